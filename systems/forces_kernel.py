"""The fall Diagram's float force path as one compiled call (numba): the formulas of the generic path of
:class:`~eptest_drake.systems.detector_forces.DetectorForces` (springs from the joint coordinates, capsule
gravity, Earth's tidal field, the EP force, summed into generalized forces) written as loops over floats, so a
derivative costs one Python call into compiled code instead of a few hundred numpy operations.  The generic path
(object arrays, the one AutoDiffXd uses) is the reference this one is tested against, and the fallback where it
does not apply.

The springs are :func:`eptest_drake.systems.suspension.spring_wrench`'s law (:func:`_spring`: the same operations
in the same order); the capsule gravity is :func:`eptest_drake.systems.wrench_kernel.contract` on the tables of
:class:`~eptest_drake.capsule.field.WrenchEvaluator` (:meth:`~eptest_drake.capsule.field.WrenchEvaluator.moment_tensors`,
:meth:`~eptest_drake.capsule.field.WrenchEvaluator.centre_tables`); C's rotation from its quaternion is written
out here, once, for the kernel.

The kernel's arguments are packed into a few arrays, filled once per fall by :class:`CompiledForces` (frames and
units as :mod:`eptest_drake.systems.detector_forces`):

- ``ints`` (int64, :data:`N_INTS`): nq, nv, C's (q, v) starts, A's, B's; the flags use_tidal, use_capsule,
  R_WK = I; the offsets of the capsule tables in ``itab`` and the number of shift rows;
- ``params`` (float64, :data:`N_PARAMS`): per proof mass A, B (19 each) the attachment points (6), k (3),
  c (3), kt (3), ct (3) and a flag (1: springs present, 2: damped); the EP force's m g, unit "down" vector and
  A's CM in A (7); the tidal field's k, û, the three bodies' masses, first moments m c (3 × 3) and second moments
  S (3 × 9) (43); η (1); the capsule pose R_WK (9, row-major) and p_WKo_W (3); the expansion centre (3), half a
  lattice step, the radius of convergence r there and log of the kept tail (4);
- ``T0`` (3, Σ 3^k), ``Hr`` (nm, n_δ·6), ``itab`` (int64): the evaluator's moment tensors (in the order C, A,
  B), the centre's weights and the integer tables (starts, order, rep, exponents, rows by degree).

The kernel writes the generalized forces (nv,) into ``out`` and returns True, or returns False (``out``
untouched) when a body is not within half a lattice step of the current expansion centre (the caller then moves
the centre, or takes the generic path).

Source: as :mod:`eptest_drake.systems.detector_forces`.
Tested in: tests/test_detector_forces.py::test_compiled_forces_match_the_generic_path
"""

from __future__ import annotations

import math

import numpy as np

from .multipole_gravity import vector12_to_pose
from .wrench_kernel import AVAILABLE, compile_kernel, tensor_contraction

__all__ = ["AVAILABLE", "CompiledForces", "N_INTS", "N_PARAMS", "warm_up"]

#: sizes of the packed kernel arguments (module docstring)
N_INTS, N_PARAMS = 17, 107
_EP, _TIDAL, _ETA, _POSE, _GEO = 38, 45, 88, 89, 101
#: the shift terms kept: relative size below 1e-20 of the kept ones (as the evaluator's tables are built for)
_LOG_TAIL = math.log(1e-20)


def _spring(law, q, v):
    """:func:`eptest_drake.systems.suspension.spring_wrench` and :func:`~.suspension.rpy_rotation_parts` for
    floats: ``(tau (3,), f (3,), D (9,))`` in C."""
    r, pt, yw = q[0], q[1], q[2]
    p0, p1, p2 = q[3], q[4], q[5]
    w0, w1, w2 = v[0], v[1], v[2]
    hr, hp, hy = 0.5 * r, 0.5 * pt, 0.5 * yw
    shr, chr_, shp, chp, shy, chy = math.sin(hr), math.cos(hr), math.sin(hp), math.cos(hp), math.sin(hy), math.cos(hy)
    sr, cr = 2.0 * shr * chr_, 1.0 - 2.0 * shr * shr
    sp, cp = 2.0 * shp * chp, 1.0 - 2.0 * shp * shp
    sy, cy = 2.0 * shy * chy, 1.0 - 2.0 * shy * shy
    mr, mp, my = -2.0 * shr * shr, -2.0 * shp * shp, -2.0 * shy * shy
    D = np.empty(9)
    D[0], D[1], D[2] = my + mp + my * mp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr
    D[3], D[4], D[5] = sy * cp, sy * sp * sr + my + mr + my * mr, sy * sp * cr - cy * sr
    D[6], D[7], D[8] = -sp, cp * sr, mp + mr + mp * mr
    tau = np.zeros(3)
    f = np.zeros(3)
    if law[18] == 0.0:
        return tau, f, D
    damped = law[18] == 2.0
    icp = 1.0 / cp
    tp = sp * icp
    n00, n01 = cy * icp, sy * icp
    n20, n21 = cy * tp, sy * tp
    g0, g1, g2 = -2.0 * law[12] * r, -2.0 * law[13] * pt, -2.0 * law[14] * yw
    if damped:
        g0 -= 2.0 * law[15] * (n00 * w0 + n01 * w1)
        g1 -= 2.0 * law[16] * (-sy * w0 + cy * w1)
        g2 -= 2.0 * law[17] * (n20 * w0 + n21 * w1 + w2)
    tx = n00 * g0 - sy * g1 + n20 * g2
    ty = n01 * g0 + cy * g1 + n21 * g2
    tz = g2
    qw = chr_ * chp * chy + shr * shp * shy
    qx = shr * chp * chy - chr_ * shp * shy
    qy = chr_ * shp * chy + shr * chp * shy
    qz = chr_ * chp * shy - shr * shp * chy
    if qw < 0.0:
        qw, qx, qy, qz = -qw, -qx, -qy, -qz
    u0 = math.sqrt(0.5 * (qw + 1.0))
    h = 1.0 / (2.0 * u0)
    ux, uy, uz = qx * h, qy * h, qz * h
    E00, E11, E22 = -2.0 * (uy * uy + uz * uz), -2.0 * (ux * ux + uz * uz), -2.0 * (ux * ux + uy * uy)
    E01, E10 = 2.0 * (ux * uy - u0 * uz), 2.0 * (ux * uy + u0 * uz)
    E02, E20 = 2.0 * (ux * uz + u0 * uy), 2.0 * (ux * uz - u0 * uy)
    E12, E21 = 2.0 * (uy * uz - u0 * ux), 2.0 * (uy * uz + u0 * ux)
    Tx, Ty, Tz = tx, ty, tz
    Fx = Fy = Fz = 0.0
    for i in range(2):
        a0, a1, a2 = law[3 * i], law[3 * i + 1], law[3 * i + 2]
        s0 = p0 + (D[0] * a0 + D[1] * a1 + D[2] * a2)
        s1 = p1 + (D[3] * a0 + D[4] * a1 + D[5] * a2)
        s2 = p2 + (D[6] * a0 + D[7] * a1 + D[8] * a2)
        x0 = s0 + (E00 * s0 + E10 * s1 + E20 * s2)
        x1 = s1 + (E01 * s0 + E11 * s1 + E21 * s2)
        x2 = s2 + (E02 * s0 + E12 * s1 + E22 * s2)
        b0, b1, b2 = -law[6] * x0, -law[7] * x1, -law[8] * x2
        if damped:
            ra0, ra1, ra2 = a0 + (s0 - p0), a1 + (s1 - p1), a2 + (s2 - p2)
            e0 = v[3] + (w1 * ra2 - w2 * ra1) - 0.5 * (w1 * s2 - w2 * s1)
            e1 = v[4] + (w2 * ra0 - w0 * ra2) - 0.5 * (w2 * s0 - w0 * s2)
            e2 = v[5] + (w0 * ra1 - w1 * ra0) - 0.5 * (w0 * s1 - w1 * s0)
            xd0 = e0 + (E00 * e0 + E10 * e1 + E20 * e2)
            xd1 = e1 + (E01 * e0 + E11 * e1 + E21 * e2)
            xd2 = e2 + (E02 * e0 + E12 * e1 + E22 * e2)
            b0, b1, b2 = b0 - law[9] * xd0, b1 - law[10] * xd1, b2 - law[11] * xd2
        f0 = b0 + (E00 * b0 + E01 * b1 + E02 * b2)
        f1 = b1 + (E10 * b0 + E11 * b1 + E12 * b2)
        f2 = b2 + (E20 * b0 + E21 * b1 + E22 * b2)
        m0, m1, m2 = a0 + 0.5 * s0 - p0, a1 + 0.5 * s1 - p1, a2 + 0.5 * s2 - p2
        Tx += m1 * f2 - m2 * f1
        Ty += m2 * f0 - m0 * f2
        Tz += m0 * f1 - m1 * f0
        Fx += f0
        Fy += f1
        Fz += f2
    tau[0], tau[1], tau[2] = Tx, Ty, Tz
    f[0], f[1], f[2] = Fx, Fy, Fz
    return tau, f, D


def _generalized_forces(x, ints, params, T0, Hr, itab, out):
    nq, nv, qC, vC = ints[0], ints[1], ints[2], ints[3]
    use_tidal, use_capsule, ident = ints[8] != 0, ints[9] != 0, ints[10] != 0
    pose = params[_POSE:_POSE + 12]
    w, qx, qy, qz = x[qC], x[qC + 1], x[qC + 2], x[qC + 3]
    s = 2.0 / (w * w + qx * qx + qy * qy + qz * qz)
    R = np.empty((3, 3, 3))                      # R_WB of C, A, B
    P = np.empty((3, 3))                         # p_WBo_W
    R[0, 0, 0], R[0, 0, 1], R[0, 0, 2] = 1.0 - s * (qy * qy + qz * qz), s * (qx * qy - w * qz), s * (qx * qz + w * qy)
    R[0, 1, 0], R[0, 1, 1], R[0, 1, 2] = s * (qx * qy + w * qz), 1.0 - s * (qx * qx + qz * qz), s * (qy * qz - w * qx)
    R[0, 2, 0], R[0, 2, 1], R[0, 2, 2] = s * (qx * qz - w * qy), s * (qy * qz + w * qx), 1.0 - s * (qx * qx + qy * qy)
    c0, c1, c2 = x[qC + 4], x[qC + 5], x[qC + 6]
    P[0, 0], P[0, 1], P[0, 2] = c0, c1, c2
    a = R[0]
    ST = np.zeros((2, 3))
    SF = np.zeros((2, 3))
    for j in range(2):
        q0, v0 = ints[4 + 2 * j], ints[5 + 2 * j]
        tau, f, D = _spring(params[19 * j:19 * j + 19], x[q0:q0 + 6], x[nq + v0:nq + v0 + 6])
        for i in range(3):
            ST[j, i] = tau[i]
            SF[j, i] = f[i]
        # R_WP = R_WC (I + D), p_WPo = p_WCo + R_WC p_CoPo_C
        for i in range(3):
            for k in range(3):
                R[j + 1, i, k] = a[i, k] + a[i, 0] * D[k] + a[i, 1] * D[3 + k] + a[i, 2] * D[6 + k]
        p0, p1, p2 = x[q0 + 3], x[q0 + 4], x[q0 + 5]
        P[j + 1, 0] = c0 + a[0, 0] * p0 + a[0, 1] * p1 + a[0, 2] * p2
        P[j + 1, 1] = c1 + a[1, 0] * p0 + a[1, 1] * p1 + a[1, 2] * p2
        P[j + 1, 2] = c2 + a[2, 0] * p0 + a[2, 1] * p1 + a[2, 2] * p2
    FT = np.zeros((3, 6))
    if use_capsule:
        centre = params[_GEO:_GEO + 3]
        half = params[_GEO + 3]
        RK = np.empty((3, 3, 3))
        PK = np.empty((3, 3))
        for b in range(3):
            for i in range(3):
                if ident:
                    PK[b, i] = P[b, i] - pose[9 + i]
                else:
                    PK[b, i] = ((P[b, 0] - pose[9]) * pose[i] + (P[b, 1] - pose[10]) * pose[3 + i]
                                + (P[b, 2] - pose[11]) * pose[6 + i])
                if not abs(PK[b, i] - centre[i]) < half:
                    return False
                for k in range(3):
                    RK[b, i, k] = R[b, i, k] if ident else (pose[i] * R[b, 0, k] + pose[3 + i] * R[b, 1, k]
                                                            + pose[6 + i] * R[b, 2, k])
        o1, o2, o3, o4, nd = ints[11], ints[12], ints[13], ints[14], ints[15]
        W = np.zeros((3, 6))
        tensor_contraction(RK, PK, centre, T0, itab[0:o1], itab[o1:o2], itab[o2:o3], Hr,
                           itab[o3:o4].reshape((nd, 3)), itab[o4:ints[16]], params[_GEO + 4], params[_GEO + 5], W)
        for b in range(3):
            for i in range(6):
                if ident:
                    FT[b, i] = W[b, i]
                else:                                   # back to W: F_W = R_WK F_K
                    o = 3 * (i // 3)
                    r = i % 3
                    FT[b, i] = pose[3 * r] * W[b, o] + pose[3 * r + 1] * W[b, o + 1] + pose[3 * r + 2] * W[b, o + 2]
    if use_tidal:
        tidal = params[_TIDAL:_TIDAL + 43]
        k = tidal[0]
        u0, u1, u2 = tidal[1], tidal[2], tidal[3]
        for b in range(3):
            r = R[b]
            p0, p1, p2 = P[b, 0], P[b, 1], P[b, 2]
            e0, e1, e2 = tidal[7 + 3 * b], tidal[8 + 3 * b], tidal[9 + 3 * b]
            Sb = tidal[16 + 9 * b:25 + 9 * b]
            m = tidal[4 + b]
            e0, e1, e2 = (r[0, 0] * e0 + r[0, 1] * e1 + r[0, 2] * e2, r[1, 0] * e0 + r[1, 1] * e1 + r[1, 2] * e2,
                          r[2, 0] * e0 + r[2, 1] * e1 + r[2, 2] * e2)
            up = 3.0 * (u0 * p0 + u1 * p1 + u2 * p2)
            g0, g1, g2 = k * (up * u0 - p0), k * (up * u1 - p1), k * (up * u2 - p2)
            ue = 3.0 * (u0 * e0 + u1 * e1 + u2 * e2)
            h0 = r[0, 0] * u0 + r[1, 0] * u1 + r[2, 0] * u2
            h1 = r[0, 1] * u0 + r[1, 1] * u1 + r[2, 1] * u2
            h2 = r[0, 2] * u0 + r[1, 2] * u1 + r[2, 2] * u2
            j0 = Sb[0] * h0 + Sb[1] * h1 + Sb[2] * h2
            j1 = Sb[3] * h0 + Sb[4] * h1 + Sb[5] * h2
            j2 = Sb[6] * h0 + Sb[7] * h1 + Sb[8] * h2
            l0 = 3.0 * k * (r[0, 0] * j0 + r[0, 1] * j1 + r[0, 2] * j2)
            l1 = 3.0 * k * (r[1, 0] * j0 + r[1, 1] * j1 + r[1, 2] * j2)
            l2 = 3.0 * k * (r[2, 0] * j0 + r[2, 1] * j1 + r[2, 2] * j2)
            FT[b, 0] += m * g0 + k * (ue * u0 - e0)
            FT[b, 1] += m * g1 + k * (ue * u1 - e1)
            FT[b, 2] += m * g2 + k * (ue * u2 - e2)
            FT[b, 3] += e1 * g2 - e2 * g1 + l1 * u2 - l2 * u1
            FT[b, 4] += e2 * g0 - e0 * g2 + l2 * u0 - l0 * u2
            FT[b, 5] += e0 * g1 - e1 * g0 + l0 * u1 - l1 * u0
    eta = params[_ETA]
    if eta != 0.0:                                      # the EP force on A, at its CM
        ep = params[_EP:_EP + 7]
        mg = ep[0]
        F0, F1, F2 = eta * mg * ep[1], eta * mg * ep[2], eta * mg * ep[3]
        r = R[1]
        e0, e1, e2 = ep[4], ep[5], ep[6]
        e0, e1, e2 = (r[0, 0] * e0 + r[0, 1] * e1 + r[0, 2] * e2, r[1, 0] * e0 + r[1, 1] * e1 + r[1, 2] * e2,
                      r[2, 0] * e0 + r[2, 1] * e1 + r[2, 2] * e2)
        FT[1, 0] += F0
        FT[1, 1] += F1
        FT[1, 2] += F2
        FT[1, 3] += e1 * F2 - e2 * F1
        FT[1, 4] += e2 * F0 - e0 * F2
        FT[1, 5] += e0 * F1 - e1 * F0
    # C's generalized forces: every wrench about Co; P's: R_WCᵀ of its wrench plus its springs
    for i in range(nv):
        out[i] = 0.0
    ha0, ha1, ha2 = P[1, 0] - c0, P[1, 1] - c1, P[1, 2] - c2
    hb0, hb1, hb2 = P[2, 0] - c0, P[2, 1] - c1, P[2, 2] - c2
    fa0, fa1, fa2, fb0, fb1, fb2 = FT[1, 0], FT[1, 1], FT[1, 2], FT[2, 0], FT[2, 1], FT[2, 2]
    out[vC] = FT[0, 3] + FT[1, 3] + FT[2, 3] + ha1 * fa2 - ha2 * fa1 + hb1 * fb2 - hb2 * fb1
    out[vC + 1] = FT[0, 4] + FT[1, 4] + FT[2, 4] + ha2 * fa0 - ha0 * fa2 + hb2 * fb0 - hb0 * fb2
    out[vC + 2] = FT[0, 5] + FT[1, 5] + FT[2, 5] + ha0 * fa1 - ha1 * fa0 + hb0 * fb1 - hb1 * fb0
    out[vC + 3] = FT[0, 0] + fa0 + fb0
    out[vC + 4] = FT[0, 1] + fa1 + fb1
    out[vC + 5] = FT[0, 2] + fa2 + fb2
    for j in range(2):
        v0 = ints[5 + 2 * j]
        h0, h1, h2, g0, g1, g2 = FT[j + 1, 3], FT[j + 1, 4], FT[j + 1, 5], FT[j + 1, 0], FT[j + 1, 1], FT[j + 1, 2]
        t0 = a[0, 0] * h0 + a[1, 0] * h1 + a[2, 0] * h2
        t1 = a[0, 1] * h0 + a[1, 1] * h1 + a[2, 1] * h2
        t2 = a[0, 2] * h0 + a[1, 2] * h1 + a[2, 2] * h2
        e0 = a[0, 0] * g0 + a[1, 0] * g1 + a[2, 0] * g2
        e1 = a[0, 1] * g0 + a[1, 1] * g1 + a[2, 1] * g2
        e2 = a[0, 2] * g0 + a[1, 2] * g1 + a[2, 2] * g2
        if params[19 * j + 18] != 0.0:
            t0 += ST[j, 0]
            t1 += ST[j, 1]
            t2 += ST[j, 2]
            e0 += SF[j, 0]
            e1 += SF[j, 1]
            e2 += SF[j, 2]
        out[v0], out[v0 + 1], out[v0 + 2], out[v0 + 3], out[v0 + 4], out[v0 + 5] = t0, t1, t2, e0, e1, e2
    return True


_spring = compile_kernel(_spring, nogil=True)
generalized_forces = compile_kernel(_generalized_forces, nogil=True)


class CompiledForces:
    """The host of the compiled kernel for one :class:`~eptest_drake.systems.detector_forces.DetectorForces`
    (float): its packed arguments (module docstring), filled once; the capsule pose and η written into them when
    they change; the expansion centre's tables taken from the system's
    :class:`~eptest_drake.capsule.field.WrenchEvaluator` when the bodies move to another centre.

    ``ok`` is False when the kernel does not cover the system (no numba; proof-mass joints other than
    roll-pitch-yaw; a tidal tensor not of the form k (3 û ûᵀ − 1)): :meth:`forces` then returns False and the
    generic path runs.  While the capsule keeps one pose, Earth's tidal field is fixed in K too and, when the
    gravity bodies are the tidal bodies (:meth:`_same_tidal_bodies`), it is added to the capsule's potential
    (one contraction gives both wrenches); once the pose changes, or the bodies straddle two centres, it is
    applied separately for good."""

    def __init__(self, system):
        self.system = system
        self.ints = np.zeros(N_INTS, dtype=np.int64)
        self.params = np.zeros(N_PARAMS)
        P = system._P
        self.ok = AVAILABLE and [p[0] for p in P] == ["A", "B"] and all(p[3] == "rpy" for p in P)
        if not self.ok:
            return
        (_, qA, vA, _), (_, qB, vB, _) = P
        self.ints[:8] = (system._nq, system._nv, system._qC, system._vC, qA, vA, qB, vB)
        for j, name in enumerate(("A", "B")):
            law = None if system._springs is None else system._springs[name]
            if law is not None:
                self.set_spring(j, law)
        m, c, _, g, down = system._ep
        self.params[_EP:_EP + 7] = [m * g, *down, *c]
        td = system._tidal
        self.tidal = td is not None
        if td is not None:
            # Γ = k (3 û ûᵀ − 1): k from the trace-free part's largest eigenvalue (2k), û its eigenvector
            w, V = np.linalg.eigh(td.Gamma)
            k, u = 0.5 * float(w[-1]), V[:, -1]
            if not (k > 0 and np.allclose(k * (3.0 * np.outer(u, u) - np.eye(3)), td.Gamma, rtol=0, atol=1e-15 * k)):
                self.ok = False
                return
            self.params[_TIDAL:_TIDAL + 43] = [k, *u, *td.m, *np.ravel(td.mc), *np.ravel(td.S)]
        self.ev = system._evaluator
        self.T0, self.Hr, self.itab = np.zeros((1, 1)), np.zeros((1, 1)), np.zeros(1, dtype=np.int64)
        self.can_merge = False
        if self.ev is not None:
            # the kernel's bodies are C, A, B; the evaluator's rows are the layout's gravity bodies
            self.order = [system._gravity_rows.index(i) for i in range(3)]
            T0, starts, order, rep, exps, upto = self.ev.moment_tensors()
            self.T0 = np.ascontiguousarray(T0[self.order])
            self.itab = np.concatenate([starts, order, rep, exps.reshape(-1), upto]).astype(np.int64)
            o = np.cumsum([starts.size, order.size, rep.size, exps.size, upto.size])
            self.ints[9] = 1
            self.ints[11:17] = (o[0], o[1], o[2], o[3], exps.shape[0], o[4])
            self.params[_GEO + 5] = _LOG_TAIL
            self.can_merge = self.tidal and self._same_tidal_bodies(td)
        self.ints[8] = int(self.tidal)
        self.tidal_merged = False
        self._quadratic = None
        self._centre = None
        self._pose_key = self._pose_v = None
        self._R_WK, self._p_WK = np.eye(3), np.zeros(3)
        self.num_centre_moves = 0

    def set_spring(self, j: int, law) -> None:
        """Write proof mass ``j``'s (0: A, 1: B) :class:`~eptest_drake.systems.suspension.SpringLaw` into the
        kernel's parameters."""
        self.params[19 * j:19 * j + 19] = (list(law.points[0]) + list(law.points[1]) + list(law.k) + list(law.c)
                                           + list(law.kt) + list(law.ct) + [2.0 if law.damped else 1.0])

    def _same_tidal_bodies(self, td) -> bool:
        """Whether the capsule gravity's bodies (their integrals, C, A, B) have the tidal bodies' masses, first
        moments and second-moment anisotropy (the part a uniform gradient acts on: dev S = S − tr S/3) to 1e-12:
        only then is the tidal field on the gravity bodies the tidal field on the plant's bodies."""
        ev = self.ev
        J = ev.rotated_integrals(np.broadcast_to(np.eye(3), (3, 3, 3)).copy())[self.order]
        pos, e = ev.tb.pos, np.eye(3, dtype=int)
        S_max = float(np.abs(td.S).max())
        for b in range(3):
            S = np.array([[J[b, pos[tuple(e[i] + e[j])]] for j in range(3)] for i in range(3)])
            d1, d2 = S - np.trace(S) / 3 * np.eye(3), td.S[b] - np.trace(td.S[b]) / 3 * np.eye(3)
            mc = np.array([J[b, pos[tuple(e[i])]] for i in range(3)])
            if (abs(J[b, 0] - td.m[b]) > 1e-12 * td.m[b] or np.abs(mc - td.mc[b]).max() > 1e-12 * td.m[b]
                    or np.abs(d1 - d2).max() > 1e-12 * S_max):
                return False
        return True

    def set_pose(self, v) -> None:
        """The capsule pose X_WK (12-vector ``v``), kept while it repeats; the tidal field merged into the capsule's
        potential at the first pose (when it can be) and separate for good once the pose changes."""
        if v is self._pose_v:
            return
        self._pose_v = v
        key = v.tolist()
        if key == self._pose_key:
            return
        R, p = vector12_to_pose(np.array(key))
        self._R_WK, self._p_WK = R, p
        self.params[_POSE:_POSE + 12] = np.concatenate([R.reshape(-1), p])
        self.ints[10] = int(np.array_equal(R, np.eye(3)))
        if self.can_merge:
            if self._pose_key is None:
                self._merge((R.T @ self.system._tidal.Gamma @ R, -(R.T @ p)))
            elif self.tidal_merged:
                self._merge(None)
        self._pose_key = key

    def _merge(self, quadratic) -> None:
        self._quadratic = quadratic
        self.tidal_merged = quadratic is not None
        self.ints[8] = int(self.tidal and not self.tidal_merged)
        self._centre = None                                   # the centre's tables carry the quadratic part

    def _move_centre(self, x) -> bool:
        """Take the expansion centre of C's origin in K; False (and the tidal field separate for good) when the
        bodies are not all within its half cell: that call takes the generic path."""
        R, p = self.system.body_poses_W(np.asarray(x))
        p_K = (p - self._p_WK) @ self._R_WK
        f = self.ev.field
        idx = f.centre_index(p_K[0])
        c = f.centre(idx)
        half = 0.5 * f.lattice_m * (1.0 - 1e-9)
        if not np.all(np.abs(p_K - c) < half):
            if self.tidal_merged:
                self._merge(None)
            return False
        centre, half, self.Hr, r = self.ev.centre_tables(idx, self._quadratic)
        self.params[_GEO:_GEO + 5] = [*centre, half, r]
        self._centre = idx
        self.num_centre_moves += 1
        return True

    def forces(self, x, pose_vector, eta: float, out) -> bool:
        """Write the generalized forces (nv,) at the plant state ``x`` (float array), the capsule pose (12-vector,
        or None without capsule gravity) and η into ``out``; False when the generic path must run instead."""
        if not self.ok:
            return False
        self.params[_ETA] = eta
        if self.ev is not None:
            self.set_pose(pose_vector)
            if self._centre is None and not self._move_centre(x):
                return False
        if generalized_forces(x, self.ints, self.params, self.T0, self.Hr, self.itab, out):
            return True
        return self.ev is not None and self._move_centre(x) and generalized_forces(
            x, self.ints, self.params, self.T0, self.Hr, self.itab, out)


def warm_up() -> bool:
    """Compile the kernels (or load them from numba's cache) with one call on placeholder arguments of the
    types the fall uses: a process that will run falls (a Dask worker at its start) pays that once, before its
    first case.  Returns True."""
    x = np.zeros(20)
    x[0] = 1.0                                        # a unit quaternion for C; no springs, capsule or tidal field
    ints = np.zeros(N_INTS, dtype=np.int64)
    ints[1] = 12
    generalized_forces(x, ints, np.zeros(N_PARAMS), np.zeros((3, 1)), np.zeros((1, 6)), np.zeros(1, dtype=np.int64),
                       np.zeros(12))
    return True
