"""A body's inertia integrals as a small set of signed point masses, and the monomial index tables of the
gravity wrench contraction.

Frames and units: B a body frame with origin Bo; points ``ρ_j`` from Bo in B [m], weights ``w_j`` [kg].

Rotating a body's integrals exactly, order by order, costs one tensor rotation per order.  A *moment-matching
point set* does it at once: signed weights ``w_j`` at points ``ρ_j`` whose moments equal the body's integrals for
every ``|α| ≤ n``,

    Σ_j w_j ρ_j^α = J[α],      ρ^α = x^αx y^αy z^αz,

so the integrals of the body rotated by R_KB (expressed in K) are, exactly for every ``|α| ≤ n`` (the rotated
order-k moments are linear combinations of the order-k moments alone),

    J_K[α] = Σ_j w_j (R_KB ρ_j)^α.

Source: the definition of the inertia integrals J[α] = ∫ ρ^α dm (closed form: a rotation maps monomials of
degree k onto monomials of degree k, so equal moments up to degree n stay equal after any rotation); the point
choice is a Vandermonde interpolation on Chebyshev nodes with approximate Fekete points picked by QR with
column pivoting (scipy.linalg.qr).
Tested in: tests/test_systems_gravity.py::test_moment_point_set_reproduces_integrals
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Dict, Sequence

import numpy as np
import scipy.linalg as sla

from eptest_drake.model.inertia import InertiaIntegrals, multi_indices

__all__ = ["MonomialTables", "monomial_tables", "MomentPointSet", "moment_point_set", "stack_point_sets"]


class MonomialTables:
    """Index tables for order n: the monomials α (|α| ≤ n) sorted by degree, and the gathers that build the
    force/torque contractions from a dense coefficient array of shape (n+2,)^3.

    ``alphas``: the ``nm`` monomials, degree by degree (:func:`eptest_drake.model.inertia.multi_indices` order);
    ``a_idx`` (nm, 3): their exponents; ``slices[k]``: the positions of the degree-k monomials;
    ``f_idx``/``f_fac`` (nm, 3): flat position of α + e_c in a (n+2,)^3 array and the factor (α_c + 1);
    ``t_idx`` (nb, 3): for |β| ≤ n − 1 the position of β + e_b in ``alphas`` (``nb`` such β).
    """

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


_TABLES: Dict[int, MonomialTables] = {}


def monomial_tables(n: int) -> MonomialTables:
    """The :class:`MonomialTables` of order ``n`` (built once per order)."""
    if n not in _TABLES:
        _TABLES[n] = MonomialTables(n)
    return _TABLES[n]


@dataclass(frozen=True)
class MomentPointSet:
    """Signed point weights reproducing a body's inertia integrals up to ``order``.

    ``points_B``: (P, 3) positions from Bo in B [m]; ``weights_kg``: (P,) [kg] (may be negative);
    ``max_rel_error``: max |Σ w ρ^α − J[α]| / (Σ |w| |ρ^α|) over |α| ≤ order (the reproduction check);
    ``mass_kg`` and ``first_moments_B`` (3,) [kg m]: the body's exact order-0 and order-1 integrals, which the
    wrench evaluator uses instead of the point sums (a CM offset of 1e-6 m is a first moment that the points,
    spread over centimetres, would reproduce only to ~1e-11 relative).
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

    Source: see the module docstring (moment matching; Vandermonde system on Chebyshev nodes).
    Tested in: tests/test_systems_gravity.py::test_moment_point_set_reproduces_integrals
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
    tb = monomial_tables(n)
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


def stack_point_sets(point_sets: Sequence[MomentPointSet]):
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
