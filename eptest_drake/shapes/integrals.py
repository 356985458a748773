"""Closed-form inertia integrals of uniform proof-mass shapes, every order up to n, and their volumes.

Frame and units (SI): every body is expressed in its own body frame B with the origin Bo at the body's
geometric centre and the symmetry (spin) axis along Bx.  Lengths in m, masses in kg, densities in kg/m³;
J[p,q,r] = ∫ x^p y^q z^r dm in kg·m^(p+q+r) (see :mod:`eptest_drake.model.inertia`).

Shapes (all uniform and centred on Bo; dimension keywords in :mod:`eptest_drake.shapes.arguments`):

- ``solid_cylinder``: radius R, length L along x, x ∈ [−L/2, L/2];
- ``hollow_cylinder``: outer radius R, inner radius R_in, length L along x;
- ``dumbbell``: two coaxial end cylinders (radius R_e, length L_e each) whose inner faces are at x = ±L_rod/2,
  joined by a coaxial rod (radius r_rod ≤ R_e, length L_rod) on x ∈ [−L_rod/2, L_rod/2]; total length
  2 L_e + L_rod;
- ``box``: full edges (a, b, c) along (x, y, z);
- ``sphere``: radius R.

Closed forms (exact, every order up to n; all odd-in-any-coordinate integrals vanish):

- 1-D:  ∫_{−h}^{h} x^p dx = 2 h^(p+1)/(p+1) for even p;
- disc/annulus:  ∫ y^q z^r dA = 2 B((q+1)/2, (r+1)/2) (R^(k+2) − R_in^(k+2))/(k+2), k = q + r, q and r even,
  with 2 B((q+1)/2, (r+1)/2) = ∫_0^{2π} cos^q θ sin^r θ dθ = 2π (q−1)!!(r−1)!!/(q+r)!!;
- ball:  ∫ x^p y^q z^r dV = 2 Γ((p+1)/2) Γ((q+1)/2) Γ((r+1)/2)/Γ((k+3)/2) · R^(k+3)/(k+3), all even,
  = 4π (p−1)!!(q−1)!!(r−1)!!/(k+1)!! · R^(k+3)/(k+3).

Source: textbook closed forms (polynomial moments of a segment, an annulus and a ball; Euler's Beta integral for
the angular factor).  The paper ("Analysis of Higher-order Mass Moments") uses the integrals, not these forms.
Tested in: tests/test_shapes.py::test_closed_form_matches_quadrature_to_order_6 (every shape against an
independent Gauss quadrature), tests/test_shapes.py::test_solid_cylinder_textbook and its siblings.
"""

from __future__ import annotations

import math
from functools import cache

import numpy as np

from eptest_drake.model.inertia import InertiaIntegrals
from eptest_drake.shapes.arguments import check_dims, check_order, check_positive, total_order_grid

__all__ = [
    "solid_cylinder", "hollow_cylinder", "dumbbell", "box", "sphere",
    "solid_cylinder_volume", "hollow_cylinder_volume", "dumbbell_volume", "box_volume", "sphere_volume",
    "volume", "uniform_body", "uniform_integrals", "extent",
]


# ============================================================================================ 1-D factors
@cache
def _double_factorial(k: int) -> int:
    """k!! for k ≥ −1 ((−1)!! = 0!! = 1)."""
    out = 1
    while k > 1:
        out *= k
        k -= 2
    return out


def _segment_moments(a: float, b: float, n: int) -> np.ndarray:
    """∫_a^b x^p dx = (b^(p+1) − a^(p+1))/(p+1) for p = 0..n, shape (n+1,).  Symmetric segments (a = −b) give
    exact zeros at odd p and 2 b^(p+1)/(p+1) at even p.

    Source: textbook closed form.  Tested in: tests/test_shapes.py::test_box_textbook.
    """
    p = np.arange(n + 1)
    if a == -b:
        out = np.where(p % 2 == 0, 2.0 * b ** (p + 1) / (p + 1), 0.0)
    else:
        out = (b ** (p + 1) - a ** (p + 1)) / (p + 1)
    return out


@cache
def _circle_angular(n: int) -> np.ndarray:
    """A[q, r] = ∫_0^{2π} cos^q θ sin^r θ dθ (q + r ≤ n), = 2π (q−1)!!(r−1)!!/(q+r)!! for even q, r, else 0.

    Source: textbook closed form (Wallis / Beta integral).
    Tested in: tests/test_shapes.py::test_solid_cylinder_textbook (∫y⁴ dm, ∫y²z² dm).
    """
    A = np.zeros((n + 1, n + 1))
    for q in range(0, n + 1, 2):
        for r in range(0, n + 1 - q, 2):
            A[q, r] = 2.0 * math.pi * _double_factorial(q - 1) * _double_factorial(r - 1) / _double_factorial(q + r)
    A.setflags(write=False)
    return A


@cache
def _sphere_angular(n: int) -> np.ndarray:
    """Ω[p, q, r] = ∫ over the unit sphere of x^p y^q z^r dΩ = 4π (p−1)!!(q−1)!!(r−1)!!/(k+1)!! (all even).

    Source: textbook closed form (Folland, "How to integrate a polynomial over a sphere", 2001).
    Tested in: tests/test_shapes.py::test_sphere_textbook.
    """
    O = np.zeros((n + 1, n + 1, n + 1))
    for p in range(0, n + 1, 2):
        for q in range(0, n + 1 - p, 2):
            for r in range(0, n + 1 - p - q, 2):
                O[p, q, r] = (4.0 * math.pi * _double_factorial(p - 1) * _double_factorial(q - 1)
                              * _double_factorial(r - 1) / _double_factorial(p + q + r + 1))
    O.setflags(write=False)
    return O


def _annulus_moments(r_out: float, r_in: float, n: int) -> np.ndarray:
    """D[q, r] = ∫ y^q z^r dA = A[q, r] (r_out^(k+2) − r_in^(k+2))/(k+2), k = q + r, over the annulus
    r_in ≤ √(y²+z²) ≤ r_out (q + r ≤ n; zero above).

    Source: textbook closed form (polar coordinates).  Tested in: tests/test_shapes.py::test_hollow_cylinder_textbook.
    """
    k = np.add.outer(np.arange(n + 1), np.arange(n + 1))
    radial = (r_out ** (k + 2) - r_in ** (k + 2)) / (k + 2)
    return np.where(k <= n, _circle_angular(n) * radial, 0.0)


def _coaxial_cylinder_J(density, r_out, r_in, x0, x1, n) -> np.ndarray:
    """Uniform cylinder/tube r_in ≤ ρ ≤ r_out, x ∈ [x0, x1]: J = density × segment × annulus, order n."""
    X = _segment_moments(x0, x1, n)
    D = _annulus_moments(r_out, r_in, n)
    J = density * X[:, None, None] * D[None, :, :]
    J[total_order_grid(n) > n] = 0.0
    return J


# ============================================================================================ volumes
def solid_cylinder_volume(radius_m: float, length_m: float) -> float:
    """π R² L [m³].  Source: textbook.  Tested in: tests/test_shapes.py::test_solid_cylinder_textbook (mass)."""
    return math.pi * radius_m ** 2 * length_m


def hollow_cylinder_volume(radius_m: float, inner_radius_m: float, length_m: float) -> float:
    """π (R² − R_in²) L [m³].  Source: textbook.  Tested in: tests/test_shapes.py::test_hollow_cylinder_textbook."""
    return math.pi * (radius_m ** 2 - inner_radius_m ** 2) * length_m


def dumbbell_volume(radius_m: float, length_m: float, rod_radius_m: float, rod_length_m: float) -> float:
    """π (2 R_e² L_e + r_rod² L_rod) [m³] (``radius_m``, ``length_m``: each end cylinder's).

    Source: textbook (sum of three cylinders).  Tested in: tests/test_shapes.py::test_dumbbell_parallel_axis.
    """
    return math.pi * (2.0 * radius_m ** 2 * length_m + rod_radius_m ** 2 * rod_length_m)


def box_volume(size_m) -> float:
    """a b c [m³].  Source: textbook.  Tested in: tests/test_shapes.py::test_box_textbook (mass)."""
    a, b, c = size_m
    return float(a) * float(b) * float(c)


def sphere_volume(radius_m: float) -> float:
    """4/3 π R³ [m³].  Source: textbook.  Tested in: tests/test_shapes.py::test_sphere_textbook (mass)."""
    return 4.0 / 3.0 * math.pi * radius_m ** 3


def volume(kind: str, **dims) -> float:
    """Volume [m³] of a ``kind`` with the dimension keywords of its closed-form function (``size_m`` for a box)."""
    d = check_dims(kind, dims)
    if kind == "solid_cylinder":
        return solid_cylinder_volume(d["radius_m"], d["length_m"])
    if kind == "hollow_cylinder":
        return hollow_cylinder_volume(d["radius_m"], d["inner_radius_m"], d["length_m"])
    if kind == "dumbbell":
        return dumbbell_volume(d["radius_m"], d["length_m"], d["rod_radius_m"], d["rod_length_m"])
    if kind == "box":
        return box_volume(d["size_m"])
    return sphere_volume(d["radius_m"])


def extent(kind, d) -> tuple:
    """Full extents (along x, y, z) [m] of a ``kind`` with checked dimensions ``d`` (:func:`check_dims`)."""
    if kind == "box":
        return tuple(d["size_m"])
    R = d["radius_m"]
    if kind == "sphere":
        return (2 * R, 2 * R, 2 * R)
    L = d["length_m"] if kind != "dumbbell" else 2 * d["length_m"] + d["rod_length_m"]
    return (L, 2 * R, 2 * R)


# ============================================================================================ closed forms
def uniform_integrals(kind, d, density, n) -> InertiaIntegrals:
    """Uniform body of ``density`` [kg/m³] with checked dimensions ``d``, integrals to order n, about Bo in B.

    The dumbbell is assembled exactly from the cylinder closed form: the two end cylinders moved to
    x = ±(L_rod + L_e)/2 with :meth:`InertiaIntegrals.translated`, plus the rod, summed with ``+``.
    Source: textbook closed forms (module docstring).
    Tested in: tests/test_shapes.py::test_closed_form_matches_quadrature_order_8,
    tests/test_shapes.py::test_dumbbell_parallel_axis.
    """
    if kind == "solid_cylinder":
        L = d["length_m"]
        return InertiaIntegrals(_coaxial_cylinder_J(density, d["radius_m"], 0.0, -L / 2, L / 2, n))
    if kind == "hollow_cylinder":
        L = d["length_m"]
        return InertiaIntegrals(_coaxial_cylinder_J(density, d["radius_m"], d["inner_radius_m"], -L / 2, L / 2, n))
    if kind == "dumbbell":
        Re, Le, r, Lr = d["radius_m"], d["length_m"], d["rod_radius_m"], d["rod_length_m"]
        end = InertiaIntegrals(_coaxial_cylinder_J(density, Re, 0.0, -Le / 2, Le / 2, n))
        c = Lr / 2 + Le / 2                                   # centre of each end cylinder on x
        body = end.translated([c, 0.0, 0.0]) + end.translated([-c, 0.0, 0.0])
        if Lr > 0:
            body = body + InertiaIntegrals(_coaxial_cylinder_J(density, r, 0.0, -Lr / 2, Lr / 2, n))
        return body
    if kind == "box":
        a, b, c = d["size_m"]
        X, Y, Z = (_segment_moments(-s / 2, s / 2, n) for s in (a, b, c))
        J = density * X[:, None, None] * Y[None, :, None] * Z[None, None, :]
        J[total_order_grid(n) > n] = 0.0
        return InertiaIntegrals(J)
    # sphere
    R = d["radius_m"]
    k = total_order_grid(n)
    J = density * _sphere_angular(n) * R ** (k + 3) / (k + 3)
    J[k > n] = 0.0
    return InertiaIntegrals(J)


def uniform_body(kind: str, mass_kg: float, order: int, **dims) -> InertiaIntegrals:
    """A uniform body of ``kind`` and total mass ``mass_kg`` [kg], centred on Bo, symmetry axis Bx.

    ``dims``: the keywords of the matching function below (``size_m`` for a box).  Integrals to ``order``.
    Tested in: tests/test_shapes.py::test_closed_form_matches_quadrature_to_order_6.
    """
    m = check_positive("mass_kg", mass_kg)
    n = check_order(order)
    d = check_dims(kind, dims)
    return uniform_integrals(kind, d, m / volume(kind, **d), n)


def solid_cylinder(mass_kg: float, radius_m: float, length_m: float, order: int) -> InertiaIntegrals:
    """Uniform solid cylinder: radius R [m], length L [m] along Bx, centred on Bo; mass [kg]; to ``order``.

    S_xx = m L²/12, S_yy = S_zz = m R²/4; ∫x⁴ dm = m L⁴/80, ∫y⁴ dm = m R⁴/8.
    Source: textbook.  Tested in: tests/test_shapes.py::test_solid_cylinder_textbook.
    """
    return uniform_body("solid_cylinder", mass_kg, order, radius_m=radius_m, length_m=length_m)


def hollow_cylinder(mass_kg: float, radius_m: float, inner_radius_m: float, length_m: float,
                    order: int) -> InertiaIntegrals:
    """Uniform tube: outer radius R, inner radius R_in < R, length L along Bx [m], centred on Bo; mass [kg].

    S_xx = m L²/12, S_yy = S_zz = m (R² + R_in²)/4.
    Source: textbook.  Tested in: tests/test_shapes.py::test_hollow_cylinder_textbook.
    """
    return uniform_body("hollow_cylinder", mass_kg, order, radius_m=radius_m, inner_radius_m=inner_radius_m,
                        length_m=length_m)


def dumbbell(mass_kg: float, radius_m: float, length_m: float, rod_radius_m: float, rod_length_m: float,
             order: int) -> InertiaIntegrals:
    """Uniform dumbbell along Bx, centred on Bo; total mass [kg].

    Two end cylinders (``radius_m`` = R_e, ``length_m`` = L_e each) occupying L_rod/2 ≤ |x| ≤ L_rod/2 + L_e,
    a rod (``rod_radius_m`` ≤ R_e, ``rod_length_m`` = L_rod ≥ 0) on |x| ≤ L_rod/2, all of one density.
    S_xx = 2 m_e (L_e²/12 + c²) + m_rod L_rod²/12 with c = (L_rod + L_e)/2 (parallel axes).
    Source: textbook (parallel-axis theorem).  Tested in: tests/test_shapes.py::test_dumbbell_parallel_axis.
    """
    return uniform_body("dumbbell", mass_kg, order, radius_m=radius_m, length_m=length_m,
                        rod_radius_m=rod_radius_m, rod_length_m=rod_length_m)


def box(mass_kg: float, size_m, order: int) -> InertiaIntegrals:
    """Uniform rectangular box, full edges ``size_m`` = (a, b, c) along (x, y, z) [m], centred on Bo; mass [kg].

    S_xx = m a²/12, S_yy = m b²/12, S_zz = m c²/12.
    Source: textbook.  Tested in: tests/test_shapes.py::test_box_textbook.
    """
    return uniform_body("box", mass_kg, order, size_m=size_m)


def sphere(mass_kg: float, radius_m: float, order: int) -> InertiaIntegrals:
    """Uniform ball of radius R [m] centred on Bo; mass [kg].  S_xx = S_yy = S_zz = m R²/5, ∫x⁴ dm = 3 m R⁴/35.

    Source: textbook.  Tested in: tests/test_shapes.py::test_sphere_textbook.
    """
    return uniform_body("sphere", mass_kg, order, radius_m=radius_m)
