"""The instrument's noise in the configuration's terms: the configuration a noisy fall runs
(:func:`instrument_config`: the readout noise and the damping the springs apply) and the Brownian force noise
of each proof mass's suspension (:func:`thermal_force_psd`).

Fluctuation-dissipation (textbook, Callen-Welton; Saulson, Phys. Rev. D 42, 2437 (1990) for the structural
case): a suspension of 6×6 small-motion stiffness K and viscous damping D, at temperature T, pushes its proof
mass with a generalized force (force on Po, torque about Po, both in C) of one-sided PSD 4 k_B T D [N²/Hz ...].
The loss is set by the quality factor Q of the differential mode ω_1 (the lowest elastic mode at rest,
:func:`~eptest_drake.model.rest_modes.rest_elastic_frequencies`, 2.9998 Hz by default):

- ``viscous``: stiffness-proportional damping D = β K with β = 1/(Q ω_1) (mode k then has Q_k = Q ω_1/ω_k; for
  one degree of freedom of mass m this is the textbook S_F = 4 k_B T m ω0/Q);
- ``structural``: loss angle φ = 1/Q on every spring, S(f) = 4 k_B T K φ/(2π f) = 4 k_B T β K (f_1/f).  A
  time-domain spring cannot apply a hysteretic loss: the springs apply the viscous β K, equal to it at f_1.

Model of the differential channel (:func:`differential_noise_asd`), below the elastic modes: the reading
y_A − y_B carries the readout noise of both channels, 2 w² (1 + f_c/f), and each proof mass's Brownian noise
through its suspension's static compliance, r_Pᵀ K_P⁻¹ S_P(f) K_P⁻¹ r_P with r_P = (ĉ_y, p_PoE × ĉ_y) the
reading of the electrode point E for a small motion (δp, δθ); the equivalent acceleration is ω0² times the
reading (the sensor's accelerometer transfer function).

Source: the fluctuation-dissipation theorem (textbook); this project's choice of stiffness-proportional
damping to carry one Q per proof mass onto the six-axis suspension.
"""

from __future__ import annotations

import copy
import math

import numpy as np

from eptest_drake.model.constants import BOLTZMANN
from eptest_drake.model.rest_modes import _spatial_mass, rest_elastic_frequencies, rest_modal_damping
from eptest_drake.model.constants import STANDARD_GRAVITY
from eptest_drake.model.sensor import electrode_point, static_compliance
from eptest_drake.model.suspension import suspension_stiffness
from eptest_drake.schema.sections import Config

__all__ = ["accelerometer_omega0_sq", "differential_noise_asd", "instrument_config", "differential_mode_hz", "damping_beta",
           "thermal_force_psd", "effective_quality_factors", "PROOF_MASSES"]

PROOF_MASSES = ("A", "B")


def differential_mode_hz(cfg: Config) -> float:
    """f_1 [Hz]: the lowest elastic mode of the detector at rest (the differential torsion by default), the
    mode whose Q the noise section states (stiffnesses only; damping does not enter)."""
    return float(rest_elastic_frequencies(cfg.detector)[0])


def damping_beta(cfg: Config) -> dict:
    """``{"A": β_A, "B": β_B}`` [s]: the stiffness-proportional damping β_P = 1/(Q_P ω_1) the springs of P apply
    when the noise is active (ω_1 = 2π :func:`differential_mode_hz`).

    Source: stiffness-proportional (Rayleigh) damping D = β K gives a mode of angular frequency ω the quality
    factor 1/(β ω) (textbook).
    Tested in: tests/test_noise.py::test_damping_gives_the_configured_q
    """
    w1 = 2.0 * math.pi * differential_mode_hz(cfg)
    return {P: 1.0 / (float(cfg.noise.quality_factor[i]) * w1) for i, P in enumerate(PROOF_MASSES)}


def instrument_config(cfg: Config) -> Config:
    """The configuration a fall runs: ``cfg`` itself when ``noise.active`` is false; else a copy whose sensor
    readout noise is the noise section's (white level, 1/f corner) and whose suspensions apply the damping
    β_P K_P of :func:`damping_beta` (each spring's damping β k per axis, the torsional β κ)."""
    if not cfg.noise.active:
        return cfg
    out = copy.deepcopy(cfg)
    nz = out.noise
    out.sensor.white_noise_m_per_rthz = float(nz.readout_white_m_per_rthz)
    out.sensor.flicker_corner_hz = float(nz.readout_flicker_corner_hz)
    for P, beta in damping_beta(cfg).items():
        s = getattr(out.detector, f"suspension_{P}")
        s.spring_damping_N_s_per_m = [beta * float(k) for k in s.spring_stiffness_N_per_m]
        s.torsion_damping_Nm_s_per_rad = [beta * float(k) for k in s.torsion_stiffness_Nm_per_rad]
    return out


def thermal_force_psd(cfg: Config, P: str, f_hz) -> np.ndarray:
    """One-sided PSD (m, 6, 6) of P's Brownian generalized force (force on Po (3) [N], torque about Po (3)
    [N m], in C) at the frequencies ``f_hz`` (m,) [Hz] > 0: 4 k_B T_P β_P K_P (viscous) or times f_1/f
    (structural); zeros when ``noise.active`` is false.

    Source: the fluctuation-dissipation theorem (module docstring).
    Tested in: tests/test_noise.py::test_model_asd_matches_a_long_simulated_record
    """
    f = np.atleast_1d(np.asarray(f_hz, float))
    if not cfg.noise.active:
        return np.zeros((f.size, 6, 6))
    i = PROOF_MASSES.index(P)
    K = suspension_stiffness(getattr(cfg.detector, f"suspension_{P}"))
    S = 4.0 * BOLTZMANN * float(cfg.noise.temperature_K[i]) * damping_beta(cfg)[P] * K
    shape = np.ones_like(f) if cfg.noise.loss == "viscous" else differential_mode_hz(cfg) / f
    return shape[:, None, None] * S[None]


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
    readings (:func:`~eptest_drake.model.sensor.static_compliance`)."""
    electrodes, comp = _electrodes_and_compliance(cfg)
    w0 = float(cfg.sensor.accel_omega0_rad_s)
    return (w0 ** 2 if w0 > 0 else 2.0 / (comp["A"] + comp["B"])), electrodes, comp


def differential_noise_asd(cfg, f_hz) -> dict:
    """The model ASD of the differential channel at ``f_hz`` (m,) [Hz] > 0 (module docstring), for the
    configuration a fall runs (pass :func:`eptest_drake.model.noise.instrument_config` of it).  Returns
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



def _active(cfg: Config) -> Config:
    """``cfg`` with ``noise.active`` on (the damping the noise section implies), a copy when it was off."""
    if cfg.noise.active:
        return cfg
    out = copy.deepcopy(cfg)
    out.noise.active = True
    return out


def _brownian_q_modal(cfg: Config, P: str, f_hz: float, w0: float) -> float:
    """The Q that puts P's Brownian reading at f_hz through the textbook one-oscillator law, computed from P's
    own modes on a fixed case (K_P φ = ω² M_P φ, φᵀ M_P φ = 1): below the modes the reading's PSD is
    Σ_k (r·φ_k)² 4 k_B T β_P / ω_k² (× f_1/f structural), the accelerometer's ω0⁴ makes it an acceleration,
    and Q = 4 k_B T ω0 / (m S_a).

    Source: fluctuation-dissipation through P's normal modes (module docstring), the textbook one-oscillator law.
    Tested in: tests/test_noise.py::test_brownian_q_gives_back_the_model_level
    """
    rb, susp = getattr(cfg.detector, P), getattr(cfg.detector, f"suspension_{P}")
    K, L = suspension_stiffness(susp), np.linalg.cholesky(_spatial_mass(rb))
    w2, V = np.linalg.eigh(np.linalg.solve(L, np.linalg.solve(L, K).T))     # L⁻¹ K L⁻ᵀ (K symmetric)
    phi = np.linalg.solve(L.T, V)                            # M-orthonormal mode shapes (6, 6)
    e = electrode_point(susp.attachment_points_m, cfg.sensor.lever_arm_m)
    a = np.array([0.0, 1.0, 0.0])
    r = np.concatenate([a, np.cross(e, a)])
    shape = 1.0 if cfg.noise.loss == "viscous" else differential_mode_hz(cfg) / float(f_hz)
    T = float(cfg.noise.temperature_K[PROOF_MASSES.index(P)])
    S_y = shape * float(np.sum((r @ phi) ** 2 * 4.0 * BOLTZMANN * T * damping_beta(cfg)[P] / w2))
    return 4.0 * BOLTZMANN * T * w0 / (float(rb.mass_kg) * w0 ** 4 * S_y)


def effective_quality_factors(cfg: Config, f_hz: float = None) -> dict:
    """The Q the noise section's loss gives each elastic mode at rest, and the Q that sets the Brownian level at
    the signal frequency, beside the configured one (``docs/noise.md``; the damping of ``noise.active``, also when
    it is off).

    Returns ``{"configured": {"A", "B", "mode_hz"}`` (``noise.quality_factor``, the Q of the mode f_1 [Hz]),
    ``"modes": [{"frequency_hz", "q", "q_springs", "label"}]`` (12, ascending: ``q`` the loss law's Q of the mode
    — 1/(β ω_k) viscous, 1/φ structural — and ``q_springs`` the Q the time-domain springs apply, 1/(2 ζ_k) from
    the modal damping of β K), ``"brownian_at_fs": {"A", "B", "f_hz", "omega0_rad_s", "mass_kg": {"A", "B"}}``
    (the Q for which the textbook one-oscillator law S_a = 4 k_B T ω0/(m Q), with the proof mass's m and the
    accelerometer's ω0, gives the model's Brownian acceleration PSD of P at ``f_hz``, default ``release.spin_rate_hz``),
    ``"level_ratio_configured_q"`` (the model's Brownian ASD of A over the textbook's with the configured Q at
    ω_1: how far the quoted Q is from the one that acts)}.

    Source: stiffness-proportional damping D = β K gives mode k the damping ratio β ω_k/2, Q_k = 1/(β ω_k)
    (textbook Rayleigh damping); the Brownian level through P's modes on a fixed case below resonance
    (fluctuation-dissipation, module docstring) against the textbook single-oscillator S_F = 4 k_B T m ω0/Q.
    Tested in: tests/test_noise.py::test_effective_q_of_each_mode_against_the_damped_eigenvalues,
    tests/test_noise.py::test_brownian_q_gives_back_the_model_level
    """
    c = _active(cfg)
    f_s = float(cfg.release.spin_rate_hz if f_hz is None else f_hz)
    f, zeta, labels = rest_modal_damping(instrument_config(c).detector)
    beta = damping_beta(c)
    structural = c.noise.loss == "structural"
    Qc = {P: float(c.noise.quality_factor[i]) for i, P in enumerate(PROOF_MASSES)}
    modes = []
    for fk, zk, lab in zip(f, zeta, labels):
        P = lab.rsplit("_", 1)[1]                            # the suspension that dissipates most of it
        modes.append({"frequency_hz": float(fk), "label": lab, "q_springs": float(0.5 / zk),
                      "q": Qc[P] if structural else float(1.0 / (beta[P] * 2.0 * math.pi * fk))})
    w0sq = accelerometer_omega0_sq(instrument_config(c))[0]
    w0 = math.sqrt(w0sq)
    brown = {P: _brownian_q_modal(c, P, f_s, w0) for P in PROOF_MASSES}
    m = {P: float(getattr(c.detector, P).mass_kg) for P in PROOF_MASSES}
    w1 = 2.0 * math.pi * differential_mode_hz(c)
    textbook_A = math.sqrt(4.0 * BOLTZMANN * float(c.noise.temperature_K[0]) * w1 / (m["A"] * Qc["A"]))
    level_A = math.sqrt(4.0 * BOLTZMANN * float(c.noise.temperature_K[0]) * w0 / (m["A"] * brown["A"]))
    return {"configured": {**Qc, "mode_hz": differential_mode_hz(c)}, "modes": modes,
            "brownian_at_fs": {**brown, "f_hz": f_s, "omega0_rad_s": w0, "mass_kg": m},
            "level_ratio_configured_q": level_A / textbook_A}
