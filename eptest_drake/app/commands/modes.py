"""``eptest-drake modes``: natural frequencies (Figure 9), gyroscopic spectrum at spin, precession and
commensurability of the default (or configured) detector; ``eptest-drake bench modes``: timings.

Outputs in ``out_dir``: ``fig9_modes.png`` (or ``.svg``/``.pdf``; modes at rest and at steady spin, with labels; f_s, 2 f_s and λ
marked), ``modes.json`` (everything, including mode shapes and every line), ``modes.csv`` (one row per mode,
rest and spin), ``lines.csv`` (the commensurability table).
"""

from __future__ import annotations

import csv
import pathlib
import sys

import numpy as np

from eptest_drake.analysis.linear_analysis import linear_analysis

from .. import jsonio
from ..figures import COLORS, new_figure, save
from ..outputs import atomic_open

__all__ = ["run", "compute", "draw"]

TWO_PI = 2.0 * np.pi


def _summary(res: dict) -> dict:
    comm = res["commensurability"]
    short = None
    if comm is not None:                       # None: no precession (an intermediate-axis spin)
        short = {k: v for k, v in comm.items() if k not in ("lines",)}
        short["flagged"] = comm["flagged"][:20]
    return {
        "modes": [{"frequency_hz": m.frequency_hz, "label": m.label} for m in res["rest"]],
        "modes_at_spin": [{"frequency_hz": m.frequency_hz, "label": m.label, "growth_rate_1_per_s":
                           float(m.eigenvalue.real)} for m in res["spin"]],
        "precession": res["precession"],
        "commensurability": short,
        "torsion_hz": res["torsion"],
        "checks": res["checks"],
        "warnings": res.get("warnings", []),
    }


def _figure(res: dict, out_dir: pathlib.Path, f_s: float) -> str:
    panels = (("at rest", res["rest"], ""), (f"at steady spin {f_s:g} Hz", res["spin"], "spinning frame; "))
    fig, axes = new_figure(1, 2, figsize=(13, 7), squeeze=True)
    for ax, (title, modes, note) in zip(axes, panels):
        draw(ax, modes, res["precession"]["body_frame_hz"], f_s, title, note)
    fig.suptitle("Figure 9 — detector natural frequencies (paper: 2.999 Hz differential, 3.486 Hz common torsion)")
    return save(fig, out_dir, "fig9_modes")


def draw(ax, modes, lam, f_s: float, title: str = "at rest", note: str = "") -> None:
    """The modes (:class:`~eptest_drake.analysis.modes.Mode` list) above 1 µHz on ``ax``, one row each on a log
    frequency axis [Hz], elastic modes blue, with $f_s$, $2f_s$ and λ (``lam`` [Hz], None: no precession)."""
    shown = [m for m in modes if m.frequency_hz > 1e-6]
    n0 = len(modes) - len(shown)
    ys = np.arange(len(shown))
    cols = ["tab:blue" if m.kind == "elastic" else "tab:gray" for m in shown]
    ax.scatter([m.frequency_hz for m in shown], ys, c=cols, zorder=3)
    for y, m in zip(ys, shown):
        ax.hlines(y, 1e-2, m.frequency_hz, color="0.85", lw=0.8, zorder=1)
    ax.set_yticks(ys, [f"{m.label}  ({m.frequency_hz:.5g} Hz)" for m in shown], fontsize=8)
    ax.set_xscale("log")
    ax.set_xlim(2e-2, 100)
    marks = ((f_s, "$f_s$", "--"), (2 * f_s, "$2f_s$", ":"))
    marks += () if lam is None else ((lam, r"$\lambda$", "-."),)
    for f, name, ls in marks:
        ax.axvline(f, color=COLORS["f_s"], ls=ls, lw=1)
        ax.text(f, 0.5, f" {name} = {f:.4g} Hz", color=COLORS["f_s"], fontsize=8, rotation=90, va="center",
                ha="right", transform=ax.get_xaxis_transform())
    ax.set_xlabel("frequency [Hz]")
    ax.set_title(f"Natural frequencies {title}\n({note}+{n0} rigid-body modes at 0 Hz)", fontsize=10)
    ax.grid(True, which="both", axis="x", alpha=0.3)


def compute(cfg, analysis: dict | None = None):
    """Modes, precession and commensurability of ``cfg``, writing nothing: ``(summary, full, analysis)``, the
    JSON-able summary of :func:`run`, the ``modes.json`` content and :func:`~eptest_drake.analysis.
    linear_analysis.linear_analysis`'s dictionary."""
    res = linear_analysis(cfg) if analysis is None else analysis
    summary = _summary(res)
    full = dict(summary)
    full["modes"] = [m.to_dict() for m in res["rest"]]
    full["modes_at_spin"] = [m.to_dict() for m in res["spin"]]
    full["commensurability"] = res["commensurability"]
    return summary, full, res


def run(cfg, out_dir: pathlib.Path, analysis: dict | None = None) -> dict:
    """Compute modes, precession and commensurability for ``cfg`` (a :class:`~eptest_drake.config.Config`),
    write ``fig9_modes.png``, ``modes.json``, ``modes.csv`` and ``lines.csv`` in ``out_dir``, and return the
    JSON-able summary ``{"modes": [{"frequency_hz", "label"}, ...] (at rest), "modes_at_spin": [...],
    "precession": {"body_frame_hz", "inertial_nutation_hz", "spinner", "direction", ...},
    "commensurability": {"ok", "closest_bins", "paper_condition", ...}, "torsion_hz", "checks", "warnings"}``
    (an intermediate-axis spin: ``precession.divergence_rate_1_per_s``, no commensurability (null), a warning,
    also printed on stderr)."""
    out_dir = pathlib.Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    summary, full, res = compute(cfg, analysis)
    jsonio.write(out_dir / "modes.json", full, cfg)
    with atomic_open(out_dir / "modes.csv", "w", newline="", encoding="utf-8") as f:
        w = csv.writer(f)
        w.writerow(["state", "index", "frequency_hz", "label", "kind", "growth_rate_1_per_s", "relative_energy"])
        for state, modes in (("rest", res["rest"]), ("spin", res["spin"])):
            for i, m in enumerate(modes):
                w.writerow([state, i, f"{m.frequency_hz:.9g}", m.label, m.kind, f"{m.eigenvalue.real:.3g}",
                            f"{m.energy['relative']:.3g}"])
    with atomic_open(out_dir / "lines.csv", "w", newline="", encoding="utf-8") as f:
        w = csv.writer(f)
        w.writerow(["name", "frequency_hz", "order", "dist_fs_hz", "bins_fs", "dist_2fs_hz", "bins_2fs", "flagged"])
        for l in (res["commensurability"] or {}).get("lines", []):
            w.writerow([l["name"], f"{l['frequency_hz']:.9g}", l["order"], f"{l['dist_fs_hz']:.6g}",
                        f"{l['bins_fs']:.4g}", f"{l['dist_2fs_hz']:.6g}", f"{l['bins_2fs']:.4g}", l["flagged"]])
    _figure(res, out_dir, float(cfg.release.spin_rate_hz))
    for msg in summary["warnings"]:                  # on stderr even with -q: they qualify the result
        print(f"warning: {msg}", file=sys.stderr, flush=True)
    return summary
