"""The field of the continuous uniform shell (no lumping): the reference the lumped capsule converges to.

Frame K, SI; the shell of :mod:`eptest_drake.capsule.shell` (radius R, height H, mass M, uniform areal density
σ over the side wall and both end caps).  The integral across one coordinate is done in closed form and the
remaining periodic angle integral adaptively with :func:`scipy.integrate.quad` (relative accuracy ~1e-14):

- side wall: the z integral, e.g. ∫dw/(d²+w²)^{3/2} = w/(d²√(d²+w²)), then quad over the azimuth φ;
- each cap: polar coordinates (s, ψ) about the foot of p on the cap plane, the radial integral from 0 to the
  rim S(ψ) in closed form, then quad over ψ.

Signs as :mod:`eptest_drake.capsule.lump_fields` (φ = −G∫σ dA/|u|, g = −∇φ, Γ = ∂g/∂p).
Source: textbook antiderivatives of (d² + w²)^(−1/2, −3/2, −5/2) times powers of w.
Tested in: tests/test_capsule.py::test_reference_on_axis_matches_closed_forms (ring and disk closed forms),
tests/test_capsule.py::test_reference_off_axis_matches_brute_force_dblquad,
tests/test_capsule.py::test_reference_gradient_is_derivative_of_reference_field.
"""

from __future__ import annotations

import math
import warnings

import numpy as np
from scipy import integrate

from eptest_drake.capsule.shell import shell_area
from eptest_drake.model.constants import G

__all__ = ["shell_field_reference", "shell_gradient_reference", "shell_potential_reference"]


def _quad_periodic(f, n_out):
    """∫_0^{2π} f(t) dt for a smooth periodic f returning (n_out,), component by component (scipy quad, GK21).

    The absolute tolerance is 1e-14 × 2π max|f| (sampled), so components that vanish by symmetry terminate;
    quadpack's (pessimistic) round-off warnings are silenced, but an error estimate above 1e-11 × 2π max|f|
    raises RuntimeError.
    """
    t = np.linspace(0.0, 2.0 * math.pi, 64, endpoint=False)
    scale = 2.0 * math.pi * max(float(np.max(np.abs(f(ti)))) for ti in t)
    out = np.empty(n_out)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", integrate.IntegrationWarning)
        for c in range(n_out):
            val, err = integrate.quad(lambda s: f(s)[c], 0.0, 2.0 * math.pi,
                                      epsabs=1e-14 * scale, epsrel=1e-14, limit=400)
            if not err <= 1e-11 * scale:
                raise RuntimeError(f"shell reference: quadrature did not converge (error estimate {err:.3g})")
            out[c] = val
    return out


def _check_interior(radius, height, p):
    rho = math.hypot(p[0], p[1])
    if not (rho < radius and abs(p[2]) < 0.5 * height):
        raise ValueError(f"shell reference: the field point {p.tolist()} must be strictly inside the shell "
                         f"(R = {radius} m, H = {height} m)")


def _wall_integrand(radius, height, p, what):
    """Integrand in φ of the wall integral after the closed-form z integral (dimensionless σ = G = 1).

    Source: textbook antiderivatives in w = z − p_z, e.g. ∫dw/(d²+w²)^{3/2} = w/(d²√(d²+w²)),
    ∫dw/(d²+w²)^{1/2} = asinh(w/d).
    Tested in: tests/test_capsule.py::test_reference_off_axis_matches_brute_force_dblquad,
    tests/test_capsule.py::test_reference_gradient_is_derivative_of_reference_field.
    """
    R = radius
    w1, w2 = -0.5 * height - p[2], 0.5 * height - p[2]

    def f(phi):
        dx, dy = R * math.cos(phi) - p[0], R * math.sin(phi) - p[1]
        d2 = dx * dx + dy * dy
        s1, s2 = math.sqrt(d2 + w1 * w1), math.sqrt(d2 + w2 * w2)
        if what == "potential":
            d = math.sqrt(d2)
            return np.array([-R * (math.asinh(w2 / d) - math.asinh(w1 / d))])
        I0 = (w2 / s2 - w1 / s1) / d2                     # ∫ dw / (d²+w²)^{3/2}
        I1 = 1.0 / s1 - 1.0 / s2                          # ∫ w dw / (d²+w²)^{3/2}
        if what == "accel":
            return R * np.array([dx * I0, dy * I0, I1])
        # gradient
        K0 = (w2 * (2 * w2 * w2 + 3 * d2) / s2 ** 3 - w1 * (2 * w1 * w1 + 3 * d2) / s1 ** 3) / (3 * d2 * d2)
        K1 = (1.0 / s1 ** 3 - 1.0 / s2 ** 3) / 3.0        # ∫ w dw / (d²+w²)^{5/2}
        K2 = (w2 ** 3 / s2 ** 3 - w1 ** 3 / s1 ** 3) / (3 * d2)   # ∫ w² dw / (d²+w²)^{5/2}
        T = np.empty((3, 3))
        T[0, 0] = 3 * dx * dx * K0 - I0
        T[1, 1] = 3 * dy * dy * K0 - I0
        T[0, 1] = T[1, 0] = 3 * dx * dy * K0
        T[0, 2] = T[2, 0] = 3 * dx * K1
        T[1, 2] = T[2, 1] = 3 * dy * K1
        T[2, 2] = 3 * K2 - I0
        return R * T.reshape(9)

    return f


def _cap_integrand(radius, zc, p, what):
    """Integrand in ψ of one end cap's integral in polar coordinates (s, ψ) about the foot of p on the cap
    plane, after the closed-form s integral from 0 to the rim S(ψ) (dimensionless σ = G = 1).

    The rim: S(ψ) = −b + √(R² − ρ² + b²), b = p·(cos ψ, sin ψ), the positive root of |p_⊥ + S e_ψ| = R.
    Source: textbook antiderivatives in s, e.g. ∫s ds/(s²+h²)^{3/2} = 1/|h| − 1/√(S²+h²).
    Tested in: tests/test_capsule.py::test_reference_on_axis_matches_closed_forms,
    tests/test_capsule.py::test_reference_off_axis_matches_brute_force_dblquad.
    """
    h = zc - p[2]
    ah = abs(h)
    rho2 = p[0] ** 2 + p[1] ** 2

    def f(psi):
        ex, ey = math.cos(psi), math.sin(psi)
        b = p[0] * ex + p[1] * ey
        S = -b + math.sqrt(radius * radius - rho2 + b * b)
        T2 = S * S + h * h
        T1 = math.sqrt(T2)
        if what == "potential":
            return np.array([-(T1 - ah)])
        A1 = 1.0 / ah - 1.0 / T1                          # ∫ s ds / (s²+h²)^{3/2}
        A2 = math.asinh(S / ah) - S / T1                  # ∫ s² ds / (s²+h²)^{3/2}
        if what == "accel":
            return np.array([ex * A2, ey * A2, h * A1])
        B1 = (1.0 / ah ** 3 - 1.0 / (T1 * T2)) / 3.0      # ∫ s ds / (s²+h²)^{5/2}
        B2 = S ** 3 / (3.0 * h * h * T1 * T2)             # ∫ s² ds / (s²+h²)^{5/2}
        B3 = -1.0 / T1 + h * h / (3.0 * T1 * T2) + 2.0 / (3.0 * ah)   # ∫ s³ ds / (s²+h²)^{5/2}
        T = np.empty((3, 3))
        T[0, 0] = 3 * ex * ex * B3 - A1
        T[1, 1] = 3 * ey * ey * B3 - A1
        T[0, 1] = T[1, 0] = 3 * ex * ey * B3
        T[0, 2] = T[2, 0] = 3 * ex * h * B2
        T[1, 2] = T[2, 1] = 3 * ey * h * B2
        T[2, 2] = 3 * h * h * B1 - A1
        return T.reshape(9)

    return f


def _shell_reference(radius, height, mass, p_K, what):
    radius, height, mass = float(radius), float(height), float(mass)
    p = np.asarray(p_K, dtype=float).reshape(3)
    _check_interior(radius, height, p)
    a_wall, a_cap = shell_area(radius, height)
    sigma = mass / (a_wall + 2.0 * a_cap)
    n_out = {"potential": 1, "accel": 3, "gradient": 9}[what]
    total = _quad_periodic(_wall_integrand(radius, height, p, what), n_out)
    for zc in (0.5 * height, -0.5 * height):
        total += _quad_periodic(_cap_integrand(radius, zc, p, what), n_out)
    return G * sigma * total


def shell_field_reference(radius: float, height: float, mass: float, p_K) -> np.ndarray:
    """Acceleration g(p) (3,) [m/s², in K] of the continuous uniform shell (R, H, M) at an interior point
    ``p_K`` (3,) [m, in K]; independent of any lumping.

    Side wall: the z integral in closed form, then adaptive quad over φ; each cap: polar coordinates about the
    foot of p on the cap plane, the radial integral in closed form, then adaptive quad over the polar angle.
    Relative accuracy ~1e-14.  Raises ValueError unless p is strictly inside the shell.

    Tested in: tests/test_capsule.py::test_reference_on_axis_matches_closed_forms,
    tests/test_capsule.py::test_reference_off_axis_matches_brute_force_dblquad.
    """
    return _shell_reference(radius, height, mass, p_K, "accel")


def shell_gradient_reference(radius: float, height: float, mass: float, p_K) -> np.ndarray:
    """Gravity-gradient tensor Γ_jk = ∂g_j/∂p_k (3, 3) [1/s², in K] of the continuous shell at interior ``p_K``
    (same method as :func:`shell_field_reference`).

    Tested in: tests/test_capsule.py::test_reference_gradient_is_derivative_of_reference_field.
    """
    return _shell_reference(radius, height, mass, p_K, "gradient").reshape(3, 3)


def shell_potential_reference(radius: float, height: float, mass: float, p_K) -> float:
    """Potential φ(p) = −G ∫ σ dA/|r − p| [m²/s²] of the continuous shell at interior ``p_K`` (3,) [m, in K].

    Tested in: tests/test_capsule.py::test_reference_on_axis_matches_closed_forms.
    """
    return float(_shell_reference(radius, height, mass, p_K, "potential")[0])
