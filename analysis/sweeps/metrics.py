"""What one case measures: a full free fall of the detector reduced to a few numbers (:func:`evaluate_case`).

From the differential displacement ``y_A − y_B`` [m] logged by the project's free-fall runner
(:func:`eptest_drake.analysis.simulate.run_fall`: the sensor's noise-free gap changes, i.e. the displacement
along Cy, relative to the case C, of each proof mass's sensed point): ``peak_m`` = max |y_A − y_B| over the fall
(the static centrifugal deflection included: it uses up the range as well); ``peak_rigid_band_m`` = the same
after a zero-phase low-pass at ``sweep.rigid_band_hz`` (the precession-related part, below the elastic modes);
``amplitude_fs_m`` = the amplitude at the spin frequency f_s from the project's windowed least-squares line fit
(f_s + quadratic drift + the predicted precession lines λ, 2λ and the strongest detected lines below the
rigid-band corner as nuisance lines, except those within ``modes.flag_within_bins`` bins of f_s) and
``eta_equivalent_fs`` = ω0² A / g; ``passed`` = ``peak_m <= budget.end_of_scale_m``.  The release follows
``simulation.release_springs`` (``equilibrium``: proof masses released in their spinning equilibrium;
``relaxed``: springs unstretched, the paper's conservative case with undamped transients).

:func:`plant_differential_displacement` is an independent reference for the runner (the bare plant in its own
Drake simulator); :data:`METRIC_VERSION` and :data:`RUNNER_NAME` name what produced a result and enter the
store key.
"""

from __future__ import annotations

import math
from typing import List, Optional, Sequence, Tuple

import numpy as np
from pydrake.math import RollPitchYaw
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import VectorLogSink
from scipy.signal import butter, sosfiltfilt

from eptest_drake.analysis.simulate import FallRecord, configure_integrator, run_fall
from eptest_drake.analysis.spectra import amplitude_spectrum, find_peaks, fit_lines
from eptest_drake.config import Config
from eptest_drake.model.package import package_mass_properties as package_inertia_from_config
from eptest_drake.systems.plant import build_detector_plant, release_state

from .cases import DEG, effective_config

__all__ = ["METRIC_VERSION", "RUNNER_NAME", "RESULT_KEYS", "package_mass_properties", "simulate_case",
           "differential_displacement", "plant_differential_displacement", "lockin_fit", "detected_lines",
           "rigid_band_peak", "evaluate_case", "run_case"]

#: version of what :func:`evaluate_case` computes (part of the store key: bump it when a metric changes)
METRIC_VERSION = "sweeps-metric-4"
#: the simulation that produces a case's record (part of the store key)
RUNNER_NAME = "analysis.simulate.run_fall/gap_changes"
#: the keys of :func:`evaluate_case`'s dict (what a stored record's result must hold)
RESULT_KEYS = ("peak_m", "peak_time_s", "peak_rigid_band_m", "amplitude_fs_m", "amplitude_fs_sigma_m",
               "phase_fs_rad", "eta_equivalent_fs", "eta_goal", "fit_nuisance_hz", "fit_residual_rms_m",
               "release_springs", "omega0_sq", "g_local_m_s2", "end_of_scale_m", "passed", "rate_error_rad_s",
               "rate_error_deg_s", "rate_error_direction_deg", "cm_offset_A_m", "cm_offset_B_m", "cm_offset_diff_m",
               "inertia_C_x", "package", "duration_s", "n_samples", "runner")


def package_mass_properties(cfg: Config) -> dict:
    """Mass, CM (from Co, in C) and inertia about the CM (in C) of the rest package (A, B, C with their
    origins at Co, axes aligned) from the config alone (numpy, no Drake); with the precession of a spin
    about Cx: ``I_x``, ``I_t`` (mean transverse moment), ``ratio`` = I_x/I_t, ``lambda_rad_s`` (body-frame
    precession ω_s (I_t − I_x)/I_t, negative = retrograde) and ``lambda_over_spin``.

    Source: parallel-axis theorem I = Σ_b [I_b + m_b (|r_b|² 1 − r_b r_bᵀ)], r_b = p_b − p_cm; body-frame
    precession rate of a torque-free axisymmetric body (Goldstein, Classical Mechanics, section 5.6).
    Tested in: tests/test_sweeps.py::test_package_mass_properties_match_drake
    """
    pk = package_inertia_from_config(cfg.detector)        # the core's parallel-axis sum
    M, cm, I = pk.mass_kg, pk.p_CoScm_C_m, pk.I_SScm_C
    ws = 2 * math.pi * cfg.release.spin_rate_hz
    Ix, It = pk.I_x, pk.I_t
    lam = ws * (It - Ix) / It
    return {"mass_kg": float(M), "p_CoScm_C_m": cm.tolist(), "I_C": I.tolist(), "I_x": Ix, "I_t": It,
            "ratio": Ix / It, "lambda_rad_s": float(lam), "lambda_over_spin": float(lam / ws)}


def simulate_case(cfg: Config) -> FallRecord:
    """The free fall of ``cfg`` with the project's runner (:func:`eptest_drake.analysis.simulate.run_fall`,
    silent, no plant states logged): its record carries y_A − y_B (``dy``), ω0², the local g and the release
    mode."""
    return run_fall(cfg, progress=None, record_states=False)


def _t_dy(rec: FallRecord) -> Tuple[np.ndarray, np.ndarray]:
    return np.asarray(rec.t, float).copy(), np.asarray(rec.dy, float).copy()


def differential_displacement(cfg: Config):
    """Simulate the free fall of ``cfg`` (:func:`simulate_case`: the full free-fall Diagram, the sensor's
    noise-free ``gap_changes``) and return ``(t [s], y_A − y_B [m])`` sampled at ``simulation.sample_rate_hz``:
    y_P is the displacement along Cy, relative to C, of proof mass P's sensed point (the electrode point at
    ``sensor.lever_arm_m`` from its pivot line, see :mod:`eptest_drake.systems.capacitive_sensor`)."""
    return _t_dy(simulate_case(cfg))


def plant_differential_displacement(cfg: Config, point: str = "electrode"):
    """Independent reference for :func:`differential_displacement`: the bare detector plant of
    :mod:`eptest_drake.systems.plant` (no gravity, no sensor system) in a Drake :class:`Simulator` with the
    integrator set by :func:`eptest_drake.analysis.simulate.configure_integrator` from
    ``simulation.simulator`` (Drake's SimulatorConfig, the step as given), returning ``(t, y_A − y_B)`` of each proof
    mass's ``point``: ``"origin"`` (Po) or ``"electrode"`` (the point at ``sensor.lever_arm_m`` from the pivot
    line towards Po, computed here from the attachment points), from the logged joint states with R_CP from
    roll-pitch-yaw: y = y_Po + (R_CP p_E)_y − (p_E)_y.  Relaxed release only (the proof masses at rest in C,
    springs unstretched).

    Tested in: tests/test_sweeps.py::test_project_runner_matches_the_bare_plant
    """
    sim_cfg = cfg.simulation
    if sim_cfg.release_springs != "relaxed":
        raise ValueError("plant_differential_displacement: only the relaxed release (springs unstretched, "
                         f"systems.plant.release_state) is modelled, got simulation.release_springs="
                         f"{sim_cfg.release_springs!r}")
    b = DiagramBuilder()
    dp = build_detector_plant(cfg.detector, b)
    plant = dp.plant
    period = 1.0 / sim_cfg.sample_rate_hz
    log = b.AddSystem(VectorLogSink(plant.num_multibody_states(), publish_period=period))
    b.Connect(plant.get_state_output_port(), log.get_input_port())
    diagram = b.Build()
    sim = Simulator(diagram)
    ctx = sim.get_mutable_context()
    plant.SetPositionsAndVelocities(plant.GetMyMutableContextFromRoot(ctx), release_state(dp, cfg.release))
    configure_integrator(sim, sim_cfg.simulator)
    sim.Initialize()
    sim.AdvanceTo(sim_cfg.duration_s)
    L = log.FindLog(diagram.GetMyContextFromRoot(ctx))
    X, t = L.data(), L.sample_times()

    y = {}
    for blk in dp.joint_blocks():
        if blk.detector != 0 or blk.body not in ("A", "B"):
            continue
        if blk.kind != "rpy":
            raise ValueError("plant_differential_displacement: needs roll-pitch-yaw proof-mass joints")
        pts = np.asarray(getattr(cfg.detector, f"suspension_{blk.body}").attachment_points_m, float)
        piv = pts.mean(axis=0)
        u = -piv / np.linalg.norm(piv) if np.linalg.norm(piv) > 1e-12 else np.array([0.0, 0.0, -1.0])
        p_E = piv + cfg.sensor.lever_arm_m * u if point == "electrode" else np.zeros(3)
        q = X[blk.q_start:blk.q_start + 6]
        rot = np.array([RollPitchYaw(q[:3, i]).ToRotationMatrix().matrix()[1] @ p_E - p_E[1]
                        for i in range(q.shape[1])])
        y[blk.body] = q[4] + rot
    dy = y["A"] - y["B"]
    return np.asarray(t, float).copy(), np.asarray(dy, float).copy()


def lockin_fit(t, y, f_hz: float, nuisance_hz: Sequence[float] = (), *, poly_order: int = 2,
               exclude_bins: float = 2.0, win: str = "hann2") -> dict:
    """Amplitude of the line at ``f_hz`` by the project's weighted least-squares line fit
    (:func:`eptest_drake.analysis.spectra.fit_lines`, window ``win``): a sinusoid at f, a Legendre drift of
    degree ``poly_order`` and sinusoids at the ``nuisance_hz`` lines, except those within ``exclude_bins``
    resolution bins (1/T) of f (commensurate: they cannot be told apart from f in the record), at ≤ 0 Hz or
    within one bin of a line already kept.  Returns ``amplitude`` (units of y), ``amplitude_sigma`` (formal),
    ``phase_rad`` (y ≈ A cos(2πft + φ)), ``nuisance_used_hz`` and ``residual_rms``.

    Tested in: tests/test_sweeps.py::test_lockin_recovers_a_line_beside_drift_and_nuisance_lines
    """
    t = np.asarray(t, float)
    y = np.asarray(y, float)
    T = float(t[-1] - t[0]) if t.size > 1 else 1.0
    used = []
    for g in nuisance_hz:
        g = abs(float(g))
        if g <= 0 or abs(g - f_hz) * T < exclude_bins or any(abs(g - u) * T < 1.0 for u in used):
            continue
        used.append(g)
    fit = fit_lines(t, y, [float(f_hz)] + used, poly=poly_order, win=win)
    return {"amplitude": float(fit.amplitudes[0]), "amplitude_sigma": float(fit.amplitude_sigma[0]),
            "phase_rad": float(fit.phases_rad[0]), "nuisance_used_hz": [float(u) for u in used],
            "residual_rms": float(np.sqrt(np.mean(fit.residual ** 2)))}


def detected_lines(t, y, max_hz: float, *, max_lines: int = 6, min_rel: float = 1e-4) -> List[float]:
    """Frequencies [Hz] of the strongest spectral lines of ``y`` below ``max_hz`` (the project's
    :func:`~eptest_drake.analysis.spectra.find_peaks` on a hann2 spectrum, interpolated between bins),
    strongest first: the nuisance lines of the f_s fit beside the predicted precession lines."""
    t = np.asarray(t, float)
    fs = (t.size - 1) / float(t[-1] - t[0])
    f, A = amplitude_spectrum(np.asarray(y, float), fs, win="hann2", pad=8)
    sel = f <= max_hz
    peaks = find_peaks(f[sel], A[sel], min_rel=min_rel, max_peaks=max_lines)
    return [float(p.frequency_hz) for p in peaks]


def rigid_band_peak(t, y, corner_hz: float) -> float:
    """max |y| after a zero-phase 8th-order Butterworth low-pass at ``corner_hz`` (forward and backward, so
    the gain is 1/(1 + (f/f_c)^16)): the rigid-body band below the elastic modes, with their release transient
    removed (default corner 1 Hz: the 3 Hz torsion modes are attenuated ~4e7 times, f_s = 0.3 Hz and
    2 f_s pass unchanged to 1e-3).

    The record is padded by 3/f_c seconds on each side before filtering: with its value at release before it
    (the proof masses are held there until release, so this is the physical past) and with the mirror image
    of the end after it (no jump).  What remains at the start is the genuine low-frequency content of
    oscillations switched on at release (≈ 3e-14 m for the paper's case; the precession response is 100×
    larger from about 0.5 deg/s on).

    Source: Butterworth magnitude |H|² = 1/(1 + (f/f_c)^(2n)), applied twice (filtfilt) with n = 8.
    Tested in: tests/test_sweeps.py::test_rigid_band_keeps_the_slow_line_and_removes_the_elastic_ones
    """
    t = np.asarray(t, float)
    y = np.asarray(y, float)
    fs = 1.0 / float(np.median(np.diff(t)))
    if corner_hz >= 0.5 * fs:
        return float(np.max(np.abs(y)))
    sos = butter(8, corner_hz, fs=fs, output="sos")
    n = int(min(math.ceil(3.0 * fs / corner_hz), y.size - 1))
    x = np.concatenate([np.full(n, y[0]), y, y[-2:-n - 2:-1]])
    lp = sosfiltfilt(sos, x, padlen=0)[n:n + y.size]
    return float(np.max(np.abs(lp)))


def evaluate_case(cfg: Config) -> dict:
    """Run one free fall of the effective configuration ``cfg`` and reduce it (see the module docstring).

    Returns plain floats/bools: ``peak_m``, ``peak_time_s``, ``peak_rigid_band_m``, ``amplitude_fs_m`` (and
    its formal σ, phase), ``eta_equivalent_fs`` (that amplitude as an EP-like differential acceleration in
    units of the local g: ω0² A / g, beside ``eta_goal``), ``passed``, ``release_springs``, ``end_of_scale_m``,
    the case's physical parameters (``rate_error_deg_s``, ``rate_error_direction_deg``, ``rate_error_rad_s``
    (in C), ``cm_offset_A_m``/``cm_offset_B_m`` (vectors), ``cm_offset_diff_m`` = |p_A − p_B|,
    ``inertia_C_x``, ``package`` (ratio, λ)), ``duration_s``, ``n_samples`` and ``runner`` (which simulation
    produced it).  Nothing in it depends on timing or on the process, so equal configurations give
    bit-identical dicts.

    Source: η_equivalent = ω0² A / g, the differential acceleration read below resonance (ω0² y) in units of g
    (the paper's "Detector Dynamics"); ω0² is the sensor's, from the suspension's static compliance.
    Tested in: tests/test_sweeps.py::test_precession_response_is_linear_in_rate_and_offset_as_the_rigid_body_predicts
    (ω0² against a compliance built independently, and the peak against the rigid-body prediction)
    """
    rec = simulate_case(cfg)
    t, dy = _t_dy(rec)
    omega0_sq, g_local, springs = float(rec.omega0_sq), float(rec.g_local), str(rec.springs)
    pk = package_mass_properties(cfg)
    f_s = cfg.release.spin_rate_hz
    lam_hz = abs(pk["lambda_rad_s"]) / (2 * math.pi)
    lines = [lam_hz, 2 * lam_hz] + detected_lines(t, dy, cfg.sweep.rigid_band_hz)
    fit = lockin_fit(t, dy, f_s, nuisance_hz=lines, exclude_bins=cfg.modes.flag_within_bins)
    eta_fs = fit["amplitude"] * omega0_sq / g_local
    i = int(np.argmax(np.abs(dy)))
    peak = float(abs(dy[i]))
    w = [float(v) for v in cfg.release.rate_error_rad_s]
    pa = [float(v) for v in cfg.detector.A.p_BoBcm_B_m]
    pb = [float(v) for v in cfg.detector.B.p_BoBcm_B_m]
    eos = float(cfg.budget.end_of_scale_m)
    return {
        "peak_m": peak, "peak_time_s": float(t[i]),
        "peak_rigid_band_m": rigid_band_peak(t, dy, cfg.sweep.rigid_band_hz),
        "amplitude_fs_m": fit["amplitude"], "amplitude_fs_sigma_m": fit["amplitude_sigma"],
        "phase_fs_rad": fit["phase_rad"], "eta_equivalent_fs": eta_fs, "eta_goal": float(cfg.budget.eta_goal),
        "fit_nuisance_hz": fit["nuisance_used_hz"], "fit_residual_rms_m": fit["residual_rms"],
        "release_springs": springs, "omega0_sq": omega0_sq, "g_local_m_s2": g_local,
        "end_of_scale_m": eos, "passed": bool(peak <= eos),
        "rate_error_rad_s": w,
        "rate_error_deg_s": math.hypot(w[1], w[2]) / DEG,
        "rate_error_direction_deg": math.degrees(math.atan2(w[2], w[1])) if math.hypot(w[1], w[2]) > 0 else 0.0,
        "cm_offset_A_m": pa, "cm_offset_B_m": pb,
        "cm_offset_diff_m": float(np.linalg.norm(np.subtract(pa, pb))),
        "inertia_C_x": float(cfg.detector.C.inertia_kg_m2[0]),
        "package": {k: pk[k] for k in ("I_x", "I_t", "ratio", "lambda_rad_s", "lambda_over_spin")},
        "duration_s": float(cfg.simulation.duration_s), "n_samples": int(t.size), "runner": RUNNER_NAME,
    }


def run_case(config_yaml: str, overrides: Optional[dict] = None, seed: int = 0) -> dict:
    """One case in this process (no Dask): :func:`~.cases.effective_config` then :func:`evaluate_case`."""
    return evaluate_case(effective_config(config_yaml, dict(overrides or {}), seed))
