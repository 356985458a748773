"""Equal-second-moment sizing of uniform proof masses: the dimensions for which ∫x² dm = ∫y² dm = ∫z² dm.

A body with equal second moments about its CM has no quadrupole coupling to the capsule's gravity gradient at
any spin angle (paper "Minimizing the higher-order effects": the proof masses are built with equal moments of
inertia so the quadrupole term vanishes).  Dimensions in m, mass in kg, density in kg/m³.
"""

from __future__ import annotations

import math

import numpy as np
from scipy.optimize import brentq

from eptest_drake.shapes.arguments import check_kind, check_nonnegative, check_positive

__all__ = ["size_equal_moments", "equal_moment_length_error"]


def _dumbbell_moment_difference(alpha, beta, gamma):
    """(S_xx − S_yy)/(π ρ R_e⁵) of a dumbbell with r_rod = α R_e, L_rod = β R_e, L_e = γ R_e.

    Ends: 2 π γ (γ²/12 + ((β+γ)/2)²) − π γ/2;  rod: π α² β (β² − 3α²)/12.
    Source: closed form (the cylinder moments m L²/12 and m R²/4 with the parallel-axis theorem).
    Tested in: tests/test_shapes.py::test_size_dumbbell_axial_scale (the analytic root of this difference).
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

    Source: closed forms (cylinder, tube, box and ball second moments); the paper's "Minimizing the
    higher-order effects" for the idea of equalising them.
    Tested in: tests/test_shapes.py::test_size_solid_cylinder,
    tests/test_shapes.py::test_size_hollow_cylinder_keeps_ratio, tests/test_shapes.py::test_size_dumbbell_axial_scale,
    tests/test_shapes.py::test_size_dumbbell_other_free_dimensions,
    tests/test_shapes.py::test_size_dumbbell_no_solution_errors, tests/test_shapes.py::test_size_box_and_sphere.
    """

    check_kind(kind)
    m = check_positive("mass_kg", mass_kg)
    rho = check_positive("density_kg_m3", density_kg_m3)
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
    L / √(3 (R² + R_in²)) − 1 (dimensionless).  Paper: R_B = 0.0412 m, L_B = 0.0713 m → ≈ −8.5e-4.

    Source: closed form (S_xx = m L²/12 = S_yy = m (R² + R_in²)/4); the paper's "Minimizing the higher-order
    effects" for R_B and L_B.  Tested in: tests/test_shapes.py::test_paper_length_error.
    """
    R = check_positive("radius_m", radius_m)
    L = check_positive("length_m", length_m)
    r = check_nonnegative("inner_radius_m", inner_radius_m)
    if r >= R:
        raise ValueError(f"inner_radius_m: must be < radius_m ({R}), got {r}")
    return L / math.sqrt(3.0 * (R * R + r * r)) - 1.0
