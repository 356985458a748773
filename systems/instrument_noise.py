"""The instrument's noise in the free-fall Diagram and its model spectrum (``docs/noise.md``).

Brownian force noise: each proof mass P gets a generalized force (force on Po, torque about Po, in C) drawn
once per fall on the output sample grid with the PSD of :func:`eptest_drake.noise_model.thermal_force_psd`,
held constant over each sample period (a zero-order hold; its sinc² roll-off is 1 − 3e-6 at f_s for 100 Hz
samples), and applied as a joint force between P and C (the reaction on C is implied), through a Drake
``TrajectorySource`` added to the plant's generalized-force input.  Readout noise: the sensor's own
(:func:`~eptest_drake.systems.capacitive_sensor.readout_noise`).  Streams: readout channel A, B use NumPy
generators seeded ``[seed, 0]``, ``[seed, 1]``; the Brownian force on A, B ``[seed, 2]``, ``[seed, 3]``
(``seed`` = ``sensor.noise_seed``).

Model of the differential channel (:func:`differential_noise_asd`), below the elastic modes: the reading
y_A − y_B carries the readout noise of both channels, 2 w² (1 + f_c/f), and each proof mass's Brownian noise
through its suspension's static compliance, r_Pᵀ K_P⁻¹ S_P(f) K_P⁻¹ r_P with r_P = (ĉ_y, p_PoE × ĉ_y) the
reading of the electrode point E for a small motion (δp, δθ); the equivalent acceleration is ω0² times the
reading (the sensor's accelerometer transfer function).

Source: the fluctuation-dissipation theorem (:mod:`eptest_drake.noise_model`), textbook sampled white noise
(variance = one-sided PSD × fs/2) and linear elastostatics (the reading per generalized force, K⁻¹).
"""

from __future__ import annotations

import numpy as np
from pydrake.systems.primitives import Adder, TrajectorySource
from pydrake.trajectories import PiecewisePolynomial

from eptest_drake.checks import suspension_stiffness
from eptest_drake.constants import STANDARD_GRAVITY
from eptest_drake.noise_model import PROOF_MASSES, differential_mode_hz, thermal_force_psd

from .capacitive_sensor import electrode_point, static_compliance

__all__ = ["thermal_force_samples", "add_thermal_force", "accelerometer_omega0_sq", "differential_noise_asd",
           "THERMAL_STREAM"]

#: The generator stream of P's Brownian force: ``[seed, THERMAL_STREAM + index of P]``.
THERMAL_STREAM = 2


def _sqrt_psd(S: np.ndarray) -> np.ndarray:
    """L (6, 6) with L Lᵀ = S for a symmetric positive semi-definite S (eigen-decomposition, negative rounding
    clipped)."""
    w, V = np.linalg.eigh(0.5 * (S + S.T))
    return V * np.sqrt(np.clip(w, 0.0, None))[None, :]


def thermal_force_samples(cfg, n_samples: int, sample_rate_hz: float, seed: int) -> dict:
    """``{"A": (n, 6), "B": (n, 6)}``: each proof mass's Brownian generalized force (force on Po [N], torque
    about Po [N m], in C) on n samples at ``sample_rate_hz`` fs, reproducible from ``seed``.  White (viscous
    loss): six unit normal streams mixed by L with L Lᵀ = S (fs/2), S the one-sided PSD; structural: each
    stream first shaped in the frequency domain by √(f_1/f) (the DC bin takes the lowest nonzero bin's gain).
    All zeros when ``noise.active`` is false.

    Source: textbook sampled white noise (per-sample covariance = one-sided PSD × fs/2) and spectral shaping.
    Tested in: tests/test_noise.py::test_thermal_samples_have_the_model_psd
    """
    n, fs = int(n_samples), float(sample_rate_hz)
    out = {}
    for i, P in enumerate(PROOF_MASSES):
        if not cfg.noise.active or n == 0:
            out[P] = np.zeros((n, 6))
            continue
        S = thermal_force_psd(cfg, P, [1.0])[0]
        if cfg.noise.loss == "structural":
            S = S / differential_mode_hz(cfg)            # the PSD at f_1: S(f) = S(f_1) f_1/f
        xi = np.random.default_rng([int(seed), THERMAL_STREAM + i]).standard_normal((n, 6))
        if cfg.noise.loss == "structural":
            X = np.fft.rfft(xi, axis=0)
            f = np.fft.rfftfreq(n, 1.0 / fs)
            f[0] = f[1] if n > 1 else 1.0
            X *= np.sqrt(differential_mode_hz(cfg) / f)[:, None]
            xi = np.fft.irfft(X, n, axis=0)
        out[P] = xi @ _sqrt_psd(S * fs / 2.0).T
    return out


def add_thermal_force(builder, dp, cfg, n_samples: int, sample_rate_hz: float, seed: int, forces_port=None):
    """Add the Brownian joint forces of :func:`thermal_force_samples` to ``builder`` as a zero-order-hold
    ``TrajectorySource`` of the plant's generalized forces (nv,) on the sample grid (P's block: torque, then
    force, as P's floating-joint velocities w_CP_C, v_CoPo_C), summed with ``forces_port`` (the other
    generalized forces, or None) by an ``Adder``.  Returns the output port to connect to the plant's
    ``applied_generalized_force`` input."""
    plant = dp.plant
    nv = plant.num_velocities()
    samples = thermal_force_samples(cfg, n_samples, sample_rate_hz, seed)
    G = np.zeros((nv, int(n_samples)))
    for b in dp.joint_blocks():
        if b.detector == 0 and b.body in PROOF_MASSES:
            F = samples[b.body]
            G[b.v_start:b.v_start + 3] = F[:, 3:].T
            G[b.v_start + 3:b.v_start + 6] = F[:, :3].T
    t = np.arange(int(n_samples)) / float(sample_rate_hz)
    source = builder.AddSystem(TrajectorySource(PiecewisePolynomial.ZeroOrderHold(t, G)))
    source.set_name("brownian_force")
    if forces_port is None:
        return source.get_output_port(0)
    add = builder.AddSystem(Adder(2, nv))
    add.set_name("generalized_force_sum")
    builder.Connect(forces_port, add.get_input_port(0))
    builder.Connect(source.get_output_port(0), add.get_input_port(1))
    return add.get_output_port(0)


def _electrodes_and_compliance(cfg):
    electrodes, comp = {}, {}
    for P in PROOF_MASSES:
        susp = getattr(cfg.detector, f"suspension_{P}")
        electrodes[P] = electrode_point(susp.attachment_points_m, cfg.sensor.lever_arm_m)
        rb = getattr(cfg.detector, P)
        comp[P] = static_compliance(susp, rb.mass_kg, rb.p_BoBcm_B_m, electrodes[P])
    return electrodes, comp


def accelerometer_omega0_sq(cfg) -> tuple:
    """(ω0² [1/s²], electrodes p_PoE_P {P: (3,)} [m], static compliances {P: s²}): ω0² is
    ``sensor.accel_omega0_rad_s``² when set, else 2/(c_A + c_B), the inverse mean static compliance of the two
    readings (:func:`~eptest_drake.systems.capacitive_sensor.static_compliance`)."""
    electrodes, comp = _electrodes_and_compliance(cfg)
    w0 = float(cfg.sensor.accel_omega0_rad_s)
    return (w0 ** 2 if w0 > 0 else 2.0 / (comp["A"] + comp["B"])), electrodes, comp


def differential_noise_asd(cfg, f_hz) -> dict:
    """The model ASD of the differential channel at ``f_hz`` (m,) [Hz] > 0 (module docstring), for the
    configuration a fall runs (pass :func:`eptest_drake.noise_model.instrument_config` of it).  Returns
    ``{"f_hz", "readout_m", "thermal_A_m", "thermal_B_m", "total_m"}`` [m/√Hz] of the reading y_A − y_B, the
    same parts ``*_m_s2`` [m/s²/√Hz] (× ω0²) and ``total_g`` [g/√Hz], and ``omega0_sq`` [1/s²].

    Source: module docstring (readout PSD w² (1 + f_c/f) per channel; Brownian force through the static
    compliance, valid below the elastic modes).
    Tested in: tests/test_noise.py::test_model_asd_matches_a_long_simulated_record
    """
    f = np.atleast_1d(np.asarray(f_hz, float))
    w0sq, electrodes, _ = accelerometer_omega0_sq(cfg)
    s = cfg.sensor
    w = float(s.white_noise_m_per_rthz)
    out = {"f_hz": f, "omega0_sq": w0sq,
           "readout_m": np.sqrt(2.0 * w * w * (1.0 + float(s.flicker_corner_hz) / f))}
    total = out["readout_m"] ** 2
    a = np.array([0.0, 1.0, 0.0])
    for P in PROOF_MASSES:
        K = suspension_stiffness(getattr(cfg.detector, f"suspension_{P}"))
        r = np.concatenate([a, np.cross(electrodes[P], a)])
        u = np.linalg.solve(K, r)                             # K symmetric: r K⁻¹ = (K⁻¹ r)ᵀ
        S = thermal_force_psd(cfg, P, f)
        out[f"thermal_{P}_m"] = np.sqrt(np.einsum("i,mij,j->m", u, S, u))
        total = total + out[f"thermal_{P}_m"] ** 2
    out["total_m"] = np.sqrt(total)
    for k in ("readout", "thermal_A", "thermal_B", "total"):
        out[f"{k}_m_s2"] = w0sq * out[f"{k}_m"]
    out["total_g"] = out["total_m_s2"] / STANDARD_GRAVITY
    return out

