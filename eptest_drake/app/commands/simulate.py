"""``eptest-drake simulate``: the free fall of the full Diagram, its spectrum with every line identified against
the linear analysis, and the EP estimate (paper Figures 10, 11, 12); ``eptest-drake bench simulate``.

Outputs in ``out_dir``:

- ``fig10_dy_time.png``: y_A − y_B [m] in C against time (paper Figure 10) and the equivalent differential
  acceleration;
- ``fig11_spectrum.png``: its windowed amplitude spectrum (Figure 11), lines labelled;
- ``fig12_zoom.png``: the zoom around the spin frequency (Figure 12) with f_s, 2 f_s, λ and the combinations
  that could land on f_s, and the fitted EP line;
- ``fig13_fit_residual.png``: the spectrum (LPSD) of the line fit's residual against the readout-noise model,
  with the fit's χ²;
- ``fall.npz`` (every sampled output, the plant states, the spectrum), ``fall.csv`` (sensor outputs),
  ``peaks.json`` (the returned dictionary).
"""

from __future__ import annotations

import csv
import pathlib
import sys
import time
from typing import Callable, Optional

import numpy as np

from eptest_drake.analysis.campaign import model_sigma
from eptest_drake.analysis.fall_analysis import analyse_record
from eptest_drake.analysis.fit_quality import chi_square, readout_psd
from eptest_drake.analysis.simulate import ep_template, noise_sigma_mc, print_to_stderr, run_fall
from eptest_drake.config import ConfigError, intermediate_axis_message
from eptest_drake.systems.diagram import build_fall_diagram

from .. import jsonio
from ..figures import figure_name
from ..outputs import atomic_open, save_npz
from .simulate_figures import simulate_figures

__all__ = ["run", "compute", "write"]

def run(cfg, out_dir, progress: Callable[[str], None] = print_to_stderr, modes: Optional[dict] = None) -> dict:
    """Simulate the fall for ``cfg`` (``simulation.duration_s``, ``simulation.eta``), write the figures and data
    into ``out_dir`` and return the JSON-able summary (:func:`compute`'s); every warning is also printed on
    stderr."""
    out = pathlib.Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    result, rec, ana = compute(cfg, progress=progress, modes=modes)
    write(cfg, result, rec, ana, out)
    for w in ana["warnings"]:                       # on stderr even with -q: they qualify the result
        print(f"warning: {w}", file=sys.stderr, flush=True)
    return result


def write(cfg, result: dict, rec, ana: dict, out: pathlib.Path) -> None:
    """Write the figures, ``fall.npz``, ``fall.csv`` and ``peaks.json`` of a computed fall into ``out``."""
    simulate_figures(cfg, rec, ana, out, quality=result["line_fit"])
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
    jsonio.write(out / "peaks.json", result, cfg)


def compute(cfg, progress: Optional[Callable[[str], None]] = print_to_stderr, modes: Optional[dict] = None):
    """Simulate the fall for ``cfg`` and analyse it, writing nothing; returns ``(result, record, analysis)``:
    the JSON-able summary::

        {"peaks": [{"frequency_hz", "amplitude_m", "label", "linear_frequency_hz", "rel_frequency_diff",
                    "off_prediction_bins", "flagged", ...}],
         "eta_estimate", "eta_uncertainty", "eta_injected", "wall_time_s", "integrator": {...},
         "lines_identified", "record_too_short", "warnings": [...], "integrator_damping": [...], ...}

    the :class:`~eptest_drake.analysis.simulate.FallRecord` and :func:`~eptest_drake.analysis.fall_analysis.
    analyse_record`'s dictionary.  ``warnings``: a record too short to tell λ from f_s, a line a bin or more from
    its prediction, an elastic mode the integrator damps by more than 1 % over the record.
    """
    progress = progress or (lambda m: None)
    refusal = intermediate_axis_message(cfg)
    if refusal:                                      # before the fall: it has no precession line to analyse
        raise ConfigError(f"{refusal}: a fall's lines and EP estimate need a precession line")
    t0 = time.perf_counter()
    progress("simulate: building the free-fall Diagram")
    fd = build_fall_diagram(cfg)
    rec = run_fall(cfg, fd=fd, progress=progress, record_gravity=True)
    progress(f"simulate: fall done in {rec.wall_time_s:.1f} s of wall time; spectrum and EP fit")
    ana = analyse_record(cfg, rec, modes=modes, progress=progress)
    est = ana["estimate"]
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
    # with the instrument's noise on, the estimator's σ from the residual runs low or high fall to fall: its
    # covariance at the noise model's level (the campaign's σ) is reported beside it
    sigma_model = model_sigma(cfg, est, rec) if cfg.noise.active else None
    result = {
        "peaks": ana["peaks"],
        "signal_line": ana["signal"],
        "eta_estimate": est.eta,
        "eta_uncertainty": sigma,
        "eta_uncertainty_noise_mc": sigma_noise,
        "sigma_model": sigma_model,
        "sigma_model_null_reason": None if sigma_model is not None else "noise.active is false",
        "eta_uncertainty_estimator": est.sigma,
        "eta_injected": rec.eta,
        "eta_error": est.eta - rec.eta,
        "eta_uncertainty_formal": est.sigma_formal,
        "eta_uncertainty_at_fs": est.sigma_noise,
        "eta_quadrature": est.eta_quadrature,
        "eta_estimate_valid": ana["lines_identified"],
        "lines_identified": ana["lines_identified"],
        "record_too_short": ana["refusal"],
        "warnings": ana["warnings"],
        "integrator_damping": ana["integrator_damping"],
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
        "line_fit": line_fit_quality(cfg, rec, est.fit),
        "wall_time_s": rec.wall_time_s,
        "total_time_s": time.perf_counter() - t0,
        "duration_s": float(rec.t[-1]),
        "real_time_factor": float(rec.t[-1]) / rec.wall_time_s,
        "integrator": rec.integrator,
        "release_springs": rec.springs,
        "files": [figure_name(n) for n in ("fig10_dy_time", "fig11_spectrum", "fig12_zoom",
                                                   "fig13_fit_residual")]
                 + ["fall.npz", "fall.csv", "peaks.json"],
    }
    return result, rec, ana


def line_fit_quality(cfg, rec, fit) -> dict:
    """The EP line fit's quality: ``{"n_parameters", "residual_rms_m", "noise_model", "chi2", "dof",
    "chi2_reduced", "p_value"}``; χ² (:func:`~eptest_drake.analysis.fit_quality.chi_square`) against the
    readout noise of y_A − y_B (two channels, ``sensor.white_noise_m_per_rthz``, ``sensor.flicker_corner_hz``),
    None without readout noise (a noise-free record has no noise to compare with)."""
    sc = cfg.sensor
    out = {"n_parameters": int(fit.coef.size), "residual_rms_m": float(np.sqrt(np.mean(fit.residual ** 2))),
           "noise_model": None, "chi2": None, "dof": None, "chi2_reduced": None, "p_value": None}
    if sc.white_noise_m_per_rthz > 0:
        fs = (rec.t.size - 1) / (rec.t[-1] - rec.t[0])
        out["noise_model"] = {"white_m_per_rthz": sc.white_noise_m_per_rthz, "flicker_corner_hz": sc.flicker_corner_hz,
                              "channels": 2}
        out.update(chi_square(fit.residual, fs, fit.coef.size,
                              lambda f: readout_psd(f, sc.white_noise_m_per_rthz, sc.flicker_corner_hz)))
    return out


def _template(rec, ana):

    return ep_template(rec, ana["response"]["y"].real, ana["response"]["z"].real,
                       lines=ana["response"].get("lines"))
