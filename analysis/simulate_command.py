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
from typing import Callable, List, Optional

import numpy as np

from .simulate import print_to_stderr

__all__ = ["run", "bench", "identify_lines", "candidate_lines", "REPORT_REL"]

#: Lines reported: at least this fraction of the strongest fitted line (and 3 σ).
REPORT_REL = 1e-4


def candidate_lines(f_s: float, lam_hz: float, elastic, *, order: int = 3) -> List[dict]:
    """Lines the linear analysis predicts in the spinning frame: harmonics k f_s (k ≤ 4), |n f_s + m λ|
    (|n| + |m| ≤ ``order``), and each elastic mode f_i (at spin, body frame) with ±λ, ±f_s.
    ``elastic``: ``[(label, f_hz)]``.  Returns ``[{"name", "frequency_hz", "order"}]``."""
    from .simulate import combination_lines

    out = [{"name": ("f_s" if k == 1 else f"{k}f_s"), "frequency_hz": k * f_s, "order": k} for k in range(1, 5)]
    for name, f in combination_lines(f_s, lam_hz, order=order):
        n_ord = _order_of(name)
        out.append({"name": name, "frequency_hz": f, "order": n_ord})
    from .simulate import elastic_names

    for name, (lab, f) in zip(elastic_names(elastic), elastic):
        out.append({"name": name, "frequency_hz": f, "order": 1})
        for dn, df in (("+λ", lam_hz), ("-λ", -lam_hz), ("+f_s", f_s), ("-f_s", -f_s)):
            out.append({"name": f"{name}{dn}", "frequency_hz": abs(f + df), "order": 2})
    return out


def _order_of(name: str) -> int:
    import re

    total = 0
    for m in re.finditer(r"(\d*)(f_s|λ)", name):
        total += int(m.group(1)) if m.group(1) else 1
    return max(total, 1)


def identify_lines(peaks, candidates, T: float) -> List[dict]:
    """Label each peak with the predicted line nearest in frequency within max(0.5/T, 2e-3 f) (the lowest order
    among those within it).  Returns per peak ``{"label", "linear_frequency_hz", "rel_frequency_diff"}``
    (label ``"unidentified"`` when none is near)."""
    out = []
    for p in peaks:
        f = p["frequency_hz"]
        tol = max(0.5 / T, 2e-3 * f)
        near = [c for c in candidates if abs(c["frequency_hz"] - f) <= tol]
        if not near:
            out.append({"label": "unidentified", "linear_frequency_hz": None, "rel_frequency_diff": None})
            continue
        best = min(near, key=lambda c: (c["order"], abs(c["frequency_hz"] - f)))
        out.append({"label": best["name"], "linear_frequency_hz": best["frequency_hz"],
                    "rel_frequency_diff": (f - best["frequency_hz"]) / best["frequency_hz"]})
    return out


def analyse_record(cfg, rec, *, modes=None, response=None, progress: Optional[Callable] = None) -> dict:
    """Spectrum, identified peaks, EP estimate of a :class:`~eptest_drake.analysis.simulate.FallRecord`.

    ``modes``: the result of :func:`eptest_drake.analysis.modes_command.analyse` (computed if None);
    ``response``: :func:`~eptest_drake.analysis.simulate.accelerometer_response` at f_s (computed if None).
    ``peaks``: the fitted lines (:func:`~eptest_drake.analysis.simulate.estimate_eta`'s model) at least
    :data:`REPORT_REL` of the strongest and 3 σ, each labelled with the linear-analysis line it is
    (``label``, ``linear_frequency_hz``, ``rel_frequency_diff``); ``signal``: the fitted f_s line (the EP fit).
    Returns ``{"f", "A", "peaks", "signal", "estimate", "lam_linear_hz", "elastic", "response", "modes"}``.
    """
    from .modes_command import analyse
    from .simulate import accelerometer_response, estimate_eta
    from .spectra import amplitude_spectrum

    f_s = float(cfg.release.spin_rate_hz)
    if modes is None:
        if progress:
            progress("simulate: linear analysis (modes, precession) for the line labels")
        modes = analyse(cfg)
    lam = float(modes["precession"]["linearized_elastic_detector"]["body_frame_hz"])
    elastic = [(m.label, m.frequency_hz) for m in modes["spin"] if m.kind == "elastic"]
    if response is None:
        response = accelerometer_response(cfg, f_s)
    est = estimate_eta(rec, response, f_s, lam, elastic=elastic)
    T = rec.t[-1] - rec.t[0]
    fs = (rec.t.size - 1) / T
    f, A = amplitude_spectrum(rec.measured[:, 2], fs, win="nuttall")  # Figures 11/12 (lines: the fit's)
    lin_f = _linear_frequencies(f_s, lam, elastic)
    cands = candidate_lines(f_s, lam, elastic)
    big = max(a for _, _, a, _, _ in est.named_lines)
    peaks = []
    for name, fr, amp, sig, kind in est.named_lines:
        if amp < REPORT_REL * big or amp < 3.0 * sig:
            continue
        if kind == "extra":
            lab = identify_lines([{"frequency_hz": fr}], cands, T)[0]
            name, lf = lab["label"], lab["linear_frequency_hz"]
        else:
            lf = lin_f.get(name)
        peaks.append({"frequency_hz": fr, "amplitude_m": amp, "amplitude_sigma_m": sig, "label": name,
                      "kind": kind, "linear_frequency_hz": lf,
                      "rel_frequency_diff": (fr / lf - 1.0) if lf else None})
    amp_fs = abs(est.eta) * abs(response["y"]) * rec.g_local
    signal = {"frequency_hz": f_s, "amplitude_m": amp_fs,
              "amplitude_sigma_m": est.sigma * abs(response["y"]) * rec.g_local, "label": "f_s (EP signal fit)"}
    peaks.sort(key=lambda p: p["frequency_hz"])
    return {"f": f, "A": A, "peaks": peaks, "signal": signal, "estimate": est, "lam_linear_hz": lam,
            "elastic": elastic, "response": response, "modes": modes}


def _linear_frequencies(f_s, lam, elastic) -> dict:
    """Line name → frequency from the linear analysis (λ from the linearised detector, elastic modes at spin)."""
    from .simulate import _combination_coefficients, _comb_name

    out = {"2f_s": 2 * f_s}
    for n_, m_ in _combination_coefficients(4):
        out[_comb_name(n_, m_)] = abs(n_ * f_s + m_ * lam)
    from .simulate import elastic_names

    for name, (_, fe) in zip(elastic_names(elastic), elastic):
        out[name] = float(fe)
    return out


def _figures(cfg, rec, ana, out: pathlib.Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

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
    fig.savefig(out / "fig10_dy_time.png", dpi=120)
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
    fig.savefig(out / "fig11_spectrum.png", dpi=120)
    plt.close(fig)

    from .simulate import combination_lines, ep_template
    from .spectra import amplitude_spectrum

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
    for name, fc in combination_lines(f_s, lam, order=3):
        if fc <= 3 * f_s:
            ax.axvline(fc, color="0.8", lw=0.6, zorder=0)
            ax.text(fc, top, name, fontsize=6, rotation=90, va="top", color="0.4")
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
    fig.savefig(out / "fig12_zoom.png", dpi=120)
    plt.close(fig)


def run(cfg, out_dir, progress: Callable[[str], None] = print_to_stderr, modes: Optional[dict] = None) -> dict:
    """Simulate the fall for ``cfg`` (``simulation.duration_s``, ``simulation.eta``), write the figures and data
    into ``out_dir`` and return the JSON-able summary::

        {"peaks": [{"frequency_hz", "amplitude_m", "label", "linear_frequency_hz", "rel_frequency_diff", ...}],
         "eta_estimate", "eta_uncertainty", "eta_injected", "wall_time_s", "integrator": {...}, ...}
    """
    from eptest_drake.systems.diagram import build_fall_diagram

    from .simulate import run_fall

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
    np.savez_compressed(out / "fall.npz", t=rec.t, gap_changes=rec.gap, measured_displacement=rec.measured,
                        capacitances=rec.capacitances, bridge=rec.bridge, differential_acceleration=rec.accel,
                        R_WC=rec.R_WC, plant_state=rec.x, gravity_per_order=rec.gravity
                        if rec.gravity is not None else np.zeros(0), spectrum_f_hz=ana["f"],
                        spectrum_amplitude_m=ana["A"], eta_template_m=_template(rec, ana))
    with open(out / "fall.csv", "w", newline="", encoding="utf-8") as fh:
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
        from .simulate import noise_sigma_mc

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
    (out / "peaks.json").write_text(json.dumps(result, indent=1, default=float, ensure_ascii=False),
                                    encoding="utf-8")
    return result


def _template(rec, ana):
    from .simulate import ep_template

    return ep_template(rec, ana["response"]["y"].real, ana["response"]["z"].real)


def bench(cfg, progress: Callable[[str], None] = print_to_stderr) -> dict:
    """Wall time of the default fall (``simulation.duration_s``) with the full Diagram and with the bare plant
    (same integrator, step, release state and output sampling, no force sources, no sensor), in the same run.

    Returns ``{"full_diagram_s", "bare_plant_s", "ratio_full_vs_bare", "real_time_factor", "duration_s",
    "target_full_diagram_s", "num_derivative_evaluations", "integrator"}``.
    """
    from pydrake.systems.analysis import Simulator
    from pydrake.systems.framework import DiagramBuilder

    from eptest_drake.systems.diagram import build_fall_diagram
    from eptest_drake.systems.plant import build_detector_plant

    from .simulate import configure_integrator, run_fall

    sim = cfg.simulation
    T = float(sim.duration_s)
    progress("bench simulate: full Diagram")
    fd = build_fall_diagram(cfg)
    ctx = fd.release_context()
    x0 = fd.state(ctx)
    rec = run_fall(cfg, fd=fd, context=ctx, progress=None)
    full = rec.wall_time_s

    progress("bench simulate: bare plant")
    b = DiagramBuilder()
    dp = build_detector_plant(cfg.detector, b)
    d = b.Build()
    dctx = d.CreateDefaultContext()
    pctx = dp.plant.GetMyMutableContextFromRoot(dctx)
    dp.plant.SetPositionsAndVelocities(pctx, x0)
    simulator = Simulator(d, dctx)
    integ = configure_integrator(simulator, rec.integrator["name"], rec.integrator["step_s"],
                                 fixed_step=rec.integrator["fixed_step"], accuracy=sim.accuracy)
    simulator.Initialize()
    n = rec.t.size
    port = dp.plant.get_state_output_port()
    t0 = time.perf_counter()
    for i in range(1, n):
        simulator.AdvanceTo(rec.t[i])
        port.Eval(pctx)
    bare = time.perf_counter() - t0
    return {"full_diagram_s": full, "bare_plant_s": bare, "ratio_full_vs_bare": full / bare,
            "real_time_factor": T / full, "duration_s": T, "target_full_diagram_s": T,
            "full_faster_than_real_time": full < T,
            "num_derivative_evaluations": {"full": rec.integrator["num_derivative_evaluations"],
                                           "bare": int(integ.get_num_derivative_evaluations())},
            "integrator": rec.integrator}
