"""``eptest-drake budget``: the error budget at the signal frequency (``budget.json``, ``budget.csv``,
``fig_budget.png`` (or ``.svg``/``.pdf``): each term as it is counted, an equivalent η with its 1 σ error bar and
its 95 % upper bound, against the goal; ``fig_tilt_requirement.png``: the release-tilt term's joint requirement;
and the line-leakage table)."""

import csv
import sys
from pathlib import Path

import numpy as np

from eptest_drake.analysis.budget import error_budget, pair_differential
from eptest_drake.model.earth_tilt import earth_tilt_eta

from .. import jsonio
from ..figures import COLORS, new_figure, save
from ..outputs import atomic_open

__all__ = ["run", "compute", "draw"]


def _counted_terms(b: dict) -> list[dict]:
    """The budget's terms as its total counts them: the capsule once (``capsule_term_counted``: the larger of the
    gravity engine's and the Diagram's estimate, which describe the same pull), the others as they are."""
    counted = b.get("capsule_term_counted", "capsule_engine")
    return [t for t in b["terms"] if t["key"] == counted] + [
        t for t in b["terms"] if t["key"] not in ("capsule_engine", "capsule_diagram")]


def _figure(b: dict, out_dir: Path) -> str:
    """``fig_budget`` in ``out_dir``: :func:`draw` on a figure of its own."""
    fig, axes = new_figure(1, 1, figsize=(9, 4.8))
    draw(axes[0][0], b)
    return save(fig, out_dir, "fig_budget")


def draw(ax, b: dict) -> None:
    """Each counted term of the budget ``b`` on ``ax`` as |η̂| with its 1 σ error bar and its 95 % upper bound
    (grey: below 3σ, an upper bound), the goal and the total's 95 % upper bound; a term that is exactly zero
    (readout noise off) is named, not drawn as a bar."""
    terms = _counted_terms(b)
    y = np.arange(len(terms))[::-1]
    nonzero = [abs(t["eta_equiv"]) for t in terms if t["eta_equiv"] != 0]
    lo = min(nonzero + [b["goal_eta"]]) / 30
    for yi, t in zip(y, terms):
        v = abs(t["eta_equiv"])
        s = t.get("sigma_eta")
        if v == 0:
            ax.text(lo * 1.3, yi, "0 (off in this configuration)", va="center", fontsize=8, color="0.3")
            continue
        ax.barh(yi, v - lo, left=lo, color=COLORS["x"] if t.get("resolved", True) else "0.7", height=0.6)
        if s:
            ax.errorbar(v, yi, xerr=[[min(s, v - lo * 1.0001)], [s]], fmt="none", ecolor="0.15", capsize=3,
                        lw=1)
        if t.get("upper_95_eta"):
            ax.plot(t["upper_95_eta"], yi, "k|", ms=12)
    ax.plot([], [], "k|", ms=12, label=r"95 % upper bound (grey bar: below 3$\sigma$)")
    ax.axvline(b["goal_eta"], color=COLORS["goal"], ls="--", label=rf"goal $\eta$ = {b['goal_eta']:g}")
    ax.axvline(b["total_upper_95_eta"], color=COLORS["total"], ls=":",
               label=f"total, 95 % upper bound {b['total_upper_95_eta']:.2g}")
    names = [t["term"].split(" (")[0] for t in terms]
    names[0] = names[0] + "\n(larger of engine and Diagram)"
    ax.set_yticks(y, names, fontsize=8)
    ax.set_ylim(-0.6, len(terms) - 0.4)
    ax.set_axisbelow(True)
    ax.set_xscale("log")
    ax.set_xlim(lo, max([b["goal_eta"] * 3, b["total_upper_95_eta"]]
                        + [abs(t["eta_equiv"]) + (t.get("sigma_eta") or 0) for t in terms]) * 1.5)
    ax.set_xlabel(r"equivalent $\eta$ at $f_s$ (error bars: 1σ, the fit's and the numerical error)")
    ax.set_title(f"Error budget at the signal frequency: goal {b['verdict']}")
    ax.legend(fontsize=7.5, loc="lower right")


def compute(cfg, progress=lambda m: None, gravity_result=None, modes=None) -> dict:
    """The budget of ``cfg`` (three η = 0 falls at two steps), writing nothing: the JSON-able dict of
    :func:`~eptest_drake.analysis.budget.error_budget`."""
    gravity_result = pair_differential(cfg) if gravity_result is None else gravity_result
    return error_budget(cfg, gravity_result, progress=progress, modes=modes)


def _tilt_figure(cfg, b: dict, out_dir: Path) -> str:
    """The release-tilt term's joint requirement as a map: |η_tilt| (closed form) over the axial CM separation Δx
    and the vertical rate error at release, its allocation's contour (the joint limit on Δx × ω_⊥,v), the two
    one-at-a-time limits, and the nominal release."""
    r = b["tilt_requirement"]
    dx0 = max(r["nominal_axial_separation_m"], 1e-7)
    w0 = max(r["nominal_rate_error_rad_s"], 1e-4)
    dx = np.geomspace(dx0 / 30, dx0 * 30, 120)
    wv = np.geomspace(w0 / 30, w0 * 30, 120)
    DX, WV = np.meshgrid(dx, wv)
    err = np.stack([np.zeros_like(WV), np.zeros_like(WV), WV], axis=-1)        # along Cz: vertical at phase 0
    pA = np.stack([DX, np.zeros_like(DX), np.zeros_like(DX)], axis=-1)
    eta = np.abs(earth_tilt_eta(cfg, rate_error_C=err, phase_deg=0.0, p_A_C=pA, p_B_C=np.zeros_like(pA)))
    fig, axes = new_figure(1, 1, figsize=(7, 5))
    ax = axes[0][0]
    cs = ax.pcolormesh(DX * 1e6, WV, np.log10(eta), shading="auto", cmap="viridis")
    fig.colorbar(cs, ax=ax, label=r"$\log_{10}|\eta_{\rm tilt}|$")
    ax.contour(DX * 1e6, WV, eta, levels=[r["allocation_eta"]], colors="w", linewidths=2)
    ax.plot([], [], "w-", lw=2, label=rf"joint limit: $|\eta_{{\rm tilt}}|$ = {r['allocation_eta']:g}")
    if r["max_axial_separation_m"]:
        ax.axvline(r["max_axial_separation_m"] * 1e6, color=COLORS["goal"], ls="--",
                   label=rf"one at a time: $\Delta x$ at the nominal $|\omega_\perp|$ = {w0:g} rad/s, all vertical")
    if r["max_vertical_rate_error_rad_s"]:
        ax.axhline(r["max_vertical_rate_error_rad_s"], color=COLORS["total"], ls=":",
                   label=rf"one at a time: $\omega_{{\perp,v}}$ at the nominal $\Delta x$ = {dx0 * 1e6:g} µm")
    ax.plot([dx0 * 1e6], [w0], "r*", ms=12, label="nominal magnitudes")
    ax.set_xscale("log")
    ax.set_yscale("log")
    ax.set_xlabel(r"axial CM separation $\Delta x$ of A and B [µm]")
    ax.set_ylabel(r"vertical rate error at release $\omega_{\perp,v}$ [rad/s]")
    ax.set_title("Release tilt x Earth's gradient: the joint requirement")
    ax.legend(fontsize=7, loc="lower left")
    return save(fig, out_dir, "fig_tilt_requirement")


def run(cfg, out_dir, progress=lambda m: None, gravity_result=None, modes=None) -> dict:
    """Compute the budget (:func:`compute`), write its files, return the JSON-able dict."""
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    b = compute(cfg, progress=progress, gravity_result=gravity_result, modes=modes)
    jsonio.write(out_dir / "budget.json", b, cfg)
    with atomic_open(out_dir / "budget.csv", "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["key", "term", "accel_m_s2", "accel_g", "eta_equiv", "sigma_eta", "resolved", "upper_95_eta",
                    "source"])
        for t in b["terms"]:
            w.writerow([t["key"], t["term"], t["accel_m_s2"], t["accel_g"], t["eta_equiv"], t["sigma_eta"],
                        t["resolved"], t["upper_95_eta"], t["source"]])
    _figure(b, out_dir)
    _tilt_figure(cfg, b, out_dir)
    for w in b["warnings"]:                          # on stderr even with -q: they qualify the result
        print(f"warning: {w}", file=sys.stderr, flush=True)
    progress(f"budget: total {b['total_eta']:.3g} ± {b['total_sigma_eta']:.2g} (95 % upper bound "
             f"{b['total_upper_95_eta']:.3g}), goal {b['goal_eta']:g}: {b['verdict']}")
    return b
