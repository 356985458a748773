"""Similarity laws verified on rescaled bodies; requirements checked by re-evaluating at the derived limits."""

import dataclasses

import numpy as np
import pytest

from eptest_drake.capsule import capsule_lumps
from eptest_drake.config import default_config, pair_proof_masses
from eptest_drake.engines.gravity import capsule_field, differential_P1, imperfect, proof_mass_gravity
from eptest_drake.engines.requirements import (
    derive_requirements,
    imperfection_tolerance,
    moment_mismatch_tolerance,
    p1_accel_g,
    pair_size_requirement,
    size_requirement,
)
from eptest_drake.shapes import bounding_radius
from eptest_drake.engines.similarity import measured_exponents, scaled, table1

PAIR = pair_proof_masses(default_config().detector)   # the differential pair, centred


@pytest.fixture(scope="module")
def setup():
    cfg = default_config()
    g = dataclasses.replace(cfg.gravity, spin_angles=64,
                            capsule=dataclasses.replace(cfg.gravity.capsule, n_nodes=4000))
    return g, capsule_field(g, capsule_lumps(g.capsule))


def test_table1_is_the_papers_table():
    rows = table1(4)
    # paper Table 1: inertia similarity M, M^4/3, M^5/3, M^2, M^7/3; acceleration 1, M^1/3, M^2/3, M, M^4/3
    assert [r["inertia_exponent_M"] for r in rows] == pytest.approx([1, 4 / 3, 5 / 3, 2, 7 / 3])
    assert [r["accel_exponent_M"] for r in rows] == pytest.approx([0, 1 / 3, 2 / 3, 1, 4 / 3])
    assert [r["inertia_exponent_L"] for r in rows] == [3, 4, 5, 6, 7]
    assert [r["potential_order_n"] for r in rows] == [1, 2, 3, 4, 5]


def test_scaled_bodies_follow_the_laws_to_1e12(setup):
    g, T = setup
    body = imperfect(g.proof_mass, 1e-4)  # every order 0..4 present
    m = measured_exponents(g, body, T)
    assert m["max_rel_deviation"] < 1e-11
    np.testing.assert_allclose(m["inertia_exponent_L"], [3, 4, 5, 6, 7], atol=1e-10)
    np.testing.assert_allclose(m["accel_exponent_L"], [0, 1, 2, 3, 4], atol=1e-10)
    assert scaled(body, 2.0).mass_kg == pytest.approx(8 * body.mass_kg)


def test_size_limit_reevaluated_at_the_limit_meets_the_allocation(setup):
    g, T = setup
    req = size_requirement(g, g.proof_mass, T)
    lim = req["limiting"]
    s = lim["max_size_m"] / req["size_m"]
    big = scaled(g.proof_mass, s)
    assert 2 * bounding_radius(big) == pytest.approx(lim["max_size_m"], rel=1e-12)
    assert p1_accel_g(g, big, T)[lim["order"]] == pytest.approx(g.allocation_g, rel=1e-9)
    # the paper: hexadecapole of the 1 kg equal-moment cylinder below 1e-16 g at the worst location
    assert lim["order"] == 4 and lim["P1_accel_g"] < 1e-16


@pytest.mark.parametrize("field", ["delta_length_rel", "delta_radius_rel"])
def test_length_and_radius_tolerances_meet_the_allocation_when_applied(setup, field):
    g, T = setup
    r = imperfection_tolerance(g, g.proof_mass, T, field, 1e-4)
    assert r["exponent"] == pytest.approx(1.0, abs=1e-3)
    again = imperfection_tolerance(g, g.proof_mass, T, field, r["tolerance"])
    assert again["P1_accel_g_at_eps"] == pytest.approx(g.allocation_g, rel=1e-2)


def test_moment_mismatch_is_half_as_sensitive_as_length(setup):
    # ΔL/L at fixed density changes J_xx/J_yy by (1+ε)^2 − 1 ≈ 2ε, so its tolerance is half the mismatch's.
    g, T = setup
    dL = imperfection_tolerance(g, g.proof_mass, T, "delta_length_rel", 1e-4)
    mm = moment_mismatch_tolerance(g, g.proof_mass, T, 1e-4)
    assert mm["tolerance"] == pytest.approx(2 * dL["tolerance"], rel=2e-3)


def test_density_gradient_about_cm_is_second_order_here(setup):
    # At x = 0 the capsule is mirror-symmetric in x, so the octupole a gradient creates gives no P1; the
    # quadrupole change is O(ΔM/M^2): the fitted exponent must be 2.
    g, T = setup
    r = imperfection_tolerance(g, g.proof_mass, T, "density_gradient_rel", 1e-3, about_cm=True,
                               density_gradient_axis="x")
    assert r["exponent"] == pytest.approx(2.0, abs=1e-3)


def test_pair_scale_brings_the_differential_to_the_allocation(setup):
    g, T = setup
    r = pair_size_requirement(g, T, PAIR)
    s = r["scale_to_allocation"]
    a = proof_mass_gravity(g, scaled(PAIR["A"], s), "detector.A.shape", T_K=T)
    b = proof_mass_gravity(g, scaled(PAIR["B"], s), "detector.B.shape", T_K=T)
    assert differential_P1(a, b)[0] == pytest.approx(g.allocation_g, rel=1e-6)


def test_cm_offset_along_the_spin_axis_off_the_mirror_plane(setup):
    # Off the x = 0 plane the gradient couples an offset d along the spin axis into the sensitive axis:
    # F = m Γ d e_x is fixed in K, so the body-frame P1 on y is m d |(Γ_yx, Γ_zx)|.
    g, _ = setup
    g2 = dataclasses.replace(g, p_KB_K_m=[0.1, 0.1, -0.5])
    T = capsule_field(g2, capsule_lumps(g2.capsule))
    G2 = T.tensor(2)
    cm = derive_requirements(g2, T, pair=PAIR)["cm_offset"]["per_axis"]
    expect = 1e-6 * np.hypot(G2[1, 0], G2[2, 0]) / 9.80665
    assert cm[0]["axis"] == "x" and cm[0]["P1_accel_g_per_um"] == pytest.approx(expect, rel=1e-9)
    assert cm[0]["tolerance_m"] == pytest.approx(g2.allocation_g / expect * 1e-6, rel=1e-9)
