"""Spherical multipole moments q_lm of a body and Q_lm of a source, from the Cartesian inertia integrals.

Normalisation (the one of Jackson's Classical Electrodynamics, eq. 4.3, with mass for charge; the convention of
the Eöt-Wash group's multipole codes): orthonormal complex spherical harmonics Y_lm with the Condon-Shortley
phase, ∫ |Y_lm|² dΩ = 1, and

- inner moments of a body about its origin: q_lm = ∫ r^l Y*_lm(θ, φ) dm  [kg m^l];
- outer moments of a source about an origin inside which it has no mass: Q_lm = ∫ r^-(l+1) Y*_lm(θ, φ) dm
  [kg m^-(l+1)];

so that the potential U = G ∫ dm/|x − x'| (positive, U = G M / r of a point mass) is, outside the body,
U = G Σ_lm 4π/(2l+1) q_lm Y_lm / r^(l+1), and inside the source U = G Σ_lm 4π/(2l+1) Q_lm r^l Y_lm.  For
m < 0, q_l,−m = (−1)^m q*_lm.  θ is measured from the frame's z axis, φ from x towards y.

r^l Y_lm(θ, φ) is a homogeneous polynomial of degree l in (x, y, z) (a regular solid harmonic): the q_lm are
exact linear combinations of the order-l inertia integrals J[p, q, r] = ∫ x^p y^q z^r dm, e.g.
q_00 = M/√(4π), q_10 = √(3/4π) J_001, q_11 = −√(3/8π) (J_100 − i J_010),
q_20 = √(5/16π) (2 J_002 − J_200 − J_020), q_22 = √(15/32π) (J_200 − J_020 − 2i J_110).
"""

from __future__ import annotations

import functools
from math import comb, factorial, pi, sqrt

import numpy as np
from numpy.polynomial import legendre

__all__ = ["solid_harmonic_coefficients", "inner_moments", "outer_moments", "moments_table", "NORMALISATION"]

#: The normalisation, as quoted in the outputs.
NORMALISATION = ("q_lm = integral of r^l conj(Y_lm) dm (inner, kg m^l); Q_lm = integral of r^-(l+1) conj(Y_lm) "
                 "dm (outer, kg m^-(l+1)); Y_lm orthonormal with the Condon-Shortley phase (Jackson eq. 4.3); "
                 "U = G sum 4 pi/(2l+1) q_lm Y_lm / r^(l+1) outside the body")


@functools.cache
def solid_harmonic_coefficients(l: int, m: int) -> dict:
    """r^l Y_lm(θ, φ) as a polynomial: ``{(p, q, r): complex coefficient of x^p y^q z^r}`` (p + q + r = l).

    For m ≥ 0: r^l Y_lm = (−1)^m N_lm (x + iy)^m Σ_k a_k z^(l−m−2k) (x² + y² + z²)^k, where Σ_k a_k t^(l−m−2k)
    is the m-th derivative of the Legendre polynomial P_l(t) and N_lm = √((2l+1)/(4π) (l−m)!/(l+m)!);
    for m < 0, Y_l,−|m| = (−1)^|m| Y*_l|m|.

    Source: the associated Legendre functions with the Condon-Shortley phase, P_l^m(t) = (−1)^m (1−t²)^(m/2)
    d^m P_l/dt^m (Jackson eqs. 3.49, 3.53).
    Tested in: tests/test_spherical_multipoles.py::test_solid_harmonics_are_the_spherical_harmonics_times_r_to_the_l
    """
    if m < 0:
        return {k: (-1) ** (-m) * np.conj(v) for k, v in solid_harmonic_coefficients(l, -m).items()}
    if m > l:
        raise ValueError(f"m: must satisfy |m| <= l, got l={l}, m={m}")
    d = legendre.leg2poly(legendre.legder([0] * l + [1], m) if m else [0] * l + [1])   # d^m P_l / dt^m, power basis
    norm = (-1) ** m * sqrt((2 * l + 1) / (4 * pi) * factorial(l - m) / factorial(l + m))
    out: dict = {}
    for j, a in enumerate(d):                      # a t^j, j = l − m − 2k
        if a == 0 or (l - m - j) % 2:
            continue
        k = (l - m - j) // 2
        for k1 in range(k + 1):                    # (x² + y² + z²)^k = Σ k!/(k1! k2! k3!) x^2k1 y^2k2 z^2k3
            for k2 in range(k - k1 + 1):
                k3 = k - k1 - k2
                c = factorial(k) / (factorial(k1) * factorial(k2) * factorial(k3))
                for s in range(m + 1):             # (x + iy)^m = Σ C(m, s) x^(m−s) (iy)^s
                    key = (2 * k1 + m - s, 2 * k2 + s, 2 * k3 + j)
                    out[key] = out.get(key, 0j) + norm * a * c * comb(m, s) * (1j) ** s
    return {k: complex(v) for k, v in out.items() if abs(v) > 0}


def inner_moments(J: np.ndarray, l_max: int) -> dict:
    """Inner moments q_lm [kg m^l] (the module's normalisation) of a body from its inertia integrals ``J``
    (shape (n+1, n+1, n+1), J[p,q,r] = ∫ x^p y^q z^r dm about its origin, n ≥ ``l_max``): ``{(l, m): complex}``
    for 0 ≤ l ≤ ``l_max``, −l ≤ m ≤ l.  Exact: q_lm = Σ conj(c_pqr) J[p,q,r] with c the coefficients of
    :func:`solid_harmonic_coefficients`.

    Source: the definition q_lm = ∫ r^l Y*_lm dm (Jackson eq. 4.3) with r^l Y_lm a polynomial.
    Tested in: tests/test_spherical_multipoles.py::test_inner_moments_match_the_closed_forms_of_the_cartesian_integrals
    """
    J = np.asarray(J, dtype=float)
    if J.shape[0] <= l_max:
        raise ValueError(f"l_max: the inertia integrals go to order {J.shape[0] - 1}, got l_max={l_max}")
    return {(l, m): complex(sum(np.conj(c) * J[p, q, r] for (p, q, r), c in solid_harmonic_coefficients(l, m).items()))
            for l in range(l_max + 1) for m in range(-l, l + 1)}


def outer_moments(p_m: np.ndarray, mass_kg: np.ndarray, l_max: int) -> dict:
    """Outer moments Q_lm [kg m^-(l+1)] about the origin of point masses ``mass_kg`` (N,) at ``p_m`` (N, 3) [m]
    (none at the origin): Q_lm = Σ_i M_i r_i^-(2l+1) conj(r_i^l Y_lm(θ_i, φ_i)); ``{(l, m): complex}``.

    Source: the definition Q_lm = ∫ r^-(l+1) Y*_lm dm (Jackson eq. 4.3, the interior expansion).
    Tested in: tests/test_spherical_multipoles.py::test_outer_moments_give_the_capsule_potential_inside
    """
    p = np.asarray(p_m, dtype=float).reshape(-1, 3)
    M = np.asarray(mass_kg, dtype=float).reshape(-1)
    r2 = np.einsum("ij,ij->i", p, p)
    if np.any(r2 == 0):
        raise ValueError("p_m: a point mass at the origin has no outer moments")
    out = {}
    for l in range(l_max + 1):
        w = M * r2 ** (-(2 * l + 1) / 2)
        for m in range(-l, l + 1):
            R = sum(c * p[:, 0] ** a * p[:, 1] ** b * p[:, 2] ** e
                    for (a, b, e), c in solid_harmonic_coefficients(l, m).items())
            out[(l, m)] = complex(np.sum(w * np.conj(R)))
    return out


def moments_table(moments: dict) -> list:
    """``{(l, m): complex}`` as JSON-able rows ``[{"l", "m", "re", "im", "abs"}]``, m ≥ 0 only (q_l,−m =
    (−1)^m q*_lm)."""
    return [{"l": l, "m": m, "re": float(v.real), "im": float(v.imag), "abs": float(abs(v))}
            for (l, m), v in sorted(moments.items()) if m >= 0]
