"""The capacitive pickup's geometry and statics, numpy only: the pivot and the sensed point E of a proof mass,
and its static reading per unit acceleration (the accelerometer's 1/ω0² below resonance).  Frames: P the proof
mass's body frame (origin Po), C the case's; lengths in m.
"""

import numpy as np

from eptest_drake.model.suspension import suspension_stiffness

__all__ = ["pivot_point", "electrode_point", "static_compliance"]


def pivot_point(attachment_points) -> np.ndarray:
    """The pivot: midpoint of a proof mass's two spring attachment points, p_PoPivot_P (3,) [m], from
    ``attachment_points`` (2, 3) [m] in P.

    Source: geometry (the paper's "Equations of motion": the masses "pivot about an axis that is parallel to the
    axis of symmetry", the line through the two attachment points).
    Tested in: tests/test_systems_sensor.py::test_electrode_point_geometry
    """
    p = np.asarray(attachment_points, dtype=float).reshape(-1, 3)
    return p.mean(axis=0)


def electrode_point(attachment_points, lever_arm_m: float) -> np.ndarray:
    """The sensed point E of a proof mass, p_PoE_P (3,) [m]: at ``lever_arm_m`` l [m] from the pivot point towards
    the proof mass's centre Po (or along −z when the pivot passes through Po):

        p_PoE_P = p_piv + l (−p_piv / |p_piv|)        (p_piv = :func:`pivot_point`; −l ẑ if |p_piv| ≤ 1e-12 m).

    Source: geometry, a documented choice (the paper gives no pickup geometry; "Equations of motion": a rotation
    of the proof mass changes the gap to the case).
    Tested in: tests/test_systems_sensor.py::test_electrode_point_geometry,
    tests/test_systems_sensor.py::test_static_compliance_closed_form
    """
    piv = pivot_point(attachment_points)
    d = -piv
    nd = np.linalg.norm(d)
    u = d / nd if nd > 1e-12 else np.array([0.0, 0.0, -1.0])
    return piv + float(lever_arm_m) * u


def static_compliance(susp, mass_kg: float, p_PoPcm_P, p_PoE_P, axis_C=(0.0, 1.0, 0.0)) -> float:
    """Static reading y_E per unit acceleration of the proof mass along ``axis_C`` [m per m/s² = s²], with C
    held fixed: solve K δ = (f, p_cm × f) for f = m·axis, then y_E = axis · (δp + δθ × p_PoE).  Its inverse is
    the accelerometer's ω0² below resonance.

    ``susp``: the proof mass's SuspensionConfig (K its 6×6 small-motion stiffness about Po in C,
    :func:`eptest_drake.model.suspension.suspension_stiffness`); ``mass_kg`` m; ``p_PoPcm_P`` (3,) [m] its CM;
    ``p_PoE_P`` (3,) [m] the electrode point; ``axis_C`` (3,) the sensitive axis (Cy), unit.

    Source: linear elastostatics of the suspension (the spring law of the paper's "Elastic Forces" and "Elastic
    torques" at small motion: a force f = m a at the CM, as a differential acceleration a of the proof mass
    such as the EP force exerts, deflects it by δ = K⁻¹ (f, p_cm × f)) and the accelerometer's transfer function
    below resonance, y = a/ω0² ("Numerical cases").
    Tested in: tests/test_systems_sensor.py::test_static_compliance_closed_form,
    tests/test_systems_diagram.py::test_ports_and_sizes (1/ω0² against Drake's linearised response at 1 mHz)
    """
    a = np.asarray(axis_C, float).reshape(3)
    f = float(mass_kg) * a
    c = np.asarray(p_PoPcm_P, float).reshape(3)
    Q = np.concatenate([f, np.cross(c, f)])
    d = np.linalg.solve(suspension_stiffness(susp), Q)
    return float(a @ (d[:3] + np.cross(d[3:], np.asarray(p_PoE_P, float))))
