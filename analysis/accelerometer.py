"""The accelerometer's linear response: the sensor reading y_A − y_B [m] per unit acceleration of proof mass A
[m/s²] at a frequency, from Drake's linearisation of the detector plant (paper "Detector Dynamics": "the
displacement is then converted into acceleration through the accelerometer's transfer function").

Used by the EP template (:mod:`~eptest_drake.analysis.ep_estimate`), the fall analysis and the budget.
"""

from __future__ import annotations

from typing import Dict

import numpy as np
from pydrake.multibody.math import SpatialForce
from pydrake.multibody.plant import ExternallyAppliedSpatialForce

from eptest_drake.model.sensor import electrode_point
from eptest_drake.systems.plant import build_detector_plant, steady_spin_state

from .linearize import linearize_detector

__all__ = ["accelerometer_response", "accelerometer_responses", "template_response", "default_electrodes",
           "reading_row"]


def accelerometer_response(cfg, f_hz, *, electrodes=None, spinning: bool = True) -> Dict[str, complex]:
    """Linear response of the sensor reading y_A − y_B [m] to an acceleration of A along Cy and along Cz
    [per m/s², i.e. s²] at frequency ``f_hz`` [Hz], from Drake's linearisation of the detector plant.

    The force ``m_A a`` acts at A's CM.  ``spinning``: linearise about the steady spin and use the spinning-frame
    Jacobian ``A_body`` (what the body-fixed sensor sees: centrifugal and gyroscopic terms included); else at
    rest.  ``H(iω) = c (iω I − A)⁻¹ b`` (nz = 2 nv minimal coordinates) with ``b`` the plant's velocity response
    to the force (central finite difference of its time derivatives through the applied-force input) and ``c``
    the electrode reading in minimal coordinates: ĉ_y · (dp + dθ × E) of A minus that of B, E the electrode
    point in P [m] (``electrodes``: ``{"A": E_A, "B": E_B}``, default from the sensor's lever arm).  Returns
    ``{"y": H_y, "z": H_z}`` [s²] (complex; the imaginary parts are the phase lag the gyroscopic coupling adds,
    ~1e-4 of the real part at f_s).

    Source: textbook closed form (transfer function of a linear state-space model, c (sI − A)⁻¹ b at s = iω).
    Tested in: tests/test_simulate.py::test_ep_template_amplitude_and_phase (below the 3 Hz torsion: the
    static compliance, lifted by the torsion's dynamic factor) and
    tests/test_budget.py::test_earth_gradient_response_at_2fs_matches_closed_form (at 2 f_s).
    """
    return accelerometer_responses(cfg, [f_hz], electrodes=electrodes, spinning=spinning)[0]


def template_response(cfg, f_s: float, lam_hz: float, *, k_max: int = 2, electrodes=None) -> Dict[str, object]:
    """The accelerometer response the EP template needs: ``{"y", "z"}`` at ``f_s`` (as
    :func:`accelerometer_response`) and ``"lines"``: ``[(f, H_y(f), H_z(f))]`` at the spin frequency and its
    precession sidebands f = f_s + k λ, |k| ≤ ``k_max`` (frequencies [Hz], responses [s²], complex).

    The EP acceleration seen in C is a line at f_s whose amplitude and phase the nutation of the spin axis
    modulates at the body-frame precession λ: sidebands at f_s ± λ, f_s ± 2λ of relative size θ, θ² (θ the
    nutation half-angle).  The response at a sideband differs from H(f_s) by the slope of H (the 3 Hz torsion's
    dynamic factor): using H(f_s) for all of it makes the template's gain wrong by ≈ 1e-4 for the paper's release
    error; :func:`~eptest_drake.analysis.ep_estimate.ep_template` applies each line's own response.

    Source: textbook (superposition of the steady-state responses of a linear system to its input's lines).
    Tested in: tests/test_simulate.py::test_eta_recovery_end_to_end_short (η̂ linear in η to 1e-5 of η)
    """
    freqs = [f_s + k * lam_hz for k in range(-int(k_max), int(k_max) + 1)]
    H = accelerometer_responses(cfg, freqs, electrodes=electrodes)
    out = dict(H[int(k_max)])
    out["lines"] = [(f, h["y"], h["z"]) for f, h in zip(freqs, H)]
    return out


def default_electrodes(cfg) -> Dict[str, np.ndarray]:
    """``{"A": E_A, "B": E_B}``: each proof mass's electrode point p_PoE_P (3,) [m], in P, from its spring
    attachment points and ``sensor.lever_arm_m`` (:func:`~eptest_drake.model.sensor.electrode_point`), the point
    the free-fall Diagram's sensor reads."""
    return {k: electrode_point(getattr(cfg.detector, f"suspension_{k}").attachment_points_m, cfg.sensor.lever_arm_m)
            for k in ("A", "B")}


def reading_row(lin, electrodes) -> np.ndarray:
    """The sensor reading y_A − y_B [m] as a row (nz,) over the minimal coordinates of ``lin`` (detector 0):
    ĉ_y · (dp + dθ × E) of A minus that of B, with dp, dθ A's and B's position and rotation perturbations
    relative to C, in C (their joints' coordinates), and E = ``electrodes[P]`` (3,) [m] in P; so the rotation
    entries are (E × ĉ_y) and the velocity entries are 0.

    Source: textbook small-motion kinematics (first order of the sensor's y_P = ĉ_y · (p_CoPo_C + (R_CP − I)
    p_PoE_P), R_CP − I ≈ [dθ]×).
    Tested in: tests/test_line_leakage.py::test_reading_row_is_the_sensor_reading_at_first_order
    """
    nv = lin.num_dof
    c = np.zeros(2 * nv)
    for i, (d, body, qty) in enumerate(lin.keys[:nv]):
        if d != 0 or body not in ("A", "B"):
            continue
        sgn = 1.0 if body == "A" else -1.0
        E = np.asarray(electrodes[body], float)
        ax = "xyz".index(qty[-1])
        if qty.startswith("p_"):
            c[i] = sgn * (1.0 if ax == 1 else 0.0)
        else:                                    # ĉ_y · (dθ × E) = dθ · (E × ĉ_y)
            c[i] = sgn * np.cross(E, [0.0, 1.0, 0.0])[ax]
    return c


def accelerometer_responses(cfg, freqs, *, electrodes=None, spinning: bool = True):
    """:func:`accelerometer_response` at each frequency of ``freqs`` [Hz] from one linearisation: a list of
    ``{"y": H_y, "z": H_z}`` [s²]."""
    dp = build_detector_plant(cfg.detector)
    plant = dp.plant
    ws = 2 * np.pi * cfg.release.spin_rate_hz if spinning else 0.0
    x0 = steady_spin_state(dp, ws)
    lin = linearize_detector(dp, x0)
    A = lin.A_body if spinning else lin.A
    nv = plant.num_velocities()
    c = reading_row(lin, default_electrodes(cfg) if electrodes is None else electrodes)
    ctx = plant.CreateDefaultContext()
    plant.SetPositionsAndVelocities(ctx, x0)
    port = plant.get_applied_spatial_force_input_port()
    bodyA = dp.bodies["A"]
    p_cm = np.asarray(cfg.detector.A.p_BoBcm_B_m, float)
    m = float(cfg.detector.A.mass_kg)

    def vdot(f_W):
        F = ExternallyAppliedSpatialForce()
        F.body_index = bodyA.index()
        F.p_BoBq_B = p_cm
        F.F_Bq_W = SpatialForce(np.zeros(3), np.asarray(f_W, float))
        port.FixValue(ctx, [F])
        return plant.EvalTimeDerivatives(ctx).CopyToVector()[plant.num_positions():]

    eps = 1e-3
    bs = {}
    for name, axis in (("y", [0.0, 1.0, 0.0]), ("z", [0.0, 0.0, 1.0])):
        bv = (vdot(eps * m * np.asarray(axis)) - vdot(-eps * m * np.asarray(axis))) / (2 * eps)
        bs[name] = np.concatenate([np.zeros(nv), bv])
    out = []
    eye = np.eye(2 * nv)
    for f_hz in freqs:
        # In the spinning frame a uniform translation of the whole package in W is a mode at exactly ±i ω_s, so
        # (iω − A) is singular at the spin frequency; the relative reading does not couple to that mode, and the
        # response is evaluated as the mean at ω (1 ± 1e-3) (smooth there: error O(1e-6) relative).
        w0 = 2 * np.pi * float(f_hz)
        ws_ = (w0 * (1 - 1e-3), w0 * (1 + 1e-3)) if spinning and w0 > 0 else (w0,)
        out.append({name: complex(np.mean([c @ np.linalg.solve(1j * w * eye - A, b) for w in ws_]))
                    for name, b in bs.items()})
    return out
