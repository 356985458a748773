"""Common-mode rejection of the differential accelerometer: how much of an acceleration common to both proof
masses (the case C pulled or pushed relative to them: the capsule's gravity on C, residual drag) the
differential reading y_A − y_B shows, and how a mismatch of B against A makes it (``docs/budget.md``).

A proof mass P on a case that accelerates by a_C feels, in C, the uniform field −a_C; its small motion q_P =
(δp of Po, δθ), in C, obeys M_P q̈ + D_P q̇ + K_P q = M_P ê a(t) for a common-mode acceleration a along the
sensitive axis ê = Cy (M_P ê the generalized inertial force of a uniform field: force m ê at the CM, torque
p_PoPcm × m ê about Po).  At angular frequency ω the electrode reading y_P = g_P r_P · q_P (r_P = (ĉ_y,
p_PoE × ĉ_y) the electrode point's reading of a small motion, g_P the pickup's gain) is

    c_P(ω) = g_P r_Pᵀ (K_P + iω D_P − ω² M_P)⁻¹ M_P ê            [m per m/s² = s²]

(one oscillator: m/(k − ω² m) = 1/(ω_P² − ω²)).  The sensor turns both readings into accelerations with the
same ω0², so the differential output per unit common-mode output is the transfer

    T(ω) = (c_A − c_B) / ((c_A + c_B)/2)        (1e-4 is a rejection of 10⁴)

— the compliance difference 1/(ω_A² − ω²) − 1/(ω_B² − ω²) over the mean compliance, for one degree of freedom
each.  A mismatch of B against A (:data:`MISMATCH_NAMES`) is applied to B's parameters: relative changes of its
springs' and torsion's stiffness, its damping, its mass, its electrode gap (the bridge reads y_B/g_B with the
nominal gap's scale: a gain 1/(1 + δ)), its pickup gain and its lever arm, and an absolute CM offset [m] in B.

Source: small-motion dynamics of a proof mass on its suspension in the case's accelerating frame (textbook
d'Alembert force −m a_C), the suspension's law (:mod:`eptest_drake.model.suspension`), the electrode reading of
:func:`eptest_drake.model.sensor.static_compliance` and the parallel-plate bridge of the capacitive sensor.
"""

from __future__ import annotations

import copy
import math

import numpy as np

from eptest_drake.model.noise import instrument_config
from eptest_drake.model.rest_modes import _spatial_mass
from eptest_drake.model.sensor import electrode_point
from eptest_drake.model.suspension import suspension_damping, suspension_stiffness

__all__ = ["MISMATCH_NAMES", "RELATIVE_MISMATCHES", "reading_compliance", "common_mode_transfer",
           "mismatched_b", "mismatch_sensitivities"]

#: The mismatches of B against A: relative (``spring_stiffness`` … ``lever_arm``) and ``cm_offset_m`` (absolute,
#: per component [m]).
RELATIVE_MISMATCHES = ("spring_stiffness", "torsion_stiffness", "damping", "mass", "electrode_gap", "gain",
                       "lever_arm")
MISMATCH_NAMES = RELATIVE_MISMATCHES + ("cm_offset_m",)


def mismatched_b(cfg, mismatch: dict | None = None):
    """(RigidBodyConfig, SuspensionConfig, lever arm [m], gain [1]) of B with ``mismatch`` ({name: δ}, names of
    :data:`MISMATCH_NAMES`; ``cm_offset_m`` a (3,) [m]) applied to the configuration a fall runs
    (:func:`~eptest_drake.model.noise.instrument_config`: its damping).  The gap enters as a gain: the bridge
    reads b = y/g_B and the readout scales it by the nominal gap g0, so the reading is y g0/g_B = y/(1 + δ).

    Source: the parallel-plate bridge of the capacitive sensor (b = y/g, exact); each relative mismatch as
    B's value = A's × (1 + δ).
    Tested in: tests/test_common_mode.py::test_transfer_against_one_oscillator_and_static_compliance
    """
    icfg = instrument_config(cfg)
    rb, s = copy.deepcopy(icfg.detector.B), copy.deepcopy(icfg.detector.suspension_B)
    lever, gain = float(icfg.sensor.lever_arm_m), 1.0
    m = dict(mismatch or {})
    unknown = set(m) - set(MISMATCH_NAMES)
    if unknown:
        raise ValueError(f"unknown mismatch {sorted(unknown)}; known: {MISMATCH_NAMES}")
    k, t, d = (1.0 + float(m.get(n, 0.0)) for n in ("spring_stiffness", "torsion_stiffness", "damping"))
    s.spring_stiffness_N_per_m = [k * float(x) for x in s.spring_stiffness_N_per_m]
    s.torsion_stiffness_Nm_per_rad = [t * float(x) for x in s.torsion_stiffness_Nm_per_rad]
    # the damping scales with its own mismatch and with the stiffness it is proportional to (D = β K)
    s.spring_damping_N_s_per_m = [d * k * float(x) for x in s.spring_damping_N_s_per_m]
    s.torsion_damping_Nm_s_per_rad = [d * t * float(x) for x in s.torsion_damping_Nm_s_per_rad]
    rb.mass_kg = float(rb.mass_kg) * (1.0 + float(m.get("mass", 0.0)))
    rb.p_BoBcm_B_m = list(np.asarray(rb.p_BoBcm_B_m, float) + np.asarray(m.get("cm_offset_m", np.zeros(3)), float))
    lever *= 1.0 + float(m.get("lever_arm", 0.0))
    gain = (1.0 + float(m.get("gain", 0.0))) / (1.0 + float(m.get("electrode_gap", 0.0)))
    return rb, s, lever, gain


def reading_compliance(rb, susp, lever_arm_m: float, f_hz, gain: float = 1.0) -> np.ndarray:
    """c_P(ω) (module docstring) of one proof mass at ``f_hz`` (m,) [Hz] ≥ 0: complex (m,) [m per m/s²]; at 0 Hz
    it is :func:`~eptest_drake.model.sensor.static_compliance` (times ``gain``).  ``rb``, ``susp``: the proof
    mass's RigidBodyConfig and SuspensionConfig (K_P, D_P (6, 6) about Po in C, M_P (6, 6) its small-motion
    mass matrix), ``lever_arm_m`` [m] the electrode's; the acceleration along Cy.

    Source: module docstring (the proof mass's small-motion dynamics in the case's frame).
    Tested in: tests/test_common_mode.py::test_transfer_against_one_oscillator_and_static_compliance
    """
    f = np.atleast_1d(np.asarray(f_hz, float))
    K, D, M = suspension_stiffness(susp), suspension_damping(susp), _spatial_mass(rb)
    e = electrode_point(susp.attachment_points_m, lever_arm_m)
    y = np.array([0.0, 1.0, 0.0])
    r = np.concatenate([y, np.cross(e, y)])
    Q = M @ np.concatenate([y, np.zeros(3)])
    out = np.empty(f.size, complex)
    for i, fi in enumerate(f):
        w = 2.0 * math.pi * fi
        out[i] = gain * r @ np.linalg.solve(K + 1j * w * D - w * w * M, Q)
    return out


def common_mode_transfer(cfg, f_hz, mismatch: dict | None = None) -> np.ndarray:
    """T(ω) = (c_A − c_B)/((c_A + c_B)/2) (module docstring) at ``f_hz`` (m,) [Hz]: complex (m,), the
    differential output per unit common-mode output, with ``mismatch`` applied to B (:func:`mismatched_b`).

    Source: module docstring.
    Tested in: tests/test_common_mode.py::test_transfer_against_one_oscillator_and_static_compliance,
    tests/test_common_mode.py::test_transfer_against_the_diagram
    """
    icfg = instrument_config(cfg)
    cA = reading_compliance(icfg.detector.A, icfg.detector.suspension_A, icfg.sensor.lever_arm_m, f_hz)
    rb, s, lever, gain = mismatched_b(cfg, mismatch)
    cB = reading_compliance(rb, s, lever, f_hz, gain=gain)
    return (cA - cB) / (0.5 * (cA + cB))


def mismatch_sensitivities(cfg, f_hz: float, mismatch: dict | None = None) -> dict:
    """∂T/∂δ at ``f_hz`` [Hz] about ``mismatch`` (default none) for each of :data:`MISMATCH_NAMES`, by central
    differences of :func:`common_mode_transfer` (steps 1e-6 relative, 1e-9 m for the CM): ``{name: complex}``,
    ``cm_offset_m``: (3,) complex [1/m] (its gradient).

    Source: central differences (textbook); T is smooth in each mismatch.
    Tested in: tests/test_common_mode.py::test_sensitivities_against_a_wide_difference
    """
    base = dict(mismatch or {})
    out = {}
    for name in RELATIVE_MISMATCHES:
        h = 1e-6
        up, dn = dict(base), dict(base)
        up[name] = base.get(name, 0.0) + h
        dn[name] = base.get(name, 0.0) - h
        out[name] = complex((common_mode_transfer(cfg, [f_hz], up) - common_mode_transfer(cfg, [f_hz], dn))[0] / (2 * h))
    g = np.zeros(3, complex)
    c0 = np.asarray(base.get("cm_offset_m", np.zeros(3)), float)
    for j in range(3):
        h = np.zeros(3)
        h[j] = 1e-9
        up, dn = dict(base, cm_offset_m=c0 + h), dict(base, cm_offset_m=c0 - h)
        g[j] = (common_mode_transfer(cfg, [f_hz], up) - common_mode_transfer(cfg, [f_hz], dn))[0] / 2e-9
    out["cm_offset_m"] = g
    return out
