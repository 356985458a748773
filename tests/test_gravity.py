"""Capsule gravity on proof masses: closed-form nulls, symmetry, series vs brute force, the differential pair."""

import dataclasses

import numpy as np
import pytest

from eptest_drake.capsule import capsule_lumps
from eptest_drake.config import default_config, pair_proof_masses
from eptest_drake.model.constants import STANDARD_GRAVITY, G
from eptest_drake.engines.gravity import capsule_field, differential_P1, imperfect, ordered_gravity, proof_mass_gravity
from eptest_drake.model.multipole import potential_derivatives, rotations_about_x, wrench_brute_force, wrench_tensor_method
from eptest_drake.shapes import body_from_config, quadrature_from_config, solid_cylinder, sphere

PAIR = pair_proof_masses(default_config().detector)   # the differential pair, centred


@pytest.fixture(scope="module")
def setup():
    cfg = default_config()
    g = dataclasses.replace(cfg.gravity, capsule=dataclasses.replace(cfg.gravity.capsule, n_nodes=4000))
    lumps = capsule_lumps(g.capsule)
    return g, lumps, capsule_field(g, lumps, order=g.max_order + 3)


def test_uniform_sphere_has_no_higher_order_terms(setup):
    g, lumps, T = setup
    J = sphere(1.0, 0.04, 6)
    og = ordered_gravity(T, J, 24, 6)
    mono = np.abs(og.force_B[:, 0]).max()
    assert mono > 0
    assert np.abs(og.force_B[:, 1:]).max() < 1e-14 * mono
    assert np.abs(og.torque_B).max() < 1e-14 * mono * 0.04


def test_monopole_is_newtons_law_summed_over_lumps(setup):
    g, lumps, T = setup
    d = lumps.p_KL_K - np.asarray(g.p_KB_K_m)
    a = (G * lumps.mass_kg[:, None] * d / np.linalg.norm(d, axis=1)[:, None] ** 3).sum(0)
    og = ordered_gravity(T, sphere(2.0, 0.03, 2), 8, 2)
    # at φ = 0 the body frame is K
    np.testing.assert_allclose(og.force_B[0, 0], 2.0 * a, rtol=1e-13, atol=1e-13 * np.abs(2.0 * a).max())


def test_equal_second_moments_kill_the_quadrupole(setup):
    g, lumps, T = setup
    R = 0.0412
    J = solid_cylinder(1.0, R, np.sqrt(3) * R, 4)
    S = J.second_moments
    assert S[0, 0] == pytest.approx(S[1, 1], rel=1e-14)
    og = ordered_gravity(T, J, 36, 4)
    mono = np.abs(og.force_B[:, 0]).max()
    assert np.abs(og.force_B[:, 2]).max() < 1e-15 * mono
    assert np.abs(og.torque_B[:, 2]).max() < 1e-15 * mono * R
    # while a non-equal cylinder has one
    og2 = ordered_gravity(T, solid_cylinder(1.0, R, 2 * R, 4), 36, 4)
    assert np.abs(og2.force_B[:, 2]).max() > 1e-6 * mono


def test_capsule_centre_gives_no_force_on_a_symmetric_body(setup):
    g, lumps, _ = setup
    T0 = potential_derivatives(lumps.p_KL_K, lumps.mass_kg, np.zeros(3), 6)
    # inversion symmetry: odd-order potential derivatives vanish at the centre
    scale = np.abs(T0.A[2, 0, 0])
    for k in (1, 3, 5):
        assert np.abs(T0.tensor(k)).max() < 1e-12 * scale
    J = solid_cylinder(1.0, 0.04, 0.09, 5)
    f, t = wrench_tensor_method(T0, J, rotations_about_x(np.linspace(0, 6, 7)), 5)
    assert np.abs(f).max() < 1e-12 * G * 500 / 0.75**2
    assert np.abs(t).max() < 1e-12 * G * 500 / 0.75**2 * 0.05


def test_series_matches_brute_force_quadrature(setup):
    # Same body (the quadrature cloud's own integrals) so only the series truncation is tested; then the
    # closed-form integrals against the cloud's, so the closed forms are tested against quadrature too.
    g, lumps, _ = setup
    pm = dataclasses.replace(g.proof_mass, delta_length_rel=1e-3, density_gradient_rel=1e-2)
    pts, w = quadrature_from_config(pm, 8)
    T = capsule_field(g, lumps, order=10)
    R = rotations_about_x([0.0, 1.0, 2.5])
    fb, tb = wrench_brute_force(lumps.p_KL_K, lumps.mass_kg, g.p_KB_K_m, pts, w, R)
    J = body_from_config(pm, 9)
    f, t = wrench_tensor_method(T, J, R, 9)
    mono = np.abs(f[:, 0]).max()
    np.testing.assert_allclose(f.sum(1), fb, rtol=0, atol=1e-12 * mono)
    np.testing.assert_allclose(t.sum(1), tb, rtol=0, atol=1e-12 * mono * 0.05)


def test_default_pair_differential_and_identical_pair_is_zero(setup):
    g, lumps, T = setup
    a = proof_mass_gravity(g, PAIR["A"], "detector.A.shape", lumps, T)
    b = proof_mass_gravity(g, PAIR["B"], "detector.B.shape", lumps, T)
    tot, per = differential_P1(a, b)
    assert per[0] < 1e-14 * a.P1_accel_y_g()[0]  # same mass, same CM: the monopole cancels
    assert tot > 0
    same, per_same = differential_P1(a, a)
    assert same == 0.0
    # P1 on y of the body-frame monopole equals |a_K ⊥ x| (a fixed vector in K turning in the body frame)
    aK = T.acceleration
    assert a.P1_accel_y_g()[0] == pytest.approx(np.hypot(aK[1], aK[2]) / STANDARD_GRAVITY, rel=1e-12)


def test_placement_errors_name_the_field(setup):
    g, lumps, T = setup
    bad = dataclasses.replace(g, p_KB_K_m=[0.0, 0.74, 0.0])
    with pytest.raises(ValueError, match=r"^gravity.p_KB_K_m"):
        proof_mass_gravity(bad, g.proof_mass, "gravity.proof_mass", lumps)


def test_differential_pair_P1_against_brute_force_quadrature(setup):
    # Both bodies are symmetric about their x axis, so in K their force does not depend on the spin angle and
    # the P1 amplitude of (a_A − a_B)_y in the body frame is |Δa ⊥ x| at any angle.  Brute force: direct sums
    # over Gauss-Legendre body nodes x every lump, no expansion.
    g, lumps, _ = setup
    R = rotations_about_x([0.0, 1.1])
    acc = {}
    for name in ("A", "B"):
        pts, w = quadrature_from_config(PAIR[name], 10)
        F, _ = wrench_brute_force(lumps.p_KL_K, lumps.mass_kg, g.p_KB_K_m, pts, w, R)
        acc[name] = F / w.sum()
    d = acc["A"] - acc["B"]
    brute = np.hypot(d[:, 1], d[:, 2]) / STANDARD_GRAVITY
    assert brute[1] == pytest.approx(brute[0], rel=1e-6)  # axisymmetry: same at both angles
    for order, rel in ((8, 1e-5), (4, 1e-3)):
        gg = dataclasses.replace(g, max_order=order, spin_angles=max(g.spin_angles, 2 * (order + 2)))
        T = capsule_field(gg, lumps)
        a = proof_mass_gravity(gg, PAIR["A"], "detector.A.shape", lumps, T)
        b = proof_mass_gravity(gg, PAIR["B"], "detector.B.shape", lumps, T)
        assert differential_P1(a, b)[0] == pytest.approx(brute[0], rel=rel)


def test_imperfect_adds_length_error_and_density_gradient():
    # The paper's imperfect body: ΔL/L = ε (mass × (1 + ε) at fixed density) and a linear gradient ΔM/M = ε
    # across y, which moves the CM of a solid cylinder by ε R/8 (textbook: (ε/2R) ∫y² dm / m = ε R/8).
    pm = default_config().gravity.proof_mass
    eps = 1e-3
    J = body_from_config(imperfect(pm, eps, "y"), 2)
    assert J.mass == pytest.approx(pm.mass_kg * (1 + eps), rel=1e-14)
    np.testing.assert_allclose(J.com, [0.0, eps * pm.radius_m / 8, 0.0], rtol=1e-12, atol=1e-18)
    # the length error stretches ∫x² dm by (1 + ε)³ (mass × length²) and leaves ∫y² dm / m alone
    J0 = body_from_config(pm, 2)
    assert J.J[2, 0, 0] == pytest.approx(J0.J[2, 0, 0] * (1 + eps) ** 3, rel=1e-12)
