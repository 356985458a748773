"""Inertia integrals J[p, q, r] = ∫ x^p y^q z^r dm of a body, all orders up to n, and their exact transforms.

Storage: a dense array ``J`` of shape ``(n+1, n+1, n+1)`` [kg m^(p+q+r)], expressed in the body frame B about
its origin Bo; entries with p + q + r > n are zero and never read.  "Order" of an entry is p + q + r
(0 monopole = mass, 1 dipole = first moments, 2 quadrupole = second moments, 3 octupole, 4 hexadecapole).

Exact operations (no truncation below order n):

- :meth:`InertiaIntegrals.translated`: the same body moved by t (ρ → ρ + t): binomial expansion.
- :meth:`InertiaIntegrals.rotated`: the same body rotated by R (ρ → R ρ): each order is a symmetric tensor
  M_{i1..ik} = ∫ ρ_i1 … ρ_ik dm, rotated on every index.
- ``+`` adds the integrals of two bodies (a composite body), ``scaled_density`` multiplies by a factor.

These are the paper's "inertia integrals" of increasing order ("Analysis of Higher-order Mass Moments").
"""

import functools
from dataclasses import dataclass
from math import comb

import numpy as np

__all__ = ["InertiaIntegrals", "multi_indices", "full_index_counts", "from_point_cloud"]


@functools.cache
def multi_indices(k: int) -> tuple:
    """All (p, q, r) with p + q + r = k, in a fixed order (descending p, then q): tuple of length (k+1)(k+2)/2.

    Tested in: tests/test_inertia.py::test_multi_indices_count_and_order.
    """
    return tuple((p, q, k - p - q) for p in range(k, -1, -1) for q in range(k - p, -1, -1))


@functools.cache
def full_index_counts(k: int) -> np.ndarray:
    """For every full tensor index (i1, …, ik) ∈ {0,1,2}^k in C order, its multi-index (counts of 0, 1, 2).

    Returns a read-only int array of shape (3^k, 3) (the result is cached).
    """
    if k == 0:
        out = np.zeros((1, 3), dtype=int)
    else:
        idx = np.indices((3,) * k).reshape(k, -1).T  # (3^k, k)
        out = np.stack([(idx == a).sum(axis=1) for a in range(3)], axis=1)
    out.setflags(write=False)
    return out


def to_tensor(J: np.ndarray, k: int) -> np.ndarray:
    """The order-k block of ``J`` as a full symmetric tensor of shape (3,)*k."""
    c = full_index_counts(k)
    return J[c[:, 0], c[:, 1], c[:, 2]].reshape((3,) * k)


def rotate_tensor(M: np.ndarray, R: np.ndarray) -> np.ndarray:
    """Rotate a tensor on every index: M'_{a..} = R_ai … M_{i..}.  ``R`` is (3, 3) or a batch (B, 3, 3);
    ``M`` is (3,)*k or (B,)+(3,)*k.  Returns (B,)+(3,)*k when R is batched.

    Source: textbook (a Cartesian tensor transforms with one R per index).
    Tested in: tests/test_inertia.py::test_rotation_is_exact.
    """
    R = np.asarray(R)
    k = M.ndim - (1 if (R.ndim == 3 and M.ndim and M.shape[0] != 3) else 0)
    batched = R.ndim == 3
    if batched and M.ndim == k:
        M = np.broadcast_to(M, (R.shape[0],) + M.shape)
    out = M
    for axis in range(k):
        if batched:
            # contract index `axis` (position axis+1 after batch) with R[b, a, i]
            out = np.moveaxis(np.einsum("bai,bi...->ba...", R, np.moveaxis(out, axis + 1, 1)), 1, axis + 1)
        else:
            out = np.moveaxis(np.tensordot(R, out, axes=([1], [axis])), 0, axis)
    return out


@dataclass(frozen=True)
class InertiaIntegrals:
    """All inertia integrals of a body up to order ``n``.

    ``J``: array (n+1, n+1, n+1), J[p,q,r] = ∫ x^p y^q z^r dm in the body frame about Bo [kg m^(p+q+r)].
    """
    J: np.ndarray

    def __post_init__(self):
        J = np.asarray(self.J, dtype=float)
        if J.ndim != 3 or not (J.shape[0] == J.shape[1] == J.shape[2]):
            raise ValueError(f"InertiaIntegrals.J: must have shape (n+1, n+1, n+1), got {J.shape}")
        object.__setattr__(self, "J", J)

    # ------------------------------------------------------------------ basic properties
    @property
    def order(self) -> int:
        """Highest order n held."""
        return self.J.shape[0] - 1

    @property
    def mass(self) -> float:
        """J[0,0,0] [kg]."""
        return float(self.J[0, 0, 0])

    @property
    def first_moments(self) -> np.ndarray:
        """(J_x, J_y, J_z) = ∫ρ dm [kg m], shape (3,)."""
        return self.tensor(1).copy()

    @property
    def com(self) -> np.ndarray:
        """Centre of mass from Bo, in B [m], shape (3,)."""
        return self.first_moments / self.mass

    @property
    def second_moments(self) -> np.ndarray:
        """S_ij = ∫ ρ_i ρ_j dm [kg m²], shape (3, 3)."""
        return self.tensor(2).copy()

    @property
    def inertia_tensor(self) -> np.ndarray:
        """I = tr(S) 1 − S about Bo [kg m²], shape (3, 3).

        Source: textbook.  Tested in: tests/test_inertia.py::test_inertia_tensor_parallel_axis_and_trace_invariance.
        """
        S = self.second_moments
        return np.trace(S) * np.eye(3) - S

    def tensor(self, k: int) -> np.ndarray:
        """Order-k integrals as the full symmetric tensor ∫ρ_i1…ρ_ik dm, shape (3,)*k."""
        self._check_order(k)
        return to_tensor(self.J, k)

    def of_order(self, k: int) -> "InertiaIntegrals":
        """A copy holding only the order-k entries (all others zero), same n."""
        self._check_order(k)
        mask = np.add.outer(np.add.outer(np.arange(self.order + 1), np.arange(self.order + 1)),
                            np.arange(self.order + 1)) == k
        return InertiaIntegrals(np.where(mask, self.J, 0.0))

    def truncated(self, n: int) -> "InertiaIntegrals":
        """The integrals up to order n ≤ self.order."""
        self._check_order(n)
        return InertiaIntegrals(_zero_above(self.J[: n + 1, : n + 1, : n + 1], n))

    def _check_order(self, k):
        if not 0 <= k <= self.order:
            raise ValueError(f"order: must be in 0..{self.order}, got {k}")

    # ------------------------------------------------------------------ algebra
    def __add__(self, other: "InertiaIntegrals") -> "InertiaIntegrals":
        """The composite body (integrals are additive over disjoint mass).  Tested in:
        tests/test_inertia.py::test_addition_is_the_union_of_bodies."""
        n = min(self.order, other.order)
        return InertiaIntegrals(self.truncated(n).J + other.truncated(n).J)

    def __sub__(self, other: "InertiaIntegrals") -> "InertiaIntegrals":
        n = min(self.order, other.order)
        return InertiaIntegrals(self.truncated(n).J - other.truncated(n).J)

    def scaled_density(self, factor: float) -> "InertiaIntegrals":
        """The same shape with density multiplied by ``factor``."""
        return InertiaIntegrals(self.J * factor)

    # ------------------------------------------------------------------ exact transforms
    def translated(self, t) -> "InertiaIntegrals":
        """The body moved by ``t`` (every point ρ → ρ + t), t in B [m]; exact to order n.

        J'[a] = Σ_{b ≤ a} C(a,b) t^(a−b) J[b] (multi-index binomial).

        Source: textbook (binomial theorem per coordinate).
        Tested in: tests/test_inertia.py::test_translation_is_exact.
        """
        t = np.asarray(t, dtype=float).reshape(3)
        n = self.order
        # powers t_i^j, j = 0..n
        pw = np.array([[ti ** j for j in range(n + 1)] for ti in t])
        binom = np.array([[comb(a, b) for b in range(n + 1)] for a in range(n + 1)], dtype=float)
        # 1-D shift matrices S_i[a, b] = C(a,b) t_i^(a-b) for b <= a
        S = []
        for i in range(3):
            Si = np.zeros((n + 1, n + 1))
            for a in range(n + 1):
                for b in range(a + 1):
                    Si[a, b] = binom[a, b] * pw[i, a - b]
            S.append(Si)
        Jp = np.einsum("ap,bq,cr,pqr->abc", S[0], S[1], S[2], self.J)
        return InertiaIntegrals(_zero_above(Jp, n))

    def rotated(self, R) -> "InertiaIntegrals":
        """The body rotated by ``R`` (every point ρ → R ρ); exact to order n.

        Equivalently: the same body's integrals re-expressed in a frame F with R = R_FB.

        Source: textbook (tensor transformation).  Tested in: tests/test_inertia.py::test_rotation_is_exact.
        """
        R = np.asarray(R, dtype=float)
        if R.shape != (3, 3):
            raise ValueError(f"R: must be a 3x3 rotation matrix, got shape {R.shape}")
        n = self.order
        Jp = np.zeros_like(self.J)
        for k in range(n + 1):
            Mk = rotate_tensor(to_tensor(self.J, k), R)
            for (p, q, r) in multi_indices(k):
                Jp[p, q, r] = Mk[(0,) * p + (1,) * q + (2,) * r] if k else Mk
        return InertiaIntegrals(Jp)


def _zero_above(J, n):
    mask = np.add.outer(np.add.outer(np.arange(n + 1), np.arange(n + 1)), np.arange(n + 1)) > n
    J = np.array(J, dtype=float)
    J[mask] = 0.0
    return J


def from_point_cloud(points, masses, order: int) -> InertiaIntegrals:
    """Integrals of point masses: J[p,q,r] = Σ m_j x_j^p y_j^q z_j^r.

    ``points``: (N, 3) positions in B from Bo [m]; ``masses``: (N,) [kg]; ``order``: n ≥ 0.

    Tested in: tests/test_inertia.py::test_point_cloud_integrals_are_the_sums.
    """
    P = np.asarray(points, dtype=float).reshape(-1, 3)
    m = np.asarray(masses, dtype=float).reshape(-1)
    if order < 0:
        raise ValueError(f"order: must be >= 0, got {order}")
    if m.shape[0] != P.shape[0]:
        raise ValueError(f"masses: need one per point ({P.shape[0]}), got {m.shape[0]}")
    n = order
    # Vandermonde per axis: V[i][j, a] = P[j, i]^a
    V = [np.vander(P[:, i], n + 1, increasing=True) for i in range(3)]
    J = np.einsum("j,ja,jb,jc->abc", m, V[0], V[1], V[2])
    return InertiaIntegrals(_zero_above(J, n))
