"""Tests of eptest_drake.capsule: the lumped capsule shell, its continuous-shell reference, convergence, checks.

Expected values come from closed forms (ring / disk on the axis, a point mass, Gauss–Legendre exactness),
symmetry (the field vanishes at the centre), an independent brute-force scipy ``dblquad`` of the surface
integral, or finite differences — never from the code under test.
"""

import csv
import io
import json
import math

import numpy as np
import pytest
from scipy import integrate

from eptest_drake import capsule as cap
from eptest_drake.capsule import shell as cap_shell
from eptest_drake.config import CapsuleConfig, ConfigError, PointMassConfig
from eptest_drake.model.constants import G

R, H, M = 0.75, 3.0, 500.0
AREA = 2 * math.pi * R * H + 2 * math.pi * R ** 2
SIGMA = M / AREA
P_WORST = np.array([0.0, 0.1, -0.5])        # gravity.p_KB_K_m default
SCALE_G = G * M / R ** 2                     # a natural acceleration scale [m/s^2]


# ------------------------------------------------------------------------------------------ closed forms
def axis_gz(z0):
    """g_z on the axis at height z0: side wall as a stack of rings, each cap a uniform disk (closed forms)."""
    wall = 2 * math.pi * R * SIGMA * G * (1 / math.hypot(R, -H / 2 - z0) - 1 / math.hypot(R, H / 2 - z0))

    def disk(h):  # disk at signed height h above the point
        return 2 * math.pi * G * SIGMA * math.copysign(1.0, h) * (1 - abs(h) / math.hypot(h, R))

    return wall + disk(H / 2 - z0) + disk(-H / 2 - z0)


def axis_dgz_dz(z0):
    """d g_z / d z0 on the axis, differentiating the closed forms of :func:`axis_gz` by hand."""
    def ring_term(u):  # d/dz0 of 1/sqrt(R^2 + (c - z0)^2) with u = c - z0
        return u / (R * R + u * u) ** 1.5

    wall = 2 * math.pi * R * SIGMA * G * (ring_term(-H / 2 - z0) - ring_term(H / 2 - z0))

    def ddisk(h):  # d/dz0 [sign(h)(1 - |h|/sqrt(h^2+R^2))] = R^2 / (h^2+R^2)^{3/2}  (dh/dz0 = -1)
        return 2 * math.pi * G * SIGMA * R * R / (h * h + R * R) ** 1.5

    return wall + ddisk(H / 2 - z0) + ddisk(-H / 2 - z0)


def axis_potential(z0):
    """φ on the axis: −Gσ [2πR asinh((c − z0)/R) over the wall, 2π(√(h²+R²) − |h|) per cap]."""
    wall = -G * SIGMA * 2 * math.pi * R * (math.asinh((H / 2 - z0) / R) - math.asinh((-H / 2 - z0) / R))
    caps = sum(-G * SIGMA * 2 * math.pi * (math.hypot(h, R) - abs(h)) for h in (H / 2 - z0, -H / 2 - z0))
    return wall + caps


def brute_force_accel(p):
    """g(p) of the continuous shell by a plain 2-D adaptive dblquad over each surface (no closed-form step)."""
    opts = dict(epsabs=1e-13, epsrel=1e-12)
    out = np.zeros(3)
    for i in range(3):
        def wall(z, phi):
            u = np.array([R * math.cos(phi), R * math.sin(phi), z]) - p
            return u[i] / np.linalg.norm(u) ** 3 * R

        val = integrate.dblquad(wall, 0, 2 * math.pi, -H / 2, H / 2, **opts)[0]
        for zc in (H / 2, -H / 2):
            def disk(r, phi, zc=zc):
                u = np.array([r * math.cos(phi), r * math.sin(phi), zc]) - p
                return u[i] / np.linalg.norm(u) ** 3 * r

            val += integrate.dblquad(disk, 0, 2 * math.pi, 0, R, **opts)[0]
        out[i] = G * SIGMA * val
    return out


# ------------------------------------------------------------------------------------------ lumps
@pytest.mark.parametrize("method", cap.METHODS)
@pytest.mark.parametrize("n", [16, 500, 20000])
def test_lumps_shapes_mass_and_on_surface(method, n):
    L = cap.shell_lumps(R, H, M, n, method)
    N = L.mass_kg.shape[0]
    assert L.p_KL_K.shape == (N, 3) and L.mass_kg.shape == (N,)
    if n >= 500:
        assert abs(N - n) < 0.05 * n
    assert np.all(L.mass_kg > 0)
    assert math.isclose(L.mass_kg.sum(), M, rel_tol=1e-14)
    rho = np.hypot(L.p_KL_K[:, 0], L.p_KL_K[:, 1])
    z = L.p_KL_K[:, 2]
    on_wall = np.isclose(rho, R, rtol=0, atol=1e-14) & (np.abs(z) <= H / 2)
    on_cap = np.isclose(np.abs(z), H / 2, rtol=0, atol=1e-14) & (rho <= R)
    assert np.all(on_wall | on_cap)
    # masses split between wall and caps by area (uniform sigma), exactly
    assert math.isclose(L.mass_kg[on_wall & ~on_cap].sum(), SIGMA * 2 * math.pi * R * H, rel_tol=1e-13)


def test_equal_cells_are_equal_within_each_part():
    L = cap.shell_lumps(R, H, M, 5000, "equal-cells")
    on_cap = np.isclose(np.abs(L.p_KL_K[:, 2]), H / 2)
    for part in (on_cap, ~on_cap):
        m = L.mass_kg[part]
        assert np.ptp(m) <= 1e-15 * m.max()
    # wall and cap cells are the same size to within the rounding of the cell counts
    assert abs(L.mass_kg[on_cap][0] / L.mass_kg[~on_cap][0] - 1) < 0.1


@pytest.mark.parametrize("r1, r2, alpha", [(0.0, 0.1, 2 * math.pi / 3), (0.2, 0.25, 2 * math.pi / 15),
                                            (0.7, 0.75, 0.01)])
def test_annular_sector_centroid_matches_quadrature(r1, r2, alpha):
    # the equal-cell cap lump sits at the sector's centroid: ∫ r cos ψ dA / ∫ dA over |ψ| ≤ α/2, by dblquad
    num = integrate.dblquad(lambda r, psi: r * r * math.cos(psi), -alpha / 2, alpha / 2, r1, r2,
                            epsabs=0, epsrel=1e-13)[0]
    area = 0.5 * alpha * (r2 ** 2 - r1 ** 2)
    assert cap_shell.annular_sector_centroid(r1, r2, alpha) == pytest.approx(num / area, rel=1e-12)


@pytest.mark.parametrize("method", cap.METHODS)
def test_field_vanishes_at_centre_by_symmetry(method):
    L = cap.shell_lumps(R, H, M, 3000, method)
    g = cap.lump_acceleration(L, [0.0, 0.0, 0.0])
    assert np.linalg.norm(g) < 1e-15 * SCALE_G
    T = cap.lump_gravity_gradient(L, [0.0, 0.0, 0.0])
    # axisymmetric and mirror symmetric: diagonal with T_xx = T_yy, traceless
    assert np.allclose(T - np.diag(np.diag(T)), 0.0, atol=1e-15 * abs(T[2, 2]))
    assert math.isclose(T[0, 0], T[1, 1], rel_tol=1e-12)


def test_extra_point_mass_appears_exactly():
    q, m = [0.2, -0.1, 0.3], 2.5
    cfg = CapsuleConfig(n_nodes=2000, extra_point_masses=[PointMassConfig(mass_kg=m, p_KM_K_m=q)])
    L = cap.capsule_lumps(cfg)
    shell = cap.shell_lumps(R, H, M, 2000)
    assert L.mass_kg.size == shell.mass_kg.size + 1
    assert L.mass_kg[-1] == m and list(L.p_KL_K[-1]) == q
    assert math.isclose(L.mass_kg.sum(), M + m, rel_tol=1e-14)
    p = P_WORST
    u = np.array(q) - p
    g_point = G * m * u / np.linalg.norm(u) ** 3
    diff = cap.lump_acceleration(L, p) - cap.lump_acceleration(shell, p)
    assert np.allclose(diff, g_point, rtol=1e-12, atol=1e-12 * np.linalg.norm(g_point))


def test_capsule_lumps_uses_config_fields():
    cfg = CapsuleConfig(radius_m=0.5, height_m=1.0, mass_kg=100.0, n_nodes=800, discretization="equal-cells")
    L = cap.capsule_lumps(cfg)
    assert math.isclose(L.mass_kg.sum(), 100.0, rel_tol=1e-14)
    assert np.max(np.hypot(L.p_KL_K[:, 0], L.p_KL_K[:, 1])) <= 0.5 + 1e-15
    assert math.isclose(np.max(np.abs(L.p_KL_K[:, 2])), 0.5)


def test_bad_inputs_raise():
    with pytest.raises(ValueError, match="method"):
        cap.shell_lumps(R, H, M, 100, "monte-carlo")
    with pytest.raises(ValueError, match="n_nodes"):
        cap.shell_lumps(R, H, M, 4)
    with pytest.raises(ValueError, match="radius_m"):
        cap.shell_lumps(-1.0, H, M, 100)
    with pytest.raises(ValueError, match="split"):
        cap.shell_lumps(R, H, M, 100, split="volume")
    with pytest.raises(ValueError, match="inside"):
        cap.shell_field_reference(R, H, M, [0.0, 0.0, 2.0])


# ------------------------------------------------------------------------------------------ field helpers
def test_lump_field_helpers_point_mass_closed_form_and_derivatives():
    L = cap.Lumps(p_KL_K=np.array([[1.0, 2.0, -0.5]]), mass_kg=np.array([3.0]))
    p = np.array([0.1, -0.2, 0.3])
    u = L.p_KL_K[0] - p
    d = np.linalg.norm(u)
    assert math.isclose(cap.lump_potential(L, p), -G * 3.0 / d, rel_tol=1e-15)
    assert np.allclose(cap.lump_acceleration(L, p), G * 3.0 * u / d ** 3, rtol=1e-15, atol=0)
    T_exact = G * 3.0 * (3 * np.outer(u, u) - np.eye(3) * d * d) / d ** 5
    assert np.allclose(cap.lump_gravity_gradient(L, p), T_exact, rtol=1e-14, atol=0)

    # on a many-lump shell: g = −∇φ and Γ = ∂g/∂p by central differences
    S = cap.shell_lumps(R, H, M, 2000)
    h = 1e-4
    g = cap.lump_acceleration(S, P_WORST)
    T = cap.lump_gravity_gradient(S, P_WORST)
    for k in range(3):
        e = np.zeros(3)
        e[k] = h
        dphi = (cap.lump_potential(S, P_WORST + e) - cap.lump_potential(S, P_WORST - e)) / (2 * h)
        assert abs(-dphi - g[k]) < 1e-6 * np.linalg.norm(g)
        dg = (cap.lump_acceleration(S, P_WORST + e) - cap.lump_acceleration(S, P_WORST - e)) / (2 * h)
        assert np.allclose(dg, T[:, k], atol=1e-6 * np.linalg.norm(T))
    assert abs(np.trace(T)) < 1e-13 * np.linalg.norm(T)


def test_min_distance():
    L = cap.Lumps(p_KL_K=np.array([[1.0, 0, 0], [0, 3.0, 0], [0, 0, -0.5]]), mass_kg=np.ones(3))
    assert math.isclose(cap.min_distance(L, [0.0, 0.0, 0.1]), 0.6)
    # every lump is on the surface, 0.65 m from the worst point at best; the nearest is within a node spacing
    S = cap.shell_lumps(R, H, M, 20000)
    d = cap.min_distance(S, P_WORST)
    assert R - 0.1 - 1e-12 <= d <= R - 0.1 + 0.03


# ------------------------------------------------------------------------------------------ reference
@pytest.mark.parametrize("z0", [0.0, 0.3, -0.9, 1.3])
def test_reference_on_axis_matches_closed_forms(z0):
    p = [0.0, 0.0, z0]
    g = cap.shell_field_reference(R, H, M, p)
    gz = axis_gz(z0)
    assert abs(g[0]) < 1e-14 * SCALE_G and abs(g[1]) < 1e-14 * SCALE_G
    assert abs(g[2] - gz) <= 1e-13 * SCALE_G
    if z0 != 0.0:
        assert math.isclose(g[2], gz, rel_tol=1e-12)
    T = cap.shell_gradient_reference(R, H, M, p)
    Tzz = axis_dgz_dz(z0)
    assert math.isclose(T[2, 2], Tzz, rel_tol=1e-12)
    assert math.isclose(T[0, 0], -Tzz / 2, rel_tol=1e-12) and math.isclose(T[1, 1], -Tzz / 2, rel_tol=1e-12)
    assert math.isclose(cap.shell_potential_reference(R, H, M, p), axis_potential(z0), rel_tol=1e-13)


def test_reference_off_axis_matches_brute_force_dblquad():
    g_ref = cap.shell_field_reference(R, H, M, P_WORST)
    g_bf = brute_force_accel(P_WORST)
    assert np.linalg.norm(g_ref - g_bf) < 1e-11 * np.linalg.norm(g_bf)
    # symmetry: the worst point lies in the x = 0 mirror plane, so g_x = 0
    assert abs(g_ref[0]) < 1e-15 * np.linalg.norm(g_ref)


def test_reference_gradient_is_derivative_of_reference_field():
    p = np.array([0.3, -0.2, 0.7])
    T = cap.shell_gradient_reference(R, H, M, p)
    assert np.allclose(T, T.T, atol=1e-14 * np.linalg.norm(T))
    assert abs(np.trace(T)) < 1e-13 * np.linalg.norm(T)
    h = 1e-3
    for k in range(3):
        e = np.zeros(3)
        e[k] = h
        # 4th-order central difference: error ~ h^4 g^(5) ~ 1e-12 relative here
        dg = (8 * (cap.shell_field_reference(R, H, M, p + e) - cap.shell_field_reference(R, H, M, p - e))
              - (cap.shell_field_reference(R, H, M, p + 2 * e) - cap.shell_field_reference(R, H, M, p - 2 * e))
              ) / (12 * h)
        assert np.allclose(dg, T[:, k], atol=1e-9 * np.linalg.norm(T))


# ------------------------------------------------------------------------------------------ convergence
def test_gauss_legendre_converges_spectrally_to_1e12_by_1e4():
    rows = cap.convergence_table(CapsuleConfig(), P_WORST, [300, 1000, 3000, 10000], "gauss-legendre")
    err = [r["rel_error"] for r in rows]
    assert err[0] > 1e-5                      # coarse is genuinely coarse: the reference is not the lumps
    assert err[0] > 100 * err[1] > 1e4 * err[2]
    assert err[3] < 1e-12
    assert rows[3]["gradient_rel_error"] < 1e-12


def test_gauss_legendre_converges_near_a_cap_and_resolution_split_beats_area_split():
    p = [0.4, 0.3, 1.1]                        # 0.4 m below the top cap, 0.25 m from the wall
    cfg = CapsuleConfig()
    rows = cap.convergence_table(cfg, p, [30000], "gauss-legendre")
    assert rows[0]["rel_error"] < 1e-12 and rows[0]["gradient_rel_error"] < 1e-12
    g_ref = cap.shell_field_reference(R, H, M, p)
    errs = {}
    for split in cap.SPLITS:
        L = cap.shell_lumps(R, H, M, 3000, split=split)
        errs[split] = np.linalg.norm(cap.lump_acceleration(L, p) - g_ref) / np.linalg.norm(g_ref)
    assert errs["resolution"] < 1e-2 * errs["area"]


def test_equal_cells_converge_as_one_over_n():
    n_list = [1000, 3000, 10000, 30000]
    rows = cap.convergence_table(CapsuleConfig(), P_WORST, n_list, "equal-cells")
    n = [r["n_lumps"] for r in rows]
    err = [r["rel_error"] for r in rows]
    slope = cap.fit_loglog_slope(n, err)
    assert -1.1 < slope < -0.9, slope          # measured: -1.00
    assert err[-1] > 1e-6                      # algebraic, not spectral
    slope_T = cap.fit_loglog_slope(n, [r["gradient_rel_error"] for r in rows])
    assert -1.1 < slope_T < -0.9, slope_T


def test_fit_loglog_slope_closed_form():
    n = np.array([10.0, 100.0, 1000.0])
    assert math.isclose(cap.fit_loglog_slope(n, 3.0 * n ** -1.5), -1.5, rel_tol=1e-12)


def test_convergence_table_is_plain_data_and_includes_extras():
    cfg = CapsuleConfig(extra_point_masses=[PointMassConfig(mass_kg=5.0, p_KM_K_m=[0.3, 0.3, 0.0])])
    rows = cap.convergence_table(cfg, P_WORST, [500, 8000])
    text = json.dumps(rows)
    assert json.loads(text) == rows
    buf = io.StringIO()
    w = csv.DictWriter(buf, fieldnames=list(rows[0]))
    w.writeheader()
    w.writerows(rows)
    assert buf.getvalue().count("\n") == 3
    for r in rows:
        assert type(r["n_nodes"]) is int and type(r["rel_error"]) is float
        assert all(type(v) is float for v in r["accel_m_s2"]) and len(r["accel_m_s2"]) == 3
    # with the extra mass in both the lumps and the reference, the table still converges
    assert rows[1]["rel_error"] < 1e-12


def test_gauss_legendre_rule_exact_and_accurate_at_large_n():
    for n in (1, 2, 5, 40):
        x, w = cap.gauss_legendre(n)
        for k in range(2 * n):                 # exact for degree <= 2n - 1
            exact = 2.0 / (k + 1) if k % 2 == 0 else 0.0
            assert abs(w @ x ** k - exact) < 1e-14
    a = 0.3
    exact = 2 * math.atan(1 / a) / a
    for n in (258, 500):                       # numpy's leggauss is ~2e-14 off here
        x, w = cap.gauss_legendre(n)
        assert abs(w @ (1 / (x * x + a * a)) - exact) < 2e-15 * exact


# ------------------------------------------------------------------------------------------ checks
def test_check_inside_accepts_default_and_names_field():
    cfg = CapsuleConfig()
    cap.check_inside(cfg, P_WORST, 0.05)
    with pytest.raises(ConfigError, match=r"^gravity\.p_KB_K_m: proof mass \(bounding radius 0\.05 m\) "
                                          r"intersects the capsule wall \(side wall"):
        cap.check_inside(cfg, [0.0, 0.72, 0.0], 0.05)
    with pytest.raises(ValueError, match="bottom end cap"):
        cap.check_inside(cfg, [0.0, 0.0, -1.46], 0.05)
    with pytest.raises(ValueError, match="top end cap"):
        cap.check_inside(cfg, [0.0, 0.0, 1.5], 0.0)          # touching is not strictly inside
    with pytest.raises(ValueError, match="outside the capsule"):
        cap.check_inside(cfg, [0.0, 0.9, 0.0], 0.05)
    with pytest.raises(ValueError, match="^detector.A.shape: "):
        cap.check_inside(cfg, [0.7, 0.0, 0.0], 0.06, field="detector.A.shape")
    cfg_x = CapsuleConfig(extra_point_masses=[PointMassConfig(mass_kg=1.0, p_KM_K_m=[0.0, 0.12, -0.5])])
    with pytest.raises(ValueError, match=r"extra_point_masses\[0\]"):
        cap.check_inside(cfg_x, P_WORST, 0.05)
    try:
        cap.check_inside(cfg, [0.0, 0.72, 0.0], 0.05)
    except ValueError as e:
        assert "\n" not in str(e)
