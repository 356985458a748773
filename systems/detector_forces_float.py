"""The float path of :class:`~eptest_drake.systems.detector_forces.DetectorForces`: its formulas written out in
Python scalars for the fall Diagram's plant (C on a quaternion joint in W, A and B on roll-pitch-yaw joints in
C), with the capsule gravity in a few numpy calls (:class:`~eptest_drake.capsule.wrench_fast.FastWrench`).

Frames, units and formulas: as :mod:`eptest_drake.systems.detector_forces` (generalized forces of each body's
wrench about its origin; the springs from the joint coordinates, :mod:`eptest_drake.systems.suspension`; Earth's
tidal field Γ = k (3 û ûᵀ − 1), whose torque ε:(S_W Γ) on a body of second moments S is 3k (S_W û) × û).

Source: as :mod:`eptest_drake.systems.detector_forces`.
Tested in: tests/test_detector_forces.py::test_float_path_matches_the_generic_path
"""

from __future__ import annotations

import numpy as np

from eptest_drake.capsule.wrench_fast import FastWrench, LeftCentre

from . import forces_kernel
from .multipole_gravity import vector12_to_pose
from .suspension import rpy_rotation_parts, spring_wrench

__all__ = ["FloatForces"]


class FloatForces:
    """The float path of :class:`DetectorForces`: the same formulas as its generic (object-array) path, written
    out in Python scalars (the bodies are C, A, B), with a few numpy calls for the capsule gravity
    (:class:`~eptest_drake.capsule.wrench_fast.FastWrench`).  Used when C floats on a quaternion joint and A, B
    on roll-pitch-yaw joints (the fall Diagram's plant) and the tidal tensor has the form k (3 û ûᵀ − 1);
    otherwise the generic path runs."""

    def __init__(self, system):
        self.system = system
        self.compiled = False
        self.nq, self.nv = system._nq, system._nv
        self.qC, self.vC = system._qC, system._vC
        self.ok = [P[0] for P in system._P] == ["A", "B"] and all(P[3] == "rpy" for P in system._P)
        if not self.ok:
            return
        sp = system._springs
        self.P = [(q0, v0, None if sp is None else sp[name]) for name, q0, v0, _ in system._P]
        # the evaluator's rows are the layout's gravity bodies; here the bodies are C, A, B
        self.fast = None if system._evaluator is None else FastWrench(
            system._evaluator, order=[system._gravity_rows.index(i) for i in range(3)])
        self._pose_key, self._pose, self._pose_v = None, None, None
        self.tidal_merged = False
        td = system._tidal
        self.tidal = None
        if td is not None:
            # Γ = k (3 û ûᵀ − 1): k from the trace-free part's largest eigenvalue (2k), û its eigenvector
            w, V = np.linalg.eigh(td.Gamma)
            k = 0.5 * float(w[-1])
            u = V[:, -1]
            if k > 0 and np.allclose(k * (3.0 * np.outer(u, u) - np.eye(3)), td.Gamma, rtol=0, atol=1e-15 * k):
                self.tidal = (k, tuple(float(v) for v in u), td.m.tolist(), td.mc.tolist(), td.S.tolist())
            else:
                self.ok = False
                return
        m, c, _, g, down = system._ep
        self.ep = (m * g, tuple(down.tolist()), tuple(c.tolist()))
        self.can_merge = self.fast is not None and self.tidal is not None and self._same_tidal_bodies(td)
        self._setup_compiled()

    def _setup_compiled(self):
        """The arrays of :func:`eptest_drake.systems.forces_kernel.generalized_forces` (``self.compiled``: False
        when numba is not installed)."""
        self.compiled = forces_kernel.AVAILABLE
        if not self.compiled:
            return
        (_, qA, vA, _), (_, qB, vB, _) = [(n, q0, v0, t) for n, q0, v0, t in self.system._P]
        self._layout = np.array([self.nq, self.nv, self.qC, self.vC, qA, vA, qB, vB], dtype=np.int64)
        self._springs = np.zeros((2, 19))
        for j, (_, _, law) in enumerate(self.P):
            if law is not None:
                self._springs[j] = (list(law.points[0]) + list(law.points[1]) + list(law.k) + list(law.c)
                                    + list(law.kt) + list(law.ct) + [2.0 if law.damped else 1.0])
        mg, down, c = self.ep
        self._ep = np.array([mg, *down, *c], dtype=float)
        self._tidal = np.zeros(43)
        if self.tidal is not None:
            k, u, ms, mcs, Ss = self.tidal
            self._tidal[:] = [k, *u, *ms, *np.ravel(mcs), *np.ravel(Ss)]
        self._no_tables = (np.zeros(3), 0.0, np.zeros((3, 1)), np.zeros(2, dtype=np.int64),
                           np.zeros(1, dtype=np.int64), np.zeros(1, dtype=np.int64), np.zeros((1, 6)),
                           np.zeros((1, 3), dtype=np.int64), np.zeros(1, dtype=np.int64), 1.0, 0.0)
        self._pose_arr = np.zeros(12)
        self._out = np.zeros(self.nv)

    def compiled_forces(self, x, pose, eta):
        """The generalized forces (nv,) of :meth:`generalized_forces` from the compiled kernel
        (:mod:`eptest_drake.systems.forces_kernel`), or None when it cannot be used for this call (no numba, a
        plant layout the float path does not cover, no expansion centre yet, or a body outside the current one:
        the Python path then runs and moves the centre)."""
        if not (self.compiled and self.ok):
            return None
        tabs = self._no_tables
        if self.fast is not None:
            tabs = self.fast.kernel_tables()
            if tabs is None:
                return None
        ident = True if pose is None else pose[2]
        ok = forces_kernel.generalized_forces(
            x, self._layout, self._springs, self._ep, float(eta), self.tidal is not None and not self.tidal_merged,
            self._tidal, self.fast is not None, ident, self._pose_arr, *tabs, self._out)
        return self._out.copy() if ok else None

    def _same_tidal_bodies(self, td) -> bool:
        """Whether the capsule gravity's bodies (their integrals, C, A, B) have the tidal bodies' masses, first
        moments and second-moment anisotropy (the part a uniform gradient acts on: dev S = S − tr S/3) to 1e-12:
        only then is the tidal field on the gravity bodies the tidal field on the plant's bodies."""
        J = self.fast.integrals_at_identity()
        pos = self.fast.evaluator.tb.pos
        S_max = float(np.abs(td.S).max())
        for b in range(3):
            S = np.array([[J[b, pos[tuple(np.eye(3, dtype=int)[i] + np.eye(3, dtype=int)[j])]] for j in range(3)]
                          for i in range(3)])
            d1, d2 = S - np.trace(S) / 3 * np.eye(3), td.S[b] - np.trace(td.S[b]) / 3 * np.eye(3)
            mc = np.array([J[b, pos[tuple(np.eye(3, dtype=int)[i])]] for i in range(3)])
            if (abs(J[b, 0] - td.m[b]) > 1e-12 * td.m[b] or np.abs(mc - td.mc[b]).max() > 1e-12 * td.m[b]
                    or np.abs(d1 - d2).max() > 1e-12 * S_max):
                return False
        return True

    def capsule_pose(self, v):
        """``(R_WK (3, 3), p_WKo_W (3 floats), R_WK is I)`` from the 12-vector ``v``, kept while it repeats.

        While the capsule keeps one pose, Earth's tidal field is fixed in K too and, when the gravity bodies are
        the tidal bodies (:meth:`_same_tidal_bodies`), is added to the capsule's potential
        (:meth:`~eptest_drake.capsule.wrench_fast.FastWrench.set_quadratic`: one contraction gives both wrenches);
        once the pose changes it is applied separately for good."""
        if v is self._pose_v:
            return self._pose
        self._pose_v = v
        key = v.tolist()
        if key != self._pose_key:
            R, p = vector12_to_pose(np.array(key))
            self._pose = (R, p.tolist(), bool(np.array_equal(R, np.eye(3))))
            if getattr(self, "compiled", False):
                self._pose_arr = np.concatenate([R.reshape(-1), p])
            if self.can_merge:
                if self._pose_key is None:
                    G = self.system._tidal.Gamma
                    self.fast.set_quadratic(R.T @ G @ R, -(R.T @ p))
                    self.tidal_merged = True
                elif self.tidal_merged:
                    self.fast.set_quadratic()
                    self.tidal_merged = False
            self._pose_key = key
        return self._pose

    def generalized_forces(self, x, pose, eta):
        """Generalized forces (nv,) from the plant state ``x`` (a list of floats), the capsule pose (from
        :meth:`capsule_pose`, or None without capsule gravity) and η; see :class:`DetectorForces`."""
        if not self.ok:
            return self.system.generalized_forces(np.asarray(x), None if pose is None else pose[:2], eta)
        qC, nq = self.qC, self.nq
        w, qx, qy, qz = x[qC], x[qC + 1], x[qC + 2], x[qC + 3]
        s = 2.0 / (w * w + qx * qx + qy * qy + qz * qz)
        a00, a01, a02 = 1.0 - s * (qy * qy + qz * qz), s * (qx * qy - w * qz), s * (qx * qz + w * qy)
        a10, a11, a12 = s * (qx * qy + w * qz), 1.0 - s * (qx * qx + qz * qz), s * (qy * qz - w * qx)
        a20, a21, a22 = s * (qx * qz - w * qy), s * (qy * qz + w * qx), 1.0 - s * (qx * qx + qy * qy)
        c0, c1, c2 = x[qC + 4], x[qC + 5], x[qC + 6]
        Rs, ps, springs = [(a00, a01, a02, a10, a11, a12, a20, a21, a22)], [(c0, c1, c2)], []
        for q0, v0, law in self.P:
            r, pt, yw, p0, p1, p2 = x[q0], x[q0 + 1], x[q0 + 2], x[q0 + 3], x[q0 + 4], x[q0 + 5]
            parts = rpy_rotation_parts(r, pt, yw)
            d00, d01, d02, d10, d11, d12, d20, d21, d22 = parts[2]
            # R_WP = R_WC (I + D), p_WPo = p_WCo + R_WC p_CoPo_C
            Rs.append((a00 + a00 * d00 + a01 * d10 + a02 * d20, a01 + a00 * d01 + a01 * d11 + a02 * d21,
                       a02 + a00 * d02 + a01 * d12 + a02 * d22,
                       a10 + a10 * d00 + a11 * d10 + a12 * d20, a11 + a10 * d01 + a11 * d11 + a12 * d21,
                       a12 + a10 * d02 + a11 * d12 + a12 * d22,
                       a20 + a20 * d00 + a21 * d10 + a22 * d20, a21 + a20 * d01 + a21 * d11 + a22 * d21,
                       a22 + a20 * d02 + a21 * d12 + a22 * d22))
            ps.append((c0 + a00 * p0 + a01 * p1 + a02 * p2, c1 + a10 * p0 + a11 * p1 + a12 * p2,
                       c2 + a20 * p0 + a21 * p1 + a22 * p2))
            if law is not None:
                springs.append(spring_wrench(law, (r, pt, yw, p0, p1, p2), x[nq + v0:nq + v0 + 6], parts))
            else:
                springs.append(None)
        if self.fast is not None:
            R_WK, p_WK, ident = pose
            R_W = np.array(Rs[0] + Rs[1] + Rs[2]).reshape(3, 3, 3)
            k0, k1, k2 = p_WK
            if ident:
                R_K, p_K = R_W, [(p[0] - k0, p[1] - k1, p[2] - k2) for p in ps]
            else:
                R_K, p_K = R_WK.T @ R_W, ((np.array(ps) - np.array(p_WK)) @ R_WK).tolist()
            try:
                FT = self.fast.wrench_rows(R_K, p_K)
            except LeftCentre:                                  # apply the tidal field separately from now on
                self.fast.set_quadratic()
                self.tidal_merged = False
                FT = self.fast.wrench_rows(R_K, p_K)
            FT = FT.tolist() if ident else np.concatenate([FT[:, :3] @ R_WK.T, FT[:, 3:] @ R_WK.T], axis=1).tolist()
        else:
            FT = [[0.0] * 6, [0.0] * 6, [0.0] * 6]
        if self.tidal is not None and not self.tidal_merged:
            k, (u0, u1, u2), ms, mcs, Ss = self.tidal
            for b in range(3):
                r00, r01, r02, r10, r11, r12, r20, r21, r22 = Rs[b]
                p0, p1, p2 = ps[b]
                e0, e1, e2 = mcs[b]
                (s00, s01, s02), (s10, s11, s12), (s20, s21, s22) = Ss[b]
                m = ms[b]
                # m c in W; Γ v = k (3 û (û·v) − v)
                e0, e1, e2 = (r00 * e0 + r01 * e1 + r02 * e2, r10 * e0 + r11 * e1 + r12 * e2,
                              r20 * e0 + r21 * e1 + r22 * e2)
                up = 3.0 * (u0 * p0 + u1 * p1 + u2 * p2)
                g0, g1, g2 = k * (up * u0 - p0), k * (up * u1 - p1), k * (up * u2 - p2)      # Γ p
                ue = 3.0 * (u0 * e0 + u1 * e1 + u2 * e2)
                # ε:(S_W Γ) = 3k (S_W û) × û with S_W û = R S Rᵀ û
                h0 = r00 * u0 + r10 * u1 + r20 * u2
                h1 = r01 * u0 + r11 * u1 + r21 * u2
                h2 = r02 * u0 + r12 * u1 + r22 * u2
                j0 = s00 * h0 + s01 * h1 + s02 * h2
                j1 = s10 * h0 + s11 * h1 + s12 * h2
                j2 = s20 * h0 + s21 * h1 + s22 * h2
                l0 = 3.0 * k * (r00 * j0 + r01 * j1 + r02 * j2)
                l1 = 3.0 * k * (r10 * j0 + r11 * j1 + r12 * j2)
                l2 = 3.0 * k * (r20 * j0 + r21 * j1 + r22 * j2)
                row = FT[b]
                row[0] += m * g0 + k * (ue * u0 - e0)
                row[1] += m * g1 + k * (ue * u1 - e1)
                row[2] += m * g2 + k * (ue * u2 - e2)
                row[3] += e1 * g2 - e2 * g1 + l1 * u2 - l2 * u1
                row[4] += e2 * g0 - e0 * g2 + l2 * u0 - l0 * u2
                row[5] += e0 * g1 - e1 * g0 + l0 * u1 - l1 * u0
        if eta != 0.0:                                          # the EP force on A, at its CM
            mg, (n0, n1, n2), (e0, e1, e2) = self.ep
            F0, F1, F2 = eta * mg * n0, eta * mg * n1, eta * mg * n2
            r00, r01, r02, r10, r11, r12, r20, r21, r22 = Rs[1]
            e0, e1, e2 = (r00 * e0 + r01 * e1 + r02 * e2, r10 * e0 + r11 * e1 + r12 * e2,
                          r20 * e0 + r21 * e1 + r22 * e2)
            row = FT[1]
            row[0] += F0
            row[1] += F1
            row[2] += F2
            row[3] += e1 * F2 - e2 * F1
            row[4] += e2 * F0 - e0 * F2
            row[5] += e0 * F1 - e1 * F0
        # C's generalized forces: every wrench about Co; P's: R_WCᵀ of its wrench plus its springs
        (f0, f1, f2, t0, t1, t2), (fa0, fa1, fa2, ta0, ta1, ta2), (fb0, fb1, fb2, tb0, tb1, tb2) = FT
        (_, _, _), (pa0, pa1, pa2), (pb0, pb1, pb2) = ps
        ha0, ha1, ha2 = pa0 - c0, pa1 - c1, pa2 - c2
        hb0, hb1, hb2 = pb0 - c0, pb1 - c1, pb2 - c2
        out = [0.0] * self.nv
        vC = self.vC
        out[vC:vC + 6] = (t0 + ta0 + tb0 + ha1 * fa2 - ha2 * fa1 + hb1 * fb2 - hb2 * fb1,
                          t1 + ta1 + tb1 + ha2 * fa0 - ha0 * fa2 + hb2 * fb0 - hb0 * fb2,
                          t2 + ta2 + tb2 + ha0 * fa1 - ha1 * fa0 + hb0 * fb1 - hb1 * fb0,
                          f0 + fa0 + fb0, f1 + fa1 + fb1, f2 + fa2 + fb2)
        for (q0, v0, law), sw, (g0, g1, g2, h0, h1, h2) in zip(self.P, springs, FT[1:]):
            t0 = a00 * h0 + a10 * h1 + a20 * h2                 # R_WCᵀ τ
            t1 = a01 * h0 + a11 * h1 + a21 * h2
            t2 = a02 * h0 + a12 * h1 + a22 * h2
            e0 = a00 * g0 + a10 * g1 + a20 * g2                 # R_WCᵀ f
            e1 = a01 * g0 + a11 * g1 + a21 * g2
            e2 = a02 * g0 + a12 * g1 + a22 * g2
            if sw is not None:
                (st0, st1, st2), (sf0, sf1, sf2) = sw
                t0 += st0
                t1 += st1
                t2 += st2
                e0 += sf0
                e1 += sf1
                e2 += sf2
            out[v0:v0 + 6] = (t0, t1, t2, e0, e1, e2)
        return out
