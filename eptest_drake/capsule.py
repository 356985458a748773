"""The capsule as lumped point masses: a thin closed cylindrical shell (plus optional extra point masses).

Geometry (frame K, DESIGN.md §3): origin Ko at the shell's geometric centre, Kz its symmetry axis.  The shell has
radius R, height H and a uniform areal density σ = M / (2πRH + 2πR²) over the side wall (ρ = R, |z| ≤ H/2) and
both flat end caps (z = ±H/2, ρ ≤ R).  All lengths [m], masses [kg], accelerations [m/s²].

The continuous shell is replaced by lumps (a cubature of the surface integral) with masses σ × weight:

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

Sign conventions used by the field helpers (for a field point p and lumps L_i, u_i = p_KL_K[i] − p):

- potential energy per unit mass  φ(p) = −G Σ m_i / |u_i|                              [m²/s²]
- gravitational acceleration      g(p) = −∇φ = G Σ m_i u_i / |u_i|³                   [m/s²]
- gravity-gradient tensor         Γ_jk(p) = ∂g_j/∂p_k = G Σ m_i (3 u_j u_k − δ_jk |u|²)/|u|⁵   [1/s²]

:func:`shell_field_reference` (and its gradient/potential siblings) computes the same quantities for the
continuous shell independently of any lumping: the integral across one coordinate is done in closed form and
the remaining periodic angle integral adaptively with :func:`scipy.integrate.quad` (relative accuracy ~1e-14).
"""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass

import numpy as np
from scipy import integrate

from .constants import G
from .schema import ConfigError

__all__ = [
    "Lumps", "METHODS", "SPLITS", "shell_lumps", "gauss_legendre", "capsule_lumps", "shell_area",
    "lump_potential", "lump_acceleration", "lump_gravity_gradient",
    "shell_field_reference", "shell_gradient_reference", "shell_potential_reference",
    "convergence_table", "fit_loglog_slope", "check_inside", "min_distance",
]

METHODS = ("gauss-legendre", "equal-cells")


@dataclass
class Lumps:
    """Lumped point masses fixed to the capsule.

    ``p_KL_K``: (N, 3) float array, position of each lump from Ko expressed in K [m].
    ``mass_kg``: (N,) float array, each lump's mass [kg].
    """
    p_KL_K: np.ndarray
    mass_kg: np.ndarray


# ---------------------------------------------------------------------------------------------- discretisation
def shell_area(radius_m: float, height_m: float) -> tuple[float, float]:
    """Areas of the side wall and of ONE end cap [m²]: (2πRH, πR²)."""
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
    a smooth integral came out ~6e-14 relative wrong at n = 258 (docs/capsule.md).  Here their nodes are taken as a
    start, refined by two Newton steps on P_n (three-term recurrence), and the weights recomputed as
    2 / ((1 − x²) P_n'(x)²); the rule then integrates to ~1e-16 at any n.
    """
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
    """
    a_wall, a_cap = shell_area(radius_m, height_m)
    a = (a_wall + 2.0 * a_cap) / n_nodes
    side = math.sqrt(a)
    n_z = max(1, int(round(height_m / side)))
    n_phi = max(3, int(round(2.0 * math.pi * radius_m / side)))
    n_r = max(1, int(round(radius_m / math.sqrt(3.0 * a / math.pi))))
    return n_phi, n_z, n_r


def _equal_cell_shell(radius_m, height_m, sigma, n_nodes):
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
        # centroid of the annular sector [r1, r2] x [psi, psi + alpha]
        r_c = (2.0 / 3.0) * (r2 ** 3 - r1 ** 3) / (r2 ** 2 - r1 ** 2) * math.sin(alpha / 2) / (alpha / 2)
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


def capsule_lumps(cfg) -> Lumps:
    """Lumps of the capsule described by a :class:`~eptest_drake.config.CapsuleConfig`.

    The shell (``radius_m``, ``height_m``, ``mass_kg``, ``n_nodes``, ``discretization``) followed by every entry
    of ``extra_point_masses`` as one lump at ``p_KM_K_m`` (its mass adds to the shell's ``mass_kg``).
    """
    shell = shell_lumps(cfg.radius_m, cfg.height_m, cfg.mass_kg, cfg.n_nodes, cfg.discretization)
    extras = list(cfg.extra_point_masses)
    if not extras:
        return shell
    p = np.array([list(map(float, e.p_KM_K_m)) for e in extras], dtype=float).reshape(-1, 3)
    m = np.array([float(e.mass_kg) for e in extras], dtype=float)
    return Lumps(p_KL_K=np.concatenate([shell.p_KL_K, p]), mass_kg=np.concatenate([shell.mass_kg, m]))


# ---------------------------------------------------------------------------------------------- lump fields
def _rel(lumps: Lumps, p_K) -> tuple[np.ndarray, np.ndarray]:
    """u_i = L_i − p as a contiguous (3, N) array (so that sums over lumps run along the contiguous axis and
    numpy's pairwise summation keeps the rounding error ~ε log N), and the masses (N,)."""
    p = np.asarray(p_K, dtype=float).reshape(3, 1)
    u = np.ascontiguousarray(np.asarray(lumps.p_KL_K, dtype=float).T) - p
    return u, np.asarray(lumps.mass_kg, dtype=float)


def lump_potential(lumps: Lumps, p_K) -> float:
    """φ(p) = −G Σ m_i/|L_i − p| [m²/s²] at ``p_K`` (3,) [m, in K]."""
    u, m = _rel(lumps, p_K)
    return float(-G * np.sum(m / np.sqrt(np.sum(u * u, axis=0))))


def lump_acceleration(lumps: Lumps, p_K) -> np.ndarray:
    """g(p) = G Σ m_i (L_i − p)/|L_i − p|³: (3,) [m/s², in K] at ``p_K`` (3,) [m, in K]."""
    u, m = _rel(lumps, p_K)
    d2 = np.sum(u * u, axis=0)
    return G * np.sum(u * (m / (d2 * np.sqrt(d2))), axis=1)


def lump_gravity_gradient(lumps: Lumps, p_K) -> np.ndarray:
    """Γ_jk = ∂g_j/∂p_k = G Σ m_i (3 u_j u_k − δ_jk |u|²)/|u|⁵, u = L_i − p: (3, 3) [1/s², in K]."""
    u, m = _rel(lumps, p_K)
    d2 = np.sum(u * u, axis=0)
    w5 = m / (d2 * d2 * np.sqrt(d2))
    T = np.empty((3, 3))
    for j in range(3):
        for k in range(j, 3):
            T[j, k] = T[k, j] = np.sum((3.0 * u[j] * u[k] - (d2 if j == k else 0.0)) * w5)
    return G * T


def min_distance(lumps: Lumps, p_K) -> float:
    """Smallest distance [m] from the point ``p_K`` (3,) [m, in K] to any lump."""
    u, _ = _rel(lumps, p_K)
    return float(np.sqrt(np.min(np.sum(u * u, axis=0))))


# ---------------------------------------------------------------------------------------------- reference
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
    """Integrand in φ of the wall integral after the closed-form z integral (dimensionless σ = G = 1)."""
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
    plane, after the closed-form s integral from 0 to the rim S(ψ) (dimensionless σ = G = 1)."""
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
    """
    return _shell_reference(radius, height, mass, p_K, "accel")


def shell_gradient_reference(radius: float, height: float, mass: float, p_K) -> np.ndarray:
    """Gravity-gradient tensor Γ_jk = ∂g_j/∂p_k (3, 3) [1/s², in K] of the continuous shell at interior ``p_K``
    (same method as :func:`shell_field_reference`)."""
    return _shell_reference(radius, height, mass, p_K, "gradient").reshape(3, 3)


def shell_potential_reference(radius: float, height: float, mass: float, p_K) -> float:
    """Potential φ(p) = −G ∫ σ dA/|r − p| [m²/s²] of the continuous shell at interior ``p_K`` (3,) [m, in K]."""
    return float(_shell_reference(radius, height, mass, p_K, "potential")[0])


# ---------------------------------------------------------------------------------------------- convergence
def convergence_table(cfg, p_K_m, n_list, method: str | None = None) -> list[dict]:
    """Convergence of the lumped capsule's acceleration (and gradient tensor) at ``p_K_m`` with the node count.

    ``cfg``: a CapsuleConfig (its ``discretization`` is used unless ``method`` is given); ``p_K_m`` (3,) [m, in
    K], strictly inside; ``n_list``: requested ``n_nodes`` values.  The reference is the continuous shell
    (:func:`shell_field_reference`, :func:`shell_gradient_reference`) plus the exact field of the extra point
    masses.  Returns one dict per entry, all plain Python types (ready for ``json.dump``/``csv.DictWriter``):

    ``n_nodes`` (requested), ``n_lumps`` (actual shell lumps), ``method``, ``accel_m_s2`` ([gx, gy, gz]),
    ``rel_error`` (|g_N − g_ref| / |g_ref|), ``gradient_rel_error`` (‖Γ_N − Γ_ref‖_F / ‖Γ_ref‖_F).
    """
    method = cfg.discretization if method is None else method
    p = np.asarray(p_K_m, dtype=float).reshape(3)
    g_ref = shell_field_reference(cfg.radius_m, cfg.height_m, cfg.mass_kg, p)
    T_ref = shell_gradient_reference(cfg.radius_m, cfg.height_m, cfg.mass_kg, p)
    extras = [(float(e.mass_kg), np.asarray(e.p_KM_K_m, dtype=float)) for e in cfg.extra_point_masses]
    if extras:
        ex = Lumps(p_KL_K=np.array([q for _, q in extras]).reshape(-1, 3), mass_kg=np.array([m for m, _ in extras]))
        g_ref = g_ref + lump_acceleration(ex, p)
        T_ref = T_ref + lump_gravity_gradient(ex, p)
    rows = []
    for n in n_list:
        shell = shell_lumps(cfg.radius_m, cfg.height_m, cfg.mass_kg, int(n), method)
        lumps = shell
        if extras:
            lumps = Lumps(p_KL_K=np.concatenate([shell.p_KL_K, ex.p_KL_K]),
                          mass_kg=np.concatenate([shell.mass_kg, ex.mass_kg]))
        g = lump_acceleration(lumps, p)
        T = lump_gravity_gradient(lumps, p)
        rows.append({
            "n_nodes": int(n),
            "n_lumps": int(shell.mass_kg.size),
            "method": str(method),
            "accel_m_s2": [float(v) for v in g],
            "rel_error": float(np.linalg.norm(g - g_ref) / np.linalg.norm(g_ref)),
            "gradient_rel_error": float(np.linalg.norm(T - T_ref) / np.linalg.norm(T_ref)),
        })
    return rows


def fit_loglog_slope(n, err) -> float:
    """Least-squares slope of log(err) against log(n) (the algebraic convergence order; −1 means 1/N)."""
    n, err = np.asarray(n, dtype=float), np.asarray(err, dtype=float)
    return float(np.polyfit(np.log(n), np.log(err), 1)[0])


# ---------------------------------------------------------------------------------------------- validation
def check_inside(cfg, p_K_m, radius_m: float, field: str = "gravity.p_KB_K_m") -> None:
    """Raise ValueError (:class:`~eptest_drake.config.ConfigError`) unless the sphere of ``radius_m`` [m] about
    ``p_K_m`` (3,) [m, in K] lies strictly inside the capsule shell ``cfg`` (a CapsuleConfig) and contains none
    of its extra point masses.  The one-line message names ``field``, e.g. ``"gravity.p_KB_K_m: proof mass
    (bounding radius 0.05 m) intersects the capsule wall (side wall 0.02 m from the centre)"``.
    """

    p = [float(v) for v in p_K_m]
    what = f"{field}: proof mass (bounding radius {radius_m:g} m)"
    if len(p) != 3 or not all(math.isfinite(v) for v in p):
        raise ConfigError(f"{field}: must be 3 finite numbers, got {list(p_K_m)}")
    if not (math.isfinite(radius_m) and radius_m >= 0):
        raise ConfigError(f"{what}: the bounding radius must be >= 0")
    rho = math.hypot(p[0], p[1])
    d_wall = cfg.radius_m - rho
    d_cap = 0.5 * cfg.height_m - abs(p[2])
    cap = "top end cap" if p[2] > 0 else "bottom end cap"
    if d_wall < 0 or d_cap < 0:
        raise ConfigError(f"{what} has its centre {p} outside the capsule "
                          f"(R = {cfg.radius_m:g} m, H = {cfg.height_m:g} m)")
    if d_wall <= radius_m:
        raise ConfigError(f"{what} intersects the capsule wall (side wall {d_wall:.6g} m from the centre)")
    if d_cap <= radius_m:
        raise ConfigError(f"{what} intersects the capsule wall ({cap} {d_cap:.6g} m from the centre)")
    for i, e in enumerate(cfg.extra_point_masses):
        d = math.dist(p, [float(v) for v in e.p_KM_K_m])
        if d <= radius_m:
            raise ConfigError(f"{what} contains gravity.capsule.extra_point_masses[{i}] "
                              f"({d:.6g} m from the centre)")
