"""The campaign's figures (:mod:`.campaign`): η̂ per fall, η_95 against N, and the differential channel's ASD
with its parts against one noisy fall's measured spectrum."""

from __future__ import annotations

from pathlib import Path
from typing import Optional

import numpy as np

from eptest_drake.model.constants import STANDARD_GRAVITY
from eptest_drake.model.noise import differential_noise_asd

from ..figures import new_figure, save

__all__ = ["campaign_figures", "eta_figure", "sensitivity_figure", "asd_figure"]


def eta_figure(res: dict, out: Path) -> str:
    """η̂ per fall with its 1 σ bar, the injected η, the combined estimate ± σ and the reference bias."""
    fig, axes = new_figure(1, 1, figsize=(8, 4.4))
    ax = axes[0][0]
    falls = res["falls"]
    i = np.array([f["index"] for f in falls])
    ax.errorbar(i, [f["eta_estimate"] for f in falls], yerr=[f["eta_uncertainty"] for f in falls], fmt="o",
                ms=4, capsize=2, label="η̂ per fall ± 1σ")
    c = res["combined"]
    ax.axhspan(c["eta_estimate"] - c["eta_uncertainty"], c["eta_estimate"] + c["eta_uncertainty"], color="C1",
               alpha=0.25, label=f"combined {c['eta_estimate']:.3g} ± {c['eta_uncertainty']:.2g}")
    ax.axhline(res["eta_injected"], color="k", lw=1, label=f"injected η = {res['eta_injected']:.3g}")
    b = res["systematic"]["eta_bias"]
    ax.axhline(res["eta_injected"] + b, color="C3", ls="--", lw=1,
               label=f"injected + common bias ({b:.2g}, noise-free reference)")
    ax.set_xlabel("fall")
    ax.set_ylabel("η̂")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7)
    ax.set_title(f"Campaign of {len(falls)} falls: each fall's EP estimate", fontsize=10)
    return save(fig, out, "fig_campaign_eta")


def sensitivity_figure(res: dict, out: Path) -> str:
    """η_95 against N (log-log) with the goal, the common bias and the campaign's own point."""
    fig, axes = new_figure(1, 1, figsize=(7, 4.4))
    ax = axes[0][0]
    n = [p["falls"] for p in res["eta_95_vs_n"]]
    v = [p["eta_95"] for p in res["eta_95_vs_n"]]
    ax.loglog(n, v, "-", label="η_95(N) = |b| + 1.96 σ₁/√N")
    ax.axhline(res["goal_eta"], color="r", ls="--", lw=1, label=f"goal {res['goal_eta']:.2g}")
    b = abs(res["systematic"]["eta_bias"])
    if b > 0:
        ax.axhline(b, color="C3", ls=":", lw=1, label=f"common bias |b| = {b:.2g}")
    ax.plot([res["n_falls"]], [res["eta_95"]], "ko", label=f"this campaign (N = {res['n_falls']})")
    need = res["falls_needed_for_goal"]
    if need:
        ax.axvline(need, color="C2", ls="--", lw=1, label=f"falls needed: {need}")
    ax.set_xlabel("falls N")
    ax.set_ylabel("η reached at 95 %")
    ax.grid(alpha=0.3, which="both")
    ax.legend(fontsize=7)
    ax.set_title("Campaign sensitivity against its size", fontsize=10)
    return save(fig, out, "fig_campaign_sensitivity")


def asd_figure(icfg, out: Path, record=None) -> str:
    """The model ASD of the differential channel in g/√Hz (readout, Brownian force of A and of B, total) and,
    given a noisy fall's result ``record`` (its ``welch_df_hz`` and ``welch_asd_m_s2``: the Welch ASD of its
    measured ω0² (y_A − y_B)), that spectrum (the fall's lines on top)."""
    fig, axes = new_figure(1, 1, figsize=(8, 4.6))
    ax = axes[0][0]
    f = np.geomspace(0.02, 0.5 * icfg.simulation.sample_rate_hz, 400)
    m = differential_noise_asd(icfg, f)
    if record is not None:
        asd = np.asarray(record["welch_asd_m_s2"], float)
        fw = np.arange(asd.size) * float(record["welch_df_hz"])
        ax.loglog(fw[1:], asd[1:] / STANDARD_GRAVITY, color="0.6", lw=0.8,
                  label="one noisy fall: ω0² (y_A − y_B), Welch")
    for k, lab in (("readout", "readout (both channels)"), ("thermal_A", "Brownian force, A"),
                   ("thermal_B", "Brownian force, B"), ("total", "model total")):
        ax.loglog(f, m[f"{k}_m_s2"] / STANDARD_GRAVITY, lw=2 if k == "total" else 1, label=lab,
                  ls="--" if k == "thermal_B" else "-")
    f_s = icfg.release.spin_rate_hz
    ax.axvline(f_s, color="k", ls=":", lw=1, label=f"f_s = {f_s:g} Hz")
    ax.set_xlabel("frequency [Hz]")
    ax.set_ylabel("acceleration ASD [g/√Hz]")
    ax.grid(alpha=0.3, which="both")
    ax.legend(fontsize=7)
    ax.set_title("Differential channel: noise model (valid below the 3 Hz torsion) and a fall", fontsize=10)
    return save(fig, out, "fig_noise_asd")


def campaign_figures(res: dict, icfg, out: Path, record: Optional[object] = None) -> list:
    """The three figures; returns their file names."""
    return [eta_figure(res, out), sensitivity_figure(res, out), asd_figure(icfg, out, record)]
