"""Figures 10-13 of ``eptest-drake simulate``: y_A − y_B against time, its spectrum on a log-frequency axis with
every line labelled, the zoom around the spin frequency with the η goal's level and the resolution 1/T, and the
line fit's residual spectrum against the noise model with its χ²."""

import numpy as np

from eptest_drake.analysis.fit_quality import readout_psd
from eptest_drake.analysis.lines import combination_lines
from eptest_drake.analysis.lpsd import lpsd
from eptest_drake.analysis.simulate import ep_template
from eptest_drake.analysis.spectra import amplitude_spectrum

from ..figures import COLORS, label_lines, math_label, new_figure, save

__all__ = ["simulate_figures", "goal_amplitude_m"]


def _positive(a):
    """Amplitudes for a log axis: exact zeros left out (NaN), never clipped to a constant."""
    a = np.asarray(a, dtype=float)
    return np.where(a > 0, a, np.nan)


def goal_amplitude_m(eta_goal: float, response_y, g_local_m_s2: float) -> float:
    """Amplitude of y_A − y_B at f_s [m] that an EP violation η = ``eta_goal`` produces: η g |H_y| with H_y the
    accelerometer's response [m per m/s²] at f_s (the same conversion the EP fit uses).

    Source: the EP signal η g along W's vertical seen at f_s by the spinning sensor (the paper's Introduction).
    Tested in: tests/test_figures.py::test_goal_level_is_the_fitted_line_of_an_injected_goal.
    """
    return float(abs(eta_goal) * abs(response_y) * g_local_m_s2)


def _fig10(rec, out):
    t, dy = rec.t, rec.measured[:, 2]
    fig, ax = new_figure(2, 1, figsize=(10, 6.5), squeeze=True, sharex=True)
    ax[0].plot(t, dy, lw=0.6, color=COLORS["y"])
    ax[0].set_ylabel(r"$y_A - y_B$ [m]")
    ax[0].set_title(f"Figure 10 — differential displacement in C ({rec.springs} release, "
                    rf"$\eta$ = {rec.eta:g})")
    ax[1].plot(t, rec.accel, lw=0.6, color=COLORS["z"])
    ax[1].set_ylabel(r"$\omega_0^2\,(y_A - y_B)$ [m/s$^2$]")
    ax[1].set_xlabel("time [s]")
    ax[1].set_xlim(t[0], t[-1])
    return save(fig, out, "fig10_dy_time")


def _fig11(ana, f_s, T, out):
    f, A = ana["f"], ana["A"]
    fig, ax = new_figure(1, 1, figsize=(11, 7.5), squeeze=True)
    lo_f = 0.5 / T
    sel = f >= lo_f
    ax.loglog(f[sel], _positive(A[sel]), lw=0.6, color=COLORS["x"], label=r"$y_A - y_B$ (Nuttall window)")
    ax.set_xlim(lo_f, min(60.0, f[-1]))
    ymax = np.nanmax(A[sel])
    ax.set_ylim(ymax * 1e-9, ymax * 10)
    for fe in [fe for _, fe in ana["elastic"]]:
        ax.axvline(fe, color=COLORS["lines"], lw=0.6, zorder=0)
    for k, ls in ((1, "--"), (2, ":")):
        ax.axvline(k * f_s, color=COLORS["f_s"], ls=ls, lw=1)
    for i, p in enumerate(ana["peaks"]):
        ax.plot(p["frequency_hz"], p["amplitude_m"], "v", color=COLORS["f_s"], ms=4,
                label="fitted amplitude of an identified line" if i == 0 else None)
    marks = [(p["frequency_hz"], f"{math_label(p['label'])} ({p['frequency_hz']:.4g} Hz)") for p in ana["peaks"]]
    marks += [(fe, f"{lab} ({fe:.4g} Hz)") for lab, fe in ana["elastic"]
              if all(abs(fe / p["frequency_hz"] - 1) > 1e-3 for p in ana["peaks"])]
    marks += [(k * f_s, text) for k, text in ((1, f"$f_s$ = {f_s:g} Hz (signal)"), (2, f"$2f_s$ = {2 * f_s:g} Hz"))
              if all(abs(p["frequency_hz"] / (k * f_s) - 1) > 1e-3 for p in ana["peaks"])]
    label_lines(ax, marks, log=True)
    ax.set_xlabel("frequency [Hz] (spinning frame)")
    ax.set_ylabel(r"amplitude of $y_A - y_B$ [m]")
    fig.suptitle(r"Figure 11 — spectrum of $y_A - y_B$; red: $f_s$, $2f_s$; grey: elastic modes at spin "
                 "(linear analysis); ▼ the identified peaks", fontsize=10)
    ax.legend(loc="lower left")
    return save(fig, out, "fig11_spectrum")


def _fig12(cfg, rec, ana, goal_m, out):
    f, A = ana["f"], ana["A"]
    f_s = cfg.release.spin_rate_hz
    est = ana["estimate"]
    T = float(rec.t[-1] - rec.t[0])
    fig, ax = new_figure(1, 1, figsize=(11, 7), squeeze=True)
    sel = f <= 3 * f_s
    ax.semilogy(f[sel], _positive(A[sel]), lw=0.8, color=COLORS["x"], label=r"$y_A - y_B$ (Nuttall window)")
    # what is left once the fitted nuisance lines are removed, with the fitted f_s (EP) line put back
    s_t = ep_template(rec, ana["response"]["y"].real, ana["response"]["z"].real,
                      lines=ana["response"].get("lines"))
    fs_ = (rec.t.size - 1) / (rec.t[-1] - rec.t[0])
    fr, Ar = amplitude_spectrum(est.fit.residual + est.eta * s_t, fs_, win="hann2")
    rsel = fr <= 3 * f_s
    ax.semilogy(fr[rsel], _positive(Ar[rsel]), lw=0.8, color="tab:purple",
                label=r"after removing the fitted lines (EP fit kept; $\sin^4$ window)")
    lam = est.precession_hz
    top = np.nanmax(A[sel]) * 3
    marks = []
    for ln in combination_lines(f_s, lam, order=3):
        if 0 < ln.frequency_hz <= 3 * f_s:
            ax.axvline(ln.frequency_hz, color=COLORS["lines"], lw=0.6, zorder=0)
            marks.append((ln.frequency_hz, math_label(ln.name)))
    for k, ls in ((1, "--"), (2, ":")):
        ax.axvline(k * f_s, color=COLORS["f_s"], ls=ls, lw=1)
    marks += [(f_s, "$f_s$"), (2 * f_s, "$2f_s$")]
    ax.axvspan(f_s - 1 / T, f_s + 1 / T, color=COLORS["f_s"], alpha=0.08, lw=0,
               label=rf"$f_s \pm 1/T$ (resolution $1/T$ = {1 / T:.3g} Hz)")
    ax.hlines(goal_m, f_s - 3 / T, f_s + 3 / T, color=COLORS["goal"], lw=2,
              label=rf"$\eta$ goal {cfg.budget.eta_goal:g}: {goal_m:.2g} m at $f_s$")
    amp_s = abs(est.eta) * abs(ana["response"]["y"]) * rec.g_local
    if amp_s > 0:
        ax.plot([f_s], [amp_s], "o", color=COLORS["f_s"],
                label=rf"fitted EP line: $\eta$ = {est.eta:.3g} (floor {est.sigma:.2g})")
    lo = max(1e-24, 0.1 * min(est.residual_floor_m, amp_s if amp_s > 0 else np.inf, goal_m))
    ax.set_ylim(lo, top)
    ax.set_xlim(0, 3 * f_s)
    label_lines(ax, marks, log=False)
    ax.set_xlabel("frequency [Hz] (spinning frame)")
    ax.set_ylabel(r"amplitude of $y_A - y_B$ [m]")
    fig.suptitle(rf"Figure 12 — zoom around $f_s$ = {f_s:g} Hz: $\lambda$ = {lam:.5f} Hz and its combinations "
                 "(grey)", fontsize=10)
    ax.legend(fontsize=7.5, loc="lower right")
    return save(fig, out, "fig12_zoom")


def _fig13(cfg, rec, ana, quality, out):
    r = ana["estimate"].fit.residual
    fs = (rec.t.size - 1) / (rec.t[-1] - rec.t[0])
    s = lpsd(r, fs)
    fig, ax = new_figure(1, 1, figsize=(10, 6), squeeze=True)
    ax.loglog(s["f_hz"], _positive(s["asd"]), lw=1, color=COLORS["x"], label="residual of the line fit (LPSD)")
    sc = cfg.sensor
    if quality["chi2"] is not None:
        ax.loglog(s["f_hz"], np.sqrt(readout_psd(s["f_hz"], sc.white_noise_m_per_rthz, sc.flicker_corner_hz)),
                  color=COLORS["total"], ls="--", lw=1, label="readout-noise model (A and B)")
        verdict = (rf"$\chi^2$/dof = {quality['chi2']:.4g}/{quality['dof']} = {quality['chi2_reduced']:.3g}, "
                   f"p = {quality['p_value']:.2g}")
    else:
        verdict = (rf"no readout noise configured: no $\chi^2$ (residual RMS {quality['residual_rms_m']:.3g} m, "
                   "the model's own error)")
    f_s = cfg.release.spin_rate_hz
    ax.axvline(f_s, color=COLORS["f_s"], ls="--", lw=1, label=f"$f_s$ = {f_s:g} Hz")
    ax.set_xlabel("frequency [Hz] (spinning frame)")
    ax.set_ylabel(r"ASD of the residual [m/$\sqrt{\mathrm{Hz}}$]")
    ax.set_title(f"Line-fit residual ({quality['n_parameters']} parameters): {verdict}", fontsize=10)
    ax.legend(loc="lower left")
    return save(fig, out, "fig13_fit_residual")


def simulate_figures(cfg, rec, ana, out, quality=None) -> list:
    """Write Figures 10, 11, 12 and the fit residual's spectrum into ``out``; return their file names.
    ``quality``: the summary's ``line_fit`` (Figure 13 is left out without it)."""
    T = float(rec.t[-1] - rec.t[0])
    goal_m = goal_amplitude_m(cfg.budget.eta_goal, ana["response"]["y"], rec.g_local)
    names = [_fig10(rec, out), _fig11(ana, cfg.release.spin_rate_hz, T, out), _fig12(cfg, rec, ana, goal_m, out)]
    return names + ([_fig13(cfg, rec, ana, quality, out)] if quality is not None else [])
