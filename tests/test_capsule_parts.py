"""The capsule's detail: end caps with their own density or thickness, rings, and the placement check with them."""

import dataclasses
import math

import numpy as np
import pytest

from eptest_drake.capsule import capsule_lumps, check_inside, lump_acceleration, ring_lumps, shell_lumps
from eptest_drake.capsule.parts import cap_masses
from eptest_drake.config import ConfigError, default_config, load_config
from eptest_drake.model.constants import G
from eptest_drake.schema.sections import CapConfig, PointMassConfig, RingConfig

CAPS = default_config().gravity.capsule


def test_default_capsule_is_exactly_the_uniform_shell():
    L = capsule_lumps(CAPS)
    S = shell_lumps(CAPS.radius_m, CAPS.height_m, CAPS.mass_kg, CAPS.n_nodes, CAPS.discretization)
    assert np.array_equal(L.p_KL_K, S.p_KL_K) and np.array_equal(L.mass_kg, S.mass_kg)


def test_caps_rings_and_masses_add_up_and_sit_where_configured():
    R, H = CAPS.radius_m, CAPS.height_m
    c = dataclasses.replace(CAPS, n_nodes=3000, top_cap=CapConfig(areal_density_kg_m2=60.0),
                            bottom_cap=CapConfig(thickness_m=0.05, layers=3),
                            rings=[RingConfig(mass_kg=7.0, z_m=0.4, radius_m=0.7, n_lumps=90, phase_deg=10.0)],
                            extra_point_masses=[PointMassConfig(2.0, [0.1, 0.2, 0.3])])
    L = capsule_lumps(c)
    assert L.mass_kg.sum() == pytest.approx(CAPS.mass_kg + 7.0 + 2.0, rel=1e-13, abs=0)
    m = cap_masses(c)
    a_wall, a_cap = 2 * math.pi * R * H, math.pi * R ** 2
    assert m["top_kg"] == pytest.approx(60.0 * a_cap, rel=1e-14, abs=0)
    # the wall and the bottom cap share the rest at one density
    assert m["wall_sigma_kg_m2"] == pytest.approx((CAPS.mass_kg - 60.0 * a_cap) / (a_wall + a_cap), rel=1e-14, abs=0)
    z, rho = L.p_KL_K[:, 2], np.hypot(L.p_KL_K[:, 0], L.p_KL_K[:, 1])
    top = z == 0.5 * H
    assert L.mass_kg[top].sum() == pytest.approx(m["top_kg"], rel=1e-12, abs=0)
    bottom = (z < -0.5 * H + 0.05 + 1e-12) & (rho < R - 1e-9)
    assert L.mass_kg[bottom].sum() == pytest.approx(m["bottom_kg"], rel=1e-12, abs=0)
    assert len(np.unique(np.round(z[bottom], 12))) == 3 and z[bottom].min() > -0.5 * H
    ring = np.isclose(z, 0.4) & np.isclose(rho, 0.7)
    assert ring.sum() == 90 and L.mass_kg[ring].sum() == pytest.approx(7.0, rel=1e-14, abs=0)
    assert np.any(np.all(np.isclose(L.p_KL_K, [0.1, 0.2, 0.3]), axis=1))


def test_ring_on_axis_matches_the_closed_form():
    # on the axis every lump pulls alike: g_z = G M (z_r − z) / (r² + (z_r − z)²)^(3/2) (textbook)
    ring = ring_lumps(3.0, 0.5, 0.6, 37, 5.0)
    for z in (-0.4, 0.1, 0.45):
        g = lump_acceleration(ring, [0.0, 0.0, z])
        dz = 0.5 - z
        assert g[2] == pytest.approx(G * 3.0 * dz / (0.36 + dz * dz) ** 1.5, rel=1e-13, abs=0)
        assert abs(g[0]) + abs(g[1]) < 1e-14 * abs(g[2])


def test_thick_cap_field_matches_its_layers_integral():
    # a slab of thickness t and areal density σ: on its axis at distance u from a face, a uniform disk gives
    # 2πGσ(1 − u/√(u² + R²)); through the thickness ∫ du/t gives 2πG(σ/t)[u − √(u² + R²)] (closed form)
    R, H, t, sig = CAPS.radius_m, CAPS.height_m, 0.08, 40.0
    c = dataclasses.replace(CAPS, n_nodes=20000, top_cap=CapConfig(areal_density_kg_m2=sig, thickness_m=t,
                                                                    layers=6))
    L = capsule_lumps(c)
    z = L.p_KL_K[:, 2]
    rho = np.hypot(L.p_KL_K[:, 0], L.p_KL_K[:, 1])
    cap = (z >= 0.5 * H - t - 1e-12) & (rho < R - 1e-9)
    from eptest_drake.capsule import Lumps

    top = Lumps(L.p_KL_K[cap], L.mass_kg[cap])
    for zp in (0.0, 0.8):
        u1, u2 = 0.5 * H - t - zp, 0.5 * H - zp
        want = 2 * math.pi * G * sig / t * ((u2 - math.hypot(u2, R)) - (u1 - math.hypot(u1, R)))
        assert lump_acceleration(top, [0.0, 0.0, zp])[2] == pytest.approx(want, rel=1e-12, abs=0)


def test_placement_sees_thick_caps_and_rings():
    c = dataclasses.replace(CAPS, top_cap=CapConfig(thickness_m=0.2), rings=[RingConfig(z_m=-0.5, radius_m=0.3)])
    check_inside(c, [0.0, 0.0, 1.0], 0.1)
    with pytest.raises(ConfigError, match="top end cap"):
        check_inside(c, [0.0, 0.0, 1.25], 0.1)
    with pytest.raises(ConfigError, match=r"rings\[0\]"):
        check_inside(c, [0.0, 0.25, -0.5], 0.1)


@pytest.mark.parametrize("text,field", [
    ("gravity: {capsule: {rings: [{mass_kg: -2, z_m: 0.5}]}}", "gravity.capsule.rings[0].mass_kg"),
    ("gravity: {capsule: {rings: [{n_lumps: 2}]}}", "gravity.capsule.rings[0].n_lumps"),
    ("gravity: {capsule: {top_cap: {areal_density_kg_m2: 300}}}", "gravity.capsule.top_cap.areal_density_kg_m2"),
    ("gravity: {capsule: {bottom_cap: {thickness_m: -0.1}}}", "gravity.capsule.bottom_cap.thickness_m"),
    ("gravity: {capsule: {top_cap: {thickness_m: 1.8}, bottom_cap: {thickness_m: 1.5}}}",
     "gravity.capsule.top_cap.thickness_m"),
    ("gravity: {capsule: {bottom_cap: {thickness_m: 0.96}}}", "gravity.p_KB_K_m"),
])
def test_bad_capsule_detail_names_the_field(text, field):
    with pytest.raises(ConfigError) as e:
        load_config(text=text)
    assert str(e.value).startswith(field) and "\n" not in str(e.value)
