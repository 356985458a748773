"""Newtonian potential, acceleration and gravity gradient of a set of lumps at a field point, and the distance
to the nearest lump.

Frame K, SI.  Sign conventions (for a field point p and lumps L_i, u_i = p_KL_K[i] − p):

- potential energy per unit mass  φ(p) = −G Σ m_i / |u_i|                              [m²/s²]
- gravitational acceleration      g(p) = −∇φ = G Σ m_i u_i / |u_i|³                   [m/s²]
- gravity-gradient tensor         Γ_jk(p) = ∂g_j/∂p_k = G Σ m_i (3 u_j u_k − δ_jk |u|²)/|u|⁵   [1/s²]

Source: Newton's law of gravitation (textbook); G from :mod:`eptest_drake.model.constants`.
Tested in: tests/test_capsule.py::test_lump_field_helpers_point_mass_closed_form_and_derivatives.
"""

from __future__ import annotations

import numpy as np

from eptest_drake.capsule.shell import Lumps
from eptest_drake.model.constants import G

__all__ = ["lump_potential", "lump_acceleration", "lump_gravity_gradient", "min_distance"]


def _rel(lumps: Lumps, p_K) -> tuple[np.ndarray, np.ndarray]:
    """u_i = L_i − p as a contiguous (3, N) array (so that sums over lumps run along the contiguous axis and
    numpy's pairwise summation keeps the rounding error ~ε log N), and the masses (N,)."""
    p = np.asarray(p_K, dtype=float).reshape(3, 1)
    u = np.ascontiguousarray(np.asarray(lumps.p_KL_K, dtype=float).T) - p
    return u, np.asarray(lumps.mass_kg, dtype=float)


def lump_potential(lumps: Lumps, p_K) -> float:
    """φ(p) = −G Σ m_i/|L_i − p| [m²/s²] at ``p_K`` (3,) [m, in K].

    Source: Newton's law of gravitation.
    Tested in: tests/test_capsule.py::test_lump_field_helpers_point_mass_closed_form_and_derivatives.
    """
    u, m = _rel(lumps, p_K)
    return float(-G * np.sum(m / np.sqrt(np.sum(u * u, axis=0))))


def lump_acceleration(lumps: Lumps, p_K) -> np.ndarray:
    """g(p) = G Σ m_i (L_i − p)/|L_i − p|³: (3,) [m/s², in K] at ``p_K`` (3,) [m, in K].

    Source: Newton's law of gravitation.
    Tested in: tests/test_capsule.py::test_lump_field_helpers_point_mass_closed_form_and_derivatives,
    tests/test_capsule.py::test_field_vanishes_at_centre_by_symmetry.
    """
    u, m = _rel(lumps, p_K)
    d2 = np.sum(u * u, axis=0)
    return G * np.sum(u * (m / (d2 * np.sqrt(d2))), axis=1)


def lump_gravity_gradient(lumps: Lumps, p_K) -> np.ndarray:
    """Γ_jk = ∂g_j/∂p_k = G Σ m_i (3 u_j u_k − δ_jk |u|²)/|u|⁵, u = L_i − p: (3, 3) [1/s², in K].

    Source: the gradient of Newton's law (textbook).
    Tested in: tests/test_capsule.py::test_lump_field_helpers_point_mass_closed_form_and_derivatives.
    """
    u, m = _rel(lumps, p_K)
    d2 = np.sum(u * u, axis=0)
    w5 = m / (d2 * d2 * np.sqrt(d2))
    T = np.empty((3, 3))
    for j in range(3):
        for k in range(j, 3):
            T[j, k] = T[k, j] = np.sum((3.0 * u[j] * u[k] - (d2 if j == k else 0.0)) * w5)
    return G * T


def min_distance(lumps: Lumps, p_K) -> float:
    """Smallest distance [m] from the point ``p_K`` (3,) [m, in K] to any lump.

    Tested in: tests/test_capsule.py::test_min_distance.
    """
    u, _ = _rel(lumps, p_K)
    return float(np.sqrt(np.min(np.sum(u * u, axis=0))))
