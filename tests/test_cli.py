"""The command line, called in-process: outputs written, JSON keys, one-line errors with exit status 2."""

import json

import pytest

from eptest_drake.app.cli import main

SMALL = "gravity:\n  spin_angles: 32\n  capsule: {n_nodes: 2000}\n"


@pytest.fixture
def small_cfg(tmp_path):
    f = tmp_path / "small.yaml"
    f.write_text(SMALL)
    return f


def test_config_prints_effective_yaml(capsys, small_cfg):
    assert main(["--config", str(small_cfg), "config"]) == 0
    out = capsys.readouterr().out
    assert "n_nodes: 2000" in out and "mass_kg: 500.0" in out


def test_gravity_json_and_files(capsys, tmp_path, small_cfg):
    out = tmp_path / "o"
    assert main(["--config", str(small_cfg), "--out", str(out), "--json", "gravity"]) == 0
    d = json.loads(capsys.readouterr().out)
    assert d["location_m"] == [0.0, 0.1, -0.5]
    assert [r["order"] for r in d["orders"]] == [0, 1, 2, 3, 4]
    for r in d["orders"]:
        assert {"P1_accel_g", "force_amplitude_N", "torque_amplitude_Nm"} <= set(r)
    assert d["differential_P1_accel_g"] > 0
    for name in ("fig4_forces.png", "fig5_torques.png", "gravity.json", "gravity_orders.csv",
                 "capsule_convergence.csv", "config.yaml"):
        assert (out / name).stat().st_size > 0
    assert json.loads((out / "gravity.json").read_text())["orders"] == d["orders"]


def test_similarity_json(capsys, tmp_path, small_cfg):
    assert main(["--config", str(small_cfg), "--out", str(tmp_path), "--json", "similarity"]) == 0
    d = json.loads(capsys.readouterr().out)
    assert len(d["table1"]) == 5 and d["verification"]["max_rel_deviation"] < 1e-11
    assert d["requirements"]["max_size"]["limiting"]["order"] == 4
    assert (tmp_path / "fig6_similarity.png").stat().st_size > 0


@pytest.mark.parametrize("yaml_text, field", [
    ("gravity: {proof_mass: {mass_kg: -2}}", "gravity.proof_mass.mass_kg"),
    ("gravity: {p_KB_K_m: [0.0, 0.72, 0.0]}", "gravity.p_KB_K_m (gravity.proof_mass)"),
    ("detector: {B: {shape: {radius_m: 0.7, equalize_second_moments: false}}}", "gravity.p_KB_K_m (detector.B.shape)"),
    ("gravity: {spin_angles: 12}", "gravity.spin_angles"),
    ("gravity: {imperfection_rel: 0.6}", "gravity.imperfection_rel"),
    ("gravity: {typo: 1}", "gravity.typo"),
    ("gravity: {max_order: -1}", "gravity.max_order"),
])
def test_bad_input_exits_2_with_one_line(cli_errors, yaml_text, field):
    err = cli_errors(yaml_text, "gravity")
    assert len(err) == 1 and err[0].startswith(f"error: {field}:")  # one line, no traceback


def test_bench_gravity_small_is_consistent():
    from eptest_drake.app.bench import bench_gravity
    from eptest_drake.config import default_config

    r = bench_gravity(default_config(), n_lumps=500, n_angles=8, brute_angles=2, body_nodes_per_axis=6)
    assert r["max_rel_diff_tensor_vs_per_element"] < 1e-12
    assert r["max_rel_diff_tensor_vs_brute_force"] < 1e-8
    assert r["ratio_vs_per_element"] > 0 and r["tensor_s"] > 0


def test_similarity_below_the_hexadecapole_is_a_named_error(cli_errors):
    err = cli_errors("gravity: {max_order: 1, spin_angles: 32, capsule: {n_nodes: 2000}}", "similarity")
    assert len(err) == 1 and err[0].startswith("error: gravity.max_order:")


def test_an_internal_error_is_a_traceback_not_bad_input(monkeypatch, tmp_path):
    """Only the project's own configuration errors become ``error: …`` with exit 2; a bug inside a command (here
    a ValueError raised by the gravity command) propagates, so it is seen and reported, not blamed on the input."""
    from eptest_drake.app.commands import gravity

    def broken(*a, **k):
        raise ValueError("an internal bug")

    monkeypatch.setattr(gravity, "run", broken)
    with pytest.raises(ValueError, match="an internal bug"):
        main(["--out", str(tmp_path), "gravity"])
