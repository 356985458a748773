"""The map of the f_s error over the capsule's interior: the P1 functional against the gravity command's numbers,
map points against brute-force quadrature, reachability, the worst location and the allowed volume."""

import dataclasses

import numpy as np
import pytest

from eptest_drake.capsule import capsule_lumps
from eptest_drake.config import default_config, pair_proof_masses
from eptest_drake.model.constants import STANDARD_GRAVITY
from eptest_drake.engines.gravity import capsule_field, differential_P1, proof_mass_gravity
from eptest_drake.model.harmonics import harmonic_coefficients
from eptest_drake.capsule.accessible import accessible, envelope, margins
from eptest_drake.capsule.interior_map import (
    in_allowed_volume,
    interior_map,
    map_bodies,
    pair_p1,
    worst_location_checks,
)
from eptest_drake.model.multipole import rotations_about_x, wrench_brute_force
from eptest_drake.model.p1_field import p1_at
from eptest_drake.shapes import quadrature_from_config

PAIR = pair_proof_masses(default_config().detector)


def _small(n_nodes=2000, spacing=0.1, map_kw=None, **gravity):
    c = default_config()
    g = dataclasses.replace(c.gravity, capsule=dataclasses.replace(c.gravity.capsule, n_nodes=n_nodes),
                            map=dataclasses.replace(c.gravity.map, spacing_m=spacing, **(map_kw or {})), **gravity)
    return dataclasses.replace(c, gravity=g)


def test_p1_weights_reproduce_the_gravity_command_at_the_assumed_location():
    cfg = _small()
    g = cfg.gravity
    lumps = capsule_lumps(g.capsule)
    T = capsule_field(g, lumps)
    bodies = map_bodies(cfg)
    c = p1_at(lumps.p_KL_K, lumps.mass_kg, [g.p_KB_K_m], {k: v[0] for k, v in bodies.items()}, g.max_order)
    for key, pm, name in (("A", PAIR["A"], "detector.A.shape"), ("B", PAIR["B"], "detector.B.shape"),
                          ("proof_mass", g.proof_mass, "gravity.proof_mass")):
        og = proof_mass_gravity(g, pm, name, lumps, T)
        C1 = harmonic_coefficients(og.accel_B[:, :, 1], 2)[1] / STANDARD_GRAVITY       # complex, per order
        mono = abs(C1[0])
        np.testing.assert_allclose(c[key][0], C1, rtol=0, atol=1e-13 * mono)
    a = proof_mass_gravity(g, PAIR["A"], "A", lumps, T)
    b = proof_mass_gravity(g, PAIR["B"], "B", lumps, T)
    # the differential: the monopoles cancel to rounding (1e-16 of 1.4e-10 g), so agreement is absolute
    assert abs(pair_p1(c)[0]) == pytest.approx(differential_P1(a, b)[0], abs=1e-14 * a.P1_accel_y_g()[0])


def test_map_points_match_brute_force_quadrature():
    # Both bodies are symmetric about x, so the body-frame P1 of (a_A − a_B)_y is |Δa ⊥ x| at any spin angle.
    # The brute force sums every body node × lump (no expansion); the map runs at order 10 on points kept at
    # ≤ 0.2 of the series' convergence radius, where the terms fall by ~0.2 per order (measured at 0.26: order 8
    # is 1e-4 off, order 10 7e-6, order 12 2e-6).  Points with a differential above 1e-3 of the largest (not
    # the centre, where it vanishes by symmetry).
    cfg = _small(n_nodes=1500, spacing=0.2, max_order=10, spin_angles=28,
                 map_kw={"max_series_ratio": 0.2, "refine_worst": False})
    lumps = capsule_lumps(cfg.gravity.capsule)
    m = interior_map(cfg, lumps)
    sl = m["slices"][0]
    pts = sl["points_K"][sl["mapped"]]
    vals = sl["differential_P1_g"][sl["mapped"]]
    keep = np.flatnonzero(vals > 1e-3 * vals.max())
    order = keep[np.argsort(vals[keep])]
    pick = [order[-1], order[0], order[len(order) // 2]]
    R = rotations_about_x([0.7])
    for j in pick:
        acc = {}
        for name in ("A", "B"):
            P, w = quadrature_from_config(PAIR[name], 10)
            F, _ = wrench_brute_force(lumps.p_KL_K, lumps.mass_kg, pts[j], P, w, R)
            acc[name] = F[0] / w.sum()
        d = acc["A"] - acc["B"]
        assert vals[j] == pytest.approx(np.hypot(d[1], d[2]) / STANDARD_GRAVITY, rel=3e-5, abs=0), pts[j]


def test_map_marks_reachable_points_and_finds_the_worst_in_the_allowed_volume():
    cfg = _small(spacing=0.05)
    lumps = capsule_lumps(cfg.gravity.capsule)
    m = interior_map(cfg, lumps)
    r = m["bounding_radius_m"]
    assert r == pytest.approx(max(v[1] for v in map_bodies(cfg).values()))
    for sl in m["slices"]:
        P = sl["points_K"].reshape(-1, 3)
        d = np.linalg.norm(P[:, None] - lumps.p_KL_K[None], axis=2).min(axis=1)
        inside = (np.hypot(P[:, 0], P[:, 1]) < 0.75 - r) & (np.abs(P[:, 2]) < 1.5 - r)
        np.testing.assert_array_equal(sl["mapped"].reshape(-1), inside & (r <= 0.5 * d))
        assert np.all(np.isnan(sl["differential_P1_g"][~sl["mapped"]]))
    top = max(float(np.nanmax(sl["differential_P1_g"])) for sl in m["slices"])
    # the worst over the accessible volume: refined off the grid, inside it, and bound by its boundary here
    acc_top = max(float(np.nanmax(np.where(sl["allowed"], sl["differential_P1_g"], np.nan))) for sl in m["slices"])
    assert m["worst_differential_P1_accel_g"] >= acc_top
    assert m["worst_on_grid_differential_P1_accel_g"] == acc_top <= top
    w = np.array([m["worst_location_m"]])
    assert in_allowed_volume(cfg, w)[0] and m["limited_by"] == "accessible-volume boundary"
    assert min(float(v[0]) for v in margins(cfg, w).values()) < 1e-5
    assert m["series_order_at_worst"] == cfg.gravity.max_order and m["n_wall_points"] == 0
    # the x → −x mirror of the capsule maps the spin axis and both bodies onto themselves
    sl = next(s for s in m["slices"] if s["kind"] == "axial" and s["azimuth_deg"] == 0.0)
    top0 = np.nanmax(sl["differential_P1_g"])
    np.testing.assert_allclose(sl["differential_P1_g"], sl["differential_P1_g"][:, ::-1], rtol=1e-6, atol=1e-9 * top0)


def test_accessible_volume_keeps_the_case_inside_the_capsule():
    cfg = _small()
    env = envelope(cfg)
    # C's inertia ellipsoid: I_x = m (b_y² + b_z²)/5 and its companions
    m, (Ix, Iy, Iz) = cfg.detector.C.mass_kg, cfg.detector.C.inertia_kg_m2
    assert m * 2 * env["b_m"] ** 2 / 5 == pytest.approx(Ix, rel=1e-12)
    assert m * (env["a_m"] ** 2 + env["b_m"] ** 2) / 5 == pytest.approx(Iy, rel=1e-12)
    R, top = cfg.gravity.capsule.radius_m, 0.5 * cfg.gravity.capsule.height_m
    a, b, eps = env["a_m"], env["b_m"], 1e-6
    for p, ok in (((R - a - eps, 0, 0), True), ((R - a + eps, 0, 0), False), ((0, R - b - eps, 0), True),
                  ((0, R - b + eps, 0), False), ((0, 0, top - b - eps), True), ((0, 0, -top + b - eps), False)):
        assert accessible(cfg, np.array([p]))[0] == ok, p
    # a cryostat of radius 0.3 m and height 1 m: its wall and ends against the capsule's
    cyl = dataclasses.replace(cfg.gravity.map, envelope=dataclasses.replace(cfg.gravity.map.envelope, kind="cylinder",
                                                                             radius_m=0.3, height_m=1.0))
    c2 = dataclasses.replace(cfg, gravity=dataclasses.replace(cfg.gravity, map=cyl))
    assert accessible(c2, np.array([[0.0, 0.45 - eps, 0.0], [0.0, 0.0, 1.0 - eps]])).all()
    assert not accessible(c2, np.array([[0.32, 0.32, 0.0], [0.0, 0.0, 1.0 + eps]])).any()
    # an allowed cylinder around the assumed location: the worst stays in it, the case inside it
    cyl = dataclasses.replace(cfg.gravity.allowed_volume, kind="cylinder", radius_m=0.6, z_min_m=-1.2, z_max_m=0.0)
    c3 = dataclasses.replace(cfg, gravity=dataclasses.replace(cfg.gravity, allowed_volume=cyl))
    m3 = interior_map(dataclasses.replace(c3, gravity=dataclasses.replace(
        c3.gravity, map=dataclasses.replace(c3.gravity.map, spacing_m=0.05))))
    w = np.array(m3["worst_location_m"])
    assert np.hypot(w[0], w[1]) + b <= 0.6 + 1e-6 and w[2] + b <= 1e-6 and w[2] - b >= -1.2 - 1e-6
    assert m3["worst_differential_P1_accel_g"] >= m3["assumed_differential_P1_accel_g"]


def test_worst_location_checks_on_the_default_capsule():
    cfg = default_config()
    chk = worst_location_checks(cfg, [-0.5927, -0.0126, 1.3428])
    assert chk["discretisation_rel_change"] < 1e-5          # 2e4 lumps are converged there
    assert 1e-3 < chk["truncation_rel_change"] < 0.05      # the order-6 term at ratio 0.5: a few percent


def test_x_rotated_integrals_match_the_tensor_rotation():
    from eptest_drake.capsule.series_order import x_rotated_integrals
    from eptest_drake.model.multipole import rotated_integrals_batch
    from eptest_drake.shapes import body_from_config

    J = body_from_config(PAIR["A"], 6, name="A")
    phi = np.array([0.0, 0.3, 1.9, 4.0])
    ref = rotated_integrals_batch(J.truncated(6), rotations_about_x(phi))
    got = x_rotated_integrals(J.truncated(6).J, phi)
    np.testing.assert_allclose(got, ref, rtol=0, atol=1e-13 * np.abs(ref).max())


def _rim_point(cfg, lumps, ratio, r):
    """The point on the diagonal from the centre to the top rim (R, 0, H/2) where r / (nearest-lump distance)
    equals ``ratio`` (bisection)."""
    from eptest_drake.model.field_kernel import nearest_lump_distance

    c = cfg.gravity.capsule
    corner = np.array([c.radius_m, 0.0, 0.5 * c.height_m])
    lo, hi = 0.0, 1.0
    for _ in range(50):
        t = 0.5 * (lo + hi)
        d = nearest_lump_distance(lumps.p_KL_K, (t * corner)[None])[0]
        lo, hi = (t, hi) if r / d < ratio else (lo, t)
    return lo * corner


def _rim_diagonal_agrees_with_brute_force(cfg, ref_nodes):
    # Beyond the map's trusted ratio 0.5 the fixed order-4 series is off by more than 1e-3 near the rim; the order
    # raised until it converges (or the brute force where it does not) agrees with the pairwise sum to 1e-3.
    from eptest_drake.capsule.series_order import WallSeries

    lumps = capsule_lumps(cfg.gravity.capsule)
    ws = WallSeries(cfg, lumps)
    fixed_off = []
    for ratio in (0.6, 0.8):
        p = _rim_point(cfg, lumps, ratio, ws.radius_m)
        ev = ws.evaluate(p)
        ref = ws.brute_force(p, nodes_per_axis=ref_nodes)
        assert ev["series_ratio"] == pytest.approx(ratio, rel=1e-6)
        assert abs(ev["C1"] - ref) <= 1e-3 * abs(ref), (ratio, ev, ref)
        s = ws.series(p)
        fixed_off.append(abs(s["C1_g"][0] - ref) / abs(ref))
        if ev["method"] == "series":
            assert ev["series_order"] > cfg.gravity.max_order
    assert max(fixed_off) > 1e-3          # the fixed order alone would not do


def test_rim_diagonal_beyond_the_trusted_ratio_agrees_with_brute_force_short():
    """The same on a coarser capsule (600 lumps), 32 spin angles and 7 and 8 nodes per axis: a brute force of
    7 nodes per axis agrees with one of 8 to 2e-8 at the ratio 0.6 and 5e-4 at 0.8, inside the 1e-3 asserted."""
    _rim_diagonal_agrees_with_brute_force(_small(n_nodes=600, map_kw={"brute_force_nodes": 7}, spin_angles=32), 8)


@pytest.mark.slow
def test_rim_diagonal_beyond_the_trusted_ratio_agrees_with_brute_force():
    """The default map settings (1500 lumps, 360 spin angles, 12 nodes per axis) against 14 nodes per axis."""
    _rim_diagonal_agrees_with_brute_force(_small(n_nodes=1500), 14)
