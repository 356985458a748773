"""Tests of eptest_drake.shapes: closed forms vs independent quadrature, textbook moments, imperfections,
equal-moment sizing, the paper's ΔL/L note, input errors.

Expected values come from textbook formulas written out here (not from the module's output); the
quadrature point clouds are an independent numerical route to the same integrals.
"""

import dataclasses
import math

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from eptest_drake import shapes
from eptest_drake.config import ProofMassConfig, default_config, pair_proof_masses
from eptest_drake.model.inertia import from_point_cloud

MASS = 1.3
SHAPES = {
    "solid_cylinder": dict(radius_m=0.04, length_m=0.07),
    "hollow_cylinder": dict(radius_m=0.05, inner_radius_m=0.035, length_m=0.1),
    "dumbbell": dict(radius_m=0.03, length_m=0.02, rod_radius_m=0.01, rod_length_m=0.04),
    "box": dict(size_m=[0.05, 0.03, 0.04]),
    "sphere": dict(radius_m=0.04),
}
HALF_SIZE = {"solid_cylinder": 0.04, "hollow_cylinder": 0.05, "dumbbell": 0.04, "box": 0.025, "sphere": 0.04}


def _order_grid(n):
    i = np.arange(n + 1)
    return i[:, None, None] + i[None, :, None] + i[None, None, :]


def assert_integrals_close(J, Jref, mass, ell, n, rtol=1e-13, atol_rel=1e-14):
    """Entry-wise: |J − Jref| ≤ rtol |Jref| + atol_rel · mass · ell^k (k = p + q + r), for every k ≤ n."""
    k = _order_grid(n)
    scale = mass * ell ** k
    bad = (np.abs(J - Jref) > rtol * np.abs(Jref) + atol_rel * scale) & (k <= n)
    if bad.any():
        idx = np.argwhere(bad)[0]
        raise AssertionError(f"J{tuple(idx)}: {J[tuple(idx)]!r} vs {Jref[tuple(idx)]!r} "
                             f"({bad.sum()} entries off)")


# ------------------------------------------------------------------------------------------ closed vs quadrature
@pytest.mark.parametrize("kind", list(SHAPES))
def test_closed_form_matches_quadrature_to_order_6(kind):
    n = 6
    cf = shapes.uniform_body(kind, MASS, n, **SHAPES[kind])
    P, W = shapes.quadrature(kind, MASS, 6, **SHAPES[kind])     # exact to order 2*6-3 = 9
    q = from_point_cloud(P, W, n)
    assert_integrals_close(cf.J, q.J, MASS, HALF_SIZE[kind], n)
    # not vacuous: some entries at every even order are non-zero
    for k in range(0, n + 1, 2):
        assert np.abs(cf.tensor(k)).max() > 1e-3 * MASS * HALF_SIZE[kind] ** k


@pytest.mark.parametrize("kind", ["dumbbell", "sphere", "hollow_cylinder"])
def test_closed_form_matches_quadrature_order_8(kind):
    n = 8
    cf = shapes.uniform_body(kind, MASS, n, **SHAPES[kind])
    P, W = shapes.quadrature(kind, MASS, 8, **SHAPES[kind])
    q = from_point_cloud(P, W, n)
    assert_integrals_close(cf.J, q.J, MASS, HALF_SIZE[kind], n, rtol=5e-13)


def test_underresolved_quadrature_is_detected():
    # guard that the comparison can fail: 2 nodes per axis cannot integrate x^4 exactly
    kind = "solid_cylinder"
    cf = shapes.uniform_body(kind, MASS, 4, **SHAPES[kind])
    q = from_point_cloud(*shapes.quadrature(kind, MASS, 2, **SHAPES[kind]), 4)
    with pytest.raises(AssertionError):
        assert_integrals_close(cf.J, q.J, MASS, HALF_SIZE[kind], 4)


def test_higher_order_is_consistent_with_lower_order():
    for kind, dims in SHAPES.items():
        hi = shapes.uniform_body(kind, MASS, 9, **dims)
        lo = shapes.uniform_body(kind, MASS, 5, **dims)
        keep = _order_grid(5) <= 5       # (InertiaIntegrals.truncated keeps the order > 5 corner entries)
        np.testing.assert_allclose(hi.J[:6, :6, :6][keep], lo.J[keep], rtol=1e-14, atol=0)


def test_order_8_for_every_shape_and_imperfection():
    # (speed is measured by `eptest-drake bench`, not asserted here)
    pm = default_config().detector.A.proof_mass()          # dumbbell with equal-moment sizing
    pm = dataclasses.replace(pm, density_gradient_rel=1e-4, delta_length_rel=1e-4, p_BoBcm_B_m=[1e-6, 0, 0])
    J = shapes.body_from_config(pm, 8)
    assert J.order == 8 and np.all(np.isfinite(J.J)) and J.J[8, 0, 0] > 0
    for kind, dims in SHAPES.items():
        Jk = shapes.uniform_body(kind, MASS, 8, **dims)
        assert Jk.order == 8 and Jk.J[0, 8, 0] > 0 and Jk.mass == pytest.approx(MASS)


# ------------------------------------------------------------------------------------------ textbook values
def test_solid_cylinder_textbook():
    m, R, L = 2.0, 0.03, 0.08
    b = shapes.solid_cylinder(m, R, L, 4)
    assert b.mass == pytest.approx(m, rel=1e-15)
    np.testing.assert_allclose(np.diag(b.second_moments), [m * L ** 2 / 12, m * R ** 2 / 4, m * R ** 2 / 4],
                               rtol=1e-14)
    # fourth moments: ∫x⁴ = m L⁴/80, ∫y⁴ = m R⁴/8, ∫y²z² = m R⁴/24, ∫x²y² = m L² R²/48
    assert b.J[4, 0, 0] == pytest.approx(m * L ** 4 / 80, rel=1e-14)
    assert b.J[0, 4, 0] == pytest.approx(m * R ** 4 / 8, rel=1e-14)
    assert b.J[0, 0, 4] == pytest.approx(m * R ** 4 / 8, rel=1e-14)
    assert b.J[0, 2, 2] == pytest.approx(m * R ** 4 / 24, rel=1e-14)
    assert b.J[2, 2, 0] == pytest.approx(m * L ** 2 * R ** 2 / 48, rel=1e-14)


def test_hollow_cylinder_textbook():
    m, R, r, L = 1.0, 0.05, 0.04, 0.1
    b = shapes.hollow_cylinder(m, R, r, L, 2)
    assert b.mass == pytest.approx(m, rel=1e-15)
    np.testing.assert_allclose(np.diag(b.second_moments),
                               [m * L ** 2 / 12, m * (R ** 2 + r ** 2) / 4, m * (R ** 2 + r ** 2) / 4], rtol=1e-14)
    assert shapes.hollow_cylinder_volume(R, r, L) == pytest.approx(math.pi * (R * R - r * r) * L, rel=1e-15)


def test_sphere_textbook():
    m, R = 3.0, 0.05
    b = shapes.sphere(m, R, 4)
    assert b.mass == pytest.approx(m, rel=1e-15)
    # I = 2/5 m R² about any axis → each ∫x_i² dm = m R²/5
    np.testing.assert_allclose(np.diag(b.second_moments), [m * R ** 2 / 5] * 3, rtol=1e-14)
    np.testing.assert_allclose(np.diag(b.inertia_tensor), [2 * m * R ** 2 / 5] * 3, rtol=1e-14)
    assert b.J[4, 0, 0] == pytest.approx(3 * m * R ** 4 / 35, rel=1e-14)
    assert b.J[2, 2, 0] == pytest.approx(m * R ** 4 / 35, rel=1e-14)


def test_box_textbook():
    m, (a, b_, c) = 0.7, (0.05, 0.03, 0.02)
    b = shapes.box(m, [a, b_, c], 4)
    assert b.mass == pytest.approx(m, rel=1e-15)
    np.testing.assert_allclose(np.diag(b.second_moments), [m * a * a / 12, m * b_ * b_ / 12, m * c * c / 12],
                               rtol=1e-14)
    assert b.J[2, 0, 2] == pytest.approx(m * a * a * c * c / 144, rel=1e-14)
    assert b.J[0, 4, 0] == pytest.approx(m * b_ ** 4 / 80, rel=1e-14)


def test_dumbbell_parallel_axis():
    m, Re, Le, r, Lr = 1.0, 0.03, 0.02, 0.01, 0.04
    b = shapes.dumbbell(m, Re, Le, r, Lr, 4)
    ve, vr = math.pi * Re ** 2 * Le, math.pi * r ** 2 * Lr
    rho = m / (2 * ve + vr)
    me, mr = rho * ve, rho * vr
    c = Lr / 2 + Le / 2
    Sxx = 2 * me * (Le ** 2 / 12 + c ** 2) + mr * Lr ** 2 / 12
    Syy = 2 * me * Re ** 2 / 4 + mr * r ** 2 / 4
    assert b.mass == pytest.approx(m, rel=1e-14)
    np.testing.assert_allclose(np.diag(b.second_moments), [Sxx, Syy, Syy], rtol=1e-14)
    assert shapes.dumbbell_volume(Re, Le, r, Lr) == pytest.approx(2 * ve + vr, rel=1e-15)
    # zero-length rod: the two ends touch and form one solid cylinder of length 2 L_e
    b0 = shapes.dumbbell(m, Re, Le, r, 0.0, 6)
    np.testing.assert_allclose(b0.J, shapes.solid_cylinder(m, Re, 2 * Le, 6).J, rtol=1e-13, atol=1e-30)


@pytest.mark.parametrize("kind", list(SHAPES))
def test_rotation_invariants(kind):
    b = shapes.uniform_body(kind, MASS, 4, **SHAPES[kind])
    R = Rotation.from_rotvec([0.3, -1.1, 0.7]).as_matrix()
    br = b.rotated(R)
    assert np.trace(br.second_moments) == pytest.approx(np.trace(b.second_moments), rel=1e-13)
    # full contraction of the order-4 tensor Σ M_iijj = ∫|ρ|⁴ dm
    assert np.einsum("iijj->", br.tensor(4)) == pytest.approx(np.einsum("iijj->", b.tensor(4)), rel=1e-13)
    # the rotated body is not the same body unless the shape is isotropic
    if kind != "sphere":
        assert not np.allclose(br.second_moments, b.second_moments, rtol=1e-6, atol=0)


@pytest.mark.parametrize("kind", list(SHAPES))
def test_odd_orders_vanish_for_symmetric_bodies(kind):
    n = 7
    b = shapes.uniform_body(kind, MASS, n, **SHAPES[kind])
    idx = np.indices((n + 1,) * 3)
    odd = ((idx % 2).sum(axis=0) > 0) & (_order_grid(n) <= n)
    scale = MASS * HALF_SIZE[kind] ** _order_grid(n)
    assert np.all(np.abs(b.J[odd]) <= 1e-15 * scale[odd])
    assert np.all(b.J[~odd & (_order_grid(n) <= n)] > 0)    # every all-even entry is positive


# ------------------------------------------------------------------------------------------ equal-moment sizing
def _assert_equal_moments(body, mass):
    d = np.diag(body.second_moments)
    assert body.mass == pytest.approx(mass, rel=1e-13)
    assert np.ptp(d) <= 1e-12 * d.mean()
    off = body.second_moments - np.diag(d)
    assert np.abs(off).max() <= 1e-15 * d.mean()


def test_size_solid_cylinder():
    m, rho = 1.0, 2700.0
    d = shapes.size_equal_moments("solid_cylinder", m, rho)
    assert d["length_m"] == pytest.approx(math.sqrt(3) * d["radius_m"], rel=1e-15)
    assert rho * math.pi * d["radius_m"] ** 2 * d["length_m"] == pytest.approx(m, rel=1e-14)
    _assert_equal_moments(shapes.solid_cylinder(m, d["radius_m"], d["length_m"], 2), m)


def test_size_hollow_cylinder_keeps_ratio():
    m, rho, k = 1.0, 2700.0, 0.8
    d = shapes.size_equal_moments("hollow_cylinder", m, rho, inner_radius_ratio=k)
    R, r, L = d["radius_m"], d["inner_radius_m"], d["length_m"]
    assert r / R == pytest.approx(k, rel=1e-15)
    assert L ** 2 == pytest.approx(3 * (R ** 2 + r ** 2), rel=1e-14)
    assert rho * math.pi * (R * R - r * r) * L == pytest.approx(m, rel=1e-14)
    _assert_equal_moments(shapes.hollow_cylinder(m, R, r, L, 2), m)


def test_size_dumbbell_axial_scale():
    m, rho, alpha = 1.0, 8000.0, 1.0 / 3.0
    d = shapes.size_equal_moments("dumbbell", m, rho, rod_radius_ratio=alpha, rod_length_ratio=4 / 3,
                                  end_length_ratio=2 / 3)
    Re, Le, r, Lr = d["radius_m"], d["length_m"], d["rod_radius_m"], d["rod_length_m"]
    assert r / Re == pytest.approx(alpha, rel=1e-15)
    assert Lr / Le == pytest.approx(2.0, rel=1e-14)           # axial proportion kept
    # analytic root of the axial-scale condition with δ = L_rod/L_e
    delta = 2.0
    gamma2 = (0.5 + alpha ** 4 * delta / 4) / (2 / 3 + delta + delta ** 2 / 2 + alpha ** 2 * delta ** 3 / 12)
    assert (Le / Re) ** 2 == pytest.approx(gamma2, rel=1e-13)
    assert rho * shapes.dumbbell_volume(Re, Le, r, Lr) == pytest.approx(m, rel=1e-14)
    _assert_equal_moments(shapes.dumbbell(m, Re, Le, r, Lr, 2), m)


@pytest.mark.parametrize("free,ratios,kept", [
    ("rod_length", dict(rod_radius_ratio=0.3, end_length_ratio=0.5), ("length_m", 0.5)),
    ("end_length", dict(rod_radius_ratio=0.5, rod_length_ratio=0.6), ("rod_length_m", 0.6)),
])
def test_size_dumbbell_other_free_dimensions(free, ratios, kept):
    m, rho = 2.0, 7800.0
    d = shapes.size_equal_moments("dumbbell", m, rho, free=free, **ratios)
    key, val = kept
    assert d[key] / d["radius_m"] == pytest.approx(val, rel=1e-14)
    assert d["rod_radius_m"] / d["radius_m"] == pytest.approx(ratios["rod_radius_ratio"], rel=1e-15)
    _assert_equal_moments(shapes.dumbbell(m, d["radius_m"], d["length_m"], d["rod_radius_m"],
                                          d["rod_length_m"], 2), m)


def test_size_dumbbell_no_solution_errors():
    with pytest.raises(ValueError, match="end_length_ratio"):
        shapes.size_equal_moments("dumbbell", 1.0, 8000.0, free="rod_length", rod_radius_ratio=0.3,
                                  end_length_ratio=0.9)
    with pytest.raises(ValueError, match="rod_length_ratio"):
        # default pair A proportions: the rod alone is too long (4/3 > √3/3) to solve for the end length
        shapes.size_equal_moments("dumbbell", 1.0, 8000.0, free="end_length", rod_radius_ratio=1 / 3,
                                  rod_length_ratio=4 / 3)
    with pytest.raises(ValueError, match="free"):
        shapes.size_equal_moments("dumbbell", 1.0, 8000.0, free="rod_radius", rod_radius_ratio=0.3)


def test_size_box_and_sphere():
    m, rho = 1.0, 19300.0
    a = shapes.size_equal_moments("box", m, rho)["box_size_m"]
    assert a[0] == a[1] == a[2] and a[0] ** 3 * rho == pytest.approx(m, rel=1e-14)
    R = shapes.size_equal_moments("sphere", m, rho)["radius_m"]
    assert 4 / 3 * math.pi * R ** 3 * rho == pytest.approx(m, rel=1e-14)


def test_default_config_pair_is_equalised():
    g = default_config().gravity
    pair = pair_proof_masses(default_config().detector)
    for pm in (pair["A"], pair["B"], g.proof_mass):
        b = shapes.body_from_config(pm, 4)
        _assert_equal_moments(b, pm.mass_kg)
    bp = shapes.body_parameters(pair["B"])
    d = bp["dims"]
    assert d["inner_radius_m"] / d["radius_m"] == pytest.approx(0.04 / 0.05, rel=1e-14)
    assert bp["density_kg_m3"] == pytest.approx(2700.0, rel=1e-13)


# ------------------------------------------------------------------------------------------ paper ΔL/L note
def test_paper_length_error():
    R_B, L_B = 0.0412, 0.0713
    expected = L_B / (math.sqrt(3.0) * R_B) - 1.0
    d = shapes.equal_moment_length_error(R_B, L_B)
    assert d == pytest.approx(expected, rel=1e-14)
    assert abs(d - (-8.5e-4)) < 0.05e-4                       # the paper's rounded note: ≈ −8.5e-4
    # the same cylinder as a √3 R_B cylinder with ΔL/L = d, built exactly through the config
    pm = ProofMassConfig(kind="solid_cylinder", mass_kg=1.0, radius_m=R_B, length_m=math.sqrt(3) * R_B,
                         delta_length_rel=d)
    b = shapes.body_from_config(pm, 6)
    ref = shapes.solid_cylinder(1.0 * (1 + d), R_B, L_B, 6)
    np.testing.assert_allclose(b.J, ref.J, rtol=1e-13, atol=0)
    S = np.diag(b.second_moments)
    assert S[0] / S[1] - 1 == pytest.approx((1 + d) ** 2 - 1, rel=1e-10)
    # hollow: relative to √(3(R² + r²))
    assert shapes.equal_moment_length_error(0.05, math.sqrt(3 * (0.05 ** 2 + 0.04 ** 2)), 0.04) == \
        pytest.approx(0.0, abs=1e-15)


# ------------------------------------------------------------------------------------------ imperfections
@pytest.mark.parametrize("kind,axis,shift_over_g", [
    ("solid_cylinder", "x", 0.07 / 12),                       # L/12
    ("solid_cylinder", "y", 0.04 / 8),                        # (1/2R) R²/4 = R/8
    ("hollow_cylinder", "z", (0.05 ** 2 + 0.035 ** 2) / (8 * 0.05)),
    ("hollow_cylinder", "x", 0.1 / 12),
    ("box", "z", 0.04 / 12),                                  # c/12
    ("sphere", "y", 0.04 / 10),                               # (1/2R) R²/5
])
def test_density_gradient_mass_and_cm(kind, axis, shift_over_g):
    g = 0.3
    dims = SHAPES[kind]
    pm = _pm(kind, MASS, density_gradient_rel=g, density_gradient_axis=axis)
    b = shapes.body_from_config(pm, 4)
    assert b.mass == pytest.approx(MASS, rel=1e-15)
    cm = np.zeros(3)
    cm["xyz".index(axis)] = g * shift_over_g
    np.testing.assert_allclose(b.com, cm, rtol=1e-13, atol=1e-18)
    # against an independent quadrature of the graded body, every order
    q = from_point_cloud(*shapes.quadrature(kind, MASS, 6, density_gradient_rel=g, density_gradient_axis=axis,
                                            **dims), 4)
    assert_integrals_close(b.J, q.J, MASS, HALF_SIZE[kind], 4)


def test_density_gradient_dumbbell_along_x():
    g = 1e-2
    Re, Le, r, Lr = 0.03, 0.02, 0.01, 0.04
    pm = _pm("dumbbell", 1.0, density_gradient_rel=g, density_gradient_axis="x")
    b = shapes.body_from_config(pm, 4)
    ve, vr = math.pi * Re ** 2 * Le, math.pi * r ** 2 * Lr
    rho = 1.0 / (2 * ve + vr)
    c = Lr / 2 + Le / 2
    Sxx = rho * (2 * ve * (Le ** 2 / 12 + c ** 2) + vr * Lr ** 2 / 12)
    assert b.mass == pytest.approx(1.0, rel=1e-15)
    assert b.com[0] == pytest.approx(g / (2 * Le + Lr) * Sxx, rel=1e-13)


def _pm(kind, mass, **kw):
    d = SHAPES[kind]
    base = dict(kind=kind, mass_kg=mass)
    if kind == "box":
        base["box_size_m"] = list(d["size_m"])
    else:
        base.update({k: v for k, v in d.items()})
    base.update(kw)
    return ProofMassConfig(**base)


def test_length_and_radius_errors_are_exact_rescalings():
    dL, dR = 2e-3, -3e-3
    pm = _pm("hollow_cylinder", 1.0, delta_length_rel=dL, delta_radius_rel=dR)
    b = shapes.body_from_config(pm, 6)
    ref = shapes.hollow_cylinder((1 + dL) * (1 + dR) ** 2, 0.05 * (1 + dR), 0.035 * (1 + dR), 0.1 * (1 + dL), 6)
    np.testing.assert_allclose(b.J, ref.J, rtol=1e-13, atol=0)
    pm = _pm("box", 1.0, delta_length_rel=dL, delta_radius_rel=dR)
    ref = shapes.box((1 + dL) * (1 + dR) ** 2, [0.05 * (1 + dL), 0.03 * (1 + dR), 0.04 * (1 + dR)], 6)
    np.testing.assert_allclose(shapes.body_from_config(pm, 6).J, ref.J, rtol=1e-13, atol=0)
    # sphere with ΔL/L becomes a spheroid: ∫x² dm = m a²/5, ∫y² dm = m b²/5
    pm = _pm("sphere", 1.0, delta_length_rel=dL, delta_radius_rel=dR)
    b = shapes.body_from_config(pm, 2)
    m = (1 + dL) * (1 + dR) ** 2
    a, bb = 0.04 * (1 + dL), 0.04 * (1 + dR)
    np.testing.assert_allclose(np.diag(b.second_moments), [m * a * a / 5, m * bb * bb / 5, m * bb * bb / 5],
                               rtol=1e-14)


def test_offset_moves_cm():
    off = [1e-6, -2e-6, 3e-6]
    b = shapes.body_from_config(_pm("solid_cylinder", 1.0, p_BoBcm_B_m=off), 4)
    np.testing.assert_allclose(b.com, off, rtol=1e-12)
    g = 1e-4
    b = shapes.body_from_config(_pm("solid_cylinder", 1.0, p_BoBcm_B_m=off, density_gradient_rel=g,
                                    density_gradient_axis="x"), 4)
    np.testing.assert_allclose(b.com, [off[0] + g * 0.07 / 12, off[1], off[2]], rtol=1e-12)


def test_density_field_is_informational_without_equalizing():
    a = shapes.body_from_config(_pm("dumbbell", 1.0, density_kg_m3=0.0), 4)
    b = shapes.body_from_config(_pm("dumbbell", 1.0, density_kg_m3=1234.0), 4)
    np.testing.assert_array_equal(a.J, b.J)
    assert a.mass == pytest.approx(1.0, rel=1e-14)


@pytest.mark.parametrize("kind", list(SHAPES))
def test_config_body_matches_config_quadrature(kind):
    pm = _pm(kind, 0.9, delta_length_rel=1e-3, delta_radius_rel=-2e-3, density_gradient_rel=0.05,
             density_gradient_axis="yzxzx"[list(SHAPES).index(kind)], p_BoBcm_B_m=[2e-4, -1e-4, 3e-4],
             density_kg_m3=5000.0, equalize_second_moments=kind in ("hollow_cylinder", "dumbbell"))
    n = 6
    b = shapes.body_from_config(pm, n)
    q = from_point_cloud(*shapes.quadrature_from_config(pm, 7), n)
    assert_integrals_close(b.J, q.J, b.mass, 0.06, n)
    assert b.mass == pytest.approx(0.9 * (1 + 1e-3) * (1 - 2e-3) ** 2, rel=1e-14)
    assert shapes.body_parameters(pm)["mass_kg"] == pytest.approx(b.mass, rel=1e-14)


# ------------------------------------------------------------------------------------------ bad input
@pytest.mark.parametrize("call,field", [
    (lambda: shapes.solid_cylinder(1.0, -0.1, 0.1, 4), "radius_m"),
    (lambda: shapes.solid_cylinder(0.0, 0.1, 0.1, 4), "mass_kg"),
    (lambda: shapes.solid_cylinder(1.0, 0.1, float("nan"), 4), "length_m"),
    (lambda: shapes.solid_cylinder(1.0, 0.1, 0.1, -1), "order"),
    (lambda: shapes.hollow_cylinder(1.0, 0.04, 0.05, 0.1, 4), "inner_radius_m"),
    (lambda: shapes.dumbbell(1.0, 0.03, 0.02, 0.04, 0.04, 4), "rod_radius_m"),
    (lambda: shapes.dumbbell(1.0, 0.03, 0.02, 0.01, -0.04, 4), "rod_length_m"),
    (lambda: shapes.box(1.0, [0.1, 0.1], 4), "size_m"),
    (lambda: shapes.uniform_body("cone", 1.0, 4, radius_m=0.1), "kind"),
    (lambda: shapes.uniform_body("sphere", 1.0, 4, radius_m=0.1, length_m=0.1), "length_m"),
    (lambda: shapes.quadrature("sphere", 1.0, 0, radius_m=0.1), "n_per_axis"),
    (lambda: shapes.quadrature("box", 1.0, 4, density_gradient_axis="w", size_m=[1, 1, 1]),
     "density_gradient_axis"),
    (lambda: shapes.size_equal_moments("hollow_cylinder", 1.0, 2700.0, inner_radius_ratio=1.2),
     "inner_radius_ratio"),
    (lambda: shapes.size_equal_moments("solid_cylinder", 1.0, 0.0), "density_kg_m3"),
    (lambda: shapes.size_equal_moments("solid_cylinder", 1.0, 1.0, inner_radius_ratio=0.5), "inner_radius_ratio"),
    (lambda: shapes.with_density_gradient(shapes.sphere(1.0, 0.1, 3), 0.1, "x", 0.0), "extent_m"),
    (lambda: shapes.body_from_config(ProofMassConfig(radius_m=-1.0), 4), "proof_mass.radius_m"),
    (lambda: shapes.body_from_config(ProofMassConfig(kind="dumbbell", rod_radius_m=0.01,
                                                     equalize_second_moments=True), 4), "proof_mass.density_kg_m3"),
    (lambda: shapes.body_from_config(ProofMassConfig(density_gradient_rel=2.5), 4),
     "proof_mass.density_gradient_rel"),
    (lambda: shapes.body_from_config(ProofMassConfig(), 2.5), "order"),
])
def test_bad_input_names_the_field(call, field):
    with pytest.raises(ValueError) as e:
        call()
    msg = str(e.value)
    assert msg.startswith(field + ":"), msg
    assert "\n" not in msg


@pytest.mark.parametrize("kind, dims", [
    ("solid_cylinder", dict(radius_m=0.04, length_m=0.07)),
    ("hollow_cylinder", dict(radius_m=0.05, inner_radius_m=0.04, length_m=0.1)),
    ("dumbbell", dict(radius_m=0.03, length_m=0.02, rod_radius_m=0.01, rod_length_m=0.04)),
    ("box", dict(box_size_m=[0.03, 0.05, 0.07])),
    ("sphere", dict(radius_m=0.04)),
    ("sphere", dict(radius_m=0.04, delta_length_rel=0.2, delta_radius_rel=-0.3)),    # prolate spheroid
    ("sphere", dict(radius_m=0.04, delta_length_rel=-0.3, delta_radius_rel=0.2)),    # oblate spheroid
    ("hollow_cylinder", dict(radius_m=0.05, inner_radius_m=0.04, length_m=0.1, delta_radius_rel=-0.2)),
])
def test_bounding_radius_bounds_a_fine_quadrature_tightly(kind, dims):
    pm = ProofMassConfig(kind=kind, mass_kg=1.0, p_BoBcm_B_m=[0.001, -0.002, 0.0], **dims)
    r = shapes.bounding_radius(pm)
    pts, _ = shapes.quadrature_from_config(pm, 24)
    far = np.linalg.norm(pts, axis=1).max()
    assert far < r < far * 1.05
