"""The instrument's noise in the free-fall Diagram and its model spectrum (``docs/noise.md``).

Brownian force noise: each proof mass P gets a generalized force (force on Po, torque about Po, in C) drawn
once per fall on the output sample grid with the PSD of :func:`eptest_drake.model.noise.thermal_force_psd`,
held constant over each sample period (a zero-order hold; its sinc² roll-off is 1 − 3e-6 at f_s for 100 Hz
samples), and applied as a joint force between P and C (the reaction on C is implied), through a Drake
``TrajectorySource`` added to the plant's generalized-force input.  Readout noise: the sensor's own
(:func:`~eptest_drake.systems.capacitive_sensor.readout_noise`).  Streams: readout channel A, B use NumPy
generators seeded ``[seed, 0]``, ``[seed, 1]``; the Brownian force on A, B ``[seed, 2]``, ``[seed, 3]``
(``seed`` = ``sensor.noise_seed``).

The model spectrum of the differential channel is :func:`eptest_drake.model.noise.differential_noise_asd`.

Source: the fluctuation-dissipation theorem (:mod:`eptest_drake.model.noise`), textbook sampled white noise
(variance = one-sided PSD × fs/2) and linear elastostatics (the reading per generalized force, K⁻¹).
"""

from __future__ import annotations

import numpy as np
from pydrake.trajectories import PiecewisePolynomial

from eptest_drake.systems.case_force import add_force_source
from eptest_drake.model.noise import PROOF_MASSES, differential_mode_hz, thermal_force_psd

__all__ = ["thermal_force_samples", "add_thermal_force", "THERMAL_STREAM"]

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
    return add_force_source(builder, PiecewisePolynomial.ZeroOrderHold(t, G), "brownian_force", forces_port)
