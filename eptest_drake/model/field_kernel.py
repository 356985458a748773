"""The capsule potential's Taylor coefficients at many points at once: the O(N_lumps) sum of
:func:`eptest_drake.model.multipole.potential_derivatives` vectorised over the points.

Frame K (any frame the lumps and points share), SI.  For the points p_j and lumps L_i (masses m_i), the
coefficients are ``A_j[α] = Σ_i G m_i a_α(p_j − L_i)`` with ``a_α(x) = ∂^α(1/|x|)/α!``, the same numbers
:func:`~eptest_drake.model.multipole.potential_derivatives` gives one point at a time.

Two identities make the sum over lumps matrix products (BLAS) instead of one recurrence per pair:

1. **The Taylor coefficients of 1/r are homogeneous polynomials over a power of r.**  For |α| = n,
   ``a_α(x) = P_α(x) / r^(2n+1)`` with P_α homogeneous of degree n, from the recurrence of
   :func:`~eptest_drake.model.multipole.inv_r_taylor` multiplied through by r^(2k−1):

       k P_α = −(2k − 1) Σ_i x_i P_(α−e_i) − (k − 1) r² Σ_i P_(α−2e_i),     P_0 = 1,

   so ``a_α(x) = Σ_{|β|=n} K_n[α, β] x^β / r^(2n+1)`` with a constant matrix K_n (:func:`inv_r_polynomials`).
2. **A local centre per block of points.**  For points p = c + q near a centre c and lumps L = c + M,
   x = q − M and the binomial theorem gives

       Σ_i m_i x^α / r_i^(2n+1) = Σ_{β ≤ α} C(α, β) q^(α−β) G_n[β],   G_n[β] = Σ_i r_i^−(2n+1) m_i (−M_i)^β,

   where G_n (points × columns) is one matrix product of the r^−(2n+1) block with the lumps' monomials.  The
   terms are bounded by (|q| + |M|)^n ≤ (|x| + 2|q|)^n, so with |q| at most the block's half-size the
   rounding grows by at most (1 + 2|q|/|x|)^n over a direct sum; the blocks are kept small for that reason.

Cost: (points × lumps) × (one square root, one division, n multiplications) plus matrix products of
2 (points × lumps) Σ_n C(n+3, 3) flops (250 per pair for order 5).  BLAS runs on one thread here: the
many small products oversubscribe a shared machine's cores (measured 10× slower with two threads under load).

Source: Newton's law summed over lumps (the paper's "Overview": the capsule as lumped masses); the Cartesian
Taylor recurrence of 1/r (Duan & Krasny, J. Comput. Chem. 22 (2001) 184); the binomial theorem.
Tested in: tests/test_field_kernel.py::test_kernel_matches_potential_derivatives_point_by_point,
tests/test_field_kernel.py::test_inv_r_polynomials_match_the_recurrence.
"""

from __future__ import annotations

import functools
import os
from concurrent.futures import ThreadPoolExecutor
from contextlib import contextmanager
from math import comb

import numpy as np

from eptest_drake.model.constants import G
from eptest_drake.model.inertia import multi_indices

#: Threads evaluating blocks of points in parallel (each block's BLAS runs on one thread).
MAX_THREADS = 4

__all__ = ["inv_r_polynomials", "coefficients_at", "coefficient_columns", "nearest_lump_distance", "one_blas_thread", "spatial_blocks"]


@functools.cache
def coefficient_columns(order: int):
    """Multi-indices of total degree ≤ order, by degree (multi_indices order within a degree), as an (n_c, 3)
    int array, and the number of columns of degree ≤ n for each n (so degree ≤ n is the slice [:ncol[n]])."""
    cols = [a for k in range(order + 1) for a in multi_indices(k)]
    ncol = [sum(len(multi_indices(k)) for k in range(n + 1)) for n in range(order + 1)]
    return np.array(cols, dtype=int).reshape(-1, 3), tuple(ncol)


@functools.cache
def inv_r_polynomials(order: int) -> tuple:
    """K_n for n = 0 … order: ``a_α(x) = Σ_β K_n[α, β] x^β / |x|^(2n+1)`` for |α| = |β| = n, rows and columns in
    :func:`~eptest_drake.model.inertia.multi_indices` order (each a read-only (n_α, n_α) float array).

    Source: the recurrence of the module docstring (Duan & Krasny's, multiplied through by r^(2k−1)).
    Tested in: tests/test_field_kernel.py::test_inv_r_polynomials_match_the_recurrence.
    """
    n1 = order + 1
    polys = {(0, 0, 0): np.zeros((n1,) * 3)}
    polys[(0, 0, 0)][0, 0, 0] = 1.0

    def times_x(P, i):
        out = np.zeros_like(P)
        sl_to = [slice(None)] * 3
        sl_from = [slice(None)] * 3
        sl_to[i], sl_from[i] = slice(1, None), slice(None, -1)
        out[tuple(sl_to)] = P[tuple(sl_from)]
        return out

    for k in range(1, n1):
        for alpha in multi_indices(k):
            acc = np.zeros((n1,) * 3)
            for i in range(3):
                if alpha[i] >= 1:
                    b = list(alpha)
                    b[i] -= 1
                    acc -= (2 * k - 1) * times_x(polys[tuple(b)], i)
                if alpha[i] >= 2:
                    b = list(alpha)
                    b[i] -= 2
                    P = polys[tuple(b)]
                    acc -= (k - 1) * (times_x(times_x(P, 0), 0) + times_x(times_x(P, 1), 1)
                                      + times_x(times_x(P, 2), 2))
            polys[alpha] = acc / k
    out = []
    for n in range(n1):
        idx = multi_indices(n)
        Kn = np.array([[polys[a][b] for b in idx] for a in idx], dtype=float)
        Kn.setflags(write=False)
        out.append(Kn)
    return tuple(out)


@functools.cache
def _binomial_tables(n: int, order: int):
    """For |α| = n: rows (β column, γ column, α row, C(α, β)) over every β ≤ α, columns in :func:`coefficient_columns`
    order, and the 0/1 matrix summing the rows into their α (rows × n_α)."""
    cols, _ = coefficient_columns(order)
    where = {tuple(c): j for j, c in enumerate(cols.tolist())}
    rows = []
    for ia, a in enumerate(multi_indices(n)):
        for b0 in range(a[0] + 1):
            for b1 in range(a[1] + 1):
                for b2 in range(a[2] + 1):
                    g = (a[0] - b0, a[1] - b1, a[2] - b2)
                    rows.append((where[(b0, b1, b2)], where[g], ia, comb(a[0], b0) * comb(a[1], b1) * comb(a[2], b2)))
    r = np.array(rows, dtype=np.int64)
    agg = np.zeros((r.shape[0], len(multi_indices(n))))
    agg[np.arange(r.shape[0]), r[:, 2]] = 1.0
    return r[:, 0].copy(), r[:, 1].copy(), r[:, 3].astype(float), agg


@functools.cache
def _parents(order: int):
    """For each column of :func:`coefficient_columns` but the first: (the column of β − e_axis, axis), axis the first
    non-zero one."""
    cols, _ = coefficient_columns(order)
    where = {tuple(c): j for j, c in enumerate(cols.tolist())}
    out = []
    for c in cols.tolist()[1:]:
        ax = next(i for i in range(3) if c[i] > 0)
        b = list(c)
        b[ax] -= 1
        out.append((where[tuple(b)], ax))
    return tuple(out)


def _monomials(X, order: int) -> np.ndarray:
    """X^β for every |β| ≤ order in :func:`coefficient_columns` order: (P, n_c) for X (P, 3), Fortran-ordered (each
    column contiguous), one product per column."""
    X = np.asarray(X, dtype=float)
    cols, _ = coefficient_columns(order)
    out = np.empty((cols.shape[0], X.shape[0]))
    out[0] = 1.0
    Xt = np.ascontiguousarray(X.T)
    for j, (par, ax) in enumerate(_parents(order), 1):
        np.multiply(out[par], Xt[ax], out=out[j])
    return out.T


@functools.cache
def _blas_controller():
    # Deferred: threadpoolctl is a dependency of the package but not of the core's import (numpy/scipy only);
    # the kernel alone needs it, to run its many small BLAS products on one thread (module docstring).
    from threadpoolctl import ThreadpoolController

    return ThreadpoolController()


@contextmanager
def one_blas_thread():
    """Run the enclosed numpy/scipy BLAS calls on one thread (restored afterwards)."""
    with _blas_controller().limit(limits=1, user_api="blas"):
        yield


def spatial_blocks(points, max_points: int = 128, max_halfwidth_m: float = 0.05) -> list:
    """Index arrays partitioning ``points`` (P, 3) [m] into compact blocks: at most ``max_points`` each, within a
    cube of half-width ``max_halfwidth_m`` about the block's centre (Morton order of cells of that size, then
    runs of one cell or of neighbouring cells packed while they fit)."""
    P = np.asarray(points, dtype=float).reshape(-1, 3)
    if P.shape[0] == 0:
        return []
    h = 2.0 * max_halfwidth_m
    cell = np.floor((P - P.min(axis=0)) / h).astype(np.int64)
    key = np.zeros(P.shape[0], dtype=np.int64)
    for bit in range(20):                                  # interleave the cell indices' bits (Morton order)
        for ax in range(3):
            key |= ((cell[:, ax] >> bit) & 1) << (3 * bit + ax)
    order = np.argsort(key, kind="stable")
    blocks, cur = [], []
    lo = hi = None
    for j in order:
        p = P[j]
        nlo = p if lo is None else np.minimum(lo, p)
        nhi = p if hi is None else np.maximum(hi, p)
        if cur and (len(cur) >= max_points or np.max(nhi - nlo) > h):
            blocks.append(np.array(cur))
            cur, nlo, nhi = [], p, p
        cur.append(j)
        lo, hi = nlo, nhi
    blocks.append(np.array(cur))
    return blocks


def _augmented(q, M):
    """Rows whose products are r² = |q|² − 2 q·M + |M|² (one matrix product; |q| is small and |M| ≈ r, so the
    sum does not cancel)."""
    qa = np.column_stack([q, np.ones(q.shape[0]), np.einsum("ij,ij->i", q, q)])
    Ma = np.column_stack([-2.0 * M, np.einsum("ij,ij->i", M, M), np.ones(M.shape[0])])
    return qa, Ma


def nearest_lump_distance(p_KL_K, points_K, lump_chunk: int = 2048) -> np.ndarray:
    """Distance [m] from each point (P, 3) to its nearest lump (N, 3): (P,)."""
    P = np.ascontiguousarray(points_K, dtype=float).reshape(-1, 3)
    L = np.ascontiguousarray(p_KL_K, dtype=float).reshape(-1, 3)
    d2 = np.full(P.shape[0], np.inf)
    with one_blas_thread():
        for rows in spatial_blocks(P, 512, 0.25):
            c = P[rows].mean(axis=0)
            qa, Ma = _augmented(P[rows] - c, L - c)
            for s in range(0, L.shape[0], lump_chunk):
                d2[rows] = np.minimum(d2[rows], (qa @ Ma[s:s + lump_chunk].T).min(axis=1))
    return np.sqrt(np.maximum(d2, 0.0))


def _refined_blocks(P, d, n, blocks, max_amplification):
    """Split each block (halving its longest side) until the binomial rounding growth (1 + 2ρ/d)^n, with ρ the
    block's half-diagonal and d its points' smallest distance to a lump, is at most ``max_amplification``."""
    f = 0.5 * (max_amplification ** (1.0 / max(n, 1)) - 1.0)
    out = []
    stack = list(blocks)
    while stack:
        rows = stack.pop()
        p = P[rows]
        lo, hi = p.min(axis=0), p.max(axis=0)
        rho = 0.5 * float(np.linalg.norm(hi - lo))
        if rows.size == 1 or rho <= f * float(d[rows].min()):
            out.append(rows)
            continue
        ax = int(np.argmax(hi - lo))
        cut = p[:, ax] <= 0.5 * (lo[ax] + hi[ax])
        stack += [rows[cut], rows[~cut]]
    return out


def coefficients_at(p_KL_K, mass_kg, points_K, order: int, *, max_block_points: int = 256,
                    max_block_halfwidth_m: float = 0.1, max_amplification: float = 16.0,
                    lump_chunk: int = 2048, nearest_m=None, threads: int | None = None) -> np.ndarray:
    """Taylor coefficients of the capsule potential at every point: (P, n+1, n+1, n+1) with ``order`` = n.

    ``p_KL_K`` (N, 3) [m] and ``mass_kg`` (N,) [kg]: the lumps; ``points_K`` (P, 3) [m]: the expansion points
    (none may coincide with a lump).  Entry [j, α] (zero above total degree n) is A[α] = ∂^α U(p_j)/α!
    [m^(2−|α|) s^-2] of :func:`~eptest_drake.model.multipole.potential_derivatives` at p_j.  Blocks of points (at
    most ``max_block_points`` within ±``max_block_halfwidth_m``) share a local centre; lumps are taken
    ``lump_chunk`` at a time.

    Source: the module docstring.
    Tested in: tests/test_field_kernel.py::test_kernel_matches_potential_derivatives_point_by_point.
    """
    L = np.ascontiguousarray(p_KL_K, dtype=float).reshape(-1, 3)
    m = np.ascontiguousarray(mass_kg, dtype=float).reshape(-1)
    P = np.ascontiguousarray(points_K, dtype=float).reshape(-1, 3)
    n = int(order)
    if n < 0:
        raise ValueError(f"order: must be >= 0, got {order}")
    cols, ncol = coefficient_columns(n)
    Ks = inv_r_polynomials(n)
    tables = [_binomial_tables(k, n) for k in range(n + 1)]
    out = np.zeros((P.shape[0], n + 1, n + 1, n + 1))

    def block(rows):
        p = P[rows]
        c = 0.5 * (p.min(axis=0) + p.max(axis=0))
        q, M = p - c, L - c
        Q = _monomials(-M, n) * (G * m)[:, None]                      # (N, n_c), columns contiguous
        qa, Ma = _augmented(q, M)
        Gs = [np.zeros((p.shape[0], ncol[k])) for k in range(n + 1)]
        for s in range(0, L.shape[0], lump_chunk):
            w = np.sqrt(qa @ Ma[s:s + lump_chunk].T)
            np.reciprocal(w, out=w)                                    # 1/r
            inv2 = w * w
            Qs = Q[s:s + lump_chunk]
            for k in range(n + 1):
                Gs[k] += w @ Qs[:, :ncol[k]]
                if k < n:
                    w *= inv2                                          # r^−(2k+3)
        qp = _monomials(q, n)
        for k in range(n + 1):
            b_col, g_col, coef, agg = tables[k]
            S = (Gs[k][:, b_col] * qp[:, g_col] * coef) @ agg          # Σ_i G m_i x^α / r^(2k+1), |α| = k
            A = S @ Ks[k].T
            for ia, a in enumerate(multi_indices(k)):
                out[rows, a[0], a[1], a[2]] = A[:, ia]

    with one_blas_thread():
        d = nearest_lump_distance(L, P, lump_chunk) if nearest_m is None else np.asarray(nearest_m, float)
        if np.any(d == 0.0):
            raise ValueError("points_K: an expansion point coincides with a lump")
        blocks = _refined_blocks(P, d, n, spatial_blocks(P, max_block_points, max_block_halfwidth_m),
                                 max_amplification)
        workers = max(1, min(int(threads or os.cpu_count() or 1), MAX_THREADS, len(blocks)))
        if workers == 1:
            for rows in blocks:
                block(rows)
        else:                         # numpy releases the GIL in its products and ufuncs: one block per thread
            with ThreadPoolExecutor(workers) as ex:
                list(ex.map(block, blocks))
    return out
