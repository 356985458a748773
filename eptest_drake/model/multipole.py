"""Capsule gravity on a finite body, order by order in the body's inertia integrals.

Derivation (the paper's "Gravitational Model", eqs. 2-5, derived here rather than transcribed: their text is
damaged).  The capsule's gravitational potential (positive convention, acceleration = ∇U) at a point x is

    U(x) = Σ_i G M_i / |x − R_i|.

The force on a body with origin at p and mass elements at p + ρ is F = ∫ ∇U(p + ρ) dm.  Taylor-expanding
about p with multi-indices α = (α_x, α_y, α_z), ρ^α = x^αx y^αy z^αz, α! = αx! αy! αz!:

    F_a = Σ_α ∂^α ∂_a U(p) J[α] / α!,                              J[α] = ∫ ρ^α dm,
    τ_a = ε_abc ∫ ρ_b ∂_c U(p + ρ) dm = ε_abc Σ_β ∂^β ∂_c U(p) J[β + e_b] / β!      (torque about p).

With the Taylor coefficients A[α] = ∂^α U(p) / α! these become

    F_a^(k) = Σ_{|α|=k}   (α_a + 1) A[α + e_a] J[α],
    τ_a^(k) = ε_abc Σ_{|β|=k−1} (β_c + 1) A[β + e_c] J[β + e_b],

where "order k" is the order of the inertia integrals involved (0 monopole, 1 dipole, 2 quadrupole,
3 octupole, 4 hexadecapole; the paper's potential order is k + 1).  The order-k force needs the potential
derivatives of order k + 1, the order-k torque those of order k.

The coefficients of 1/|x| obey (Cartesian Taylor recurrence, e.g. Duan & Krasny 2001, checked in the tests
against finite differences and closed forms)

    k |x|² a[α] + (2k − 1) Σ_i x_i a[α − e_i] + (k − 1) Σ_i a[α − 2 e_i] = 0,   k = |α|,  a[0] = 1/|x|,

so the coefficients of U at p follow from x = p − R_i for every lump, summed with weights G M_i: O(N) once
per location (:func:`potential_derivatives`).  Force and torque at any body orientation are then O(1)
contractions (:func:`wrench_by_order`).  The series converges when the body lies inside the largest sphere
about p that contains no source: max |ρ| < min_i |p − R_i| (:func:`check_convergence`).

References kept for tests and the benchmark:
:func:`wrench_per_element` (the paper's approach: every lump re-expressed in the rotating body frame and
expanded per element, O(N) per orientation) and :func:`wrench_brute_force` (direct sum over body quadrature
nodes × lumps, no expansion at all).

Source: the paper's "Analysis of Higher-order Mass Moments" ("Overview" and "Gravitational Model": the
capsule as lumped masses, the body's potential expanded in its increasing-order inertia integrals); the
multivariate Taylor series and Newton's law are textbook.
Tested in: tests/test_multipole.py::test_series_converges_to_brute_force_and_torque_is_sum_of_element_torques,
tests/test_multipole.py::test_truncation_residual_falls_like_size_to_the_m_plus_1.
"""

import functools
from dataclasses import dataclass
from math import factorial

import numpy as np

from eptest_drake.model.constants import G
from eptest_drake.model.inertia import InertiaIntegrals, full_index_counts, multi_indices, rotate_tensor, to_tensor

__all__ = [
    "inv_r_taylor", "PotentialDerivatives", "potential_derivatives", "wrench_by_order",
    "wrench_tensor_method", "rotated_integrals_batch", "wrench_per_element", "wrench_brute_force",
    "check_convergence", "rotations_about_x",
]

_LEVI = np.zeros((3, 3, 3))
_LEVI[0, 1, 2] = _LEVI[1, 2, 0] = _LEVI[2, 0, 1] = 1.0
_LEVI[0, 2, 1] = _LEVI[2, 1, 0] = _LEVI[1, 0, 2] = -1.0


def inv_r_taylor(x, order: int) -> np.ndarray:
    """Taylor coefficients a[α] = ∂^α (1/|x|) / α! for all |α| ≤ order.

    ``x``: (N, 3) [m] (no row may be zero).  Returns (N, n+1, n+1, n+1) with zeros above the order
    [m^(−1−|α|)].  Recurrence: k |x|² a[α] + (2k − 1) Σ_i x_i a[α − e_i] + (k − 1) Σ_i a[α − 2 e_i] = 0.

    Source: the Cartesian Taylor recurrence of 1/|x| (Duan & Krasny, J. Comput. Chem. 22 (2001) 184).
    Tested in: tests/test_multipole.py::test_inv_r_taylor_matches_closed_forms,
    tests/test_multipole.py::test_inv_r_taylor_matches_finite_differences_at_order_4,
    tests/test_multipole.py::test_harmonic_laplace_identity_every_order.
    """
    x = np.asarray(x, dtype=float).reshape(-1, 3)
    n = int(order)
    if n < 0:
        raise ValueError(f"order: must be >= 0, got {order}")
    r2 = np.einsum("ij,ij->i", x, x)
    if np.any(r2 == 0.0):
        raise ValueError("x: the expansion point coincides with a source")
    a = np.zeros((x.shape[0], n + 1, n + 1, n + 1))
    a[:, 0, 0, 0] = 1.0 / np.sqrt(r2)
    for k in range(1, n + 1):
        for alpha in multi_indices(k):
            acc = np.zeros(x.shape[0])
            for i in range(3):
                if alpha[i] >= 1:
                    b = list(alpha)
                    b[i] -= 1
                    acc += (2 * k - 1) * x[:, i] * a[:, b[0], b[1], b[2]]
                if alpha[i] >= 2:
                    b = list(alpha)
                    b[i] -= 2
                    acc += (k - 1) * a[:, b[0], b[1], b[2]]
            a[:, alpha[0], alpha[1], alpha[2]] = -acc / (k * r2)
    return a


@dataclass(frozen=True)
class PotentialDerivatives:
    """Taylor coefficients of the capsule potential about one point p, in one frame F.

    ``A``: (n+1, n+1, n+1), A[α] = ∂^α U(p) / α! [m^(2−|α|) s^-2]; ``order`` n is the highest derivative
    held.  ``p_F``: the expansion point [m] (informational).
    """
    A: np.ndarray
    p_F: np.ndarray

    @property
    def order(self) -> int:
        return self.A.shape[0] - 1

    def tensor(self, k: int) -> np.ndarray:
        """The k-th derivative tensor T_k = ∂^k U(p) = α! A[α] on every full index, shape (3,)*k [m^(2−k) s^-2].

        Tested in: tests/test_multipole.py::test_potential_derivative_tensor_matches_finite_differences.
        """
        if not 0 <= k <= self.order:
            raise ValueError(f"k: must be in 0..{self.order}, got {k}")
        c = full_index_counts(k)
        fact = np.prod(np.vectorize(factorial)(c), axis=1).astype(float)
        return (self.A[c[:, 0], c[:, 1], c[:, 2]] * fact).reshape((3,) * k)

    @property
    def acceleration(self) -> np.ndarray:
        """∇U(p), the monopole acceleration of a point at p [m/s²], shape (3,)."""
        return np.array([self.A[1, 0, 0], self.A[0, 1, 0], self.A[0, 0, 1]])

    def rotated_to(self, R_GF) -> "PotentialDerivatives":
        """The same coefficients expressed in frame G, given R_GF (the derivative tensors rotate on every
        index).  Exact; O(3^n) — used by tests and the Drake system, not by the spin-harmonic fast path.

        Tested in: tests/test_multipole.py::test_rotated_coefficients_give_the_same_wrench.
        """

        R = np.asarray(R_GF, dtype=float)
        n = self.order
        A = np.zeros_like(self.A)
        for k in range(n + 1):
            Tk = rotate_tensor(self.tensor(k), R)
            for (p, q, r) in multi_indices(k):
                v = Tk[(0,) * p + (1,) * q + (2,) * r] if k else Tk
                A[p, q, r] = v / (factorial(p) * factorial(q) * factorial(r))
        return PotentialDerivatives(A, R @ np.asarray(self.p_F))


def potential_derivatives(p_FL_F, mass_kg, p_FB_F, order: int, chunk: int = 4096) -> PotentialDerivatives:
    """Sum over lumps of the potential's Taylor coefficients at the point p_FB_F.

    ``p_FL_F``: (N, 3) lump positions in frame F [m]; ``mass_kg``: (N,) [kg]; ``p_FB_F``: (3,) expansion
    point [m]; ``order``: highest derivative order (the order-k force needs k + 1).  O(N · order³).
    A[α] = Σ_i G M_i a[α](p − R_i), a from :func:`inv_r_taylor`.

    Source: Newton's law summed over the lumps (the paper's "Overview": the capsule as lumped masses).
    Tested in: tests/test_multipole.py::test_potential_derivative_tensor_matches_finite_differences.
    """
    L = np.asarray(p_FL_F, dtype=float).reshape(-1, 3)
    m = np.asarray(mass_kg, dtype=float).reshape(-1)
    p = np.asarray(p_FB_F, dtype=float).reshape(3)
    A = np.zeros((order + 1,) * 3)
    for s in range(0, L.shape[0], chunk):
        a = inv_r_taylor(p - L[s:s + chunk], order)
        A += np.tensordot(G * m[s:s + chunk], a, axes=(0, 0))
    return PotentialDerivatives(A, p)


@functools.cache
def _contraction_tables(k: int, n_A: int):
    """Index tables for the order-k force and torque contractions (see module docstring), as tuples (the
    result is cached, so it must not be mutable)."""
    f_rows = []  # (a, alpha, alpha+e_a, factor)
    for alpha in multi_indices(k):
        for a in range(3):
            up = list(alpha)
            up[a] += 1
            f_rows.append((a, alpha, tuple(up), alpha[a] + 1))
    t_rows = []  # (a, beta+e_b, beta+e_c, factor*levi)
    if k >= 1:
        for beta in multi_indices(k - 1):
            for a in range(3):
                for b in range(3):
                    for c in range(3):
                        e = _LEVI[a, b, c]
                        if e == 0:
                            continue
                        jb = list(beta)
                        jb[b] += 1
                        ac = list(beta)
                        ac[c] += 1
                        t_rows.append((a, tuple(jb), tuple(ac), e * (beta[c] + 1)))
    return tuple(f_rows), tuple(t_rows)


def _ravel(idx, n):
    idx = np.asarray(idx)
    return (idx[:, 0] * (n + 1) + idx[:, 1]) * (n + 1) + idx[:, 2]


def wrench_by_order(T: PotentialDerivatives, J: np.ndarray, max_order: int):
    """Force and torque on the body, order by order, from coefficients and integrals in the same frame.

    ``T``: potential coefficients of order ≥ max_order + 1 about the body origin, frame F.
    ``J``: (n+1,)^3 inertia integrals in F, or a batch (B,)+(n+1,)^3 (one per orientation), n ≥ max_order.
    Returns ``(force, torque)``, each (B, max_order+1, 3) (or (max_order+1, 3) unbatched) in F:
    force [N] and torque about the body origin [N m] contributed by each order k = 0 … max_order:
    F_a^(k) = Σ_{|α|=k} (α_a + 1) A[α + e_a] J[α],  τ_a^(k) = ε_abc Σ_{|β|=k−1} (β_c + 1) A[β + e_c] J[β + e_b].

    Source: the Taylor expansion of the module docstring (the paper's "Gravitational Model", derived).
    Tested in: tests/test_multipole.py::test_point_mass_force_is_exact_newton,
    tests/test_multipole.py::test_newtons_third_law_body_on_capsule.
    """
    if T.order < max_order + 1:
        raise ValueError(f"max_order: potential derivatives of order {max_order + 1} needed, have {T.order}")
    J = np.asarray(J, dtype=float)
    single = J.ndim == 3
    Jb = J[None] if single else J
    nJ = Jb.shape[1] - 1
    if nJ < max_order:
        raise ValueError(f"max_order: inertia integrals up to order {max_order} needed, have {nJ}")
    nA = T.order
    Jflat = Jb.reshape(Jb.shape[0], -1)
    Aflat = T.A.reshape(-1)
    B = Jb.shape[0]
    force = np.zeros((B, max_order + 1, 3))
    torque = np.zeros((B, max_order + 1, 3))
    for k in range(max_order + 1):
        f_rows, t_rows = _contraction_tables(k, nA)
        a_idx = np.array([r[0] for r in f_rows])
        jv = Jflat[:, _ravel([r[1] for r in f_rows], nJ)]
        av = Aflat[_ravel([r[2] for r in f_rows], nA)] * np.array([r[3] for r in f_rows], dtype=float)
        np.add.at(force[:, k, :], (slice(None), a_idx), jv * av)
        if t_rows:
            a_idx = np.array([r[0] for r in t_rows])
            jv = Jflat[:, _ravel([r[1] for r in t_rows], nJ)]
            av = Aflat[_ravel([r[2] for r in t_rows], nA)] * np.array([r[3] for r in t_rows], dtype=float)
            np.add.at(torque[:, k, :], (slice(None), a_idx), jv * av)
    if single:
        return force[0], torque[0]
    return force, torque


def rotated_integrals_batch(J_B: InertiaIntegrals, R_FB) -> np.ndarray:
    """The body's integrals expressed in F for a batch of orientations R_FB (B, 3, 3): (B, n+1, n+1, n+1).

    Each order k is the symmetric tensor M_{i1..ik} = ∫ρ_i1…ρ_ik dm rotated on every index.
    Source: textbook (tensor transformation).
    Tested in: tests/test_multipole.py::test_tensor_method_equals_per_element.
    """

    R = np.asarray(R_FB, dtype=float).reshape(-1, 3, 3)
    n = J_B.order
    out = np.zeros((R.shape[0], n + 1, n + 1, n + 1))
    for k in range(n + 1):
        if k == 0:
            out[:, 0, 0, 0] = J_B.J[0, 0, 0]
            continue
        Mk = rotate_tensor(to_tensor(J_B.J, k), R)  # (B,)+(3,)*k
        flat = Mk.reshape(R.shape[0], -1)
        for (p, q, r) in multi_indices(k):
            full = np.ravel_multi_index((0,) * p + (1,) * q + (2,) * r, (3,) * k)
            out[:, p, q, r] = flat[:, full]
    return out


def wrench_tensor_method(T_K: PotentialDerivatives, J_B: InertiaIntegrals, R_KB, max_order: int):
    """Fast path: body-frame force/torque per order for many orientations.

    ``T_K``: coefficients at the body origin in K (order ≥ max_order+1); ``J_B``: integrals in B;
    ``R_KB``: (B, 3, 3).  Returns (force_B, torque_B), each (B, max_order+1, 3) [N], [N m], in B.

    Tested in: tests/test_multipole.py::test_tensor_method_equals_per_element,
    tests/test_gravity.py::test_series_matches_brute_force_quadrature.
    """
    R = np.asarray(R_KB, dtype=float).reshape(-1, 3, 3)
    J_K = rotated_integrals_batch(J_B.truncated(max_order), R)
    f_K, t_K = wrench_by_order(T_K, J_K, max_order)
    # v_B = R_KB^T v_K
    return np.einsum("bji,bkj->bki", R, f_K), np.einsum("bji,bkj->bki", R, t_K)


def wrench_per_element(p_KL_K, mass_kg, p_KB_K, J_B: InertiaIntegrals, R_KB, max_order: int):
    """Reference: the paper's per-element evaluation.  For each orientation every lump is re-expressed in
    the body frame (direction cosines l, m, n and distance R of the paper's eq. 6) and its expansion
    contracted with the body-frame integrals; O(N) work per orientation.  Same signature/returns as
    :func:`wrench_tensor_method`.

    Source: the paper's "Gravitational Model" and "Minimizing the higher-order effects" (eq. 6).
    Tested in: tests/test_multipole.py::test_tensor_method_equals_per_element.
    """
    L = np.asarray(p_KL_K, dtype=float).reshape(-1, 3) - np.asarray(p_KB_K, dtype=float)
    R = np.asarray(R_KB, dtype=float).reshape(-1, 3, 3)
    forces, torques = [], []
    JB = J_B.truncated(max_order).J
    for Rb in R:
        T_B = potential_derivatives(L @ Rb, mass_kg, np.zeros(3), max_order + 1)  # rows: R^T (R_i - p)
        f, t = wrench_by_order(T_B, JB, max_order)
        forces.append(f)
        torques.append(t)
    return np.array(forces), np.array(torques)


def wrench_brute_force(p_KL_K, mass_kg, p_KB_K, points_B, weights_kg, R_KB, chunk: int = 2_000_000):
    """Reference: direct pairwise Newtonian sum over body quadrature nodes × capsule lumps (no expansion).

    ``points_B``: (Nb, 3) body nodes from Bo in B [m]; ``weights_kg``: (Nb,) node masses.
    Returns (force_B, torque_B), each (B, 3) [N], [N m] about Bo, in B — the *total* (all orders).

    Source: Newton's law (the paper's "Overview", first approach: the double sum over both bodies' elements).
    Tested in: tests/test_multipole.py::test_series_converges_to_brute_force_and_torque_is_sum_of_element_torques,
    tests/test_gravity.py::test_differential_pair_P1_against_brute_force_quadrature.
    """
    L = np.asarray(p_KL_K, dtype=float).reshape(-1, 3)
    m = np.asarray(mass_kg, dtype=float).reshape(-1)
    p = np.asarray(p_KB_K, dtype=float).reshape(3)
    P = np.asarray(points_B, dtype=float).reshape(-1, 3)
    w = np.asarray(weights_kg, dtype=float).reshape(-1)
    R = np.asarray(R_KB, dtype=float).reshape(-1, 3, 3)
    per = max(1, chunk // max(1, L.shape[0]))
    F = np.zeros((R.shape[0], 3))
    Tq = np.zeros((R.shape[0], 3))
    for b, Rb in enumerate(R):
        rho_K = P @ Rb.T
        for s in range(0, P.shape[0], per):
            x = p + rho_K[s:s + per]                    # (nb, 3) node positions in K
            d = L[None, :, :] - x[:, None, :]           # (nb, N, 3) node -> lump
            r2 = np.einsum("bnj,bnj->bn", d, d)
            f = G * w[s:s + per, None] * np.einsum("bn,bnj->bj", m / (r2 * np.sqrt(r2)), d)
            F[b] += f.sum(axis=0)
            Tq[b] += np.cross(rho_K[s:s + per], f).sum(axis=0)
        F[b] = Rb.T @ F[b]
        Tq[b] = Rb.T @ Tq[b]
    return F, Tq


def check_convergence(p_KL_K, p_KB_K, body_radius_m: float, field: str = "gravity.p_KB_K_m") -> float:
    """Raise ValueError naming ``field`` unless the series converges: the body's bounding radius about its
    origin must be smaller than the distance from the origin to the nearest lump.  Returns that ratio
    (radius / distance; the series' terms fall roughly like its powers).

    Source: the convergence of the Taylor series of 1/|R − ρ| for |ρ| < |R| (textbook).
    Tested in: tests/test_multipole.py::test_convergence_check_names_the_field.
    """
    d = np.linalg.norm(np.asarray(p_KL_K, dtype=float).reshape(-1, 3) - np.asarray(p_KB_K, dtype=float),
                       axis=1).min()
    ratio = body_radius_m / d
    if ratio >= 1.0:
        raise ValueError(f"{field}: the multipole series cannot converge here: the body's bounding radius "
                         f"{body_radius_m:.4g} m reaches the nearest source at {d:.4g} m")
    return float(ratio)


def rotations_about_x(phi, R_KB0=None) -> np.ndarray:
    """R_KB(φ) = R_KB0 · Rx(φ) for spin angles ``phi`` (n,) [rad]: (n, 3, 3).  Body x stays the spin axis.

    Rx(φ) = [[1, 0, 0], [0, cos φ, −sin φ], [0, sin φ, cos φ]], built from ``numpy.cos``/``numpy.sin`` directly.
    ``scipy.spatial.transform.Rotation.from_euler("x", φ).as_matrix()`` gives the same matrices to 2.2e-16 but
    through a quaternion, so about a quarter of the entries differ in the last bit; downstream quantities that
    are differences of nearly cancelling terms then move by more than rounding (the density-gradient tolerance
    of the requirements by 4e-7 relative), so the direct form is kept.  The paper's "Minimizing the
    higher-order effects" (eq. 6) gives the same direction cosines.
    Tested in: tests/test_multipole.py::test_rotations_about_x_match_scipy_rotation.
    """
    phi = np.asarray(phi, dtype=float).reshape(-1)
    c, s = np.cos(phi), np.sin(phi)
    R = np.zeros((phi.size, 3, 3))
    R[:, 0, 0] = 1.0
    R[:, 1, 1] = c
    R[:, 1, 2] = -s
    R[:, 2, 1] = s
    R[:, 2, 2] = c
    if R_KB0 is not None:
        R = np.asarray(R_KB0, dtype=float) @ R
    return R
