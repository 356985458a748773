"""The detector's path through the capsule: the lattice of expansion centres along a 2 m path, the Diagram's
capsule pose and gravity along it, the engine's path term and the largest release speed."""

import numpy as np
import pytest

from eptest_drake.analysis.capsule_path import max_release_speed, path_fit, path_term
from eptest_drake.capsule import capsule_lumps
from eptest_drake.capsule.field import CapsuleField
from eptest_drake.capsule.motion import capsule_motion
from eptest_drake.config import default_config, load_config, pair_proof_masses
from eptest_drake.model.constants import G
from eptest_drake.engines.gravity import capsule_field, differential_P1, proof_mass_gravity
from eptest_drake.model.inertia import multi_indices
from eptest_drake.capsule.interior_map import goal_accel_g, map_bodies, reachable
from eptest_drake.model.multipole import potential_derivatives, wrench_tensor_method

SMALL = "gravity: {capsule: {n_nodes: 2000}}\n"


def test_lattice_truncation_along_a_2_m_path():
    # The Diagram's field: centres every 1 cm holding 5 extra orders, shifted exactly to the body.  Along a
    # 2 m vertical path (z = +1 … −1 m at 0.1 m off axis, with a 3 cm wobble) the shifted coefficients agree with
    # the full sum at the point to ≤ 2e-12 of the terms' magnitudes for orders ≤ 5 (measured 4e-13).
    lumps = capsule_lumps(load_config(text=SMALL).gravity.capsule)
    f = CapsuleField(lumps.p_KL_K, lumps.mass_kg, 5, anchor_K=[0.0, 0.1, 1.0])
    s = np.linspace(0.0, 1.0, 400)
    path = np.column_stack([0.03 * np.sin(7 * s), 0.1 + 0.03 * np.cos(5 * s), 1.0 - 2.0 * s])
    assert f.prefetch(path) == len(f._cache) > 200
    rng = np.random.default_rng(5)
    worst = 0.0
    for p in path[rng.choice(len(path), 30, replace=False)]:
        A = f.coefficients_at(p)
        ref = potential_derivatives(lumps.p_KL_K, lumps.mass_kg, p, 5).A
        r = np.linalg.norm(lumps.p_KL_K - p, axis=1)
        for k in range(1, 6):
            idx = tuple(np.array(multi_indices(k)).T)
            worst = max(worst, np.abs(A[idx] - ref[idx]).max() / np.sum(G * lumps.mass_kg / r ** (k + 1)))
    assert worst < 2e-12
    # the batch-computed centres are the one-at-a-time sums
    i = next(iter(f._cache))
    c = f.centre(i)
    ref = potential_derivatives(lumps.p_KL_K, lumps.mass_kg, c, f.expansion_order).A
    r = np.linalg.norm(lumps.p_KL_K - c, axis=1)
    for k in range(f.expansion_order + 1):
        idx = tuple(np.array(multi_indices(k)).T)
        assert np.abs(f._cache[i][idx] - ref[idx]).max() < 1e-12 * np.sum(G * lumps.mass_kg / r ** (k + 1))


def test_pose_trajectory_follows_the_motion():
    from eptest_drake.systems.capsule_motion_source import capsule_pose_trajectory

    cfg = load_config(text="gravity: {p_KB_K_m: [0.0, 0.1, 1.0]}\nsimulation: {capsule_motion: {profile: ballistic, "
                           "ballistic_coefficient_kg_m2: 6000, angular_velocity_W_rad_s: [0.0, 0.0, 0.002]}}")
    m = capsule_motion(cfg)
    tr = capsule_pose_trajectory(m)
    for t in (0.0, 0.013, 7.77, 19.031, 27.99):
        M = np.asarray(tr.value(t)).reshape(3, 4)
        np.testing.assert_allclose(M[:, 3], m.p_WK(t)[0], rtol=0, atol=1e-11)
        np.testing.assert_allclose(M[:, :3], m.R_WK(t)[0], rtol=0, atol=1e-13)


def test_the_diagram_gravity_follows_the_detector_along_the_path():
    # the capsule moves (a constant relative acceleration and a slow turn): at each time the gravity system's
    # per-order wrench on A, B and C equals the engine's full sum at the bodies' poses in K at that time
    from eptest_drake.systems.diagram import build_fall_diagram, gravity_bodies
    from eptest_drake.systems.multipole_gravity import vector12_to_pose

    cfg = load_config(text=SMALL + "simulation: {duration_s: 10.0, capsule_accel_W_m_s2: [0.0, 0.0, 0.01], "
                                   "capsule_motion: {angular_velocity_W_rad_s: [0.0, 0.0, 0.01]}}")
    lumps = capsule_lumps(cfg.gravity.capsule)
    fd = build_fall_diagram(cfg, lumps=lumps, include_earth_gradient=False)
    J = gravity_bodies(cfg, 4)
    ctx = fd.release_context(springs="relaxed")
    gctx = fd.gravity.GetMyContextFromRoot(ctx)
    for t in (0.0, 3.0, 9.5):
        ctx.SetTime(t)
        R_WK, p_WK = vector12_to_pose(fd.gravity.get_capsule_pose_input_port().Eval(gctx))
        np.testing.assert_allclose(p_WK, capsule_motion(cfg).p_WK(t)[0], atol=1e-11)
        per = np.asarray(fd.gravity.get_per_order_output_port().Eval(gctx)).reshape(3, 5, 6)
        poses = fd.plant.get_body_poses_output_port().Eval(fd.plant.GetMyContextFromRoot(ctx))
        for k, name in enumerate(("A", "B", "C")):
            X = poses[int(fd.body_indices[name])]
            R_KB = R_WK.T @ X.rotation().matrix()
            p_KB = R_WK.T @ (X.translation() - p_WK)
            T = potential_derivatives(lumps.p_KL_K, lumps.mass_kg, p_KB, 5)
            fB, tB = wrench_tensor_method(T, J[name], R_KB[None], 4)
            F = np.abs(fB).max()
            assert np.abs(per[k, :, 3:] - fB[0]).max() < 1e-11 * F, (t, name)
            assert np.abs(per[k, :, :3] - tB[0]).max() < 1e-11 * F * 0.05, (t, name)


def test_path_term_at_rest_is_the_fixed_location_term():
    cfg = load_config(text=SMALL)
    g = cfg.gravity
    lumps = capsule_lumps(g.capsule)
    T = capsule_field(g, lumps)
    pair = pair_proof_masses(cfg.detector)
    a = proof_mass_gravity(g, pair["A"], "A", lumps, T)
    b = proof_mass_gravity(g, pair["B"], "B", lumps, T)
    r = path_term(cfg, lumps)
    assert r["at_rest"] and r["n_samples"] == 1 and r["travel_m"] == 0.0
    assert r["fixed_location_accel_g"] == pytest.approx(differential_P1(a, b)[0], rel=1e-9, abs=0)
    # a constant P1 fitted with the EP template and its quadrature over the window returns itself
    assert r["path_accel_g"] == pytest.approx(r["fixed_location_accel_g"], rel=1e-9, abs=0)


def test_path_fit_reads_a_slowly_varying_amplitude_as_its_window_weighted_mean():
    # C₁(t) = c (1 + t/T): the fit of Re(C₁ e^{iφ}) with sin⁴ weights (symmetric about T/2) gives c · 1.5
    cfg = default_config()
    t = np.linspace(0.0, 28.0, 281)
    C1 = (2e-16 - 1e-16j) * (1 + t / 28.0)
    fit = path_fit(cfg, t, C1)
    assert fit["accel_g"] == pytest.approx(abs(1.5 * (2e-16 - 1e-16j)), rel=2e-3, abs=0)
    assert fit["in_phase_g"] == pytest.approx(1.5 * (-1e-16), rel=2e-3, abs=0)


def test_max_release_speed_is_where_the_path_leaves_the_volume_or_meets_the_goal():
    from eptest_drake.capsule.accessible import envelope
    from eptest_drake.capsule.interior_map import in_allowed_volume

    cfg = load_config(text=SMALL)
    lumps = capsule_lumps(cfg.gravity.capsule)
    r = max_release_speed(cfg, lumps=lumps, directions=[(0.0, 0.0, -1.0), (0.0, 1.0, 0.0)])
    down, side = r["directions"]
    assert down["limited_by"] == side["limited_by"] == "accessible-volume boundary"
    # straight down from z = −0.5: the path ends where the case (the spheroid of C's inertia, semi-axis b across
    # the spin axis) touches the bottom cap, not where the series' trust would end
    b = envelope(cfg)["b_m"]
    for s, ok in ((down["speed_m_s"], True), (down["speed_m_s"] * 1.003, False)):
        end = np.array([[0.0, 0.1, -0.5 - 28.0 * s]])
        assert in_allowed_volume(cfg, end)[0] == ok
    assert down["speed_m_s"] * 28.0 == pytest.approx(1.0 - b, rel=2e-3, abs=0)
    assert r["min_speed_m_s"] == min(down["speed_m_s"], side["speed_m_s"])
    # a limit below the path's term at rest: nothing is allowed; a limit between: the goal binds
    low = max_release_speed(cfg, limit_g=1e-17, lumps=lumps, directions=[(0.0, 0.0, -1.0)])
    assert low["directions"][0]["limited_by"] == "at rest" and low["min_speed_m_s"] == 0.0
    mid = 0.5 * (path_term(cfg, lumps)["path_accel_g"] + down["path_accel_g"])
    g = max_release_speed(cfg, limit_g=mid, lumps=lumps, directions=[(0.0, 0.0, -1.0)])["directions"][0]
    assert g["limited_by"] == "allocation" and 0 < g["speed_m_s"] < down["speed_m_s"]
    assert g["path_accel_g"] == pytest.approx(mid, rel=2e-2, abs=0)
    assert r["limit_g"] == goal_accel_g(cfg)


def test_moving_path_term_differs_from_the_fixed_one_and_stays_inside():
    cfg = load_config(text="gravity: {p_KB_K_m: [0.0, 0.1, 1.0], capsule: {n_nodes: 2000}}\nsimulation: "
                           "{capsule_motion: {profile: ballistic, ballistic_coefficient_kg_m2: 6000}}")
    r = path_term(cfg)
    assert not r["at_rest"] and r["travel_m"] == pytest.approx(2.0, rel=0.05, abs=0)
    assert r["within_allowed_volume"]
    assert r["max_along_path_accel_g"] >= r["fixed_location_accel_g"]
    assert abs(r["path_accel_g"] / r["fixed_location_accel_g"] - 1) > 0.05


def test_budget_capsule_term_along_a_moving_path_short():
    # short variant of the budget with the capsule moving: the engine's term is the path's, the Diagram's fall
    # follows the path, and one more fall gives its fixed-location value
    from eptest_drake.analysis.budget import error_budget, pair_differential

    cfg = load_config(text="gravity: {p_KB_K_m: [0.0, 0.1, 0.5], capsule: {n_nodes: 2000}}\nsimulation: "
                           "{duration_s: 10.0, capsule_accel_W_m_s2: [0.0, 0.0, 0.018]}")   # the same 0.9 m path in 10 s
    b = error_budget(cfg, pair_differential(cfg))
    cp = b["capsule_path"]
    assert cp["moving"] and cp["travel_m"] == pytest.approx(0.5 * 0.018 * 10.0 ** 2, rel=1e-9, abs=0)
    assert "along the detector's path" in b["terms"][0]["term"]
    assert b["terms"][0]["eta_equiv"] == pytest.approx(cp["engine_path_eta"], rel=1e-12, abs=0)
    assert cp["engine_path_eta"] != pytest.approx(cp["engine_fixed_location_eta"], rel=1e-2, abs=0)
    assert b["terms"][1]["eta_equiv"] == pytest.approx(cp["diagram_path_eta"], rel=1e-12, abs=0)
    assert cp["diagram_path_eta"] != pytest.approx(cp["diagram_fixed_location_eta"], rel=1e-3, abs=0)
    # the release speed is judged against what the goal leaves after the other terms (in a 10 s fall)
    allowance_g = max(cp["capsule_allowance_eta"], 0.0) * b["g_local_m_s2"] / 9.80665
    assert cp["max_release_speed"]["limit_g"] == pytest.approx(allowance_g, rel=1e-12, abs=0)
    if allowance_g == 0.0:
        assert cp["max_release_speed"]["min_speed_m_s"] == 0.0


def test_a_turning_capsule_is_a_turned_spin_axis():
    # The path in a capsule turning about Kz: its coefficients are re-expressed in W, where the spin axis stays
    # along Wx.  Independently: the unrotated coefficients with the spin axis turned back in K, R_KB0 = R_WKᵀ.
    from eptest_drake.analysis.capsule_path import path_p1
    from eptest_drake.model.p1_field import p1_at, p1_weights
    from eptest_drake.shapes import body_from_config

    cfg = load_config(text=SMALL + "simulation: {capsule_motion: {angular_velocity_W_rad_s: [0.0, 0.0, 0.02]}}")
    lumps = capsule_lumps(cfg.gravity.capsule)
    pp = path_p1(cfg, lumps)
    m = capsule_motion(cfg)
    pair = pair_proof_masses(cfg.detector)
    for j in (0, 140, 280):
        R = m.R_WK(pp["t"][j])[0]
        W = {n: p1_weights(body_from_config(pair[n], 4), 4, 360, R_KB0=R.T) for n in ("A", "B")}
        c = p1_at(lumps.p_KL_K, lumps.mass_kg, pp["p_KB"][j][None], W, 4)
        ref = (c["A"] - c["B"]).sum(axis=1)[0]
        assert abs(pp["C1"][j] - ref) < 1e-9 * abs(ref), j
    assert abs(pp["C1"][280] - pp["C1"][0]) > 1e-3 * abs(pp["C1"][0])       # it does change along the fall


@pytest.mark.slow
def test_drift_budget_engine_and_diagram_agree_along_the_path():
    # the shipped 'drift' case, 28 s: the Diagram's EP fit along the path and at rest agree with the engine's part
    # along the EP template within the fit's σ (measured: −3.9e-16 vs −4.7e-16 ± 8.3e-16 along the path)
    from eptest_drake.analysis.budget import error_budget, pair_differential
    from eptest_drake.config import config_text

    cfg = load_config(text=config_text("drift"))
    cp = error_budget(cfg, pair_differential(cfg))["capsule_path"]
    assert cp["moving"] and cp["travel_m"] == pytest.approx(2.0, rel=0.02, abs=0)
    for eng, dia, sig in (("engine_path_in_phase_eta", "diagram_path_eta", "diagram_path_sigma_eta"),
                          ("engine_fixed_location_in_phase_eta", "diagram_fixed_location_eta",
                           "diagram_fixed_location_sigma_eta")):
        assert abs(cp[eng] - cp[dia]) < 2 * cp[sig], (eng, cp[eng], cp[dia], cp[sig])
    assert cp["engine_path_eta"] > 2 * cp["engine_fixed_location_eta"]
