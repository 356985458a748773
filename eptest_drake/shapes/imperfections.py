"""Exact (not linearised) imperfections of a body's inertia integrals: a stretch at fixed density and a linear
density gradient.  (A rigid offset is :meth:`eptest_drake.model.inertia.InertiaIntegrals.translated`.)

Frame and units: the body frame B about Bo, SI; the integrals J[p,q,r] [kg·m^(p+q+r)].  The paper models
construction errors as ΔL/L and ΔM/M ("Minimizing the higher-order effects"); these are their exact forms.
"""

from __future__ import annotations

import math

import numpy as np

from eptest_drake.model.inertia import InertiaIntegrals
from eptest_drake.shapes.arguments import AXES, check_positive, total_order_grid

__all__ = ["stretched", "with_density_gradient"]


def stretched(body: InertiaIntegrals, factors) -> InertiaIntegrals:
    """The body stretched by ``factors`` = (sx, sy, sz) > 0 about Bo at fixed density (every point
    (x, y, z) → (sx x, sy y, sz z), mass × sx sy sz): J[p,q,r] → sx^(p+1) sy^(q+1) sz^(r+1) J[p,q,r], exact.

    Source: closed form (change of variables in the integral; the Jacobian is sx sy sz).
    Tested in: tests/test_shapes.py::test_length_and_radius_errors_are_exact_rescalings.
    """
    s = [check_positive("factors", f) for f in np.asarray(factors, dtype=float).reshape(-1)]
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

    Source: closed form (∫ρ^α (1 + g s/E) dm0 splits into two uniform integrals).
    Tested in: tests/test_shapes.py::test_density_gradient_mass_and_cm (against an independent graded quadrature).
    """
    if axis not in AXES:
        raise ValueError(f"axis: must be x, y or z, got {axis!r}")
    try:
        g = float(delta_m_rel)
    except (TypeError, ValueError):
        raise ValueError(f"delta_m_rel: must be a number, got {delta_m_rel!r}") from None
    if not math.isfinite(g):
        raise ValueError(f"delta_m_rel: must be finite, got {delta_m_rel!r}")
    E = check_positive("extent_m", extent_m)
    if uniform.order < 1:
        raise ValueError(f"uniform: needs order >= 1 (one more than wanted), got {uniform.order}")
    n = uniform.order - 1
    J = uniform.J
    a = AXES[axis]
    shifted = [slice(0, n + 1)] * 3
    shifted[a] = slice(1, n + 2)
    out = J[: n + 1, : n + 1, : n + 1] + (g / E) * J[tuple(shifted)]
    out[total_order_grid(n) > n] = 0.0
    return InertiaIntegrals(out)
