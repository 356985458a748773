"""The designer's outputs end to end: capsule_design, the gravity command's map/path/compensation keys and files,
bad input with exit status 2, the report's section and the map bench."""

import json

import numpy as np
import pytest

from eptest_drake.analysis.capsule_design import capsule_design
from eptest_drake.app import jsonio
from eptest_drake.app.cli import main
from eptest_drake.config import load_config

MOVING = """
gravity:
  p_KB_K_m: [0.0, 0.1, 1.0]
  spin_angles: 32
  capsule: {n_nodes: 2000, rings: [{mass_kg: 10.0, z_m: 0.0, radius_m: 0.75}]}
  map: {spacing_m: 0.1, envelope: {kind: cylinder, radius_m: 0.05, height_m: 0.1}}
  allowed_volume: {kind: cylinder, radius_m: 0.5, z_min_m: -1.2, z_max_m: 1.2}
  compensation:
    candidates:
      - {kind: ring, z_m: 1.4, radius_m: 0.72, mass_max_kg: 30.0}
      - {kind: ring, z_m: -1.4, radius_m: 0.72, mass_max_kg: 30.0}
      - {kind: point, p_KM_K_m: [0.0, -0.6, 0.0], mass_max_kg: 5.0}
simulation:
  capsule_motion: {profile: ballistic, ballistic_coefficient_kg_m2: 6000.0}
"""


@pytest.fixture(scope="module")
def design():
    return capsule_design(load_config(text=MOVING))


def test_design_reports_map_path_and_compensation(design):
    d = dict(design)
    arrays = d.pop("_arrays")
    json.loads(jsonio.dumps(d))                                          # plain, strict JSON
    m, p, c = d["map"], d["path"], d["compensation"]
    assert m["n_points"] == sum(s["n_points"] for s in m["slices"]) > 100
    w = np.array(m["worst_location_m"])
    assert np.hypot(w[0], w[1]) <= 0.5 + 1e-9 and -1.2 - 1e-9 <= w[2] <= 1.2 + 1e-9    # in the allowed cylinder
    assert m["worst_differential_P1_accel_g"] >= m["assumed_differential_P1_accel_g"]       # the start is inside too
    assert not p["at_rest"] and p["within_allowed_volume"] and p["n_samples"] == len(p["accel_g"]) == 281
    assert p["max_along_path_accel_g"] == max(p["accel_g"])
    # the masses respect their bounds and lower the objective; the additions are the candidates with them
    for mk, (lo, hi) in zip(c["masses_kg"], c["bounds_kg"]):
        assert lo - 1e-12 <= mk <= hi + 1e-12
    assert c["after"]["rms_g"] < c["before"]["rms_g"]
    assert c["margin_gain_rms"] == pytest.approx(c["before"]["rms_g"] / c["after"]["rms_g"], rel=1e-12, abs=0)
    assert [r["z_m"] for r in c["capsule_additions"]["rings"]] == [1.4, -1.4]
    assert len(arrays["compensation"]["after_map"]) == len(arrays["map"]["slices"])
    speed = d["max_release_speed"]
    assert speed["min_speed_m_s"] == min(x["speed_m_s"] for x in speed["directions"])


def test_gravity_command_writes_the_map_path_and_compensation(capsys, tmp_path):
    f = tmp_path / "moving.yaml"
    f.write_text(MOVING.replace("spacing_m: 0.1", "spacing_m: 0.2"))      # the files, not the map's resolution
    out = tmp_path / "o"
    assert main(["--config", str(f), "--out", str(out), "--json", "-q", "gravity"]) == 0
    d = json.loads(capsys.readouterr().out)
    assert {"n_points", "worst_location_m", "worst_differential_P1_accel_g"} <= set(d["map"])
    assert d["map"]["assumed_differential_P1_accel_g"] == pytest.approx(d["differential_P1_accel_g"], rel=1e-6,
                                                                        abs=0)
    for name in ("fig_map.png", "fig_map_orders.png", "map.npz", "fig_path.png", "fig_compensation.png"):
        assert (out / name).stat().st_size > 0, name
    z = np.load(out / "map.npz")
    np.testing.assert_array_equal(np.isfinite(z["slice0_differential_P1_g"]), z["slice0_mapped"])


@pytest.mark.parametrize("yaml_text, field", [
    ("simulation: {capsule_motion: {profile: table, table_times_s: [0, 20, 10, 30], "
     "table_accel_W_m_s2: [[0,0,0],[0,0,0],[0,0,0],[0,0,0]]}}", "simulation.capsule_motion.table_times_s"),
    ("simulation: {capsule_motion: {profile: table, table_times_s: [0, 30], "
     "table_accel_W_m_s2: [[0,0,0.01],[0,0,0.01]]}}", "simulation.capsule_motion (the detector's path"),
    ("gravity: {capsule: {rings: [{mass_kg: -3.0, z_m: 0.5}]}}", "gravity.capsule.rings[0].mass_kg"),
    ("gravity: {compensation: {candidates: [{kind: ring, z_m: 1.2, radius_m: 0.7, mass_min_kg: -1}]}}",
     "gravity.compensation.candidates[0].mass_min_kg"),
    ("gravity: {compensation: {candidates: [{kind: point, p_KM_K_m: [0.0, 0.12, -0.5]}]}}",
     "gravity.compensation.candidates[0]"),
    ("gravity: {allowed_volume: {kind: cylinder, radius_m: 0.9, z_min_m: -1, z_max_m: 1}}",
     "gravity.allowed_volume.radius_m"),
    ("gravity: {map: {max_series_ratio: 1.5}}", "gravity.map.max_series_ratio"),
])
def test_bad_path_and_capsule_input_exits_2_with_one_line(cli_errors, yaml_text, field):
    err = cli_errors(yaml_text, "gravity")
    assert len(err) == 1 and err[0].startswith(f"error: {field}")


def test_report_section_tables_match_the_json(design):
    from eptest_drake.app.report import Page
    from eptest_drake.app.report_map import map_section

    d = {k: v for k, v in design.items() if k != "_arrays"}
    page = Page("t")
    map_section(page, {"gravity": d})
    md = page.markdown()
    assert "## The detector's path through the capsule" in md
    worst = next(ln for ln in md.splitlines() if ln.startswith("| worst over the allowed volume"))
    assert float(worst.split("|")[3]) == pytest.approx(d["map"]["worst_differential_P1_accel_g"], rel=1e-3, abs=0)
    fit = next(ln for ln in md.splitlines() if ln.startswith("| engine, EP fit along the path"))
    assert float(fit.split("|")[2]) == pytest.approx(d["path"]["path_accel_g"], rel=1e-3, abs=0)
    masses = [ln for ln in md.splitlines() if ln.startswith("| ring z =") or ln.startswith("| point (")]
    assert [float(ln.split("|")[2]) for ln in masses] == pytest.approx(d["compensation"]["masses_kg"], rel=1e-3,
                                                                        abs=1e-9)


def test_bench_map_small_is_consistent():
    from eptest_drake.app.bench import bench_map

    r = bench_map(load_config(text="gravity: {capsule: {n_nodes: 1000}, map: {spacing_m: 0.1}}"), n_points=300,
                  loop_points=5, brute_points=1, body_nodes_per_axis=6)
    assert r["n_points"] == 300 and {"n_points", "map_s"} <= set(r)
    assert r["max_rel_diff_vs_per_point_loop"] < 1e-9          # the same sums, batched
    assert r["max_rel_diff_vs_brute_force"] < 5e-2             # the series stops at order 4
