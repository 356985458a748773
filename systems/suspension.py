"""The suspension springs of a proof mass computed from its joint (relative) coordinates.

Each proof mass P hangs from the case C on two springs (paper "Elastic Forces", "Elastic torques"): spring i
joins the point r_i of C (``attachment_points_m[i]``) to the point r_i of P (the same coordinates at rest) with
zero natural length, per-spring stiffness k (kx, ky, kz) [N/m] and damping c [N s/m] along its axes, and half
of the proof mass's torsional stiffness kθ/2 [N m/rad] and damping cθ/2 [N m s/rad].  The law is Drake's
:class:`~pydrake.multibody.tree.LinearBushingRollPitchYaw` between a frame A on C at r_i (C's axes) and a frame
Ĉ on P at r_i (P's axes):

- X_AĈ: R_AĈ = R_CP and p_AoĈo_A = p_CoPo_C + (R_CP − I) r_i (the separation of the two points, in C);
- roll-pitch-yaw q = rpy(R_CP) and their rates q̇ = N(q) w_CP_C; the "gimbal" torque on P
  t = Nᵀ τ with τ = −(kθ/2 ⊙ q + cθ/2 ⊙ q̇), expressed in C;
- the halfway frame B (R_AB: half the rotation angle of R_AĈ about its axis), the displacement
  xyz = R_BA p_AoĈo_A and its rate in B, (xyz)˙ = R_BA (v_AĈo_A − ½ w_AĈ_A × p_AoĈo_A);
- the force on P, f = R_AB (−(k ⊙ xyz + c ⊙ (xyz)˙)), applied at the midpoint of the two points (and −f, −t
  on C).

Its stiffness part derives from the potential ½ Σ k ⊙ xyz·xyz + ½ Σ kθ ⊙ q·q (:func:`spring_potential`) to first
order in the relative rotation: Drake takes the halfway frame's angular velocity as half of P's, which is exact
only about a fixed axis (at the 1e-9 rad of a fall, the difference is of relative size 1e-9 of the spring force).

Drake forms X_AĈ from the two frames' world poses, so an O(1) rotation's rounding (~1e-16 rad) enters the
spring torque (~1e-16 rad × 1000 N m/rad) and the relative acceleration of the proof mass.  Here the same law is
evaluated from the joint coordinates (roll-pitch-yaw, p_CoPo_C, w_CP_C, v_CoPo_C of P's floating joint), with
R_CP − I and R_AB − I formed without cancellation, so every term keeps its relative precision at 1e-18 m.

The resulting wrench on P about Po, expressed in C, is the generalized force on P's joint velocities
(w_CP_C, v_CoPo_C): a joint force acts on P and, equal and opposite, on C.

Scalars are Python floats or AutoDiffXd (the float path uses :mod:`math`, the other pydrake's functions).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Sequence, Tuple

import numpy as np
from pydrake.math import cos as _ad_cos
from pydrake.math import sin as _ad_sin
from pydrake.math import sqrt as _ad_sqrt

__all__ = ["SpringLaw", "spring_law_from_config", "spring_wrench", "spring_potential", "rpy_rotation_parts"]


@dataclass(frozen=True)
class SpringLaw:
    """One proof mass's two springs: ``points`` ((2, 3) attachment points r_i [m], in P and in C),
    ``k`` and ``c`` (per-spring stiffness [N/m] and damping [N s/m] along x, y, z), ``kt`` and ``ct``
    (per-spring torsional stiffness [N m/rad] and damping [N m s/rad] about x, y, z: half the proof mass's)."""
    points: Tuple[Tuple[float, float, float], ...]
    k: Tuple[float, float, float]
    c: Tuple[float, float, float]
    kt: Tuple[float, float, float]
    ct: Tuple[float, float, float]

    damped: bool = False

    def __post_init__(self):
        object.__setattr__(self, "damped", any(v != 0.0 for v in tuple(self.c) + tuple(self.ct)))


def _t3(v) -> Tuple[float, float, float]:
    a = [float(x) for x in v]
    return (a[0], a[1], a[2])


def spring_law_from_config(s) -> SpringLaw:
    """The :class:`SpringLaw` of a :class:`~eptest_drake.config.SuspensionConfig` (torsion per proof mass shared
    equally by its two springs, as the plant's bushings share it)."""
    return SpringLaw(points=tuple(_t3(p) for p in s.attachment_points_m), k=_t3(s.spring_stiffness_N_per_m),
                     c=_t3(s.spring_damping_N_s_per_m),
                     kt=tuple(0.5 * float(x) for x in s.torsion_stiffness_Nm_per_rad),
                     ct=tuple(0.5 * float(x) for x in s.torsion_damping_Nm_s_per_rad))


def rpy_rotation_parts(r, pt, yw):
    """Trigonometric parts of R = Rz(yw) Ry(pt) Rx(r) (Drake's RollPitchYaw) and R − I without cancellation:
    ``((sin, cos of r/2, pt/2, yw/2), (sin r, cos r, sin pt, cos pt, sin yw, cos yw), D)`` with ``D`` the 9 entries
    of R − I row by row, cos a − 1 = −2 sin²(a/2).  Floats (:mod:`math`) or AutoDiffXd (pydrake's functions).

    Source: textbook closed form of the roll-pitch-yaw rotation matrix.
    Tested in: tests/test_suspension.py::test_spring_wrench_keeps_relative_precision_at_tiny_motion
    """
    if isinstance(r, float):
        sin, cos = math.sin, math.cos
    else:
        sin, cos = _ad_sin, _ad_cos
    hr, hp, hy = 0.5 * r, 0.5 * pt, 0.5 * yw
    shr, chr_, shp, chp, shy, chy = sin(hr), cos(hr), sin(hp), cos(hp), sin(hy), cos(hy)
    sr, cr = 2.0 * shr * chr_, 1.0 - 2.0 * shr * shr
    sp, cp = 2.0 * shp * chp, 1.0 - 2.0 * shp * shp
    sy, cy = 2.0 * shy * chy, 1.0 - 2.0 * shy * shy
    mr, mp, my = -2.0 * shr * shr, -2.0 * shp * shp, -2.0 * shy * shy            # cos − 1
    D = (my + mp + my * mp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr,
         sy * cp, sy * sp * sr + my + mr + my * mr, sy * sp * cr - cy * sr,
         -sp, cp * sr, mp + mr + mp * mr)
    return (shr, chr_, shp, chp, shy, chy), (sr, cr, sp, cp, sy, cy), D


def spring_wrench(law: SpringLaw, q: Sequence, v: Sequence, parts=None):
    """The two springs' wrench on P about Po, expressed in C: ``(tau, f)``, two lists of 3 scalars [N m], [N].

    ``q``: P's joint positions (roll, pitch, yaw [rad], p_CoPo_C [m]); ``v``: its velocities (w_CP_C [rad/s],
    v_CoPo_C [m/s]); floats or AutoDiffXd (6 each); ``parts``: :func:`rpy_rotation_parts` of q if already
    computed.  The law is Drake's LinearBushingRollPitchYaw per spring
    (module docstring), evaluated from the joint coordinates:

        t = Nᵀ τ,  τ = −Σ_i (kθ_i ⊙ q + cθ_i ⊙ N w),   N = [[cy/cp, sy/cp, 0], [−sy, cy, 0], [cy tp, sy tp, 1]],
        p_i = p + (R − I) r_i,  x_i = R_ABᵀ p_i,  ẋ_i = R_ABᵀ (v + w × (R r_i) − ½ w × p_i),
        f_i = R_AB (−(k ⊙ x_i + c ⊙ ẋ_i)),   τ_Po = t + Σ_i (r_i + ½ p_i − p) × f_i,   f = Σ_i f_i,

    with R = R_CP = Rz(y) Ry(p) Rx(r) and R_AB the rotation by half of R's angle about its axis: from R's unit
    quaternion (e₀, e) with e₀ ≥ 0, the half rotation's is (√((1 + e₀)/2), e / (2 √((1 + e₀)/2))), and
    R_AB − I = 2 ([u]×² + u₀ [u]×) for a unit quaternion (u₀, u).

    Source: Drake's LinearBushingRollPitchYaw (its documented force law: roll-pitch-yaw gimbal torques, the
    halfway frame and the midpoint of application), itself the paper's "Elastic Forces" (eq. 8) and "Elastic
    torques" (eq. 11) with l_i = 0; textbook closed forms of the roll-pitch-yaw rotation, its rate matrix and the
    quaternion half angle.
    Tested in: tests/test_suspension.py::test_spring_wrench_is_drakes_bushing_law,
    tests/test_suspension.py::test_spring_wrench_keeps_relative_precision_at_tiny_motion
    """
    r, pt, yw = q[0], q[1], q[2]
    p0, p1, p2 = q[3], q[4], q[5]
    w0, w1, w2 = v[0], v[1], v[2]
    if parts is None:
        parts = rpy_rotation_parts(r, pt, yw)
    (shr, chr_, shp, chp, shy, chy), (sr, cr, sp, cp, sy, cy), D = parts
    D00, D01, D02, D10, D11, D12, D20, D21, D22 = D
    # rpy rates q̇ = N w and the gimbal torques, both springs together
    icp = 1.0 / cp
    tp = sp * icp
    n00, n01 = cy * icp, sy * icp
    n20, n21 = cy * tp, sy * tp
    kt = law.kt
    damped = law.damped
    g0, g1, g2 = -2.0 * kt[0] * r, -2.0 * kt[1] * pt, -2.0 * kt[2] * yw
    if damped:
        ct = law.ct
        g0 -= 2.0 * ct[0] * (n00 * w0 + n01 * w1)
        g1 -= 2.0 * ct[1] * (-sy * w0 + cy * w1)
        g2 -= 2.0 * ct[2] * (n20 * w0 + n21 * w1 + w2)
    tx = n00 * g0 - sy * g1 + n20 * g2                                            # Nᵀ τ
    ty = n01 * g0 + cy * g1 + n21 * g2
    tz = g2
    # R's unit quaternion (canonical w ≥ 0) from the half angles, then the half rotation's (u0, u)
    qw = chr_ * chp * chy + shr * shp * shy
    qx = shr * chp * chy - chr_ * shp * shy
    qy = chr_ * shp * chy + shr * chp * shy
    qz = chr_ * chp * shy - shr * shp * chy
    if (qw if isinstance(qw, float) else qw.value()) < 0.0:
        qw, qx, qy, qz = -qw, -qx, -qy, -qz
    u0 = math.sqrt(0.5 * (qw + 1.0)) if isinstance(qw, float) else _ad_sqrt(0.5 * (qw + 1.0))
    h = 1.0 / (2.0 * u0)
    ux, uy, uz = qx * h, qy * h, qz * h
    # E = R_AB − I = 2 ([u]×² + u0 [u]×)
    E00, E11, E22 = -2.0 * (uy * uy + uz * uz), -2.0 * (ux * ux + uz * uz), -2.0 * (ux * ux + uy * uy)
    E01, E10 = 2.0 * (ux * uy - u0 * uz), 2.0 * (ux * uy + u0 * uz)
    E02, E20 = 2.0 * (ux * uz + u0 * uy), 2.0 * (ux * uz - u0 * uy)
    E12, E21 = 2.0 * (uy * uz - u0 * ux), 2.0 * (uy * uz + u0 * ux)
    k, c = law.k, law.c
    Tx, Ty, Tz = tx, ty, tz
    Fx = Fy = Fz = 0.0
    for a0, a1, a2 in law.points:
        # separation of the two points, in C (= A's axes)
        s0 = p0 + (D00 * a0 + D01 * a1 + D02 * a2)
        s1 = p1 + (D10 * a0 + D11 * a1 + D12 * a2)
        s2 = p2 + (D20 * a0 + D21 * a1 + D22 * a2)
        # in B: x = R_ABᵀ s = s + Eᵀ s
        x0 = s0 + (E00 * s0 + E10 * s1 + E20 * s2)
        x1 = s1 + (E01 * s0 + E11 * s1 + E21 * s2)
        x2 = s2 + (E02 * s0 + E12 * s1 + E22 * s2)
        b0, b1, b2 = -k[0] * x0, -k[1] * x1, -k[2] * x2
        if damped:
            # velocity of P's point in C, minus ½ w × s (the rate in B), then in B
            ra0, ra1, ra2 = a0 + (s0 - p0), a1 + (s1 - p1), a2 + (s2 - p2)          # R r_i
            e0 = v[3] + (w1 * ra2 - w2 * ra1) - 0.5 * (w1 * s2 - w2 * s1)
            e1 = v[4] + (w2 * ra0 - w0 * ra2) - 0.5 * (w2 * s0 - w0 * s2)
            e2 = v[5] + (w0 * ra1 - w1 * ra0) - 0.5 * (w0 * s1 - w1 * s0)
            xd0 = e0 + (E00 * e0 + E10 * e1 + E20 * e2)
            xd1 = e1 + (E01 * e0 + E11 * e1 + E21 * e2)
            xd2 = e2 + (E02 * e0 + E12 * e1 + E22 * e2)
            b0, b1, b2 = b0 - c[0] * xd0, b1 - c[1] * xd1, b2 - c[2] * xd2
        # f = R_AB b = b + E b
        f0 = b0 + (E00 * b0 + E01 * b1 + E02 * b2)
        f1 = b1 + (E10 * b0 + E11 * b1 + E12 * b2)
        f2 = b2 + (E20 * b0 + E21 * b1 + E22 * b2)
        # arm from Po to the midpoint of the two points
        m0, m1, m2 = a0 + 0.5 * s0 - p0, a1 + 0.5 * s1 - p1, a2 + 0.5 * s2 - p2
        Tx += m1 * f2 - m2 * f1
        Ty += m2 * f0 - m0 * f2
        Tz += m0 * f1 - m1 * f0
        Fx += f0
        Fy += f1
        Fz += f2
    return [Tx, Ty, Tz], [Fx, Fy, Fz]


def spring_potential(law: SpringLaw, q) -> float:
    """The two springs' potential energy [J] at P's joint positions ``q`` (roll, pitch, yaw [rad], p_CoPo_C [m]):
    Σ_i ½ (k ⊙ x_i)·x_i + ½ (kθ_i ⊙ q_rpy)·q_rpy with x_i = R_ABᵀ p_i the bushing displacement in the halfway
    frame (the notation of :func:`spring_wrench`), the potential whose gradient the stiffness part of
    :func:`spring_wrench` is.

    Source: Drake's LinearBushingRollPitchYaw (its documented potential energy).
    Tested in: tests/test_simulate.py::test_torque_free_invariants_short (energy conserved with the springs'
    forces)
    """
    r, pt, yw = float(q[0]), float(q[1]), float(q[2])
    (_, _, D) = rpy_rotation_parts(r, pt, yw)
    R = np.eye(3) + np.array(D).reshape(3, 3)
    # the halfway rotation: half the angle about the same axis
    w, x, y, z = _rpy_quaternion(r, pt, yw)
    u0 = math.sqrt(0.5 * (w + 1.0))
    u = np.array([x, y, z]) / (2.0 * u0)
    U = np.array([[0.0, -u[2], u[1]], [u[2], 0.0, -u[0]], [-u[1], u[0], 0.0]])
    R_AB = np.eye(3) + 2.0 * (U @ U + u0 * U)
    p = np.asarray(q[3:6], float)
    E = 0.5 * float(np.dot(2.0 * np.asarray(law.kt), np.array([r, pt, yw]) ** 2))
    for a in law.points:
        a = np.asarray(a, float)
        xi = R_AB.T @ (p + (R - np.eye(3)) @ a)
        E += 0.5 * float(np.dot(law.k, xi * xi))
    return E


def _rpy_quaternion(r: float, pt: float, yw: float):
    """Unit quaternion (w, x, y, z), w ≥ 0, of Rz(yw) Ry(pt) Rx(r) (textbook half-angle products)."""
    cr, sr = math.cos(0.5 * r), math.sin(0.5 * r)
    cp, sp = math.cos(0.5 * pt), math.sin(0.5 * pt)
    cy, sy = math.cos(0.5 * yw), math.sin(0.5 * yw)
    q = (cr * cp * cy + sr * sp * sy, sr * cp * cy - cr * sp * sy, cr * sp * cy + sr * cp * sy,
         cr * cp * sy - sr * sp * cy)
    return q if q[0] >= 0 else tuple(-v for v in q)


def spring_wrench_array(law: SpringLaw, q, v) -> np.ndarray:
    """:func:`spring_wrench` as one (6,) array (τ_Po_C, f_C) (object dtype for AutoDiffXd)."""
    tau, f = spring_wrench(law, list(q), list(v))
    return np.array(tau + f)
