"""``eptest-drake simulate``: the free fall of the full Diagram, its spectrum with every line identified against
the linear analysis, and the EP estimate (paper Figures 10, 11, 12); ``eptest-drake bench simulate``.

Outputs in ``out_dir``:

- ``fig10_dy_time.png``: y_A − y_B [m] in C against time (paper Figure 10) and the equivalent differential
  acceleration;
- ``fig11_spectrum.png``: its windowed amplitude spectrum (Figure 11), lines labelled;
- ``fig12_zoom.png``: the zoom around the spin frequency (Figure 12) with f_s, 2 f_s, λ and the combinations
  that could land on f_s, and the fitted EP line;
- ``fall.npz`` (every sampled output, the plant states, the spectrum), ``fall.csv`` (sensor outputs),
  ``peaks.json`` (the returned dictionary).
"""

from __future__ import annotations

import csv
import json
import pathlib
import time
from typing import Callable, Optional

import numpy as np

from eptest_drake.analysis.fall_analysis import analyse_record
from eptest_drake.analysis.lines import combination_lines
from eptest_drake.analysis.simulate import ep_template, noise_sigma_mc, print_to_stderr, run_fall
from eptest_drake.analysis.spectra import amplitude_spectrum
from eptest_drake.systems.diagram import build_fall_diagram

from ..figures import plt
from ..outputs import atomic_open, save_npz, save_png, write_text

__all__ = ["run"]

def _figures(cfg, rec, ana, out: pathlib.Path) -> None:
    t, dy = rec.t, rec.measured[:, 2]
    f_s = cfg.release.spin_rate_hz
    est = ana["estimate"]
    fig, ax = plt.subplots(2, 1, figsize=(10, 6.5), sharex=True, constrained_layout=True)
    ax[0].plot(t, dy, lw=0.6)
    ax[0].set_ylabel("y_A − y_B [m]")
    ax[0].set_title(f"Figure 10 — differential displacement in C ({rec.springs} release, η = {rec.eta:g})")
    ax[1].plot(t, rec.accel, lw=0.6, color="tab:green")
    ax[1].set_ylabel("ω0² (y_A − y_B) [m/s²]")
    ax[1].set_xlabel("time [s]")
    for a in ax:
        a.grid(alpha=0.3)
    save_png(fig, out / "fig10_dy_time.png", dpi=120)
    plt.close(fig)

    f, A = ana["f"], ana["A"]
    fig, ax = plt.subplots(figsize=(11, 6), constrained_layout=True)
    ax.semilogy(f, np.maximum(A, 1e-30), lw=0.6)
    for p in ana["peaks"]:
        ax.plot(p["frequency_hz"], p["amplitude_m"], "v", color="tab:red", ms=4)
        ax.annotate(p["label"], (p["frequency_hz"], p["amplitude_m"]), fontsize=6, rotation=60,
                    xytext=(2, 4), textcoords="offset points")
    for lab, fe in ana["elastic"]:
        ax.axvline(fe, color="0.85", lw=0.6, zorder=0)
    ax.set_xlim(0, min(60.0, f[-1]))
    ymax = max(A.max(), 1e-30)
    ax.set_ylim(ymax * 1e-9, ymax * 5)
    ax.set_xlabel("frequency [Hz] (spinning frame)")
    ax.set_ylabel("amplitude of y_A − y_B [m] (Nuttall window)")
    ax.set_title("Figure 11 — spectrum of y_A − y_B; grey: elastic modes at spin (linear analysis)")
    ax.grid(alpha=0.3, which="both")
    save_png(fig, out / "fig11_spectrum.png", dpi=120)
    plt.close(fig)


    fig, ax = plt.subplots(figsize=(11, 6), constrained_layout=True)
    sel = f <= 3 * f_s
    ax.semilogy(f[sel], np.maximum(A[sel], 1e-30), lw=0.8, label="y_A − y_B (Nuttall window)")
    # what is left once the fitted nuisance lines are removed, with the fitted f_s (EP) line put back
    s_t = ep_template(rec, ana["response"]["y"].real, ana["response"]["z"].real)
    fs_ = (rec.t.size - 1) / (rec.t[-1] - rec.t[0])
    fr, Ar = amplitude_spectrum(est.fit.residual + est.eta * s_t, fs_, win="hann2")
    rsel = fr <= 3 * f_s
    ax.semilogy(fr[rsel], np.maximum(Ar[rsel], 1e-30), lw=0.8, color="tab:purple",
                label="after removing the fitted lines (EP fit kept; sin⁴ window)")
    lam = est.precession_hz
    top = A[sel].max() * 3
    for ln in combination_lines(f_s, lam, order=3):
        if ln.frequency_hz <= 3 * f_s:
            ax.axvline(ln.frequency_hz, color="0.8", lw=0.6, zorder=0)
            ax.text(ln.frequency_hz, top, ln.name, fontsize=6, rotation=90, va="top", color="0.4")
    for k, ls in ((1, "--"), (2, ":")):
        ax.axvline(k * f_s, color="tab:red", ls=ls, lw=1)
    amp_s = abs(est.eta) * abs(ana["response"]["y"]) * rec.g_local
    ax.plot([f_s], [max(amp_s, 1e-30)], "o", color="tab:red",
            label=f"fitted EP line: η = {est.eta:.3g} (floor {est.sigma:.2g})")
    lo = max(1e-24, 0.1 * min(est.residual_floor_m, amp_s if amp_s > 0 else np.inf))
    ax.set_ylim(lo, top * 3)
    ax.set_xlabel("frequency [Hz]")
    ax.set_ylabel("amplitude of y_A − y_B [m]")
    ax.set_title(f"Figure 12 — zoom around f_s = {f_s:g} Hz: λ = {lam:.5f} Hz and its combinations (grey)")
    ax.legend(fontsize=8, loc="upper right")
    ax.grid(alpha=0.3, which="both")
    save_png(fig, out / "fig12_zoom.png", dpi=120)
    plt.close(fig)


def run(cfg, out_dir, progress: Callable[[str], None] = print_to_stderr, modes: Optional[dict] = None) -> dict:
    """Simulate the fall for ``cfg`` (``simulation.duration_s``, ``simulation.eta``), write the figures and data
    into ``out_dir`` and return the JSON-able summary::

        {"peaks": [{"frequency_hz", "amplitude_m", "label", "linear_frequency_hz", "rel_frequency_diff", ...}],
         "eta_estimate", "eta_uncertainty", "eta_injected", "wall_time_s", "integrator": {...}, ...}
    """


    out = pathlib.Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    t0 = time.perf_counter()
    progress("simulate: building the free-fall Diagram")
    fd = build_fall_diagram(cfg)
    rec = run_fall(cfg, fd=fd, progress=progress, record_gravity=True)
    progress(f"simulate: fall done in {rec.wall_time_s:.1f} s of wall time; spectrum and EP fit")
    ana = analyse_record(cfg, rec, modes=modes, progress=progress)
    est = ana["estimate"]
    _figures(cfg, rec, ana, out)
    save_npz(out / "fall.npz", t=rec.t, gap_changes=rec.gap, measured_displacement=rec.measured,
                        capacitances=rec.capacitances, bridge=rec.bridge, differential_acceleration=rec.accel,
                        R_WC=rec.R_WC, plant_state=rec.x, gravity_per_order=rec.gravity
                        if rec.gravity is not None else np.zeros(0), spectrum_f_hz=ana["f"],
                        spectrum_amplitude_m=ana["A"], eta_template_m=_template(rec, ana))
    with atomic_open(out / "fall.csv", "w", newline="", encoding="utf-8") as fh:
        w = csv.writer(fh)
        w.writerow(["t_s", "y_A_m", "y_B_m", "y_A_minus_y_B_m", "measured_y_A_minus_y_B_m", "C_A_plus_F",
                    "C_A_minus_F", "C_B_plus_F", "C_B_minus_F", "bridge_A", "bridge_B", "diff_accel_m_s2"])
        for i in range(rec.t.size):
            w.writerow([f"{rec.t[i]:.4f}"] + [f"{v:.10e}" for v in (*rec.gap[i], rec.measured[i, 2],
                                                                    *rec.capacitances[i], *rec.bridge[i],
                                                                    rec.accel[i])])
    sigma = est.sigma
    sigma_noise = None
    if cfg.sensor.white_noise_m_per_rthz > 0:
        # with readout noise the fit's own error estimates run low (its nuisance lines next to f_s absorb part of
        # the noise): add the Monte Carlo scatter of the same estimator over noise realisations
        progress("simulate: readout-noise Monte Carlo of the EP fit")
        sigma_noise = noise_sigma_mc(rec, ana["response"], cfg.release.spin_rate_hz, ana["lam_linear_hz"],
                                     cfg.sensor.white_noise_m_per_rthz, elastic=ana["elastic"],
                                     corner_hz=cfg.sensor.flicker_corner_hz, seed=cfg.sensor.noise_seed + 1)
        sigma = float(np.hypot(sigma, sigma_noise))
    result = {
        "peaks": ana["peaks"],
        "signal_line": ana["signal"],
        "eta_estimate": est.eta,
        "eta_uncertainty": sigma,
        "eta_uncertainty_noise_mc": sigma_noise,
        "eta_injected": rec.eta,
        "eta_error": est.eta - rec.eta,
        "eta_uncertainty_formal": est.sigma_formal,
        "peak_dy_m": float(np.abs(rec.dy).max()),
        "release_rate_error_rad_s": float(np.hypot(cfg.release.rate_error_rad_s[1], cfg.release.rate_error_rad_s[2])),
        "precession_hz": {"simulated": est.precession_hz, "linear": ana["lam_linear_hz"],
                          "rel_diff": est.precession_hz / ana["lam_linear_hz"] - 1.0},
        "accelerometer_response_s2": {"y": [ana["response"]["y"].real, ana["response"]["y"].imag],
                                      "z": [ana["response"]["z"].real, ana["response"]["z"].imag]},
        "omega0_rad_s": float(np.sqrt(rec.omega0_sq)),
        "g_local_m_s2": rec.g_local,
        "residual_floor_m": est.residual_floor_m,
        "nuisance_lines": est.to_dict()["nuisance_lines"],
        "wall_time_s": rec.wall_time_s,
        "total_time_s": time.perf_counter() - t0,
        "duration_s": float(rec.t[-1]),
        "real_time_factor": float(rec.t[-1]) / rec.wall_time_s,
        "integrator": rec.integrator,
        "release_springs": rec.springs,
        "files": ["fig10_dy_time.png", "fig11_spectrum.png", "fig12_zoom.png", "fall.npz", "fall.csv",
                  "peaks.json"],
    }
    write_text(out / "peaks.json", json.dumps(result, indent=1, default=float, ensure_ascii=False))
    return result


def _template(rec, ana):

    return ep_template(rec, ana["response"]["y"].real, ana["response"]["z"].real)
