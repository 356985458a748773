"""Capsule gravity on the detector bodies as a Drake LeafSystem, order by order (paper "Gravitational Model",
"Analysis of Higher-order Mass Moments"; DESIGN.md §4 "Mutual potential").

Frames and units (SI, Drake monogram notation): W the freely falling world frame; K the capsule (origin Ko at
its geometric centre, Kz its symmetry axis); B any detector body (origin Bo, the frame the plant's body frame
uses).  Forces [N], torques [N m] about Bo.

How the wrench on a body is evaluated (efficiently, and exactly to the chosen order)
------------------------------------------------------------------------------------
The engine (:mod:`eptest_drake.multipole`) gives the capsule potential's Taylor coefficients
``A[α] = ∂^α U(p)/α!`` about a point p by an O(N) sum over the N lumps.  Summing 2e4 lumps at every derivative
evaluation of a 28 s fall would dominate the run time, and the detector hardly moves relative to the capsule
(≈ 1e-5 m in 28 s under the capsule's own attraction), so :class:`CapsuleField` instead computes the
coefficients **once** about an expansion centre ``c`` (a lattice point; the lattice is anchored at the
detector's release position) to order ``N = n + 1 + extra`` and *translates them exactly* to each body origin p
at every evaluation (Taylor shift of a polynomial, d = p − c):

    A_p[β] = Σ_{γ ≥ β} C[γ] Π_i binom(γ_i, β_i) d_i^(γ_i − β_i),          |β| ≤ n + 1,

which is exact for the degree-N polynomial; the neglected terms are O((|d|/r)^(N+1−|β|)) relative (r: distance
to the nearest lump): ≈ 1e-11 of the order-4 term at the largest |d| (half a 1 cm lattice step) with the default
``extra = 5``, nothing at the 1e-5 m the detector drifts.  A body that strays further than half a lattice step
from its centre simply uses the next lattice point (computed once, cached; the cache is a memo of a pure
function of the lattice index).

The body's inertia integrals (constant in B, from :mod:`eptest_drake.shapes` or from the rigid-body
configuration) are rotated into K at every evaluation through a *moment-matching point set*: signed weights
``w_j`` at points ``ρ_j`` (a small tensor grid) whose moments ``Σ_j w_j ρ_j^α`` equal the body's ``J[α]`` for all
``|α| ≤ n`` (:func:`moment_point_set`).  Rotating the points rotates every order at once, so the rotated
integrals ``J_K[α] = Σ_j w_j (R_KB ρ_j)^α`` cost one small matrix product, exactly (the rotated order-k moments
are linear in the order-k moments).  The wrench per order is then the contraction of
:func:`eptest_drake.multipole.wrench_by_order`:

    F_a^(k) = Σ_{|α|=k} (α_a + 1) A_p[α + e_a] J_K[α],     τ_a^(k) = ε_abc Σ_{|β|=k−1} (β_c + 1) A_p[β + e_c] J_K[β + e_b].

Every step is plain numpy arithmetic (``@``, ``**``, indexing), so the same code runs for float and for
AutoDiffXd (object arrays): the systems are :class:`~pydrake.systems.scalar_conversion.TemplateSystem` s.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Dict, List, Sequence, Tuple

import numpy as np
import scipy.linalg as sla
from pydrake.autodiffutils import AutoDiffXd
from pydrake.common.value import AbstractValue
from pydrake.math import RigidTransform_
from pydrake.multibody.math import SpatialForce_
from pydrake.multibody.plant import ExternallyAppliedSpatialForce_
from pydrake.multibody.tree import BodyIndex
from pydrake.systems.framework import BasicVector_, LeafSystem_
from pydrake.systems.scalar_conversion import TemplateSystem

from eptest_drake.inertia import InertiaIntegrals, multi_indices
from eptest_drake.multipole import potential_derivatives

__all__ = [
    "moment_point_set", "MomentPointSet", "CapsuleField", "shift_coefficients", "body_wrench_K",
    "MultipoleGravity_", "MultipoleGravity", "CapsulePoseSource_", "CapsulePoseSource",
    "pose_to_vector12", "vector12_to_pose",
]


# ============================================================================================ index tables
class _Tables:
    """Index tables for order n: the monomials α (|α| ≤ n) sorted by degree, and the gathers that build the
    force/torque contractions from a dense coefficient array of shape (n+2,)^3."""

    def __init__(self, n: int):
        self.n = n
        self.alphas = [a for k in range(n + 1) for a in multi_indices(k)]
        self.pos = {a: i for i, a in enumerate(self.alphas)}
        self.nm = len(self.alphas)
        self.a_idx = np.array(self.alphas, dtype=int)                       # (nm, 3) exponents
        self.slices = []
        s = 0
        for k in range(n + 1):
            c = len(multi_indices(k))
            self.slices.append(slice(s, s + c))
            s += c
        nA = n + 2
        f_idx = np.zeros((self.nm, 3), dtype=int)
        f_fac = np.zeros((self.nm, 3))
        for i, a in enumerate(self.alphas):
            for c in range(3):
                up = list(a)
                up[c] += 1
                f_idx[i, c] = (up[0] * nA + up[1]) * nA + up[2]
                f_fac[i, c] = a[c] + 1
        self.f_idx, self.f_fac = f_idx, f_fac
        # torque: for |β| ≤ n − 1, Mb[β, b] = J_K[β + e_b] (position in the α list)
        nb = self.slices[n - 1].stop if n >= 1 else 0
        t_idx = np.zeros((nb, 3), dtype=int)
        for i, b in enumerate(self.alphas[:nb]):
            for c in range(3):
                up = list(b)
                up[c] += 1
                t_idx[i, c] = self.pos[tuple(up)]
        self.nb, self.t_idx = nb, t_idx


_TABLES: Dict[int, _Tables] = {}


def _tables(n: int) -> _Tables:
    if n not in _TABLES:
        _TABLES[n] = _Tables(n)
    return _TABLES[n]


# ============================================================================================ point sets
@dataclass(frozen=True)
class MomentPointSet:
    """Signed point weights reproducing a body's inertia integrals up to ``order``.

    ``points_B``: (P, 3) positions from Bo in B [m]; ``weights_kg``: (P,) [kg] (may be negative);
    ``max_rel_error``: max |Σ w ρ^α − J[α]| / (Σ |w| |ρ^α|) over |α| ≤ order (the reproduction check);
    ``mass_kg`` and ``first_moments_B`` (3,) [kg m]: the body's exact order-0 and order-1 integrals, which
    :func:`body_wrench_K` uses instead of the point sums (a CM offset of 1e-6 m is a first moment that the
    points, spread over centimetres, would reproduce only to ~1e-11 relative).
    """
    points_B: np.ndarray
    weights_kg: np.ndarray
    order: int
    max_rel_error: float
    mass_kg: float = 0.0
    first_moments_B: np.ndarray = None


def moment_point_set(J: InertiaIntegrals, order: int) -> MomentPointSet:
    """Build a :class:`MomentPointSet` whose moments equal ``J[α]`` for every ``|α| ≤ order``.

    Candidate points form an (order+1)^3 tensor grid of Chebyshev nodes centred on the body's CM with half-widths
    ``√3 σ_i`` (σ_i the body's RMS extent about the CM along axis i, floored at 1 mm); on such a grid the
    monomials of total degree ≤ order are linearly independent.  QR with column pivoting picks as many points as
    there are monomials (approximate Fekete points) and the square system for the weights is solved in the
    normalised coordinates (ρ − CM)/half-width; the reproduction is checked (``ValueError`` above 1e-12
    relative).
    """
    n = int(order)
    if n > J.order:
        raise ValueError(f"order: the body's integrals are known to order {J.order}, {n} requested")
    Jn = J.truncated(n)
    m = Jn.mass
    if n == 0:
        return MomentPointSet(np.zeros((1, 3)), np.array([m]), 0, 0.0, m, np.zeros(3))
    com = Jn.com if m != 0 else np.zeros(3)
    S = Jn.second_moments if n >= 2 else np.zeros((3, 3))
    var = np.diag(S) / m - com ** 2 if (n >= 2 and m != 0) else np.zeros(3)
    half = np.sqrt(3.0 * np.maximum(var, 0.0))
    half = np.maximum(half, 1e-3)
    t = np.cos(np.pi * (np.arange(n + 1) + 0.5) / (n + 1))            # Chebyshev nodes on [-1, 1]
    g = np.stack(np.meshgrid(t, t, t, indexing="ij"), axis=-1).reshape(-1, 3)
    pts = com + g * half
    tb = _tables(n)
    # Solve in the normalised coordinates u = (ρ − com)/half (well conditioned), where the targets are the
    # integrals of the translated, rescaled body; matching them to degree n matches J to degree n.
    Jc = Jn.translated(-com)
    scale_a = np.prod(half[None, :] ** tb.a_idx, axis=1)                  # (nm,)
    rhs_u = np.array([Jc.J[a] for a in tb.alphas]) / scale_a
    Vu = np.prod(g[:, None, :] ** tb.a_idx[None, :, :], axis=2).T           # (nm, P)
    # Keep only nm of the grid points, chosen by QR with column pivoting (approximate Fekete points): the
    # square system is then well conditioned and the per-evaluation cost falls from (n+1)^3 to nm points.

    _, _, piv = sla.qr(Vu, pivoting=True, mode="economic")
    keep = np.sort(piv[: tb.nm])
    g, pts, Vu = g[keep], pts[keep], Vu[:, keep]
    w = np.linalg.solve(Vu, rhs_u)
    V = np.prod(pts[:, None, :] ** tb.a_idx[None, :, :], axis=2).T          # (nm, P), in ρ
    rhs = np.array([Jn.J[a] for a in tb.alphas])
    scale = np.abs(V) @ np.abs(w)
    err = float(np.max(np.abs(V @ w - rhs) / np.where(scale > 0, scale, 1.0)))
    if err > 1e-12:
        raise ValueError(f"moment_point_set: could not reproduce the inertia integrals (rel. error {err:.2e})")
    return MomentPointSet(pts, w, n, err, m, Jn.first_moments)


# ============================================================================================ capsule field
def shift_coefficients(C: np.ndarray, d, n_out: int):
    """Exact Taylor shift of a dense coefficient array.

    ``C``: (N+1,)^3 coefficients ``C[γ]`` of a polynomial about c (zero above total degree N); ``d``: (3,)
    displacement p − c [m] (float or AutoDiffXd); returns the coefficients about p, (n_out+1,)^3, of every
    ``|β| ≤ n_out`` (entries with |β| > n_out are not meaningful and must not be read).
    """
    N = C.shape[0] - 1
    binom = _binom_table(n_out, N)
    S = []
    for i in range(3):
        di = d[i]
        pw = [1.0]
        for _ in range(N):
            pw.append(pw[-1] * di)
        pw = np.array(pw, dtype=object if not isinstance(di, (float, np.floating)) else float)
        # S_i[a, b] = binom(b, a) d_i^(b − a)  for b ≥ a
        Si = binom * pw[_EXP_TABLE(n_out, N)]
        S.append(Si)
    A = np.tensordot(S[0], C, axes=([1], [0]))                  # (a, q, r)
    A = np.tensordot(S[1], A, axes=([1], [1]))                  # (b, a, r)
    A = np.tensordot(S[2], A, axes=([1], [2]))                  # (c, b, a)
    return np.transpose(A, (2, 1, 0))


_BINOM: Dict[Tuple[int, int], np.ndarray] = {}
_EXP: Dict[Tuple[int, int], np.ndarray] = {}


def _binom_table(n_out, N):
    key = (n_out, N)
    if key not in _BINOM:
        B = np.zeros((n_out + 1, N + 1))
        E = np.zeros((n_out + 1, N + 1), dtype=int)
        for a in range(n_out + 1):
            for b in range(a, N + 1):
                B[a, b] = math.comb(b, a)
                E[a, b] = b - a
        _BINOM[key], _EXP[key] = B, E
    return _BINOM[key]


def _EXP_TABLE(n_out, N):
    _binom_table(n_out, N)
    return _EXP[(n_out, N)]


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

    def coefficients_at(self, p_K, index=None) -> np.ndarray:
        """Coefficients (order+1,)^3 about ``p_K`` (3,), float or AutoDiffXd, by the exact shift from the nearest
        (or the given) centre.  Entries above total degree ``order`` are not meaningful."""
        if index is None:
            index = self.centre_index(_values(p_K))
        C = self.centre_coefficients(index)
        d = np.asarray(p_K) - self.centre(index)
        return shift_coefficients(C, d, self.order)


def _values(a) -> np.ndarray:
    """Float values of a float or AutoDiffXd array."""
    a = np.asarray(a)
    if a.dtype == object:
        return np.array([v.value() if hasattr(v, "value") else float(v) for v in a.reshape(-1)]).reshape(a.shape)
    return a.astype(float)


def body_wrench_K(A_p: np.ndarray, ps: MomentPointSet, R_KB, n: int, *, per_order: bool = False):
    """Gravity wrench on one body from the coefficients about its origin.

    ``A_p``: (n+2,)^3 coefficients about Bo in K (:meth:`CapsuleField.coefficients_at` with order n+1);
    ``ps``: the body's moment point set (order ≥ n); ``R_KB``: (3, 3) (float or AutoDiffXd); ``n``: max order.
    Returns ``(F_Bo_K, tau_Bo_K)`` each (3,) [N], [N m about Bo, in K]; with ``per_order`` each is (n+1, 3).
    """
    tb = _tables(n)
    rho = ps.points_B
    R = np.asarray(R_KB)
    x = rho @ R.T                                              # (P, 3) = R_KB ρ_j, in K
    P = x.shape[0]
    pw = np.empty((P, 3, n + 1), dtype=x.dtype)
    pw[:, :, 0] = 1.0
    for k in range(1, n + 1):
        pw[:, :, k] = pw[:, :, k - 1] * x
    e = tb.a_idx
    mon = pw[:, 0, e[:, 0]] * pw[:, 1, e[:, 1]] * pw[:, 2, e[:, 2]]   # (P, nm)
    JK = ps.weights_kg @ mon                                    # (nm,) rotated integrals J_K[α]
    JK[0] = ps.mass_kg                                          # exact orders 0 and 1 (see MomentPointSet)
    if n >= 1:
        JK[1:4] = R @ ps.first_moments_B                        # α = (1,0,0), (0,1,0), (0,0,1)
    Af = np.asarray(A_p).reshape(-1)
    G = Af[tb.f_idx] * tb.f_fac                                 # (nm, 3): (α_c + 1) A[α + e_c]
    if tb.nb:
        Mb = JK[tb.t_idx]                                       # (nb, 3): J_K[β + e_b]
        Gt = G[: tb.nb]
    if not per_order:
        F = JK @ G
        tau = _cross_sum(Mb, Gt) if tb.nb else np.zeros(3, dtype=F.dtype)
        return F, tau
    F = np.stack([JK[s] @ G[s] for s in tb.slices])
    tau = np.zeros((n + 1, 3), dtype=F.dtype)
    for k in range(1, n + 1):
        s = tb.slices[k - 1]
        tau[k] = _cross_sum(Mb[s], Gt[s])
    return F, tau


def _cross_sum(a, b):
    """Σ_rows a × b for (m, 3) arrays (object-safe)."""
    return np.array([np.sum(a[:, 1] * b[:, 2] - a[:, 2] * b[:, 1]),
                     np.sum(a[:, 2] * b[:, 0] - a[:, 0] * b[:, 2]),
                     np.sum(a[:, 0] * b[:, 1] - a[:, 1] * b[:, 0])])


def _stack_point_sets(point_sets: Sequence["MomentPointSet"]):
    """The bodies' moment point sets stacked for batched evaluation, padded with zero-weight points:
    ``rho`` (B, P, 3) [m], ``w`` (B, P) [kg], masses ``m`` (B,) [kg], first moments ``J1`` (B, 3) [kg m]."""
    P = max(ps.points_B.shape[0] for ps in point_sets)
    B = len(point_sets)
    rho = np.zeros((B, P, 3))
    w = np.zeros((B, P))
    for i, ps in enumerate(point_sets):
        k = ps.points_B.shape[0]
        rho[i, :k] = ps.points_B
        w[i, :k] = ps.weights_kg
    m = np.array([ps.mass_kg for ps in point_sets])
    J1 = np.array([ps.first_moments_B for ps in point_sets])
    return rho, w, m, J1


class _FloatBatch:
    """Vectorised float evaluation of :func:`body_wrench_K` for several bodies at once (same maths, the
    shift and the contraction batched over bodies; used by the float instantiation of the system)."""

    def __init__(self, field: "CapsuleField", point_sets: Sequence[MomentPointSet], n: int):
        self.field, self.n = field, n
        self.tb = _tables(n)
        self.rho, self.w, self.m, self.J1 = _stack_point_sets(point_sets)
        N = field.expansion_order
        na = field.order + 1
        self.binom = _binom_table(field.order, N)
        self.exp = _EXP_TABLE(field.order, N)
        self.arN = np.arange(N + 1)
        self.arn = np.arange(n + 1)
        self.N, self.na = N, na
        e = self.tb.a_idx
        self.flat_alpha = (e[:, 0] * (n + 1) + e[:, 1]) * (n + 1) + e[:, 2]

    def coefficients(self, p_KB):
        """(B, n+2, n+2, n+2) coefficients about each body origin ``p_KB`` (B, 3)."""
        f = self.field
        q = np.rint((p_KB - f.anchor_K) / f.lattice_m).astype(int)          # (B, 3) lattice indices
        if (q == q[0]).all():
            groups = {tuple(int(v) for v in q[0]): slice(None)}
        else:
            groups = {}
            for i, k in enumerate(map(tuple, q.tolist())):
                groups.setdefault(k, []).append(i)
        out = np.empty((q.shape[0], self.na, self.na, self.na))
        N1 = self.N + 1
        for k, rows in groups.items():
            C = f.centre_coefficients(k).reshape(N1, N1 * N1)
            d = p_KB[rows] - f.centre(k)                                   # (b, 3)
            b = d.shape[0]
            pw = np.ones((b, 3, N1))                                        # (b, 3, N+1): d_i^j
            pw[..., 1:] = np.cumprod(np.broadcast_to(d[:, :, None], (b, 3, self.N)), axis=-1)
            S = self.binom * pw[:, :, self.exp]                             # (b, 3, na, N+1)
            T1 = (S[:, 0] @ C).reshape(b, self.na, N1, N1)                  # (b, a, q, r)
            T2 = S[:, 1][:, None] @ T1                                      # (b, a, b', r)
            out[rows] = T2 @ np.swapaxes(S[:, 2], 1, 2)[:, None]             # (b, a, b', c)
        return out

    def wrenches(self, R_KB, p_KB, per_order=False):
        """Forces and torques about Bo in K: (B, 3) each, or (B, n+1, 3) with ``per_order``."""
        tb, n = self.tb, self.n
        A = self.coefficients(p_KB)
        x = self.rho @ np.swapaxes(R_KB, 1, 2)                              # (B, P, 3) = R_KB ρ_j
        Bn, P = x.shape[0], x.shape[1]
        n1 = n + 1
        pw = np.empty((Bn, P, 3, n1))
        pw[..., 0] = 1.0
        for k in range(1, n1):
            pw[..., k] = pw[..., k - 1] * x
        # J_K[i, j, k] = Σ_p w_p x^i y^j z^k as a batched (outer product, matmul), then gather |α| ≤ n
        Q = (self.w[:, :, None, None] * pw[:, :, 0, :, None] * pw[:, :, 1, None, :]).reshape(Bn, P, n1 * n1)
        Jfull = np.swapaxes(Q, 1, 2) @ pw[:, :, 2, :]                      # (B, n1², n1)
        JK = Jfull.reshape(Bn, -1)[:, self.flat_alpha]                      # (B, nm)
        JK[:, 0] = self.m
        if n >= 1:
            JK[:, 1:4] = (R_KB @ self.J1[:, :, None])[:, :, 0]
        G = A.reshape(A.shape[0], -1)[:, tb.f_idx] * tb.f_fac               # (B, nm, 3)
        Mb = JK[:, tb.t_idx] if tb.nb else None                             # (B, nb, 3)
        if not per_order:
            F = (JK[:, None, :] @ G)[:, 0]
            tau = _cross_rows(Mb, G[:, : tb.nb]).sum(axis=1) if tb.nb else np.zeros_like(F)
            return F, tau
        F = np.stack([(JK[:, None, s] @ G[:, s])[:, 0] for s in tb.slices], axis=1)
        tau = np.zeros_like(F)
        if tb.nb:
            c = _cross_rows(Mb, G[:, : tb.nb])
            for k in range(1, n + 1):
                tau[:, k] = c[:, tb.slices[k - 1]].sum(axis=1)
        return F, tau


def _cross_rows(a, b):
    """a × b along the last axis (float arrays), cheaper than ``np.cross`` for small batches."""
    out = np.empty(np.broadcast_shapes(a.shape, b.shape))
    out[..., 0] = a[..., 1] * b[..., 2] - a[..., 2] * b[..., 1]
    out[..., 1] = a[..., 2] * b[..., 0] - a[..., 0] * b[..., 2]
    out[..., 2] = a[..., 0] * b[..., 1] - a[..., 1] * b[..., 0]
    return out


class _FastWrench:
    """Float fast path of :func:`body_wrench_K` for several bodies, with the shift and the contraction folded
    into one precomputed matrix per expansion centre.

    With the gradient coefficients shifted to p = c + d written as a polynomial in d,

        G[α, a] = (α_a + 1) A_p[α + e_a] = Σ_δ d^δ (α_a + 1) binom(α + e_a + δ, δ) C[α + e_a + δ],

    and the torque's weights ``W[m, a] = Σ ε_abc G[β, c]`` over the (β, b) with J_K[β + e_b] = J_K[m] (a fixed
    linear map of G), both G and W are ``mon(d) @ H`` with H (n_δ × 6 nm) precomputed per centre.  The wrench is
    then ``(F, τ)_a = Σ_m J_K[m] (G, W)[m, a]``: about 25 numpy operations for all bodies per evaluation.
    """

    def __init__(self, field: "CapsuleField", point_sets: Sequence[MomentPointSet], n: int):
        self.field, self.n = field, n
        self.tb = _tables(n)
        self.rho, self.w, self.m, self.J1 = _stack_point_sets(point_sets)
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

    def H(self, index) -> np.ndarray:
        """(n_δ, 6 nm) matrix of the centre ``index`` (built once)."""
        H = self._H.get(index)
        if H is not None:
            return H
        C = self.field.centre_coefficients(index)
        N, tb = self.N, self.tb
        nd = self.deltas.shape[0]
        EG = np.zeros((nd, tb.nm, 3))
        for j, dl in enumerate(self.deltas):
            for m, al in enumerate(tb.alphas):
                for a in range(3):
                    up = [al[0], al[1], al[2]]
                    up[a] += 1
                    g = (up[0] + dl[0], up[1] + dl[1], up[2] + dl[2])
                    if sum(g) > N:
                        continue
                    coef = (al[a] + 1) * math.comb(g[0], dl[0]) * math.comb(g[1], dl[1]) * math.comb(g[2], dl[2])
                    EG[j, m, a] = coef * C[g]
        EW = (EG.reshape(nd, -1) @ self.L.T).reshape(nd, tb.nm, 3)
        H = np.concatenate([EG, EW], axis=2).reshape(nd, tb.nm * 6)
        self._H[index] = H
        return H

    def rotated_integrals(self, R_KB):
        """J_K[α] (B, nm) for orientations R_KB (B, 3, 3), exact orders 0 and 1."""
        n = self.n
        x = self.rho @ np.swapaxes(R_KB, 1, 2)                              # (B, P, 3) = R_KB ρ_j
        Bn, P = x.shape[0], x.shape[1]
        n1 = n + 1
        pw = np.empty((Bn, P, 3, n1))
        pw[..., 0] = 1.0
        pw[..., 1:] = np.cumprod(np.broadcast_to(x[..., None], (Bn, P, 3, n)), axis=-1)
        Q = (self.w[:, :, None, None] * pw[:, :, 0, :, None] * pw[:, :, 1, None, :]).reshape(Bn, P, n1 * n1)
        JK = (np.swapaxes(Q, 1, 2) @ pw[:, :, 2, :]).reshape(Bn, -1)[:, self.flat_alpha]
        JK[:, 0] = self.m
        if n >= 1:
            JK[:, 1:4] = (R_KB @ self.J1[:, :, None])[:, :, 0]
        return JK

    def wrenches(self, R_KB, p_KB):
        """(F_Bo_K, τ_Bo_K), each (B, 3), for orientations R_KB (B, 3, 3) and origins p_KB (B, 3) in K."""
        f = self.field
        q = np.rint((p_KB - f.anchor_K) / f.lattice_m).astype(int)
        JK = self.rotated_integrals(R_KB)
        N = self.N
        dl = self.deltas
        out = np.empty((q.shape[0], 6))
        rows_by = {}
        for i, k in enumerate(map(tuple, q.tolist())):
            rows_by.setdefault(k, []).append(i)
        for k, rows in rows_by.items():
            d = p_KB[rows] - f.centre(k)
            b = d.shape[0]
            pw = np.ones((b, 3, N))
            if N > 1:
                pw[..., 1:] = np.cumprod(np.broadcast_to(d[:, :, None], (b, 3, N - 1)), axis=-1)
            mon = pw[:, 0, dl[:, 0]] * pw[:, 1, dl[:, 1]] * pw[:, 2, dl[:, 2]]      # (b, n_δ)
            GW = (mon @ self.H(k)).reshape(b, self.tb.nm, 6)
            out[rows] = (JK[rows, None, :] @ GW)[:, 0]
        return out[:, :3], out[:, 3:]


# ============================================================================================ pose vectors
def pose_to_vector12(X) -> np.ndarray:
    """A RigidTransform X_WK as the 12-vector Drake's ``GetAsMatrix34()`` gives, flattened row-major:
    ``[R00 R01 R02 p0, R10 R11 R12 p1, R20 R21 R22 p2]``."""
    return np.asarray(X.GetAsMatrix34()).reshape(-1)


def vector12_to_pose(v):
    """Inverse of :func:`pose_to_vector12`: ``(R (3, 3), p (3,))`` as numpy arrays (any scalar type)."""
    M = np.asarray(v).reshape(3, 4)
    return M[:, :3], M[:, 3]


# ============================================================================================ systems
def _lazy_drake():
    return (AutoDiffXd, AbstractValue, RigidTransform_, SpatialForce_, ExternallyAppliedSpatialForce_,
            BasicVector_, LeafSystem_, TemplateSystem, BodyIndex)


(_AutoDiffXd, _AbstractValue, _RigidTransform_, _SpatialForce_, _EASF_, _BasicVector_, _LeafSystem_,
 _TemplateSystem, _BodyIndex) = _lazy_drake()


_CLASSES: Dict[object, tuple] = {}


def _force_classes(T):
    """(ExternallyAppliedSpatialForce_[T], SpatialForce_[T]), looked up once per scalar type."""
    c = _CLASSES.get(T)
    if c is None:
        c = _CLASSES[T] = (_EASF_[T], _SpatialForce_[T])
    return c


def make_spatial_force(T, body_index, p_BoBq_B, tau_W, f_W):
    """An ExternallyAppliedSpatialForce_[T] on ``body_index`` at point Bq (``p_BoBq_B``, in B) with torque
    ``tau_W`` (about Bq) and force ``f_W``, both expressed in W."""
    E, S = _force_classes(T)
    F = E()
    F.body_index = body_index if isinstance(body_index, _BodyIndex) else _BodyIndex(int(body_index))
    F.p_BoBq_B = p_BoBq_B
    F.F_Bq_W = S(tau_W, f_W)
    return F


@_TemplateSystem.define("MultipoleGravity_", T_list=(float, _AutoDiffXd))
def MultipoleGravity_(T):
    """Capsule gravity on a set of plant bodies, to a configurable order (TemplateSystem: float, AutoDiffXd).

    Input ports:

    - ``body_poses``: the plant's ``body_poses`` output (``List[RigidTransform_[T]]`` X_WB, indexed by BodyIndex).
    - ``capsule_pose``: 12-vector X_WK (:func:`pose_to_vector12` layout: 3×4 ``[R_WK | p_WKo_W]`` row-major).

    Output ports:

    - ``spatial_forces``: ``List[ExternallyAppliedSpatialForce_[T]]``, one per body, applied at Bo with
      ``F_Bo_W`` = (torque about Bo, force), both expressed in W [N m, N] — for the plant's
      ``applied_spatial_force`` input (through a multiplexer when there are other sources).
    - ``per_order``: diagnostics, the body-frame wrench per body and per order: a vector of
      ``num_bodies × (max_order + 1) × 6`` entries laid out ``[body][order][τx τy τz fx fy fz]`` with torque
      about Bo and force, both expressed in B [N m, N] (monopole … max order).

    Construction: ``MultipoleGravity(field, bodies, max_order)`` with ``field`` a :class:`CapsuleField`
    (order ≥ max_order + 1) and ``bodies`` a list of ``(body_index, name, InertiaIntegrals J_B about Bo in B)``.
    """

    class Impl(_LeafSystem_[T]):
        def _construct(self, field: CapsuleField, bodies, max_order: int, converter=None):
            _LeafSystem_[T].__init__(self, converter)
            n = int(max_order)
            if field.order < n + 1:
                raise ValueError(f"field.order: {field.order} < max_order + 1 = {n + 1}")
            self._field = field
            self._n = n
            self._bodies = [(b[0], b[1], b[2]) for b in bodies]
            self._point_sets = [b[3] if len(b) > 3 else moment_point_set(b[2], n) for b in bodies]
            self._bodies_arg = [(b[0], b[1], b[2], ps) for b, ps in zip(self._bodies, self._point_sets)]
            self._batch = _FloatBatch(field, self._point_sets, n) if T is float else None
            self._fast = _FastWrench(field, self._point_sets, n) if T is float else None
            self._indices = [int(b[0]) for b in self._bodies]
            self._zero = np.zeros(3)
            self._poses_port = self.DeclareAbstractInputPort(
                "body_poses", _AbstractValue.Make([_RigidTransform_[T]()]))
            self._capsule_port = self.DeclareVectorInputPort("capsule_pose", 12)
            self.DeclareAbstractOutputPort(
                "spatial_forces", lambda: _AbstractValue.Make([_EASF_[T]()]), self._calc_forces)
            self.DeclareVectorOutputPort("per_order", len(self._bodies) * (n + 1) * 6, self._calc_per_order)

        def _construct_copy(self, other, converter=None):
            Impl._construct(self, other._field, other._bodies_arg, other._n, converter=converter)

        # ---- helpers
        @property
        def max_order(self) -> int:
            return self._n

        @property
        def field(self) -> CapsuleField:
            return self._field

        def body_names(self) -> List[str]:
            return [b[1] for b in self._bodies]

        def _body_states_float(self, context):
            poses = self._poses_port.Eval(context)
            R_WK, p_WK = vector12_to_pose(self._capsule_port.Eval(context))
            M = np.array([poses[i].GetAsMatrix34() for i in self._indices])      # (B, 3, 4)
            R_KB = R_WK.T @ M[:, :, :3]
            p_KB = (M[:, :, 3] - p_WK) @ R_WK
            return R_WK, R_KB, p_KB

        def _body_states(self, context):
            poses = self._poses_port.Eval(context)
            R_WK, p_WK = vector12_to_pose(self._capsule_port.Eval(context))
            out = []
            for (bi, _, _) in self._bodies:
                X = poses[int(bi)]
                R_WB = np.asarray(X.rotation().matrix())
                p_WB = np.asarray(X.translation())
                R_KB = R_WK.T @ R_WB
                p_KB = R_WK.T @ (p_WB - p_WK)
                out.append((R_KB, p_KB))
            return R_WK, out

        def _wrenches(self, context, per_order):
            if self._batch is not None:
                R_WK, R_KB, p_KB = self._body_states_float(context)
                F, tau = self._batch.wrenches(R_KB, p_KB, per_order)
                return R_WK, [(R_KB[i], F[i], tau[i]) for i in range(R_KB.shape[0])]
            R_WK, states = self._body_states(context)
            res = []
            for (R_KB, p_KB), ps in zip(states, self._point_sets):
                A = self._field.coefficients_at(p_KB)
                res.append((R_KB,) + body_wrench_K(A, ps, R_KB, self._n, per_order=per_order))
            return R_WK, res

        def _calc_forces(self, context, output):
            if self._batch is not None:
                R_WK, R_KB, p_KB = self._body_states_float(context)
                F, tau = self._fast.wrenches(R_KB, p_KB)
                F_W, tau_W = F @ R_WK.T, tau @ R_WK.T
                output.set_value([make_spatial_force(T, bi, self._zero, tau_W[i], F_W[i])
                                  for i, (bi, _, _) in enumerate(self._bodies)])
                return
            R_WK, res = self._wrenches(context, per_order=False)
            forces = []
            for (bi, _, _), (_, F_K, tau_K) in zip(self._bodies, res):
                forces.append(make_spatial_force(T, bi, np.zeros(3), R_WK @ tau_K, R_WK @ F_K))
            output.set_value(forces)

        def _calc_per_order(self, context, output):
            _, res = self._wrenches(context, per_order=True)
            rows = []
            for (R_KB, F_K, tau_K) in res:
                F_B = F_K @ R_KB                     # each row: R_KB^T F
                tau_B = tau_K @ R_KB
                rows.append(np.concatenate([tau_B, F_B], axis=1).reshape(-1))
            output.SetFromVector(np.concatenate(rows))

    return Impl


MultipoleGravity = MultipoleGravity_[None]


@_TemplateSystem.define("CapsulePoseSource_", T_list=(float, _AutoDiffXd))
def CapsulePoseSource_(T):
    """The capsule's pose in W as a function of time (TemplateSystem: float, AutoDiffXd).

    ``X_WK(t) = [R_WK0 | p_WK0 + v_WK0 t + ½ a_WK t²]``: the capsule keeps its attitude and moves with a constant
    relative acceleration ``a_WK_W`` [m/s²] (zero: at rest relative to W; a drag deceleration of the capsule
    shows in W as an upward ``a``).  Output port ``capsule_pose``: the 12-vector of :func:`pose_to_vector12`.
    """

    class Impl(_LeafSystem_[T]):
        def _construct(self, R_WK0, p_WK0, v_WK0=(0.0, 0.0, 0.0), a_WK=(0.0, 0.0, 0.0), converter=None):
            _LeafSystem_[T].__init__(self, converter)
            self._R = np.asarray(R_WK0, dtype=float).reshape(3, 3)
            self._p = np.asarray(p_WK0, dtype=float).reshape(3)
            self._v = np.asarray(v_WK0, dtype=float).reshape(3)
            self._a = np.asarray(a_WK, dtype=float).reshape(3)
            self.DeclareVectorOutputPort("capsule_pose", 12, self._calc)

        def _construct_copy(self, other, converter=None):
            Impl._construct(self, other._R, other._p, other._v, other._a, converter=converter)

        def p_WK(self, t):
            """Capsule origin in W at time t [m] (3,)."""
            return self._p + self._v * t + 0.5 * self._a * t * t

        def _calc(self, context, output):
            t = context.get_time()
            p = self.p_WK(t)
            M = np.concatenate([self._R.astype(object if not isinstance(t, float) else float), p.reshape(3, 1)],
                               axis=1)
            output.SetFromVector(M.reshape(-1))

    return Impl


CapsulePoseSource = CapsulePoseSource_[None]
