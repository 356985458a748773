"""The capsule's gravity wrench on the detector's bodies in few numpy calls: the float path of
:class:`~eptest_drake.capsule.field.WrenchEvaluator` when every body lies within half a lattice step of one
expansion centre (the detector's case: its three body origins stay within micrometres of the release point).

The same contraction as the evaluator (module :mod:`eptest_drake.capsule.field`): the bodies' integrals
rotated into K, the gradient weights about the shared centre c, ``GW = mon(d) @ H(c)`` with d = p_KB − c, and
the wrench ``(F, τ)_a = Σ_α J_K[α] GW[α, a]``.  Two things differ in how it is evaluated:

- **The rotated integrals as a tensor rotation.**  With homogeneous coordinates x̃ = (1, x, y, z), every
  integral of order ≤ n is an entry of the order-n moment tensor M̃ = ∫ x̃^⊗n dm, and a rotation acts on it as
  R̃^⊗n with R̃ = diag(1, R_KB).  Splitting the n indices in two groups (n₁ = ⌊n/2⌋, n₂ = n − n₁), M̃ is a
  4^n₁ × 4^n₂ matrix and J_K = K₁ M̃ K₂ᵀ with K_i = R̃^⊗n_i (Kronecker powers): two matrix products instead of
  the moment points' powers and monomials.  M̃ is filled once from the evaluator's own integrals at R = I (its
  moment points, orders 0 and 1 exact), so the rotation is the same linear map applied to the same numbers.
- **The shift polynomial only to the degree that matters.**  The degree-k terms in d are of relative size
  ≲ (3 |d|_∞ / r)^k with r the distance from the centre to the nearest lump (the radius of convergence of the
  field's Taylor series there); the terms above K, with (3 |d|_∞ / r)^(K+1) ≤ 1e-20, are below the rounding of
  the kept ones (the detector's bodies stay within ~1e-6 m of the release point: K = 3, 20 monomials of the
  centre's 220).

The results agree with the evaluator's to rounding (≈ 1e-15 relative per order).  A body farther than half a
lattice step from the current centre (within a 1e-9 margin) sends the call to the evaluator's general path.

Source: as :class:`~eptest_drake.capsule.field.WrenchEvaluator` (multipole contraction composed with the exact
Taylor shift); textbook tensor algebra (the moments of a rotated body are the rotated moment tensor).
Tested in: tests/test_detector_forces.py::test_fast_wrench_matches_the_evaluator
"""

from __future__ import annotations

import itertools
import math

import numpy as np

from eptest_drake.capsule.field import WrenchEvaluator

__all__ = ["FastWrench", "LeftCentre"]


class LeftCentre(RuntimeError):
    """A body left the current expansion centre while a quadratic potential is added (see
    :meth:`FastWrench.set_quadratic`)."""


class FastWrench:
    """Float wrench of a :class:`~eptest_drake.capsule.field.WrenchEvaluator`'s bodies, in K.

    :meth:`wrench_rows` takes ``R_KB`` (B, 3, 3) [float array] and ``p_KB`` (B lists of 3 floats [m]) and returns
    ``(F_Bo_K, τ_Bo_K)`` side by side, (B, 6) [N, N m about Bo], summed over the orders, like the evaluator.
    ``order``: row i here is the evaluator's body ``order[i]`` (default: the evaluator's order).
    ``num_general_calls`` counts the calls that went to the evaluator's general path.
    """

    def __init__(self, evaluator: WrenchEvaluator, *, order=None, tail: float = 1e-20):
        ev = evaluator
        self.evaluator = ev
        n, tb = ev.n, ev.tb
        B = ev.rho.shape[0]
        # ``order``: which of the evaluator's bodies is row i of this one's inputs and outputs (default: the same)
        self._order = list(range(B)) if order is None else [int(i) for i in order]
        if sorted(self._order) != list(range(B)):
            raise ValueError(f"order: must be a permutation of range({B}), got {order}")
        self._identity_order = self._order == list(range(B))
        self._n1, self._n2 = n // 2, n - n // 2
        # the order-n moment tensor of (1, x, y, z) as a 4^n1 × 4^n2 matrix, from the evaluator's integrals at R = I
        J0 = ev.rotated_integrals(np.broadcast_to(np.eye(3), (B, 3, 3)).copy())[self._order]   # (B, nm)
        M = np.zeros((B, 4 ** self._n1, 4 ** self._n2))
        pick = np.zeros(tb.nm, dtype=int)
        for t in itertools.product(range(4), repeat=n):
            alpha = (t.count(1), t.count(2), t.count(3))
            row = col = 0
            for a in t[:self._n1]:
                row = 4 * row + a
            for a in t[self._n1:]:
                col = 4 * col + a
            m = tb.pos[alpha]
            M[:, row, col] = J0[:, m]
            if t == tuple(sorted(t)):
                pick[m] = row * 4 ** self._n2 + col
        self._M = M
        self._J0 = J0
        self._pick = (pick[None, :] + (np.arange(B) * 4 ** n)[:, None])             # flat indices into K₁ M̃ K₂ᵀ
        self._Rt = np.zeros((B, 4, 4))
        self._Rt[:, 0, 0] = 1.0
        # Kronecker powers by one gather: R̃^⊗k [(a…), (c…)] = Π R̃[a_i, c_i], as flat indices into R̃ (B, 16)
        self._kron = {k: self._kron_indices(B, k) for k in {self._n1, self._n2}}
        self._exps = [tuple(int(e) for e in dl) for dl in ev.deltas]             # shift monomials, by degree
        deg = ev.deltas.sum(axis=1)
        self._rows_upto = [int(np.sum(deg <= k)) for k in range(ev.N)]           # rows of degree ≤ k
        self._nm = tb.nm
        self._log_tail = float(np.log(tail))
        self._index = None
        self._centre = None
        self._H = None
        self._r = None
        self._half = 0.5 * ev.field.lattice_m * (1.0 - 1e-9)
        self._quadratic = None
        self.num_general_calls = 0
        # the moment tensors T_k = ∫ x^⊗k dm (flat, row-major, orders 0..n one after the other) for a compiled
        # contraction (:meth:`kernel_tables`)
        starts = np.concatenate([[0], np.cumsum([3 ** k for k in range(n + 1)])]).astype(np.int64)
        T0 = np.zeros((B, int(starts[-1])))
        for k in range(n + 1):
            for j, t in enumerate(itertools.product(range(3), repeat=k)):
                T0[:, starts[k] + j] = J0[:, tb.pos[(t.count(0), t.count(1), t.count(2))]]
        rep = np.zeros(tb.nm, dtype=np.int64)
        ordm = np.zeros(tb.nm, dtype=np.int64)
        for m, al in enumerate(tb.alphas):
            t = (0,) * al[0] + (1,) * al[1] + (2,) * al[2]
            ordm[m] = len(t)
            rep[m] = sum(d * 3 ** (len(t) - 1 - i) for i, d in enumerate(t))
        self._tensors = (T0, starts, ordm, rep, np.array(self._exps, dtype=np.int64).reshape(-1, 3),
                         np.array(self._rows_upto, dtype=np.int64))

    def kernel_tables(self):
        """The contraction's tables for a compiled evaluation
        (:func:`eptest_drake.systems.wrench_kernel.tensor_contraction`), or None before the first call (no
        centre yet): ``(centre (3,) [m], half-cell [m], T0 (B, Σ 3^k) the bodies' moment tensors of orders 0..n in
        their own frames (flat, row-major, in this object's body order), starts (n + 2,) where each order begins,
        the order and the flat index of one index tuple of each moment α (nm,) each, the centre's weights by
        shift row (nm, n_δ · 6), the shift exponents (n_δ, 3), the rows of degree ≤ k (N,), the radius of
        convergence r [m], log of the tail)``."""
        if self._centre is None:
            return None
        T0, starts, ordm, rep, exps, upto = self._tensors
        return (self._centre_arr, self._half, T0, starts, ordm, rep, self._Hr, exps, upto, self._r, self._log_tail)

    def integrals_at_identity(self) -> np.ndarray:
        """The bodies' integrals (B, nm) in their own frames (R = I), in this object's body order, as the
        contraction uses them (the evaluator's moment points, orders 0 and 1 exact)."""
        return self._J0.copy()

    def set_quadratic(self, Gamma_K=None, x0_K=None) -> None:
        """Add (or, with no arguments, remove) the quadratic potential U = ½ (x − x0)ᵀ Γ (x − x0) to the capsule's
        (``Gamma_K`` (3, 3) [1/s²] symmetric and ``x0_K`` (3,) [m], both in K): a uniform-gradient (tidal) field
        fixed in K, whose wrench the multipole contraction gives exactly (its derivatives above the second vanish).
        The general path (bodies far from the centre) does not include it: a call that would need it raises
        :class:`LeftCentre`."""
        self._quadratic = None if Gamma_K is None else (np.asarray(Gamma_K, float).reshape(3, 3),
                                                         np.asarray(x0_K, float).reshape(3))
        self._centre = None

    def _quadratic_coefficients(self, c) -> np.ndarray:
        """Taylor coefficients (N+1,)^3 about ``c`` of the quadratic potential (C[γ] = ∂^γ U/γ!)."""
        G, x0 = self._quadratic
        N = self.evaluator.N
        C = np.zeros((N + 1,) * 3)
        e = np.asarray(c, float) - x0
        Ge = G @ e
        C[0, 0, 0] = 0.5 * e @ Ge
        eye = np.eye(3, dtype=int)
        for i in range(3):
            C[tuple(eye[i])] = Ge[i]
            C[tuple(2 * eye[i])] = 0.5 * G[i, i]
            for j in range(i + 1, 3):
                C[tuple(eye[i] + eye[j])] = G[i, j]
        return C

    def _use_centre(self, p_KB) -> bool:
        h, c = self._half, self._centre
        if c is not None:
            c0, c1, c2 = c
            for p in p_KB:
                if not (abs(p[0] - c0) < h and abs(p[1] - c1) < h and abs(p[2] - c2) < h):
                    break
            else:
                return True
        f = self.evaluator.field
        idx = f.centre_index(p_KB[0])
        c = f.centre(idx).tolist()
        if not all(abs(p[i] - c[i]) < h for p in p_KB for i in range(3)):
            return False
        H = self.evaluator.H(idx)
        if self._quadratic is not None:
            H = H + self.evaluator.H_from_coefficients(self._quadratic_coefficients(c))
        self._index, self._centre, self._H = idx, c, H
        self._centre_arr = np.array(c, dtype=float)
        # the weights by shift monomial r, as one (nm, n_δ·6) matrix: Y = J_K @ Hr, wrench = Σ_r d^δ_r Y[r]
        nm = self._nm
        self._Hr = np.ascontiguousarray(H.reshape(-1, nm, 6).transpose(1, 0, 2).reshape(nm, -1))
        self._r = float(np.sqrt(np.min(np.sum((f.p_KL_K - np.array(c)) ** 2, axis=1))))
        return True

    def degree(self, d_max: float) -> int:
        """The shift degree K kept for bodies at most ``d_max`` [m] (∞-norm) from the current centre."""
        N = self.evaluator.N
        ratio = 3.0 * d_max / self._r
        if ratio <= 0.0:
            return 0
        if ratio >= 1.0:
            return N - 1
        return int(min(N - 1, max(0, math.ceil(self._log_tail / math.log(ratio)) - 1)))

    @staticmethod
    def _kron_indices(B: int, k: int) -> np.ndarray:
        """(k, B, 4^k, 4^k) flat indices into R̃ (B, 4, 4) whose product over the first axis is R̃^⊗k."""
        s = 4 ** k
        idx = np.zeros((k, s, s), dtype=int)
        for row in range(s):
            a = np.unravel_index(row, (4,) * k)
            for col in range(s):
                c = np.unravel_index(col, (4,) * k)
                idx[:, row, col] = [4 * a[i] + c[i] for i in range(k)]
        return idx[:, None] + (16 * np.arange(B))[None, :, None, None]

    def _kron_power(self, Rt, k):
        T = Rt.reshape(-1).take(self._kron[k])
        K = T[0]
        for i in range(1, k):
            K = K * T[i]
        return K

    def rotated_integrals(self, R_KB) -> np.ndarray:
        """J_K (B, nm) of the bodies at orientations R_KB (B, 3, 3): K₁ M̃ K₂ᵀ (module docstring)."""
        Rt = self._Rt
        Rt[:, 1:, 1:] = R_KB
        K1 = self._kron_power(Rt, self._n1)
        K2 = K1 if self._n2 == self._n1 else self._kron_power(Rt, self._n2)
        return (K1 @ self._M @ np.swapaxes(K2, 1, 2)).reshape(-1).take(self._pick)

    def wrenches(self, R_KB, p_KB):
        """(F_Bo_K, τ_Bo_K), each (B, 3) [N, N m]; ``p_KB`` (B, 3) array or lists."""
        out = self.wrench_rows(R_KB, np.asarray(p_KB, float).tolist())
        return out[:, :3], out[:, 3:]

    def wrench_rows(self, R_KB, p_KB) -> np.ndarray:
        """(F_Bo_K, τ_Bo_K) side by side, (B, 6) [N, N m]; ``p_KB``: B lists of 3 floats."""
        if not self._use_centre(p_KB):
            if self._quadratic is not None:
                raise LeftCentre("FastWrench: a body left the centre while a quadratic potential is added; "
                                 "remove it (set_quadratic()) and apply that field separately")
            self.num_general_calls += 1
            inv = np.argsort(self._order)                       # evaluator row j holds our row inv[j]
            F, t = self.evaluator.wrenches(np.asarray(R_KB)[inv], np.asarray(p_KB, float)[inv])
            return np.concatenate([F, t], axis=1)[self._order]
        JK = self.rotated_integrals(R_KB)
        c0, c1, c2 = self._centre
        ds = []
        dm = 0.0
        for p in p_KB:
            d0, d1, d2 = p[0] - c0, p[1] - c1, p[2] - c2
            dm = max(dm, abs(d0), abs(d1), abs(d2))
            ds.append((d0, d1, d2))
        K = self.degree(dm)
        nr = self._rows_upto[K]
        exps = self._exps[:nr]
        md = []
        for d0, d1, d2 in ds:                                   # the shift monomials d^δ, |δ| ≤ K
            px, py, pz = [1.0], [1.0], [1.0]
            for _ in range(K):
                px.append(px[-1] * d0)
                py.append(py[-1] * d1)
                pz.append(pz[-1] * d2)
            md.append([px[a] * py[b] * pz[c] for a, b, c in exps])
        Y = (JK @ self._Hr[:, :nr * 6]).reshape(-1, nr, 6)                      # (B, n_δ, 6)
        return (np.array(md)[:, None, :] @ Y)[:, 0]                             # (B, 6)
