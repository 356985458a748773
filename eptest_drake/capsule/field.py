"""The capsule's gravity field about lattice expansion centres, and the one evaluator of the wrench it exerts
on a set of bodies, per order or summed, in float or in any numpy object scalar (AutoDiffXd).

Frames and units (SI, Drake monogram notation): K the capsule (origin Ko at its geometric centre); B a body
(origin Bo); ``p_KB`` the position of Bo from Ko in K [m], ``R_KB`` its orientation.  Forces [N], torques
[N m] about Bo, expressed in K.

The engine (:mod:`eptest_drake.model.multipole`) gives the capsule potential's Taylor coefficients
``A[α] = ∂^α U(p)/α!`` about a point p by an O(N) sum over the N lumps.  Summing 2e4 lumps at every derivative
evaluation of a 28 s fall would dominate the run time, and the detector hardly moves relative to the capsule
(≈ 1e-5 m in 28 s under the capsule's own attraction), so :class:`CapsuleField` computes the coefficients
**once** about an expansion centre ``c`` (a lattice point; the lattice is anchored at the detector's release
position) to order ``N = n + 1 + extra`` and *translates them exactly* to each body origin p (Taylor shift of a
polynomial, d = p − c):

    A_p[β] = Σ_{γ ≥ β} C[γ] Π_i binom(γ_i, β_i) d_i^(γ_i − β_i),          |β| ≤ n + 1,

which is exact for the degree-N polynomial; the neglected terms are O((|d|/r)^(N+1−|β|)) relative (r: distance
to the nearest lump): ≈ 1e-11 of the order-4 term at the largest |d| (half a 1 cm lattice step) with the default
``extra = 5``, nothing at the 1e-5 m the detector drifts.  A body that strays further than half a lattice step
from its centre uses the next lattice point (computed once and kept: a memo of a pure function of the index).

Source: Taylor's theorem for a polynomial (binomial expansion of (c + d)^γ).
Tested in: tests/test_systems_gravity.py::test_taylor_shift_matches_engine_at_the_new_point

The wrench per order k is the contraction of :func:`eptest_drake.model.multipole.wrench_by_order` with the body's
integrals rotated into K (``J_K``, from a moment-matching point set, :mod:`eptest_drake.model.moment_points`):

    F_a^(k) = Σ_{|α|=k} (α_a + 1) A_p[α + e_a] J_K[α],
    τ_a^(k) = ε_abc Σ_{|β|=k−1} (β_c + 1) A_p[β + e_c] J_K[β + e_b].

:class:`WrenchEvaluator` folds the shift into the contraction: ``(F, τ)_a = Σ_m J_K[m] GW[m, a]`` with the
weights ``GW = mon(d) @ H`` a polynomial in d whose matrix H is precomputed per centre.  The wrench is linear in
``J_K``, so the order-k part is the same contraction restricted to the degree-k monomials m.

Source: the multipole expansion of the mutual potential (paper "Gravitational Model"; derivation in
:mod:`eptest_drake.model.multipole`) composed with the shift above.
Tested in: tests/test_systems_gravity.py::test_wrench_evaluator_matches_wrench_by_order
"""

from __future__ import annotations

import itertools
import math
from typing import Dict, Sequence, Tuple

import numpy as np

from eptest_drake.model.field_kernel import coefficients_at
from eptest_drake.model.inertia import multi_indices
from eptest_drake.model.moment_points import MomentPointSet, monomial_tables, stack_point_sets
from eptest_drake.model.multipole import potential_derivatives

__all__ = ["shift_coefficients", "CapsuleField", "WrenchEvaluator"]


def shift_coefficients(C: np.ndarray, d, n_out: int):
    """Exact Taylor shift of a dense coefficient array (formula in the module docstring).

    ``C``: (N+1,)^3 coefficients ``C[γ]`` of a polynomial about c (zero above total degree N); ``d``: (3,)
    displacement p − c [m] (float or AutoDiffXd); returns the coefficients about p, (n_out+1,)^3, of every
    ``|β| ≤ n_out`` (entries with |β| > n_out are not meaningful and must not be read).

    Source: Taylor's theorem for a polynomial (binomial expansion).
    Tested in: tests/test_systems_gravity.py::test_taylor_shift_matches_engine_at_the_new_point
    """
    N = C.shape[0] - 1
    binom, expo = _binom_tables(n_out, N)
    S = []
    for i in range(3):
        di = d[i]
        pw = [1.0]
        for _ in range(N):
            pw.append(pw[-1] * di)
        pw = np.array(pw, dtype=object if not isinstance(di, (float, np.floating)) else float)
        # S_i[a, b] = binom(b, a) d_i^(b − a)  for b ≥ a
        S.append(binom * pw[expo])
    A = np.tensordot(S[0], C, axes=([1], [0]))                  # (a, q, r)
    A = np.tensordot(S[1], A, axes=([1], [1]))                  # (b, a, r)
    A = np.tensordot(S[2], A, axes=([1], [2]))                  # (c, b, a)
    return np.transpose(A, (2, 1, 0))


_BINOM: Dict[Tuple[int, int], Tuple[np.ndarray, np.ndarray]] = {}


def _binom_tables(n_out: int, N: int):
    """(binom(b, a), b − a) for a ≤ n_out, b ≤ N (zero below the diagonal), built once per (n_out, N)."""
    key = (n_out, N)
    if key not in _BINOM:
        B = np.zeros((n_out + 1, N + 1))
        E = np.zeros((n_out + 1, N + 1), dtype=int)
        for a in range(n_out + 1):
            for b in range(a, N + 1):
                B[a, b] = math.comb(b, a)
                E[a, b] = b - a
        _BINOM[key] = (B, E)
    return _BINOM[key]


def _values(a) -> np.ndarray:
    """Float values of a float array or of an object array of scalars with ``.value()`` (AutoDiffXd)."""
    a = np.asarray(a)
    if a.dtype == object:
        return np.array([v.value() if hasattr(v, "value") else float(v) for v in a.reshape(-1)]).reshape(a.shape)
    return a.astype(float)


class CapsuleField:
    """The capsule's potential coefficients about lattice expansion centres in K, computed on demand and kept.

    ``p_KL_K``: (N, 3) lump positions [m]; ``mass_kg``: (N,); ``order``: the highest coefficient order the
    wrench needs (max gravity order n + 1); ``extra_orders``: how many more the centres hold for the exact shift
    (default 5); ``lattice_m``: lattice step [m]; ``anchor_K``: a lattice point (the detector's release
    position, so that the first centre is exactly there).

    :meth:`coefficients_at` gives the coefficients about any point p (frame K) to ``order``.
    """

    def __init__(self, p_KL_K, mass_kg, order: int, *, extra_orders: int = 5, lattice_m: float = 0.01,
                 anchor_K=(0.0, 0.0, 0.0)):
        self.p_KL_K = np.ascontiguousarray(p_KL_K, dtype=float).reshape(-1, 3)
        self.mass_kg = np.ascontiguousarray(mass_kg, dtype=float).reshape(-1)
        self.order = int(order)
        self.extra_orders = int(extra_orders)
        if self.extra_orders < 0:
            raise ValueError(f"extra_orders: must be >= 0, got {extra_orders}")
        if not lattice_m > 0:
            raise ValueError(f"lattice_m: must be > 0, got {lattice_m}")
        self.lattice_m = float(lattice_m)
        self.anchor_K = np.asarray(anchor_K, dtype=float).reshape(3)
        self.expansion_order = self.order + self.extra_orders
        self._cache: Dict[Tuple[int, int, int], np.ndarray] = {}
        self.num_lump_sums = 0

    def centre_index(self, p_K) -> Tuple[int, int, int]:
        """Lattice index of the centre nearest to ``p_K`` (3,) [m] (float values)."""
        q = (np.asarray(p_K, dtype=float) - self.anchor_K) / self.lattice_m
        return tuple(int(v) for v in np.rint(q))

    def centre(self, index) -> np.ndarray:
        """Position of the lattice centre ``index`` in K [m], (3,)."""
        return self.anchor_K + self.lattice_m * np.asarray(index, dtype=float)

    def centre_coefficients(self, index) -> np.ndarray:
        """Dense coefficients (N+1,)^3 about the centre ``index`` (an O(N_lumps) sum the first time)."""
        index = tuple(index)
        C = self._cache.get(index)
        if C is None:
            C = potential_derivatives(self.p_KL_K, self.mass_kg, self.centre(index), self.expansion_order).A
            self._cache[index] = C
            self.num_lump_sums += 1
        return C

    def prefetch(self, points_K, margin_m: float = 1e-3) -> int:
        """Compute, in one batch (:func:`eptest_drake.model.field_kernel.coefficients_at`), the centres a body passing
        through ``points_K`` (P, 3) [m] will use: each point's nearest centre, and the neighbouring one along any
        axis where the point is within ``margin_m`` of the cell boundary.  Returns the number computed (those
        already held are kept).  Equal to the one-at-a-time sums to rounding (1e-13 of the terms' magnitudes).

        Tested in: tests/test_capsule_path.py::test_lattice_truncation_along_a_2_m_path.
        """
        P = np.asarray(points_K, dtype=float).reshape(-1, 3)
        q = (P - self.anchor_K) / self.lattice_m
        base = np.rint(q).astype(int)
        frac = q - base                                            # in [−0.5, 0.5]
        near = np.abs(np.abs(frac) - 0.5) * self.lattice_m <= margin_m
        want = {tuple(i) for i in base.tolist()}
        for ax in range(3):
            for j in np.flatnonzero(near[:, ax]):
                i = base[j].copy()
                i[ax] += 1 if frac[j, ax] > 0 else -1
                want.add(tuple(int(v) for v in i))
        new = sorted(w for w in want if w not in self._cache)
        if new:
            C = coefficients_at(self.p_KL_K, self.mass_kg, np.array([self.centre(i) for i in new]),
                                self.expansion_order)
            for i, c in zip(new, C):
                self._cache[i] = c
            self.num_lump_sums += len(new)
        return len(new)

    def coefficients_at(self, p_K, index=None) -> np.ndarray:
        """Coefficients (order+1,)^3 about ``p_K`` (3,), float or AutoDiffXd, by the exact shift from the nearest
        (or the given) centre.  Entries above total degree ``order`` are not meaningful."""
        if index is None:
            index = self.centre_index(_values(p_K))
        C = self.centre_coefficients(index)
        d = np.asarray(p_K) - self.centre(index)
        return shift_coefficients(C, d, self.order)


class WrenchEvaluator:
    """The capsule's gravity wrench on several bodies at once, summed over orders or order by order.

    ``field``: a :class:`CapsuleField` with ``order ≥ n + 1``; ``point_sets``: one
    :class:`~eptest_drake.model.moment_points.MomentPointSet` per body (order ≥ n); ``n``: the highest order of the
    inertia integrals used (0 monopole … 4 hexadecapole).

    With the gradient coefficients shifted to p = c + d written as a polynomial in d,

        G[α, a] = (α_a + 1) A_p[α + e_a] = Σ_δ d^δ (α_a + 1) binom(α + e_a + δ, δ) C[α + e_a + δ],

    and the torque's weights ``W[m, a] = Σ ε_abc G[β, c]`` over the (β, b) with J_K[β + e_b] = J_K[m] (a fixed
    linear map of G), both G and W are ``mon(d) @ H`` with H (n_δ × 6 nm) precomputed per centre.  The wrench is
    then ``(F, τ)_a = Σ_m J_K[m] (G, W)[m, a]``: about 25 numpy operations for all bodies per evaluation; the
    order-k wrench restricts the sum to the degree-k monomials m.  Every step is numpy arithmetic (``@``,
    products, indexing), so the same code runs on object arrays of AutoDiffXd.

    Source: see the module docstring (multipole contraction composed with the exact shift).
    Tested in: tests/test_systems_gravity.py::test_wrench_evaluator_matches_wrench_by_order
    """

    def __init__(self, field: CapsuleField, point_sets: Sequence[MomentPointSet], n: int):
        n = int(n)
        if field.order < n + 1:
            raise ValueError(f"field.order: {field.order} < max_order + 1 = {n + 1}")
        self.field, self.n = field, n
        self.tb = monomial_tables(n)
        self.rho, self.w, self.m, self.J1 = stack_point_sets(point_sets)
        e = self.tb.a_idx
        self.flat_alpha = (e[:, 0] * (n + 1) + e[:, 1]) * (n + 1) + e[:, 2]
        N = field.expansion_order
        self.N = N
        self.deltas = np.array([a for k in range(N) for a in multi_indices(k)], dtype=int)   # |δ| ≤ N − 1
        self._H: Dict[tuple, np.ndarray] = {}
        # torque map L: W[m', a] += ε_abc G[β, c] for t_idx[β, b] = m'
        nm, tb = self.tb.nm, self.tb
        L = np.zeros((nm, 3, nm, 3))
        eps = np.zeros((3, 3, 3))
        eps[0, 1, 2] = eps[1, 2, 0] = eps[2, 0, 1] = 1.0
        eps[0, 2, 1] = eps[2, 1, 0] = eps[1, 0, 2] = -1.0
        for beta in range(tb.nb):
            for b in range(3):
                mp = tb.t_idx[beta, b]
                for a in range(3):
                    for c in range(3):
                        if eps[a, b, c]:
                            L[mp, a, beta, c] += eps[a, b, c]
        self.L = L.reshape(nm * 3, nm * 3)

    @property
    def num_bodies(self) -> int:
        return self.rho.shape[0]

    def _H_tables(self):
        """Index tables of the gradient weights: for every (δ row j, monomial m, axis a) with |α + e_a + δ| ≤ N,
        the coefficient index g = α + e_a + δ and the integer factor (α_a + 1) Π binom(g_i, δ_i) (built once)."""
        if getattr(self, "_tables", None) is None:
            N, tb = self.N, self.tb
            rows = []
            for j, dl in enumerate(self.deltas):
                for m, al in enumerate(tb.alphas):
                    for a in range(3):
                        up = [al[0], al[1], al[2]]
                        up[a] += 1
                        g = (up[0] + dl[0], up[1] + dl[1], up[2] + dl[2])
                        if sum(g) > N:
                            continue
                        coef = (al[a] + 1) * math.comb(g[0], dl[0]) * math.comb(g[1], dl[1]) * math.comb(g[2], dl[2])
                        rows.append((j, m, a, g[0], g[1], g[2], coef))
            r = np.array(rows, dtype=np.int64).reshape(-1, 7)
            self._tables = (r[:, 0], r[:, 1], r[:, 2], r[:, 3:6], r[:, 6].astype(float))
        return self._tables

    def H(self, index) -> np.ndarray:
        """(n_δ, 6 nm) matrix of the centre ``index`` (built once)."""
        H = self._H.get(index)
        if H is not None:
            return H
        H = self._H[index] = self.H_from_coefficients(self.field.centre_coefficients(index))
        return H

    def H_from_coefficients(self, C) -> np.ndarray:
        """(n_δ, 6 nm) matrix of a potential with Taylor coefficients ``C`` ((N+1,)^3, ``C[γ] = ∂^γ U/γ!``)
        about a centre: the gradient and torque weights of the module docstring as a polynomial in d."""
        tb = self.tb
        nd = self.deltas.shape[0]
        j, m, a, g, coef = self._H_tables()
        EG = np.zeros((nd, tb.nm, 3))
        EG[j, m, a] = coef * C[g[:, 0], g[:, 1], g[:, 2]]
        EW = (EG.reshape(nd, -1) @ self.L.T).reshape(nd, tb.nm, 3)
        return np.concatenate([EG, EW], axis=2).reshape(nd, tb.nm * 6)

    # ---- the tables of a compiled float contraction (eptest_drake.systems.wrench_kernel.tensor_contraction)
    def moment_tensors(self):
        """The bodies' moment tensors for a compiled contraction, built once: ``(T0, starts, order, rep, exps,
        upto)`` with T0 (B, Σ_k 3^k) the tensors T_k = ∫ x^⊗k dm of orders 0..n of each body in its own frame
        (flat, row-major, one order after the other; from :meth:`rotated_integrals` at R = I, so the same
        numbers as this evaluator's contraction), ``starts`` (n + 2,) where each order begins, ``order`` and
        ``rep`` (nm,) the order of each moment α and the flat index of one index tuple of α within its order,
        ``exps`` (n_δ, 3) the shift exponents δ by degree and ``upto`` (N,) the number of rows of degree ≤ k.

        Source: textbook tensor algebra (a rotated body's moments are its moment tensor rotated index by index).
        Tested in: tests/test_detector_forces.py::test_compiled_forces_match_the_generic_path
        """
        if getattr(self, "_moment_tensors", None) is None:
            n, tb = self.n, self.tb
            B = self.num_bodies
            J0 = self.rotated_integrals(np.broadcast_to(np.eye(3), (B, 3, 3)).copy())
            starts = np.concatenate([[0], np.cumsum([3 ** k for k in range(n + 1)])]).astype(np.int64)
            T0 = np.zeros((B, int(starts[-1])))
            for k in range(n + 1):
                for j, t in enumerate(itertools.product(range(3), repeat=k)):
                    T0[:, starts[k] + j] = J0[:, tb.pos[(t.count(0), t.count(1), t.count(2))]]
            rep = np.zeros(tb.nm, dtype=np.int64)
            order = np.zeros(tb.nm, dtype=np.int64)
            for m, al in enumerate(tb.alphas):
                t = (0,) * al[0] + (1,) * al[1] + (2,) * al[2]
                order[m] = len(t)
                rep[m] = sum(d * 3 ** (len(t) - 1 - i) for i, d in enumerate(t))
            deg = self.deltas.sum(axis=1)
            upto = np.array([int(np.sum(deg <= k)) for k in range(self.N)], dtype=np.int64)
            self._moment_tensors = (T0, starts, order, rep, np.ascontiguousarray(self.deltas, dtype=np.int64), upto)
        return self._moment_tensors

    def centre_tables(self, index, quadratic=None):
        """The centre ``index``'s tables for a compiled contraction: ``(centre (3,) [m], half cell [m], Hr (nm,
        n_δ·6), r [m])``: the lattice point, half a lattice step (less 1e-9 of it: a body within it of the
        centre is this centre's), the weights :meth:`H` by shift row (Y = J_K Hr, wrench = Σ_r d^δ_r Y[r]) and
        the distance to the nearest lump (the radius of convergence there).  ``quadratic``: ``(Γ_K (3, 3)
        [1/s²], x0_K (3,) [m])`` of a potential ½ (x − x0)ᵀ Γ (x − x0) added to the capsule's (a uniform-gradient
        field fixed in K, whose wrench the contraction gives exactly), or None.

        Source: as :class:`WrenchEvaluator` (the quadratic potential's Taylor coefficients: textbook).
        Tested in: tests/test_detector_forces.py::test_a_quadratic_potential_gives_the_tidal_wrench
        """
        f = self.field
        c = f.centre(index)
        H = self.H(index)
        if quadratic is not None:
            H = H + self.H_from_coefficients(self._quadratic_coefficients(c, *quadratic))
        nm = self.tb.nm
        Hr = np.ascontiguousarray(H.reshape(-1, nm, 6).transpose(1, 0, 2).reshape(nm, -1))
        r = float(np.sqrt(np.min(np.sum((f.p_KL_K - np.asarray(c)) ** 2, axis=1))))
        return np.array(c, dtype=float), 0.5 * f.lattice_m * (1.0 - 1e-9), Hr, r

    def _quadratic_coefficients(self, c, Gamma_K, x0_K) -> np.ndarray:
        """Taylor coefficients (N+1,)^3 about ``c`` of U = ½ (x − x0)ᵀ Γ (x − x0) (C[γ] = ∂^γ U/γ!)."""
        G, x0 = np.asarray(Gamma_K, float).reshape(3, 3), np.asarray(x0_K, float).reshape(3)
        C = np.zeros((self.N + 1,) * 3)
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

    def rotated_integrals(self, R_KB, rows=None) -> np.ndarray:
        """J_K[α] (B, nm) for orientations R_KB (B, 3, 3), exact orders 0 and 1 (the bodies' own mass and first
        moments; see :class:`~eptest_drake.model.moment_points.MomentPointSet`).  Object arrays in, object arrays out.
        ``rows``: which body each orientation is (R,) (default: the bodies in order, R = B): several samples of
        the same bodies in one call.

        Source: moment matching (:mod:`eptest_drake.model.moment_points`).
        Tested in: tests/test_systems_gravity.py::test_moment_point_set_reproduces_integrals
        """
        n = self.n
        rho, w, m, J1 = ((self.rho, self.w, self.m, self.J1) if rows is None else
                         (self.rho[rows], self.w[rows], self.m[rows], self.J1[rows]))
        x = rho @ np.swapaxes(R_KB, 1, 2)                                   # (B, P, 3) = R_KB ρ_j
        Bn, P = x.shape[0], x.shape[1]
        n1 = n + 1
        pw = np.empty((Bn, P, 3, n1), dtype=x.dtype)
        pw[..., 0] = 1.0
        pw[..., 1:] = np.cumprod(np.broadcast_to(x[..., None], (Bn, P, 3, n)), axis=-1)
        # J_K[i, j, k] = Σ_p w_p x^i y^j z^k as a batched (outer product, matmul), then gather |α| ≤ n
        Q = (w[:, :, None, None] * pw[:, :, 0, :, None] * pw[:, :, 1, None, :]).reshape(Bn, P, n1 * n1)
        JK = (np.swapaxes(Q, 1, 2) @ pw[:, :, 2, :]).reshape(Bn, -1)[:, self.flat_alpha]
        JK[:, 0] = m
        if n >= 1:
            JK[:, 1:4] = (R_KB @ J1[:, :, None])[:, :, 0]
        return JK

    def wrenches(self, R_KB, p_KB, *, per_order: bool = False, rows=None):
        """Gravity wrench on every body, in K.

        ``R_KB`` (B, 3, 3) and ``p_KB`` (B, 3) [m]: the bodies' orientations and origins in K (float arrays, or
        object arrays of AutoDiffXd).  Returns ``(F_Bo_K, τ_Bo_K)`` [N], [N m about Bo]: each (B, 3) summed over
        orders 0 … n, or with ``per_order`` each (B, n + 1, 3), the part of order k in row k.  ``rows``: which body
        each row is (see :meth:`rotated_integrals`; several samples of the bodies in one call).
        """
        f, tb = self.field, self.tb
        R_KB, p_KB = np.asarray(R_KB), np.asarray(p_KB)
        q = np.rint((_values(p_KB) - f.anchor_K) / f.lattice_m).astype(int)       # lattice indices (values)
        JK = self.rotated_integrals(R_KB, rows)
        N = self.N
        dl = self.deltas
        dtype = np.result_type(JK, p_KB)
        out = np.empty((q.shape[0], tb.n + 1, 6) if per_order else (q.shape[0], 6), dtype=dtype)
        rows_by = {}
        for i, k in enumerate(map(tuple, q.tolist())):
            rows_by.setdefault(k, []).append(i)
        for k, rows in rows_by.items():
            d = p_KB[rows] - f.centre(k)
            b = d.shape[0]
            pw = np.full((b, 3, N), 1.0, dtype=d.dtype)
            if N > 1:
                pw[..., 1:] = np.cumprod(np.broadcast_to(d[:, :, None], (b, 3, N - 1)), axis=-1)
            mon = pw[:, 0, dl[:, 0]] * pw[:, 1, dl[:, 1]] * pw[:, 2, dl[:, 2]]      # (b, n_δ)
            GW = (mon @ self.H(k)).reshape(b, tb.nm, 6)
            Jr = JK[rows, None, :]
            if per_order:
                out[rows] = np.stack([(Jr[:, :, s] @ GW[:, s])[:, 0] for s in tb.slices], axis=1)
            else:
                out[rows] = (Jr @ GW)[:, 0]
        return out[..., :3], out[..., 3:]
