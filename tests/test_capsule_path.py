

def test_budget_capsule_term_along_a_moving_path_short():
    # short variant of the budget with the capsule moving: the engine's term is the path's, the Diagram's fall
    # follows the path, and one more fall gives its fixed-location value
    from eptest_drake.analysis.budget import error_budget, pair_differential

    cfg = load_config(text="gravity: {p_KB_K_m: [0.0, 0.1, 0.5], capsule: {n_nodes: 2000}}\nsimulation: "
                           "{duration_s: 3.0, capsule_accel_W_m_s2: [0.0, 0.0, 0.2]}")
    b = error_budget(cfg, pair_differential(cfg))
    cp = b["capsule_path"]
    assert cp["moving"] and cp["travel_m"] == pytest.approx(0.9, rel=1e-9, abs=0)
    assert "along the detector's path" in b["terms"][0]["term"]
    assert b["terms"][0]["eta_equiv"] == pytest.approx(cp["engine_path_eta"], rel=1e-12, abs=0)
    assert cp["engine_path_eta"] != pytest.approx(cp["engine_fixed_location_eta"], rel=1e-2, abs=0)
    assert b["terms"][1]["eta_equiv"] == pytest.approx(cp["diagram_path_eta"], rel=1e-12, abs=0)
    assert cp["diagram_path_eta"] != pytest.approx(cp["diagram_fixed_location_eta"], rel=1e-3, abs=0)
    assert cp["max_release_speed"]["limit_g"] > 0
