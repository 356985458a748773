"""The campaign's figures (:mod:`.campaign`): η̂ per fall, η_95 against N, and the differential channel's ASD
with its parts against one noisy fall's measured spectrum."""

from __future__ import annotations

from pathlib import Path
from typing import Optional

import numpy as np
from matplotlib.ticker import MaxNLocator

from eptest_drake.analysis.lpsd import lpsd
from eptest_drake.model.constants import STANDARD_GRAVITY
from eptest_drake.model.noise import differential_noise_asd

from ..figures import new_figure, save

__all__ = ["campaign_figures", "eta_figure", "sensitivity_figure", "asd_figure", "draw_eta", "draw_noise_asd"]


def eta_figure(res: dict, out: Path) -> str:
    """``fig_campaign_eta``: :func:`draw_eta` on a figure of its own."""
    fig, axes = new_figure(1, 1, figsize=(8, 4.4))
    draw_eta(axes[0][0], res)
    return save(fig, out, "fig_campaign_eta")


def draw_eta(ax, res: dict) -> None:
    """η̂ per fall with its 1 σ bar, the injected η, the combined estimate ± σ and the reference bias; the
    falls on integer ticks."""
    falls = res["falls"]
    i = np.array([f["index"] for f in falls])
    ax.errorbar(i, [f["eta_estimate"] for f in falls], yerr=[f["eta_uncertainty"] for f in falls], fmt="o",
                ms=4, capsize=2, label=r"$\hat\eta$ per fall $\pm 1\sigma$")
    c = res["combined"]
    ax.axhspan(c["eta_estimate"] - c["eta_uncertainty"], c["eta_estimate"] + c["eta_uncertainty"], color="C1",
               alpha=0.25, label=f"combined {c['eta_estimate']:.3g} ± {c['eta_uncertainty']:.2g}")
    ax.axhline(res["eta_injected"], color="k", lw=1, label=rf"injected $\eta$ = {res['eta_injected']:.3g}")
    b = res["systematic"]["eta_bias"]
    ax.axhline(res["eta_injected"] + b, color="C3", ls="--", lw=1,
               label=f"injected + common bias ({b:.2g}, noise-free reference)")
    ax.xaxis.set_major_locator(MaxNLocator(integer=True))
    ax.set_xlabel("fall")
    ax.set_ylabel(r"$\hat\eta$")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7)
    ax.set_title(f"Campaign of {len(falls)} falls: each fall's EP estimate", fontsize=10)


def sensitivity_figure(res: dict, out: Path) -> str:
    """η_95 against N (log-log) with the goal, the common bias and the campaign's own point."""
    fig, axes = new_figure(1, 1, figsize=(7, 4.4))
    ax = axes[0][0]
    n = [p["falls"] for p in res["eta_95_vs_n"]]
    v = [p["eta_95"] for p in res["eta_95_vs_n"]]
    ax.loglog(n, v, "-", label=r"$\eta_{95}(N) = |b| + z_{0.975}\,\sigma_1/\sqrt{N}$")
    ax.axhline(res["goal_eta"], color="r", ls="--", lw=1, label=f"goal {res['goal_eta']:.2g}")
    b = abs(res["systematic"]["eta_bias"])
    if b > 0:
        ax.axhline(b, color="C3", ls=":", lw=1, label=f"common bias |b| = {b:.2g}")
    ax.plot([res["n_falls"]], [res["eta_95"]], "ko", label=f"this campaign (N = {res['n_falls']})")
    need = res["falls_needed_for_goal"]
    if need:
        ax.axvline(need, color="C2", ls="--", lw=1, label=f"falls needed: {need}")
    ax.set_xlabel("falls $N$")
    ax.set_ylabel(r"$\eta$ reached at 95 %")
    ax.grid(alpha=0.3, which="both")
    ax.legend(fontsize=7)
    ax.set_title("Campaign sensitivity against its size", fontsize=10)
    return save(fig, out, "fig_campaign_sensitivity")


def asd_figure(icfg, out: Path, noisy=None, clean=None) -> str:
    """``fig_noise_asd``: :func:`draw_noise_asd` on a figure of its own."""
    fig, axes = new_figure(1, 1, figsize=(8, 4.6))
    draw_noise_asd(axes[0][0], icfg, noisy, clean)
    return save(fig, out, "fig_noise_asd")


def draw_noise_asd(ax, icfg, noisy=None, clean=None) -> None:
    """The model ASD of the differential channel in g/√Hz on ``ax`` (readout, Brownian force of A and of B,
    total; every part drawn with its own colour and style), and, given a noisy fall's record ``noisy`` and its
    noise-free twin ``clean`` (the same release, :func:`~eptest_drake.app.commands.campaign.noise_twin_records`),
    the log-frequency PSD estimate (:func:`~eptest_drake.analysis.lpsd.lpsd`) of the noise alone,
    ω0² (y_A − y_B) noisy minus clean, from the record's lowest resolvable frequency 2/T up."""
    f_top = 0.5 * icfg.simulation.sample_rate_hz
    f_lo = 0.02
    if noisy is not None and clean is not None:
        fs = (noisy.t.size - 1) / (noisy.t[-1] - noisy.t[0])
        est = lpsd(noisy.accel - clean.accel, fs, n_freq=150)
        f_lo = float(est["f_hz"][0])
        ax.loglog(est["f_hz"], est["asd"] / STANDARD_GRAVITY, color="0.45", lw=1.0, marker=".", ms=2.5,
                  label=r"one fall: $\omega_0^2(y_A - y_B)$, noisy $-$ noise-free twin (LPSD)", zorder=2)
    f = np.geomspace(f_lo, f_top, 400)
    m = differential_noise_asd(icfg, f)
    parts = (("readout", "readout (both channels)", "tab:blue", "-", 1.2),
             ("thermal_A", "Brownian force, A", "tab:orange", "-", 2.6),
             ("thermal_B", "Brownian force, B", "tab:green", (0, (4, 3)), 1.4),
             ("total", "model total", "black", "-", 1.6))
    for k, lab, c, ls, lw in parts:
        ax.loglog(f, m[f"{k}_m_s2"] / STANDARD_GRAVITY, color=c, ls=ls, lw=lw, label=lab, zorder=3)
    f_s = icfg.release.spin_rate_hz
    ax.axvline(f_s, color="tab:red", ls=":", lw=1, label=rf"$f_s$ = {f_s:g} Hz")
    ax.set_xlabel("frequency [Hz]")
    ax.set_ylabel(r"acceleration ASD [g/$\sqrt{\mathrm{Hz}}$]")
    ax.grid(alpha=0.3, which="both")
    ax.legend(fontsize=7)
    ax.set_title("Differential channel: noise model (valid below the 3 Hz torsion)"
                 + (" and one fall's noise" if noisy is not None and clean is not None else ""), fontsize=10)


def campaign_figures(res: dict, icfg, out: Path, noisy=None, clean=None) -> list:
    """The three figures; returns their file names."""
    return [eta_figure(res, out), sensitivity_figure(res, out), asd_figure(icfg, out, noisy, clean)]
