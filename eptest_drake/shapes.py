"""Closed-form inertia integrals of uniform proof-mass shapes, their imperfections, equal-moment sizing, and
brute-force quadrature point clouds of the same bodies (the reference for tests of the gravity engine).

Frame and units (SI throughout): every body is expressed in its own body frame B with the origin Bo at the
body's geometric centre and the symmetry (spin) axis along Bx.  Lengths in m, masses in kg, densities in
kg/m³; the integrals J[p,q,r] = ∫ x^p y^q z^r dm are in kg·m^(p+q+r) (see :mod:`eptest_drake.inertia`).

Shapes (all uniform and centred on Bo):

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

Imperfections (exact, not linearised): a stretch of the body by (sx, sy, sz) at fixed density
(:func:`stretched`: J → sx^(p+1) sy^(q+1) sz^(r+1) J), a linear density gradient (:func:`with_density_gradient`:
one extra order of the uniform integrals), a rigid offset (:meth:`InertiaIntegrals.translated`).
:func:`body_from_config` composes them from a :class:`~eptest_drake.config.ProofMassConfig`;
:func:`quadrature_from_config` builds the matching point cloud independently of the closed forms.
"""

from __future__ import annotations

import math
from functools import lru_cache

import numpy as np
from scipy.optimize import brentq

from .checks import validate_proof_mass
from .inertia import InertiaIntegrals
from .schema import ProofMassConfig

__all__ = [
    "KINDS",
    "solid_cylinder", "hollow_cylinder", "dumbbell", "box", "sphere",
    "solid_cylinder_volume", "hollow_cylinder_volume", "dumbbell_volume", "box_volume", "sphere_volume",
    "volume", "uniform_body",
    "stretched", "with_density_gradient",
    "size_equal_moments", "equal_moment_length_error",
    "body_parameters", "body_from_config", "bounding_radius",
    "quadrature", "quadrature_from_config",
]

KINDS = ("solid_cylinder", "hollow_cylinder", "dumbbell", "box", "sphere")
_AXES = {"x": 0, "y": 1, "z": 2}


# ============================================================================================ input checks
def _positive(name, value):
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise ValueError(f"{name}: must be a number > 0, got {value!r}") from None
    if not (math.isfinite(v) and v > 0):
        raise ValueError(f"{name}: must be > 0, got {value!r}")
    return v


def _nonnegative(name, value):
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise ValueError(f"{name}: must be a number >= 0, got {value!r}") from None
    if not (math.isfinite(v) and v >= 0):
        raise ValueError(f"{name}: must be >= 0, got {value!r}")
    return v


def _order(order):
    if isinstance(order, bool) or not isinstance(order, (int, np.integer)) or order < 0:
        raise ValueError(f"order: must be an integer >= 0, got {order!r}")
    return int(order)


def _kind(kind):
    if kind not in KINDS:
        raise ValueError(f"kind: must be one of {', '.join(KINDS)}, got {kind!r}")
    return kind


def _size3(name, size):
    try:
        s = [float(v) for v in size]
    except (TypeError, ValueError):
        raise ValueError(f"{name}: must be 3 numbers > 0 (edges along x, y, z), got {size!r}") from None
    if len(s) != 3:
        raise ValueError(f"{name}: must be 3 numbers > 0 (edges along x, y, z), got {size!r}")
    for v in s:
        _positive(name, v)
    return s


# ============================================================================================ 1-D factors
@lru_cache(maxsize=None)
def _double_factorial(k: int) -> int:
    """k!! for k ≥ −1 ((−1)!! = 0!! = 1)."""
    out = 1
    while k > 1:
        out *= k
        k -= 2
    return out


def _segment_moments(a: float, b: float, n: int) -> np.ndarray:
    """∫_a^b x^p dx for p = 0..n, shape (n+1,).  Symmetric segments (a = −b) give exact zeros at odd p."""
    p = np.arange(n + 1)
    if a == -b:
        out = np.where(p % 2 == 0, 2.0 * b ** (p + 1) / (p + 1), 0.0)
    else:
        out = (b ** (p + 1) - a ** (p + 1)) / (p + 1)
    return out


@lru_cache(maxsize=None)
def _circle_angular(n: int) -> np.ndarray:
    """A[q, r] = ∫_0^{2π} cos^q θ sin^r θ dθ (q + r ≤ n), = 2π (q−1)!!(r−1)!!/(q+r)!! for even q, r, else 0."""
    A = np.zeros((n + 1, n + 1))
    for q in range(0, n + 1, 2):
        for r in range(0, n + 1 - q, 2):
            A[q, r] = 2.0 * math.pi * _double_factorial(q - 1) * _double_factorial(r - 1) / _double_factorial(q + r)
    A.setflags(write=False)
    return A


@lru_cache(maxsize=None)
def _sphere_angular(n: int) -> np.ndarray:
    """Ω[p, q, r] = ∫ over the unit sphere of x^p y^q z^r dΩ = 4π (p−1)!!(q−1)!!(r−1)!!/(k+1)!! (all even)."""
    O = np.zeros((n + 1, n + 1, n + 1))
    for p in range(0, n + 1, 2):
        for q in range(0, n + 1 - p, 2):
            for r in range(0, n + 1 - p - q, 2):
                O[p, q, r] = (4.0 * math.pi * _double_factorial(p - 1) * _double_factorial(q - 1)
                              * _double_factorial(r - 1) / _double_factorial(p + q + r + 1))
    O.setflags(write=False)
    return O


def _total_order(n):
    i = np.arange(n + 1)
    return i[:, None, None] + i[None, :, None] + i[None, None, :]


def _annulus_moments(r_out: float, r_in: float, n: int) -> np.ndarray:
    """D[q, r] = ∫ y^q z^r dA over the annulus r_in ≤ √(y²+z²) ≤ r_out (q + r ≤ n; zero above)."""
    k = np.add.outer(np.arange(n + 1), np.arange(n + 1))
    radial = (r_out ** (k + 2) - r_in ** (k + 2)) / (k + 2)
    return np.where(k <= n, _circle_angular(n) * radial, 0.0)


def _coaxial_cylinder_J(density, r_out, r_in, x0, x1, n) -> np.ndarray:
    """Uniform cylinder/tube r_in ≤ ρ ≤ r_out, x ∈ [x0, x1]: J array of order n."""
    X = _segment_moments(x0, x1, n)
    D = _annulus_moments(r_out, r_in, n)
    J = density * X[:, None, None] * D[None, :, :]
    J[_total_order(n) > n] = 0.0
    return J


# ============================================================================================ volumes
def solid_cylinder_volume(radius_m: float, length_m: float) -> float:
    """π R² L [m³]."""
    return math.pi * radius_m ** 2 * length_m


def hollow_cylinder_volume(radius_m: float, inner_radius_m: float, length_m: float) -> float:
    """π (R² − R_in²) L [m³]."""
    return math.pi * (radius_m ** 2 - inner_radius_m ** 2) * length_m


def dumbbell_volume(radius_m: float, length_m: float, rod_radius_m: float, rod_length_m: float) -> float:
    """π (2 R_e² L_e + r_rod² L_rod) [m³] (``radius_m``, ``length_m``: each end cylinder's)."""
    return math.pi * (2.0 * radius_m ** 2 * length_m + rod_radius_m ** 2 * rod_length_m)


def box_volume(size_m) -> float:
    """a b c [m³]."""
    a, b, c = size_m
    return float(a) * float(b) * float(c)


def sphere_volume(radius_m: float) -> float:
    """4/3 π R³ [m³]."""
    return 4.0 / 3.0 * math.pi * radius_m ** 3


def _check_dims(kind, dims):
    """Validate and normalise the dimension keywords of ``kind``; returns a new dict of floats."""
    need = {
        "solid_cylinder": ("radius_m", "length_m"),
        "hollow_cylinder": ("radius_m", "inner_radius_m", "length_m"),
        "dumbbell": ("radius_m", "length_m", "rod_radius_m", "rod_length_m"),
        "box": ("size_m",),
        "sphere": ("radius_m",),
    }[_kind(kind)]
    for key in dims:
        if key not in need:
            raise ValueError(f"{key}: not a dimension of a {kind} (expected {', '.join(need)})")
    for key in need:
        if key not in dims:
            raise ValueError(f"{key}: required for a {kind}")
    out = {}
    if kind == "box":
        out["size_m"] = _size3("size_m", dims["size_m"])
        return out
    out["radius_m"] = _positive("radius_m", dims["radius_m"])
    if "length_m" in need:
        out["length_m"] = _positive("length_m", dims["length_m"])
    if kind == "hollow_cylinder":
        out["inner_radius_m"] = _positive("inner_radius_m", dims["inner_radius_m"])
        if out["inner_radius_m"] >= out["radius_m"]:
            raise ValueError(f"inner_radius_m: must be < radius_m ({out['radius_m']}), got {out['inner_radius_m']}")
    if kind == "dumbbell":
        out["rod_radius_m"] = _positive("rod_radius_m", dims["rod_radius_m"])
        out["rod_length_m"] = _nonnegative("rod_length_m", dims["rod_length_m"])
        if out["rod_radius_m"] > out["radius_m"]:
            raise ValueError(f"rod_radius_m: must be <= radius_m ({out['radius_m']}), got {out['rod_radius_m']}")
    return out


def volume(kind: str, **dims) -> float:
    """Volume [m³] of a ``kind`` with the dimension keywords of its closed-form function (``size_m`` for a box)."""
    d = _check_dims(kind, dims)
    if kind == "solid_cylinder":
        return solid_cylinder_volume(d["radius_m"], d["length_m"])
    if kind == "hollow_cylinder":
        return hollow_cylinder_volume(d["radius_m"], d["inner_radius_m"], d["length_m"])
    if kind == "dumbbell":
        return dumbbell_volume(d["radius_m"], d["length_m"], d["rod_radius_m"], d["rod_length_m"])
    if kind == "box":
        return box_volume(d["size_m"])
    return sphere_volume(d["radius_m"])


def _extent(kind, d):
    """Full extents (along x, y, z) of the body [m]."""
    if kind == "box":
        return tuple(d["size_m"])
    R = d["radius_m"]
    if kind == "sphere":
        return (2 * R, 2 * R, 2 * R)
    L = d["length_m"] if kind != "dumbbell" else 2 * d["length_m"] + d["rod_length_m"]
    return (L, 2 * R, 2 * R)


# ============================================================================================ closed forms
def _uniform_J(kind, d, density, n) -> InertiaIntegrals:
    """Uniform body of ``density`` [kg/m³] with checked dimensions ``d``, integrals to order n."""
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
        J[_total_order(n) > n] = 0.0
        return InertiaIntegrals(J)
    # sphere
    R = d["radius_m"]
    k = _total_order(n)
    J = density * _sphere_angular(n) * R ** (k + 3) / (k + 3)
    J[k > n] = 0.0
    return InertiaIntegrals(J)


def uniform_body(kind: str, mass_kg: float, order: int, **dims) -> InertiaIntegrals:
    """A uniform body of ``kind`` and total mass ``mass_kg`` [kg], centred on Bo, symmetry axis Bx.

    ``dims``: the keywords of the matching function below (``size_m`` for a box).  Integrals to ``order``.
    """
    m = _positive("mass_kg", mass_kg)
    n = _order(order)
    d = _check_dims(kind, dims)
    return _uniform_J(kind, d, m / volume(kind, **d), n)


def solid_cylinder(mass_kg: float, radius_m: float, length_m: float, order: int) -> InertiaIntegrals:
    """Uniform solid cylinder: radius R [m], length L [m] along Bx, centred on Bo; mass [kg]; to ``order``.

    S_xx = m L²/12, S_yy = S_zz = m R²/4.
    """
    return uniform_body("solid_cylinder", mass_kg, order, radius_m=radius_m, length_m=length_m)


def hollow_cylinder(mass_kg: float, radius_m: float, inner_radius_m: float, length_m: float,
                    order: int) -> InertiaIntegrals:
    """Uniform tube: outer radius R, inner radius R_in < R, length L along Bx [m], centred on Bo; mass [kg].

    S_xx = m L²/12, S_yy = S_zz = m (R² + R_in²)/4.
    """
    return uniform_body("hollow_cylinder", mass_kg, order, radius_m=radius_m, inner_radius_m=inner_radius_m,
                        length_m=length_m)


def dumbbell(mass_kg: float, radius_m: float, length_m: float, rod_radius_m: float, rod_length_m: float,
             order: int) -> InertiaIntegrals:
    """Uniform dumbbell along Bx, centred on Bo; total mass [kg].

    Two end cylinders (``radius_m`` = R_e, ``length_m`` = L_e each) occupying L_rod/2 ≤ |x| ≤ L_rod/2 + L_e,
    a rod (``rod_radius_m`` ≤ R_e, ``rod_length_m`` = L_rod ≥ 0) on |x| ≤ L_rod/2, all of one density.
    Assembled exactly from the cylinder closed form with ``.translated`` and ``+``.
    """
    return uniform_body("dumbbell", mass_kg, order, radius_m=radius_m, length_m=length_m,
                        rod_radius_m=rod_radius_m, rod_length_m=rod_length_m)


def box(mass_kg: float, size_m, order: int) -> InertiaIntegrals:
    """Uniform rectangular box, full edges ``size_m`` = (a, b, c) along (x, y, z) [m], centred on Bo; mass [kg].

    S_xx = m a²/12, S_yy = m b²/12, S_zz = m c²/12.
    """
    return uniform_body("box", mass_kg, order, size_m=size_m)


def sphere(mass_kg: float, radius_m: float, order: int) -> InertiaIntegrals:
    """Uniform ball of radius R [m] centred on Bo; mass [kg].  S_xx = S_yy = S_zz = m R²/5."""
    return uniform_body("sphere", mass_kg, order, radius_m=radius_m)


# ============================================================================================ imperfections
def stretched(body: InertiaIntegrals, factors) -> InertiaIntegrals:
    """The body stretched by ``factors`` = (sx, sy, sz) > 0 about Bo at fixed density (every point
    (x, y, z) → (sx x, sy y, sz z), mass × sx sy sz): J[p,q,r] → sx^(p+1) sy^(q+1) sz^(r+1) J[p,q,r], exact."""
    s = [_positive("factors", f) for f in np.asarray(factors, dtype=float).reshape(-1)]
    if len(s) != 3:
        raise ValueError(f"factors: must be 3 stretch factors (x, y, z), got {factors!r}")
    i = np.arange(body.order + 1) + 1
    scale = (s[0] ** i)[:, None, None] * (s[1] ** i)[None, :, None] * (s[2] ** i)[None, None, :]
    return InertiaIntegrals(body.J * scale)


def with_density_gradient(uniform: InertiaIntegrals, delta_m_rel: float, axis: str,
                          extent_m: float) -> InertiaIntegrals:
    """Exact integrals of the same body with a linear density gradient ρ(s) = ρ0 (1 + g s / E).

    ``uniform``: the body at its uniform density ρ0, to order n+1 (one more than wanted); ``delta_m_rel`` = g
    = ΔM/M, the relative density difference across the extent; ``axis``: ``"x"``, ``"y"`` or ``"z"`` (s is
    that body coordinate, measured from Bo); ``extent_m`` = E [m], the body's full extent along the axis.
    For a body centred on Bo the density runs from ρ0 (1 − g/2) to ρ0 (1 + g/2) end to end, its mass is
    unchanged and its CM moves by (g/E) ∫s² dm / m along the axis.  Returns order n:
    J'[α] = J[α] + (g/E) J[α + e_axis].
    """
    if axis not in _AXES:
        raise ValueError(f"axis: must be x, y or z, got {axis!r}")
    try:
        g = float(delta_m_rel)
    except (TypeError, ValueError):
        raise ValueError(f"delta_m_rel: must be a number, got {delta_m_rel!r}") from None
    if not math.isfinite(g):
        raise ValueError(f"delta_m_rel: must be finite, got {delta_m_rel!r}")
    E = _positive("extent_m", extent_m)
    if uniform.order < 1:
        raise ValueError(f"uniform: needs order >= 1 (one more than wanted), got {uniform.order}")
    n = uniform.order - 1
    J = uniform.J
    a = _AXES[axis]
    shifted = [slice(0, n + 1)] * 3
    shifted[a] = slice(1, n + 2)
    out = J[: n + 1, : n + 1, : n + 1] + (g / E) * J[tuple(shifted)]
    out[_total_order(n) > n] = 0.0
    return InertiaIntegrals(out)


# ============================================================================================ equal moments
def _dumbbell_moment_difference(alpha, beta, gamma):
    """(S_xx − S_yy)/(π ρ R_e⁵) of a dumbbell with r_rod = α R_e, L_rod = β R_e, L_e = γ R_e.

    Ends: 2 π γ (γ²/12 + ((β+γ)/2)²) − π γ/2;  rod: π α² β (β² − 3α²)/12.
    """
    return (2.0 * gamma * (gamma ** 2 / 12.0 + (beta + gamma) ** 2 / 4.0) - gamma / 2.0
            + alpha ** 2 * beta * (beta ** 2 - 3.0 * alpha ** 2) / 12.0)


def _ratio(ratios, key, lo, hi, lo_open=True, hi_open=True):
    if key not in ratios:
        raise ValueError(f"{key}: required")
    try:
        v = float(ratios[key])
    except (TypeError, ValueError):
        raise ValueError(f"{key}: must be a number, got {ratios[key]!r}") from None
    ok = math.isfinite(v) and (v > lo if lo_open else v >= lo) and (v < hi if hi_open else v <= hi)
    if not ok:
        rng = f"{'(' if lo_open else '['}{lo}, {hi}{')' if hi_open else ']'}"
        raise ValueError(f"{key}: must be in {rng}, got {ratios[key]!r}")
    return v


def size_equal_moments(kind: str, mass_kg: float, density_kg_m3: float, **ratios) -> dict:
    """Dimensions [m] of a uniform ``kind`` of mass ``mass_kg`` [kg] and density ``density_kg_m3`` [kg/m³]
    whose three second moments ∫x² dm = ∫y² dm = ∫z² dm are equal.

    Returns a dict keyed like :class:`~eptest_drake.config.ProofMassConfig` fields.  Per kind:

    - ``solid_cylinder``: L = √3 R (no ratios); ``{radius_m, length_m}``.
    - ``hollow_cylinder``: keeps ``inner_radius_ratio`` = R_in/R ∈ (0, 1); L² = 3 (R² + R_in²);
      ``{radius_m, inner_radius_m, length_m}``.
    - ``dumbbell``: keeps ``rod_radius_ratio`` = r_rod/R_e ∈ (0, 1]; ``free`` says which axial dimension is
      solved (with :func:`scipy.optimize.brentq`, on a bracket proven to hold exactly one root):

      * ``"axial_scale"`` (default): keeps the axial proportion L_rod/L_e = ``rod_length_ratio`` /
        ``end_length_ratio`` (both given relative to R_e, only their quotient is used) and solves the common
        axial scale L_e/R_e.  A solution always exists and is unique (the moment difference is
        γ [γ² (2/3 + δ + δ²/2 + α²δ³/12) − 1/2 − α⁴δ/4] with γ = L_e/R_e, δ = L_rod/L_e, α = r_rod/R_e).
      * ``"rod_length"``: keeps ``end_length_ratio`` = L_e/R_e and solves L_rod; a (unique) solution exists
        iff L_e/R_e < √3/2, i.e. the two end cylinders alone are not already longer than a
        moment-equalised solid cylinder.
      * ``"end_length"``: keeps ``rod_length_ratio`` = L_rod/R_e and solves L_e; a (unique) solution exists
        iff L_rod < √3 r_rod, i.e. the rod alone has ∫x² dm < ∫y² dm.

      Then R_e follows from the mass: m = ρ π R_e³ (2γ + α²β).  ``{radius_m, length_m, rod_radius_m,
      rod_length_m}`` (``radius_m``/``length_m``: each end cylinder's).
    - ``box``: the only box with equal second moments is a cube: ``{box_size_m: [a, a, a]}``, a³ = m/ρ.
    - ``sphere``: ``{radius_m}`` (always equal).

    Raises ValueError naming the argument for a missing/bad ratio or when no solution exists.
    """

    _kind(kind)
    m = _positive("mass_kg", mass_kg)
    rho = _positive("density_kg_m3", density_kg_m3)
    V = m / rho
    allowed = {"solid_cylinder": (), "hollow_cylinder": ("inner_radius_ratio",),
               "dumbbell": ("rod_radius_ratio", "rod_length_ratio", "end_length_ratio", "free"),
               "box": (), "sphere": ()}[kind]
    for key in ratios:
        if key not in allowed:
            raise ValueError(f"{key}: not a ratio of a {kind} (expected {', '.join(allowed) or 'none'})")

    if kind == "solid_cylinder":
        R = (V / (math.pi * math.sqrt(3.0))) ** (1.0 / 3.0)
        return {"radius_m": R, "length_m": math.sqrt(3.0) * R}
    if kind == "hollow_cylinder":
        k = _ratio(ratios, "inner_radius_ratio", 0.0, 1.0)
        # V = π R² (1 − k²) L, L = R √(3 (1 + k²))
        R = (V / (math.pi * (1 - k * k) * math.sqrt(3.0 * (1 + k * k)))) ** (1.0 / 3.0)
        return {"radius_m": R, "inner_radius_m": k * R, "length_m": R * math.sqrt(3.0 * (1 + k * k))}
    if kind == "box":
        a = V ** (1.0 / 3.0)
        return {"box_size_m": [a, a, a]}
    if kind == "sphere":
        return {"radius_m": (3.0 * V / (4.0 * math.pi)) ** (1.0 / 3.0)}

    # dumbbell
    alpha = _ratio(ratios, "rod_radius_ratio", 0.0, 1.0, hi_open=False)
    free = ratios.get("free", "axial_scale")
    f = _dumbbell_moment_difference
    if free == "axial_scale":
        g_e = _ratio(ratios, "end_length_ratio", 0.0, math.inf)
        b_r = _ratio(ratios, "rod_length_ratio", 0.0, math.inf, lo_open=False)
        delta = b_r / g_e

        def h(gamma):
            return f(alpha, delta * gamma, gamma) / gamma       # = γ² c2 − c0, increasing in γ > 0

        c0 = 0.5 + alpha ** 4 * delta / 4.0
        c2 = 2.0 / 3.0 + delta + delta ** 2 / 2.0 + alpha ** 2 * delta ** 3 / 12.0
        hi = 2.0 * math.sqrt(c0 / c2)                            # h(hi) = 3 c0 > 0, h(0+) = −c0 < 0
        gamma = brentq(h, 0.0 + 1e-300, hi, xtol=1e-15, rtol=4 * np.finfo(float).eps, maxiter=200)
        beta = delta * gamma
    elif free == "rod_length":
        gamma = _ratio(ratios, "end_length_ratio", 0.0, math.inf)
        if not gamma < math.sqrt(3.0) / 2.0:
            raise ValueError(f"end_length_ratio: with free='rod_length' must be < sqrt(3)/2 = 0.866 (the end "
                             f"cylinders alone already have int x^2 dm >= int y^2 dm), got {gamma}")
        lo, hi = 0.0, 1.0
        while f(alpha, hi, gamma) <= 0:                          # f(β) → +∞; f(0) < 0, one sign change
            hi *= 2.0
        beta = brentq(lambda b: f(alpha, b, gamma), lo, hi, xtol=1e-15, rtol=4 * np.finfo(float).eps,
                      maxiter=200)
    elif free == "end_length":
        beta = _ratio(ratios, "rod_length_ratio", 0.0, math.inf, lo_open=False)
        if beta > 0 and not beta < math.sqrt(3.0) * alpha:
            raise ValueError(f"rod_length_ratio: with free='end_length' must be < sqrt(3)*rod_radius_ratio = "
                             f"{math.sqrt(3.0) * alpha:.6g} (the rod alone must have int x^2 dm < int y^2 dm), "
                             f"got {beta}")
        if beta == 0:
            gamma = math.sqrt(3.0) / 2.0
        else:
            lo, hi = 0.0, 1.0
            while f(alpha, beta, hi) <= 0:
                hi *= 2.0
            gamma = brentq(lambda g_: f(alpha, beta, g_), lo, hi, xtol=1e-15, rtol=4 * np.finfo(float).eps,
                           maxiter=200)
    else:
        raise ValueError(f"free: must be axial_scale, rod_length or end_length, got {free!r}")
    Re = (V / (math.pi * (2.0 * gamma + alpha ** 2 * beta))) ** (1.0 / 3.0)
    return {"radius_m": Re, "length_m": gamma * Re, "rod_radius_m": alpha * Re, "rod_length_m": beta * Re}


def equal_moment_length_error(radius_m: float, length_m: float, inner_radius_m: float = 0.0) -> float:
    """ΔL/L of a (hollow) cylinder relative to the equal-second-moment length √(3 (R² + R_in²)):
    L / √(3 (R² + R_in²)) − 1 (dimensionless).  Paper: R_B = 0.0412 m, L_B = 0.0713 m → ≈ −8.5e-4."""
    R = _positive("radius_m", radius_m)
    L = _positive("length_m", length_m)
    r = _nonnegative("inner_radius_m", inner_radius_m)
    if r >= R:
        raise ValueError(f"inner_radius_m: must be < radius_m ({R}), got {r}")
    return L / math.sqrt(3.0 * (R * R + r * r)) - 1.0


# ============================================================================================ from config
def _config_dims(pm: ProofMassConfig) -> dict:
    if pm.kind == "solid_cylinder":
        return {"radius_m": pm.radius_m, "length_m": pm.length_m}
    if pm.kind == "hollow_cylinder":
        return {"radius_m": pm.radius_m, "inner_radius_m": pm.inner_radius_m, "length_m": pm.length_m}
    if pm.kind == "dumbbell":
        return {"radius_m": pm.radius_m, "length_m": pm.length_m, "rod_radius_m": pm.rod_radius_m,
                "rod_length_m": pm.rod_length_m}
    if pm.kind == "box":
        return {"size_m": list(pm.box_size_m)}
    return {"radius_m": pm.radius_m}


def body_parameters(pm: ProofMassConfig, name: str = "proof_mass") -> dict:
    """The resolved description of the body :func:`body_from_config` builds (validated; SI).

    Keys: ``kind``; ``nominal_dims`` (before ΔL/L, ΔR/R; the equal-moment solution when equalizing);
    ``dims`` (after them); ``density_kg_m3`` (the uniform/mean density actually used); ``nominal_mass_kg``
    (= ``pm.mass_kg``); ``mass_kg`` (= nominal × (1+ΔL/L)(1+ΔR/R)², the built body's mass); ``stretch``
    (sx, sy, sz); ``gradient_rel``, ``gradient_axis``, ``extent_m`` (the full extent along that axis of the
    stretched body); ``offset_m`` (the rigid translation of the geometric centre from Bo).
    """
    validate_proof_mass(name, pm)        # ConfigError (a ValueError) naming the field
    if pm.equalize_second_moments:
        if pm.kind == "hollow_cylinder":
            ratios = {"inner_radius_ratio": pm.inner_radius_m / pm.radius_m}
        elif pm.kind == "dumbbell":
            ratios = {"rod_radius_ratio": pm.rod_radius_m / pm.radius_m,
                      "rod_length_ratio": pm.rod_length_m / pm.radius_m,
                      "end_length_ratio": pm.length_m / pm.radius_m, "free": "axial_scale"}
        else:
            ratios = {}
        sized = size_equal_moments(pm.kind, pm.mass_kg, pm.density_kg_m3, **ratios)
        if pm.kind == "box":
            sized = {"size_m": sized["box_size_m"]}
        nominal = _check_dims(pm.kind, sized)
    else:
        nominal = _check_dims(pm.kind, _config_dims(pm))
    V = volume(pm.kind, **nominal)
    density = pm.mass_kg / V
    sx, sr = 1.0 + pm.delta_length_rel, 1.0 + pm.delta_radius_rel
    stretch = (sx, sr, sr)
    if pm.kind == "box":
        a, b, c = nominal["size_m"]
        dims = {"size_m": [a * sx, b * sr, c * sr]}
    else:
        dims = {k: v * (sx if k in ("length_m", "rod_length_m") else sr) for k, v in nominal.items()}
    if pm.kind == "sphere":
        ext = (2 * nominal["radius_m"] * sx, 2 * nominal["radius_m"] * sr, 2 * nominal["radius_m"] * sr)
    else:
        ext = _extent(pm.kind, dims)
    axis = pm.density_gradient_axis
    return {
        "kind": pm.kind, "nominal_dims": nominal, "dims": dims, "density_kg_m3": density,
        "nominal_mass_kg": float(pm.mass_kg), "mass_kg": density * V * sx * sr * sr, "stretch": stretch,
        "gradient_rel": float(pm.density_gradient_rel), "gradient_axis": axis, "extent_m": ext[_AXES[axis]],
        "offset_m": [float(v) for v in pm.p_BoBcm_B_m],
    }


def bounding_radius(pm: ProofMassConfig, name: str = "proof_mass") -> float:
    """Radius of the smallest sphere about Bo that holds the body described by ``pm`` [m] (after sizing,
    imperfections and offset).  Used for the series-convergence and inside-the-capsule checks."""
    bp = body_parameters(pm, name)
    ext = np.array(_extent(bp["kind"], bp["dims"]), dtype=float) if bp["kind"] != "sphere" else \
        2 * bp["dims"]["radius_m"] * np.array(bp["stretch"])
    if bp["kind"] == "sphere":
        half = ext.max() / 2
    elif bp["kind"] == "box":
        half = float(np.linalg.norm(ext / 2))
    else:  # axisymmetric about x: the rim corner (±L/2, R)
        half = float(np.hypot(ext[0] / 2, ext[1] / 2))
    return float(half + np.linalg.norm(bp["offset_m"]))


def body_from_config(pm: ProofMassConfig, order: int, name: str = "proof_mass") -> InertiaIntegrals:
    """Exact inertia integrals (to ``order``) of the proof mass described by ``pm``, in its body frame B about Bo.

    How mass, density and size interact:

    - ``equalize_second_moments`` false: the geometry is the config's sizes and the nominal mass is
      ``mass_kg``; the density used is mass_kg / V.  ``density_kg_m3`` is then informational only (0 or not).
    - ``equalize_second_moments`` true: ``mass_kg`` and ``density_kg_m3`` (> 0) fix the volume and
      :func:`size_equal_moments` the sizes (hollow cylinder: keeps inner_radius_m / radius_m; dumbbell:
      keeps rod_radius_m / radius_m and rod_length_m / length_m and solves the axial scale; box: a cube;
      the config's absolute sizes are otherwise unused).

    Imperfections, applied in this order, each exactly:

    1. ``delta_length_rel`` (ΔL/L), ``delta_radius_rel`` (ΔR/R): the body is stretched by 1+ΔL/L along x
       (cylinder and dumbbell lengths, box edge a, sphere → spheroid) and by 1+ΔR/R along y and z (all radii,
       box edges b, c) at fixed density, so the mass becomes mass_kg (1+ΔL/L)(1+ΔR/R)².
    2. ``density_gradient_rel`` = ΔM/M along ``density_gradient_axis``: ρ(s) = ρ0 (1 + (ΔM/M) s / E), E the
       full extent of the stretched body along that axis (cylinder: L or 2R; dumbbell: 2 L_e + L_rod or 2 R_e);
       mass unchanged, CM moved by (ΔM/M/E) ∫s² dm / m (solid cylinder along x: ΔM/M · L/12).
    3. ``p_BoBcm_B_m``: the body translated rigidly by this vector (its geometric centre moves there; for a
       uniform body that is the CM offset; with a gradient the CM is offset further by step 2's shift).

    Raises ValueError (:class:`~eptest_drake.config.ConfigError`) naming ``{name}.<field>`` for bad input.
    """
    n = _order(order)
    bp = body_parameters(pm, name)
    g = bp["gradient_rel"]
    n_build = n + 1 if g != 0.0 else n
    body = _uniform_J(bp["kind"], bp["nominal_dims"], bp["density_kg_m3"], n_build)
    if bp["stretch"] != (1.0, 1.0, 1.0):
        body = stretched(body, bp["stretch"])
    if g != 0.0:
        body = with_density_gradient(body, g, bp["gradient_axis"], bp["extent_m"])
    if any(bp["offset_m"]):
        body = body.translated(bp["offset_m"])
    return body


# ============================================================================================ quadrature
def _gl(n, a, b):
    """Gauss–Legendre nodes and weights on [a, b] (exact for polynomials of degree ≤ 2n − 1)."""
    x, w = np.polynomial.legendre.leggauss(n)
    return 0.5 * (b - a) * x + 0.5 * (a + b), 0.5 * (b - a) * w


def _tube_cloud(r_out, r_in, x0, x1, n):
    """Volume quadrature (points, dV) of r_in ≤ ρ ≤ r_out, x ∈ [x0, x1]: GL in x and r, trapezoid (2n) in θ."""
    xs, wx = _gl(n, x0, x1)
    rs, wr = _gl(n, r_in, r_out)
    nt = 2 * n
    th = 2.0 * math.pi * (np.arange(nt) + 0.5) / nt
    X, Rr, T = np.meshgrid(xs, rs, th, indexing="ij")
    W = wx[:, None, None] * (wr * rs)[None, :, None] * np.full(nt, 2.0 * math.pi / nt)[None, None, :]
    P = np.stack([X.ravel(), (Rr * np.cos(T)).ravel(), (Rr * np.sin(T)).ravel()], axis=1)
    return P, W.ravel()


def _volume_cloud(kind, d, n):
    """Volume quadrature (points (N,3) [m], dV (N,) [m³]) of a uniform body with checked dims ``d``."""
    if kind == "solid_cylinder":
        L = d["length_m"]
        return _tube_cloud(d["radius_m"], 0.0, -L / 2, L / 2, n)
    if kind == "hollow_cylinder":
        L = d["length_m"]
        return _tube_cloud(d["radius_m"], d["inner_radius_m"], -L / 2, L / 2, n)
    if kind == "dumbbell":
        Re, Le, r, Lr = d["radius_m"], d["length_m"], d["rod_radius_m"], d["rod_length_m"]
        parts = [_tube_cloud(Re, 0.0, Lr / 2, Lr / 2 + Le, n), _tube_cloud(Re, 0.0, -Lr / 2 - Le, -Lr / 2, n)]
        if Lr > 0:
            parts.append(_tube_cloud(r, 0.0, -Lr / 2, Lr / 2, n))
        return np.concatenate([p for p, _ in parts]), np.concatenate([w for _, w in parts])
    if kind == "box":
        nodes = [_gl(n, -s / 2, s / 2) for s in d["size_m"]]
        X, Y, Z = np.meshgrid(nodes[0][0], nodes[1][0], nodes[2][0], indexing="ij")
        W = nodes[0][1][:, None, None] * nodes[1][1][None, :, None] * nodes[2][1][None, None, :]
        return np.stack([X.ravel(), Y.ravel(), Z.ravel()], axis=1), W.ravel()
    # sphere: r (GL, weight r²), u = cos(polar angle from x) (GL), azimuth (trapezoid, 2n)
    R = d["radius_m"]
    rs, wr = _gl(n, 0.0, R)
    us, wu = _gl(n, -1.0, 1.0)
    nt = 2 * n
    ph = 2.0 * math.pi * (np.arange(nt) + 0.5) / nt
    Rr, U, PH = np.meshgrid(rs, us, ph, indexing="ij")
    S = np.sqrt(1.0 - U ** 2)
    P = np.stack([(Rr * U).ravel(), (Rr * S * np.cos(PH)).ravel(), (Rr * S * np.sin(PH)).ravel()], axis=1)
    W = (wr * rs ** 2)[:, None, None] * wu[None, :, None] * np.full(nt, 2.0 * math.pi / nt)[None, None, :]
    return P, W.ravel()


def _check_n_per_axis(n_per_axis):
    if isinstance(n_per_axis, bool) or not isinstance(n_per_axis, (int, np.integer)) or n_per_axis < 1:
        raise ValueError(f"n_per_axis: must be an integer >= 1, got {n_per_axis!r}")
    return int(n_per_axis)


def quadrature(kind: str, mass_kg: float, n_per_axis: int, *, density_gradient_rel: float = 0.0,
               density_gradient_axis: str = "y", offset_m=(0.0, 0.0, 0.0), **dims):
    """Brute-force point cloud of a ``kind`` (same frame, dims and mass as the closed forms), independent of them.

    Cylinders (and each part of a dumbbell): Gauss–Legendre in x and r (``n_per_axis`` nodes each, weight r),
    trapezoid in θ (2·n_per_axis nodes, exact for trigonometric polynomials of degree < 2·n_per_axis); box:
    tensor Gauss–Legendre; sphere: Gauss–Legendre in r (weight r²) and in cos(angle from x), trapezoid in
    azimuth.  All integrals of order ≤ 2·n_per_axis − 3 are then exact to rounding (with a density gradient,
    ≤ 2·n_per_axis − 4; cylinders and boxes one order more).  Optional linear density gradient (as :func:`with_density_gradient`, extent = the body's
    full extent along the axis) and a rigid translation ``offset_m`` [m].

    Returns ``(points, weights)``: points (N, 3) in B from Bo [m], weights (N,) point masses [kg] (sum =
    ``mass_kg``).  Feed to :func:`eptest_drake.inertia.from_point_cloud`.
    """
    m = _positive("mass_kg", mass_kg)
    n = _check_n_per_axis(n_per_axis)
    d = _check_dims(kind, dims)
    rho = m / volume(kind, **d)
    return _cloud(kind, d, rho, n, (1.0, 1.0, 1.0), density_gradient_rel, density_gradient_axis,
                  _extent(kind, d), offset_m)


def _cloud(kind, d, rho, n, stretch, g, axis, extents, offset):
    if axis not in _AXES:
        raise ValueError(f"density_gradient_axis: must be x, y or z, got {axis!r}")
    g = float(g)
    if not (math.isfinite(g) and -2.0 < g < 2.0):
        raise ValueError(f"density_gradient_rel: must be in (-2, 2) so density stays positive, got {g}")
    off = np.asarray(offset, dtype=float).reshape(-1)
    if off.shape != (3,) or not np.all(np.isfinite(off)):
        raise ValueError(f"offset_m: must be 3 finite numbers, got {offset!r}")
    P, dV = _volume_cloud(kind, d, n)
    s = np.asarray(stretch, dtype=float)
    P = P * s
    dV = dV * np.prod(s)
    a = _AXES[axis]
    w = rho * dV * (1.0 + g * P[:, a] / extents[a])
    return P + off, w


def quadrature_from_config(pm: ProofMassConfig, n_per_axis: int, name: str = "proof_mass"):
    """Point cloud of the proof mass :func:`body_from_config` describes (same sizing, ΔL/L and ΔR/R stretch,
    density gradient, offset), built by brute-force quadrature of the nominal shape mapped through the
    stretch.  Returns ``(points (N, 3) [m] in B from Bo, weights (N,) [kg])``."""
    n = _check_n_per_axis(n_per_axis)
    bp = body_parameters(pm, name)
    ext = [0.0, 0.0, 0.0]
    ext[_AXES[bp["gradient_axis"]]] = bp["extent_m"]
    return _cloud(bp["kind"], bp["nominal_dims"], bp["density_kg_m3"], n, bp["stretch"], bp["gradient_rel"],
                  bp["gradient_axis"], ext, bp["offset_m"])
