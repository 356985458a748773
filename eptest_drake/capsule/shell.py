"""The capsule's thin closed cylindrical shell as lumped point masses (its caps' own density and thickness, rings
and point masses: :mod:`eptest_drake.capsule.parts`).

Geometry (frame K): origin Ko at the shell's geometric centre, Kz its symmetry axis (vertical).  The shell has
radius R, height H and a uniform areal density σ = M / (2πRH + 2πR²) over the side wall (ρ = R, |z| ≤ H/2) and
both flat end caps (z = ±H/2, ρ ≤ R).  All lengths [m], masses [kg].  The paper's capsule ("Overview": a
hollow cylinder covered with flat caps, 500 kg) is modelled as "a discrete ensemble of lumped mass"
("Overview"); the lumps here are a cubature of the continuous shell's surface integral, with masses σ × weight:

``"gauss-legendre"``
    Side wall: Gauss–Legendre in z × equally spaced azimuth (the trapezoid rule, spectrally accurate for a
    periodic integrand); end caps: Gauss–Legendre in r (weight × r) × the same equally spaced azimuth.
    Alternate rings are rotated by half an azimuth step (a staggered lattice).  The radial node density on the
    caps matches the axial density on the wall (so the caps get about twice their area share of the budget;
    ``split="area"`` gives the strict area share).  Converges exponentially for any interior point.
``"equal-cells"``
    Wall: n_z × n_φ equal cells; caps: rings of equal width Δr, ring k (1..n_r) split into 3(2k−1) equal
    sectors, so every cap cell has area πΔr²/3.  One lump at each cell centre (wall: the surface mid-point of
    the cell; caps: the centroid of the annular sector).  A mid-point rule: the error falls as 1/N.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass

import numpy as np

__all__ = ["Lumps", "METHODS", "SPLITS", "shell_area", "gauss_legendre", "annular_sector_centroid", "shell_lumps"]


METHODS = ("gauss-legendre", "equal-cells")


@dataclass
class Lumps:
    """Lumped point masses fixed to the capsule.

    ``p_KL_K``: (N, 3) float array, position of each lump from Ko expressed in K [m].
    ``mass_kg``: (N,) float array, each lump's mass [kg].
    """
    p_KL_K: np.ndarray
    mass_kg: np.ndarray


def shell_area(radius_m: float, height_m: float) -> tuple[float, float]:
    """Areas of the side wall and of ONE end cap [m²]: (2πRH, πR²).

    Source: textbook.  Tested in: tests/test_capsule.py::test_lumps_shapes_mass_and_on_surface (the wall's mass
    share σ 2πRH).
    """
    return 2.0 * math.pi * radius_m * height_m, math.pi * radius_m ** 2


def _check_shell(radius_m, height_m, mass_kg, n_nodes):
    for name, v in (("radius_m", radius_m), ("height_m", height_m), ("mass_kg", mass_kg)):
        if not (math.isfinite(v) and v > 0):
            raise ValueError(f"shell_lumps: {name} must be > 0, got {v}")
    if int(n_nodes) < 16:
        raise ValueError(f"shell_lumps: n_nodes must be >= 16, got {n_nodes}")


def gauss_legendre(n: int) -> tuple[np.ndarray, np.ndarray]:
    """Gauss–Legendre nodes and weights on [−1, 1], each (n,), polished to rounding.

    ``numpy.polynomial.legendre.leggauss`` (and ``scipy.special.roots_legendre``) lose accuracy for n ≳ 150:
    ∫dx/(x² + 0.09) over [−1, 1] comes out ~2e-14 relative wrong at n = 258 with either (docs/capsule.md), which
    is why neither is used directly.  Here numpy's nodes are taken as a start, refined by two Newton steps on P_n
    (three-term recurrence (k) P_k = (2k − 1) x P_(k−1) − (k − 1) P_(k−2)), and the weights recomputed as
    2 / ((1 − x²) P_n'(x)²); the rule then integrates to ~2e-16 at any n.

    Source: textbook (Abramowitz & Stegun 25.4.29 for the weights; Legendre's three-term recurrence).
    Tested in: tests/test_capsule.py::test_gauss_legendre_rule_exact_and_accurate_at_large_n.
    """
    x, w = _gauss_legendre_rule(int(n))
    return x.copy(), w.copy()


@functools.lru_cache(maxsize=64)
def _gauss_legendre_rule(n: int) -> tuple[np.ndarray, np.ndarray]:
    """:func:`gauss_legendre`'s rule, computed once per ``n`` (every validation of a configuration lays out the
    capsule's shell again with the same few counts)."""
    x, _ = np.polynomial.legendre.leggauss(n)

    def legendre_and_derivative(x):
        p0, p1 = np.ones_like(x), x.copy()
        for k in range(2, n + 1):
            p0, p1 = p1, ((2 * k - 1) * x * p1 - (k - 1) * p0) / k
        return p1, n * (x * p1 - p0) / (x * x - 1.0)

    for _ in range(2):
        pn, dpn = legendre_and_derivative(x)
        x = x - pn / dpn
    _, dpn = legendre_and_derivative(x)
    w = 2.0 / ((1.0 - x * x) * dpn * dpn)
    x.setflags(write=False)
    w.setflags(write=False)
    return x, w


SPLITS = ("resolution", "area")


def _gauss_legendre_counts(radius_m, height_m, n_nodes, split="resolution"):
    """Node counts (n_phi, n_z, n_r) for the Gauss–Legendre shell with about ``n_nodes`` lumps in total.

    Wall: n_phi / n_z = 4R/H.  Near the middle of [−H/2, H/2], n Gauss–Legendre nodes are ≈ πH/(2n) apart, so
    this makes the wall lattice locally square; it also equalises the two exponential rates (trapezoid
    ≈ exp(−n_phi d/R) against Gauss–Legendre ≈ exp(−4 n_z d/H) for a point at distance d from the wall).
    Caps: the same n_phi on every ring, and n_r Gauss–Legendre rings in r ∈ [0, R]:

    - ``split="resolution"`` (default): n_r / R = n_z / H, the same radial as axial node density, so the caps
      converge at the wall's rate for a point as close to a cap as to the wall; with this tensor-product
      layout that gives the caps (2R/H)/(1 + 2R/H) of the budget, twice their share of the area;
    - ``split="area"``: the budget split in proportion to area (each cap πR² / (2πRH + 2πR²)).  Measured
      worse near the caps (docs/capsule.md), kept for comparison.

    Tested in: tests/test_capsule.py::test_gauss_legendre_converges_near_a_cap_and_resolution_split_beats_area_split.
    """
    R, H = radius_m, height_m
    if split == "resolution":
        n_z = max(2, int(round(math.sqrt(n_nodes / (4.0 * R / H * (1.0 + 2.0 * R / H))))))
        n_r = max(1, int(round(n_z * R / H)))
        n_phi = max(4, int(round(n_nodes / (n_z + 2 * n_r))))      # ≈ 4R/H n_z, total ≈ n_nodes
    elif split == "area":
        a_wall, a_cap = shell_area(R, H)
        a_tot = a_wall + 2.0 * a_cap
        n_wall = n_nodes * a_wall / a_tot
        n_cap = n_nodes * a_cap / a_tot
        n_z = max(2, int(round(math.sqrt(n_wall * H / (4.0 * R)))))
        n_phi = max(4, int(round(n_wall / n_z)))
        n_r = max(1, int(round(n_cap / n_phi)))
    else:
        raise ValueError(f"shell_lumps: split must be one of {', '.join(SPLITS)}, got {split!r}")
    return n_phi, n_z, n_r


def _gauss_legendre_shell(radius_m, height_m, sigma, n_nodes, split):
    """Lumps (points (N, 3) [m], masses (N,) [kg]) of the Gauss–Legendre × trapezoid cubature of the shell.

    Tested in: tests/test_capsule.py::test_gauss_legendre_converges_spectrally_to_1e12_by_1e4.
    """
    R, H = radius_m, height_m
    n_phi, n_z, n_r = _gauss_legendre_counts(R, H, n_nodes, split)
    dphi = 2.0 * math.pi / n_phi
    j = np.arange(n_phi)

    # side wall: z = H/2 x, x Gauss-Legendre on [-1, 1]; ring k rotated by (k mod 2) dphi/2
    x, w = gauss_legendre(n_z)
    z = 0.5 * H * x
    phi = (j[None, :] + 0.5 * (np.arange(n_z)[:, None] % 2)) * dphi          # (n_z, n_phi)
    p_wall = np.stack([R * np.cos(phi), R * np.sin(phi), np.broadcast_to(z[:, None], phi.shape)], axis=-1)
    m_wall = np.broadcast_to((sigma * R * dphi * 0.5 * H * w)[:, None], phi.shape)

    # end caps: r = R (x + 1)/2, weight (R/2) w r; rings alternate in stagger, the two caps are mirror images
    x, w = gauss_legendre(n_r)
    r = 0.5 * R * (x + 1.0)
    phi_c = (j[None, :] + 0.5 * (np.arange(n_r)[:, None] % 2)) * dphi         # (n_r, n_phi)
    m_ring = sigma * dphi * 0.5 * R * w * r
    xc, yc = r[:, None] * np.cos(phi_c), r[:, None] * np.sin(phi_c)
    m_cap = np.broadcast_to(m_ring[:, None], phi_c.shape)
    parts_p = [p_wall.reshape(-1, 3)]
    parts_m = [m_wall.reshape(-1)]
    for zc in (0.5 * H, -0.5 * H):
        parts_p.append(np.stack([xc, yc, np.full(xc.shape, zc)], axis=-1).reshape(-1, 3))
        parts_m.append(m_cap.reshape(-1))
    return np.concatenate(parts_p), np.concatenate(parts_m)


def _equal_cell_counts(radius_m, height_m, n_nodes):
    """Cell counts (n_phi, n_z, n_r) for about ``n_nodes`` cells of (nearly) equal area a = A / n_nodes.

    Wall: square-ish cells of side √a; caps: rings of width Δr with πΔr²/3 = a (3(2k−1) sectors in ring k).
    Tested in: tests/test_capsule.py::test_equal_cells_are_equal_within_each_part.
    """
    a_wall, a_cap = shell_area(radius_m, height_m)
    a = (a_wall + 2.0 * a_cap) / n_nodes
    side = math.sqrt(a)
    n_z = max(1, int(round(height_m / side)))
    n_phi = max(3, int(round(2.0 * math.pi * radius_m / side)))
    n_r = max(1, int(round(radius_m / math.sqrt(3.0 * a / math.pi))))
    return n_phi, n_z, n_r


def annular_sector_centroid(r1: float, r2: float, alpha: float) -> float:
    """Distance from the centre [m] of the centroid of the annular sector r1 ≤ r ≤ r2 [m], opening ``alpha`` [rad]:
    r_c = (2/3) (r2³ − r1³)/(r2² − r1²) · sin(α/2)/(α/2).

    Source: textbook closed form (∫r² dr dψ cos ψ / ∫r dr dψ).
    Tested in: tests/test_capsule.py::test_annular_sector_centroid_matches_quadrature.
    """
    return (2.0 / 3.0) * (r2 ** 3 - r1 ** 3) / (r2 ** 2 - r1 ** 2) * math.sin(alpha / 2) / (alpha / 2)


def _equal_cell_shell(radius_m, height_m, sigma, n_nodes):
    """Lumps (points (N, 3) [m], masses (N,) [kg]) of the equal-cell mid-point rule on the shell.

    Tested in: tests/test_capsule.py::test_equal_cells_converge_as_one_over_n.
    """
    R, H = radius_m, height_m
    n_phi, n_z, n_r = _equal_cell_counts(R, H, n_nodes)
    dphi, dz = 2.0 * math.pi / n_phi, H / n_z
    phi = (np.arange(n_phi) + 0.5) * dphi
    z = -0.5 * H + (np.arange(n_z) + 0.5) * dz
    PHI, Z = np.meshgrid(phi, z)
    p_wall = np.stack([R * np.cos(PHI), R * np.sin(PHI), Z], axis=-1).reshape(-1, 3)
    m_wall = np.full(n_z * n_phi, sigma * R * dphi * dz)

    dr = R / n_r
    xs, ys = [], []
    for k in range(1, n_r + 1):
        n_sec = 3 * (2 * k - 1)
        alpha = 2.0 * math.pi / n_sec
        r1, r2 = (k - 1) * dr, k * dr
        r_c = annular_sector_centroid(r1, r2, alpha)         # of the sector [r1, r2] x [psi, psi + alpha]
        psi = (np.arange(n_sec) + 0.5) * alpha
        xs.append(r_c * np.cos(psi))
        ys.append(r_c * np.sin(psi))
    xc, yc = np.concatenate(xs), np.concatenate(ys)
    m_cell = sigma * math.pi * dr ** 2 / 3.0
    parts_p, parts_m = [p_wall], [m_wall]
    for zc in (0.5 * H, -0.5 * H):
        parts_p.append(np.stack([xc, yc, np.full(xc.shape, zc)], axis=-1))
        parts_m.append(np.full(xc.shape, m_cell))
    return np.concatenate(parts_p), np.concatenate(parts_m)


def shell_lumps(radius_m: float, height_m: float, mass_kg: float, n_nodes: int,
                method: str = "gauss-legendre", *, split: str = "resolution") -> Lumps:
    """Lumps of a thin closed cylindrical shell centred on Ko, axis Kz (uniform areal density over wall + caps).

    ``radius_m`` R [m], ``height_m`` H [m], ``mass_kg`` M [kg]; ``n_nodes`` (≥ 16): the approximate total number
    of lumps (the exact count follows from rounding the per-part counts); ``method``: ``"gauss-legendre"`` or
    ``"equal-cells"`` (see the module docstring); ``split`` (Gauss–Legendre only): how the budget is shared
    between wall and caps, ``"resolution"`` or ``"area"`` (see :func:`_gauss_legendre_counts`).
    Returns :class:`Lumps` with positions in K [m]; the masses add up to M to rounding.

    Source: the paper's "Overview" (the capsule as a discrete ensemble of lumped masses); the cubatures are
    textbook.  Tested in: tests/test_capsule.py::test_lumps_shapes_mass_and_on_surface.
    """
    _check_shell(radius_m, height_m, mass_kg, n_nodes)
    a_wall, a_cap = shell_area(radius_m, height_m)
    sigma = mass_kg / (a_wall + 2.0 * a_cap)
    if method == "gauss-legendre":
        p, m = _gauss_legendre_shell(radius_m, height_m, sigma, int(n_nodes), split)
    elif method == "equal-cells":
        p, m = _equal_cell_shell(radius_m, height_m, sigma, int(n_nodes))
    else:
        raise ValueError(f"shell_lumps: method must be one of {', '.join(METHODS)}, got {method!r}")
    return Lumps(p_KL_K=np.ascontiguousarray(p, dtype=float), mass_kg=np.ascontiguousarray(m, dtype=float))
