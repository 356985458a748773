"""The spin-frequency (P1) acceleration of a spinning proof mass as a linear function of the capsule potential's
Taylor coefficients, and its evaluation at many points at once.

Frames: K the capsule; B the proof mass, spinning about Bx with R_KB(φ) = R_KB0 · Rx(φ) (R_KB0 = I: the spin axis
along Kx, as in :mod:`eptest_drake.engines.gravity`).  Accelerations in g (g_n = 9.80665 m/s²).

The body-frame force of order k, F_B^(k)(φ), is linear in the coefficients A[α] (|α| ≤ K + 1) at the body
origin (:func:`eptest_drake.model.multipole.wrench_tensor_method`), and so is its complex P1 coefficient on the
sensitive axis y, C₁ with a_y(φ) = Re Σ_h C_h e^{ihφ} (:func:`eptest_drake.model.harmonics.harmonic_coefficients`):

    C₁^(k)(p) = Σ_α W[α, k] A[α](p),

W computed once per body by applying the tensor method to each unit coefficient array.  |C₁| is the P1
amplitude the gravity command reports (``P1_accel_g``); the differential of the A/B pair is
|Σ_k (C₁,A^(k) − C₁,B^(k))|, the total of :func:`eptest_drake.engines.gravity.differential_P1`.  The EP fit of a fall
reads −Im C₁ (the part along the EP template −g sin φ at release phase 0) and Re C₁ in quadrature.

Source: the paper's "Minimizing the higher-order effects" (the P1 harmonic of the ordered forces), linearity of
the multipole contraction (:mod:`eptest_drake.model.multipole`).
Tested in: tests/test_interior_map.py::test_p1_weights_reproduce_the_gravity_command_at_the_assumed_location.
"""

from __future__ import annotations

import numpy as np

from eptest_drake.model.constants import STANDARD_GRAVITY
from eptest_drake.model.field_kernel import coefficient_columns, coefficients_at
from eptest_drake.model.harmonics import harmonic_coefficients, spin_angles
from eptest_drake.model.inertia import InertiaIntegrals
from eptest_drake.model.multipole import PotentialDerivatives, rotated_integrals_batch, rotations_about_x, wrench_by_order

__all__ = ["p1_weights", "flat_coefficients", "p1_at", "p1_from_coefficients", "rotate_coefficients"]


def p1_weights(J_B: InertiaIntegrals, max_order: int, n_angles: int, R_KB0=None) -> np.ndarray:
    """W (n_c, K+1) complex [g per unit coefficient]: C₁ of the body-frame y acceleration of order k from the
    flattened coefficients (:func:`flat_coefficients`, n_c = number of |α| ≤ K + 1) — see the module docstring.
    ``J_B``: the body's integrals (to ≥ K = ``max_order``) about Bo in B; ``n_angles``: spin samples (exact for
    n_angles ≥ 2 (K + 2)); ``R_KB0``: the spin axis' attitude (default I).

    Tested in: tests/test_interior_map.py::test_p1_weights_reproduce_the_gravity_command_at_the_assumed_location.
    """
    K = int(max_order)
    R = rotations_about_x(spin_angles(n_angles), R_KB0)
    J_K = rotated_integrals_batch(J_B.truncated(K), R)
    cols, _ = coefficient_columns(K + 1)
    W = np.zeros((cols.shape[0], K + 1), dtype=complex)
    for j, a in enumerate(cols.tolist()):
        if sum(a) == 0:
            continue                                  # the potential itself exerts no force
        A = np.zeros((K + 2,) * 3)
        A[tuple(a)] = 1.0
        f_K, _ = wrench_by_order(PotentialDerivatives(A, np.zeros(3)), J_K, K)
        f_B = np.einsum("bji,bkj->bki", R, f_K)       # v_B = R_KBᵀ v_K
        W[j] = harmonic_coefficients(f_B[:, :, 1], 2)[1] / J_B.mass / STANDARD_GRAVITY
    return W


def flat_coefficients(A: np.ndarray, order: int) -> np.ndarray:
    """(P, n_c) coefficients A[α], |α| ≤ ``order``, from dense (P, n+1, n+1, n+1) arrays (n ≥ order)."""
    cols, _ = coefficient_columns(order)
    return A[:, cols[:, 0], cols[:, 1], cols[:, 2]]


def rotate_coefficients(A: np.ndarray, R_GF) -> np.ndarray:
    """The coefficients (P, n+1, n+1, n+1) expressed in frame G for rotations R_GF (P, 3, 3), point by point
    (:meth:`eptest_drake.model.multipole.PotentialDerivatives.rotated_to`)."""
    R = np.asarray(R_GF, dtype=float).reshape(-1, 3, 3)
    return np.array([PotentialDerivatives(a, np.zeros(3)).rotated_to(r).A for a, r in zip(A, R)])


def p1_at(p_KL_K, mass_kg, points_K, weights: dict, max_order: int, R_WK=None, nearest_m=None) -> dict:
    """C₁ per body and per order at every point: ``{name: (P, K+1) complex}`` [g] for ``weights`` {name: W}.

    ``points_K`` (P, 3) [m]; ``R_WK`` (P, 3, 3): when given, the coefficients are first expressed in the frame
    W the spinning body keeps (a rotating capsule), so each W must be built with R_KB0 = I in that frame.
    ``nearest_m`` (P,): the points' distances to the nearest lump, when known.
    """
    A = coefficients_at(p_KL_K, mass_kg, points_K, max_order + 1, nearest_m=nearest_m)
    if R_WK is not None:
        A = rotate_coefficients(A, R_WK)
    return p1_from_coefficients(A, weights, max_order)


def p1_from_coefficients(A: np.ndarray, weights: dict, max_order: int) -> dict:
    """C₁ per body and order ``{name: (P, K+1) complex}`` [g] from dense coefficients (P, n+1, n+1, n+1)."""
    F = flat_coefficients(A, max_order + 1)
    return {name: F @ W for name, W in weights.items()}
