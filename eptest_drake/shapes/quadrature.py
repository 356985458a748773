"""Brute-force quadrature point clouds of the proof-mass shapes, built independently of the closed forms.

They are the reference for the closed-form integrals (:mod:`eptest_drake.shapes.integrals`) and for the series
of the gravity engine (:func:`eptest_drake.model.multipole.wrench_brute_force`).  Frame B about Bo, SI: points in m,
weights are point masses in kg; feed them to :func:`eptest_drake.model.inertia.from_point_cloud`.
"""

from __future__ import annotations

import math

import numpy as np

from eptest_drake.shapes.arguments import AXES, check_dims, check_positive
from eptest_drake.shapes.integrals import extent, volume

__all__ = ["quadrature", "mapped_cloud", "check_n_per_axis"]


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


def check_n_per_axis(n_per_axis) -> int:
    """The node count per axis, an integer ≥ 1."""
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
    ≤ 2·n_per_axis − 4; cylinders and boxes one order more).  Optional linear density gradient (as
    :func:`eptest_drake.shapes.with_density_gradient`, extent = the body's full extent along the axis) and a
    rigid translation ``offset_m`` [m].

    Returns ``(points, weights)``: points (N, 3) in B from Bo [m], weights (N,) point masses [kg] (sum =
    ``mass_kg``).  Feed to :func:`eptest_drake.model.inertia.from_point_cloud`.

    Source: textbook Gaussian quadrature (Gauss–Legendre exactness to degree 2n − 1; the trapezoid rule on a
    periodic integrand).  Tested in: tests/test_shapes.py::test_closed_form_matches_quadrature_to_order_6,
    tests/test_shapes.py::test_underresolved_quadrature_is_detected.
    """
    m = check_positive("mass_kg", mass_kg)
    n = check_n_per_axis(n_per_axis)
    d = check_dims(kind, dims)
    rho = m / volume(kind, **d)
    return mapped_cloud(kind, d, rho, n, (1.0, 1.0, 1.0), density_gradient_rel, density_gradient_axis,
                        extent(kind, d), offset_m)


def mapped_cloud(kind, d, rho, n, stretch, g, axis, extents, offset):
    """The quadrature of the uniform ``kind`` (checked dims ``d``, density ``rho`` [kg/m³], ``n`` nodes per
    axis) mapped through the stretch (sx, sy, sz), weighted by the density gradient 1 + g s/E (s the ``axis``
    coordinate, E = ``extents`` along it [m]) and moved by ``offset`` (3,) [m].  Returns (points, weights [kg]).

    Tested in: tests/test_shapes.py::test_config_body_matches_config_quadrature.
    """
    if axis not in AXES:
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
    a = AXES[axis]
    w = rho * dV * (1.0 + g * P[:, a] / extents[a])
    return P + off, w
