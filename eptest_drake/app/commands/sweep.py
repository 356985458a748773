"""``eptest-drake sweep``: the default release-tolerance sweeps (``bench sweep`` is in :mod:`eptest_drake.app.bench`).

:func:`run` builds four sweeps from ``cfg.sweep`` (see :class:`~eptest_drake.config.SweepConfig`), runs them in
one Dask session with :func:`~eptest_drake.analysis.sweeps.run_sweeps` (store: ``sweep.store_dir`` or
``<out>/sweep_store``, so a second call only runs what is missing), and writes

- ``sweep_rate_error.png``: peak |y_A − y_B| against the release rate error, one curve per direction, with
  the precession-related (rigid-band) part, the end-of-scale and the paper's 0.1 deg/s;
- ``sweep_cm_offset.png``: peak |y_A − y_B| against the CM offset, with the end-of-scale;
- ``sweeps.json`` (everything returned) and ``sweeps.csv`` (one row per case).

Every case is a full free fall of ``simulation.duration_s`` (or ``sweep.duration_s``) seconds.
"""

from __future__ import annotations

import csv
import json
from pathlib import Path
from typing import Callable, Optional

from eptest_drake.analysis import sweeps as S
from eptest_drake.analysis.sweeps import PAPER_RATE_TOLERANCE_DEG_S, build_default_sweeps, summarize
from eptest_drake.config import Config, dump_config, validate_sweep_grid

from ..figures import plt
from ..outputs import OutputError, atomic_open, save_png, write_text

__all__ = ["build_default_sweeps", "summarize", "run", "PAPER_RATE_TOLERANCE_DEG_S"]

_CSV_FIELDS = ["sweep", "index", "seed", "hash", "rate_error_deg_s", "rate_error_direction_deg",
               "cm_offset_A_x_m", "cm_offset_A_y_m", "cm_offset_A_z_m", "cm_offset_B_x_m", "cm_offset_B_y_m",
               "cm_offset_B_z_m", "inertia_C_x", "package_ratio", "lambda_over_spin", "peak_m", "peak_time_s",
               "peak_rigid_band_m", "amplitude_fs_m", "passed", "end_of_scale_m", "duration_s", "wall_s"]


def _write_csv(path: Path, summary: dict) -> None:
    with atomic_open(path, "w", newline="", encoding="utf-8") as f:
        w = csv.DictWriter(f, fieldnames=_CSV_FIELDS)
        w.writeheader()
        for name in ("rate_error", "cm_offset", "inertia_ratio", "monte_carlo"):
            for c in summary[name]["cases"]:
                row = {k: c.get(k) for k in _CSV_FIELDS}
                row["sweep"] = name
                for b in "AB":
                    for j, ax in enumerate("xyz"):
                        row[f"cm_offset_{b}_{ax}_m"] = repr(c[f"cm_offset_{b}_m"][j])
                row["package_ratio"] = c["package"]["ratio"]
                row["lambda_over_spin"] = c["package"]["lambda_over_spin"]
                w.writerow({k: (repr(v) if isinstance(v, float) else v) for k, v in row.items()})


def _plots(out: Path, summary: dict) -> None:
    eos = summary["end_of_scale_m"]
    r = summary["rate_error"]
    fig, ax = plt.subplots(figsize=(7, 4.5))

    def mag(c):
        return c["overrides"].get("rate_error_deg_s", c["rate_error_deg_s"])

    def ang(c):
        return c["overrides"].get("rate_error_direction_deg", c["rate_error_direction_deg"])

    dirs = sorted({ang(c) for c in r["cases"] if mag(c) > 0})
    zero = [c for c in r["cases"] if mag(c) == 0]
    for k, d in enumerate(dirs):
        cs = zero + sorted([c for c in r["cases"] if mag(c) > 0 and ang(c) == d], key=mag)
        x = [mag(c) for c in cs]
        ax.plot(x, [c["peak_m"] for c in cs], "o-", color=f"C{k}", label=f"peak, direction {d:g}° from Cy")
        ax.plot(x, [c["peak_rigid_band_m"] for c in cs], "s--", color=f"C{k}", alpha=0.6,
                label=f"rigid band (<{summary.get('rigid_band_hz', 1.0):g} Hz), {d:g}°")
    ax.axhline(eos, color="r", lw=1.5, label=f"end of scale {eos:g} m")
    ax.axvline(r["paper_deg_s"], color="k", ls=":", label=f"paper tolerance {r['paper_deg_s']} deg/s")
    lin = min([v for v in r["tolerance"]["grid"] if v > 0] or [0.01])
    ax.set_xscale("symlog", linthresh=lin)
    ax.set_xlim(-0.1 * lin, 1.5 * max(r["tolerance"]["grid"] + [r["paper_deg_s"]]))
    ax.set_yscale("log")
    ax.set_xlabel("release angular-rate error ⊥ spin axis [deg/s]")
    ax.set_ylabel("|y_A − y_B| [m]")
    ax.set_title(f"Release rate error: peak |y_A − y_B| ({summary['duration_s']:g} s fall, "
                 f"{r.get('release_springs')} release)", fontsize=10)
    ax.legend(fontsize=7, loc="center left")
    ax.grid(True, which="both", alpha=0.3)
    fig.tight_layout()
    save_png(fig, out / "sweep_rate_error.png", dpi=120)
    plt.close(fig)

    c = summary["cm_offset"]
    fig, ax = plt.subplots(figsize=(7, 4.5))
    for k, p in enumerate(c["directions"]):
        cs = sorted([q for q in c["cases"] if q.get("cm_offset_direction") == p["direction"]],
                    key=lambda q: q["cm_offset_magnitude_m"])
        x = [q["cm_offset_magnitude_m"] for q in cs]
        lab = "(" + ", ".join(f"{v:.2g}" for v in p["direction"]) + ")"
        ax.loglog(x, [q["peak_m"] for q in cs], "o-", color=f"C{k}", label=f"peak, direction {lab}")
        ax.loglog(x, [q["peak_rigid_band_m"] for q in cs], "s--", color=f"C{k}", alpha=0.5,
                  label=f"rigid band, {lab}")
        if p["interpolated_m"]:
            ax.axvline(p["interpolated_m"], color=f"C{k}", ls="-.", lw=1,
                       label=f"tolerance {lab} ≈ {p['interpolated_m']:.3g} m")
    ax.axhline(eos, color="r", lw=1.5, label=f"end of scale {eos:g} m")
    ax.axvline(1e-6, color="k", ls=":", label="paper's CM offsets (1e-6 m)")
    ax.set_xlabel(f"CM offset of proof mass {c['body']} [m]")
    ax.set_ylabel("|y_A − y_B| [m]")
    ax.set_title(f"CM offset: peak |y_A − y_B| ({summary['duration_s']:g} s fall, "
                 f"{r.get('release_springs')} release)", fontsize=10)
    ax.legend(fontsize=6.5)
    ax.grid(True, which="both", alpha=0.3)
    fig.tight_layout()
    save_png(fig, out / "sweep_cm_offset.png", dpi=120)
    plt.close(fig)


def run(cfg: Config, out_dir, workers: Optional[int] = None, scheduler: Optional[str] = None,
        progress: Optional[Callable[[str], None]] = S.stderr_progress) -> dict:
    """Run the default sweeps (:func:`build_default_sweeps`) on a local cluster of ``workers`` processes
    (default: cores) or on ``scheduler``; write the figures, ``sweeps.json`` and ``sweeps.csv`` to ``out_dir``
    and return the JSON dict (keys ``rate_error``, ``cm_offset``, ``inertia_ratio``, ``monte_carlo``, …)."""

    S.check_workers(workers)
    validate_sweep_grid(cfg)
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    store = Path(cfg.sweep.store_dir) if cfg.sweep.store_dir else out / "sweep_store"
    if not cfg.sweep.store_dir and store.is_symlink():
        raise OutputError(f"--out: {store} is a symbolic link; set sweep.store_dir to keep the store elsewhere")
    sweeps = build_default_sweeps(cfg)
    text = dump_config(cfg)
    results = S.run_sweeps(text, sweeps, workers=workers, scheduler=scheduler, store=store, progress=progress)
    summary = summarize(cfg, results)
    summary["rigid_band_hz"] = cfg.sweep.rigid_band_hz
    summary["store"] = str(store)
    summary["n_cases"] = sum(len(s.cases) for s in sweeps)
    _plots(out, summary)
    write_text(out / "sweeps.json", json.dumps(summary, indent=1))
    _write_csv(out / "sweeps.csv", summary)
    return summary
