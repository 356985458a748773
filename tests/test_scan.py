"""Scans of any numeric configuration field (``eptest-drake sweep --param``; analysis/sweeps/params.py,
measures.py, eptest_drake/app/commands/scan.py).

Each case's numbers are checked against the analysis run directly in this process on the configuration built
independently (a copy with the field set by hand); the engine's guarantees (store, resume, worker count) are
checked on cheap ``modes`` cases.
"""

import copy
import csv
import functools
import json

import numpy as np
import pytest

from eptest_drake.analysis import sweeps
from eptest_drake.analysis.budget import error_budget, pair_differential
from eptest_drake.analysis.fall_analysis import analyse_record
from eptest_drake.analysis.linear_analysis import linear_analysis
from eptest_drake.analysis.simulate import run_fall
from eptest_drake.analysis.sweeps.measures import measure_task
from eptest_drake.analysis.sweeps.params import parse_param, scan_sweep
from eptest_drake.app.cli import main
from eptest_drake.app.commands import scan as SC
from eptest_drake.app.commands.scan import scan_config
from eptest_drake.config import dump_config, load_config

INERTIA = "detector.C.inertia_kg_m2[0]=0.8:1.2:3"


def _errors(capsys, tmp_path, *argv, config=""):
    f = tmp_path / "c.yaml"
    f.write_text(config)
    assert main(["--config", str(f), "--out", str(tmp_path / "o"), "sweep", *argv]) == 2
    return [ln for ln in capsys.readouterr().err.strip().splitlines() if not ln.startswith("[eptest-drake]")]


@pytest.mark.parametrize("argv, needle", [
    (["--param", "detector.C.nonexistent=1:2:3"], "--param detector.C.nonexistent=1:2:3: unknown config field"),
    (["--param", "simulation.release_springs=1:2:3"], "is not a numeric field"),
    (["--param", "simulation.include_capsule_gravity=0:1:2"], "is not a numeric field"),
    (["--param", "detector.C.inertia_kg_m2=1:2:3"], "scan one element, e.g. detector.C.inertia_kg_m2[0]"),
    (["--param", "detector.C.inertia_kg_m2[3]=1:2:3"], "index [3] out of range"),
    (["--param", "release.spin_rate_hz=0.2:0.4"], "must be PATH=START:STOP:N"),
    (["--param", "release.spin_rate_hz=0.2:0.4:0"], "N must be >= 2"),
    (["--param", "release.spin_rate_hz=a:0.4:3"], "START and STOP must be numbers"),
    (["--param", "release.spin_rate_hz=0:0.4:3", "--log"], "--log needs START and STOP non-zero"),
    (["--param", "modes.combination_order=1:2:3"], "is an integer field"),
    (["--param", "detector.C.mass_kg=-1:30:3"], "detector.C.mass_kg = -1 leaves the valid range "
                                                "(detector.C.mass_kg: must be > 0"),
    (["--param", "detector.C.inertia_kg_m2[0]=1:4:4"], "detector.C.inertia_kg_m2[0] = 3 leaves the valid range"),
    (["--param", "release.spin_rate_hz=0.2:0.4:3", "--param", "release.spin_rate_hz=0.1:0.3:2"], "scanned twice"),
    (["--param", INERTIA, "--measure", "modes,fall"], "--measure: unknown analysis 'fall'"),
    (["--measure", "modes"], "--measure: only with --param"),
    (["--log"], "--log: only with --param"),
    (["--param", "release.spin_rate_hz=0.2:0.4:200", "--param", "detector.C.mass_kg=10:40:60"],
     "more than 10000"),
])
def test_bad_scans_are_one_line_naming_the_option(capsys, tmp_path, argv, needle):
    lines = _errors(capsys, tmp_path, *argv)
    assert len(lines) == 1 and lines[0].startswith("error: --") and needle in lines[0], lines


def test_a_combination_that_leaves_the_valid_range_names_both_options(capsys, tmp_path):
    # each value is valid alone (3.0 <= 1.6 + 1.45); I_x = 3.0 with I_y = 1.5 breaks the triangle inequality
    lines = _errors(capsys, tmp_path, "--param", "detector.C.inertia_kg_m2[0]=1.0:3.0:2",
                    "--param", "detector.C.inertia_kg_m2[1]=1.6:1.5:2",
                    config="detector: {C: {inertia_kg_m2: [0.95, 1.6, 1.45]}}\nsweep: {inertia_scale_Cx: [1.0]}\n")
    assert len(lines) == 1 and "--param detector.C.inertia_kg_m2[0]" in lines[0] \
        and "--param detector.C.inertia_kg_m2[1]" in lines[0] and "triangle inequality" in lines[0], lines


def test_grids_linear_geometric_and_integer():
    cfg = load_config()
    a = parse_param("release.spin_rate_hz=0.2:0.4:5", cfg)
    assert a.values == pytest.approx([0.2, 0.25, 0.3, 0.35, 0.4], rel=1e-15) and not a.integer
    g = parse_param("budget.end_of_scale_m=1e-7:1e-5:3", cfg, log=True)
    assert g.values == pytest.approx([1e-7, 1e-6, 1e-5], rel=1e-12)
    i = parse_param("modes.combination_order=1:3:3", cfg)
    assert i.integer and i.values == [1.0, 2.0, 3.0]
    e = parse_param("detector.suspension_A.attachment_points_m[1][2]=0.05:0.07:3", cfg)
    axes, sw = scan_sweep(cfg, ["release.spin_rate_hz=0.2:0.3:2", e.spec])
    assert [c.overrides for c in sw.cases][:2] == [{"release.spin_rate_hz": 0.2, e.path: 0.05},
                                                  {"release.spin_rate_hz": 0.2, e.path: pytest.approx(0.06)}]
    assert len(sw.cases) == 6 and sw.cases[3].overrides["release.spin_rate_hz"] == 0.3    # the last axis fastest
    c = sweeps.apply_overrides(cfg, sw.cases[5].overrides)
    assert c.detector.suspension_A.attachment_points_m == [[-0.05, 0.0, 0.06], [0.05, 0.0, 0.07]]
    assert c.release.spin_rate_hz == 0.3 and cfg.detector.suspension_A.attachment_points_m[1][2] == 0.06


def test_modes_scan_matches_the_linear_analysis_and_resumes(tmp_path, capsys):
    f = tmp_path / "c.yaml"
    f.write_text("")
    argv = ["--config", str(f), "--out", str(tmp_path / "o"), "--json", "sweep", "--param", INERTIA,
            "--workers", "1"]
    assert main(argv) == 0
    cap = capsys.readouterr()
    out = json.loads(cap.out)
    assert out["n_cases"] == 3 and out["measures"] == ["modes"] and "3 to run" in cap.err
    cfg = load_config()
    for case, I in zip(out["cases"], (0.8, 1.0, 1.2)):
        ref = copy.deepcopy(cfg)
        ref.detector.C.inertia_kg_m2[0] = I                    # the field set by hand
        la = linear_analysis(ref)
        got = case["result"]["modes"]
        assert got["closest_bins"] == la["commensurability"]["closest_bins"]
        assert got["lambda_hz"] == la["precession"]["linearized_elastic_detector"]["body_frame_hz"]
    rows = list(csv.DictReader(open(tmp_path / "o" / "scan.csv", encoding="utf-8")))
    assert [float(r["detector.C.inertia_kg_m2[0]"]) for r in rows] == [0.8, 1.0, 1.2]
    assert float(rows[1]["modes.closest_bins"]) == out["cases"][1]["result"]["modes"]["closest_bins"]
    assert (tmp_path / "o" / "scan.png").stat().st_size > 0
    # a second run reads every case from the store
    assert main(argv) == 0
    cap = capsys.readouterr()
    assert "3/3 cases done (3 from the store), 0 to run" in cap.err
    assert json.loads(cap.out)["cases"] == out["cases"]


# Slow; in the default suite,
# tests/test_campaign.py::test_short_campaign_recovers_eta_identically_on_1_and_2_workers_and_resumes runs the same
# engine on 1 and 2 workers.
@pytest.mark.slow
def test_scan_results_identical_with_one_and_two_workers():
    cfg = load_config()
    _, sw = scan_sweep(cfg, ["release.spin_rate_hz=0.25:0.35:3"])
    text = dump_config(scan_config(cfg))
    task = functools.partial(measure_task, measures=("modes",))
    one = sweeps.run_cases(text, sw.cases, workers=1, progress=None, task=task)
    two = sweeps.run_cases(text, sw.cases, workers=2, progress=None, task=task)
    assert [r["result"] for r in one] == [r["result"] for r in two]
    assert len({r["result"]["modes"]["lambda_hz"] for r in one}) == 3


def test_simulate_measure_is_the_simulate_analysis(tmp_path):
    cfg = load_config(text="simulation: {duration_s: 1.0}\n")
    base = scan_config(cfg)
    assert base.sweep.integrator == "" and base.sweep.duration_s == 0.0
    _, sw = scan_sweep(cfg, ["release.rate_error_rad_s[1]=0.02:0.02:1"])
    (rec,) = sweeps.run_cases(dump_config(base), sw.cases, workers=1, progress=None, store=tmp_path,
                         task=functools.partial(measure_task, measures=("modes", "simulate")))
    ref = copy.deepcopy(cfg)
    ref.release.rate_error_rad_s = [0.0, 0.02, 0.0]
    fall = run_fall(ref, progress=None)
    est = analyse_record(ref, fall)["estimate"]
    got = rec["result"]["simulate"]
    assert got["eta_estimate"] == pytest.approx(est.eta, rel=1e-9, abs=1e-30)
    assert got["eta_uncertainty"] == pytest.approx(est.sigma, rel=1e-9)
    assert got["peak_dy_m"] == pytest.approx(float(np.abs(fall.dy).max()), rel=1e-12)
    assert got["duration_s"] == pytest.approx(1.0, abs=0.01)


def test_the_design_section_does_not_change_a_case_key():
    base = dump_config(load_config())
    other = dump_config(load_config(text="design: {maxiter: 5, spin_rate_hz_range: [0.1, 0.9]}"))
    a, b = (sweeps.effective_config(t, {"release.spin_rate_hz": 0.25}, seed=1) for t in (base, other))
    assert a.design != b.design and sweeps.config_hash(a) == sweeps.config_hash(b)
    c = sweeps.effective_config(base, {"release.spin_rate_hz": 0.26}, seed=1)
    assert sweeps.config_hash(c) != sweeps.config_hash(a)


# Slow; in the default suite,
# tests/test_scan.py::test_a_budget_case_with_a_record_too_short_is_refused_in_its_result runs the budget measure
# and tests/test_scan.py::test_simulate_measure_is_the_simulate_analysis checks a measure against its analysis.
@pytest.mark.slow
def test_budget_measure_is_the_budget_analysis(tmp_path, capsys):
    text = "simulation: {duration_s: 10.0}\ngravity: {spin_angles: 32, capsule: {n_nodes: 2000}}\n"
    f = tmp_path / "c.yaml"
    f.write_text(text)
    assert main(["--config", str(f), "--out", str(tmp_path / "o"), "--json", "-q", "sweep", "--param",
                 "detector.A.p_BoBcm_B_m[2]=1e-6:1e-5:2", "--log", "--measure", "budget", "--workers", "1"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["measures"] == ["budget"] and out["params"][0]["values"] == pytest.approx([1e-6, 1e-5])
    ref = load_config(text=text)
    ref.detector.A.p_BoBcm_B_m = [1e-6, 0.0, 1e-5]
    b = error_budget(ref, pair_differential(ref))
    got = out["cases"][1]["result"]["budget"]
    assert got["total_linear_eta"] == pytest.approx(b["total_linear_eta"], rel=1e-12)
    assert got["dynamics_eta"] == pytest.approx(b["terms"][2]["eta_equiv"], rel=1e-12)
    assert got["total_upper_95_eta"] == pytest.approx(b["total_upper_95_eta"], rel=1e-12)
    assert "modes" not in out["cases"][0]["result"]


def test_a_budget_case_with_a_record_too_short_is_refused_in_its_result(tmp_path, capsys):
    f = tmp_path / "c.yaml"
    f.write_text("simulation: {duration_s: 1.0}\ngravity: {spin_angles: 32, capsule: {n_nodes: 2000}}\n")
    assert main(["--config", str(f), "--out", str(tmp_path / "o"), "--json", "-q", "sweep", "--param",
                 "detector.A.p_BoBcm_B_m[2]=1e-6:1e-5:2", "--measure", "budget", "--workers", "1"]) == 0
    out = json.loads(capsys.readouterr().out)
    for case in out["cases"]:
        assert case["result"]["budget"]["refused"].startswith("simulation.duration_s: a 1 s record cannot tell")


@pytest.mark.parametrize("n_axes", [1, 2, 3])
def test_one_figure_per_scan_for_any_number_of_fields(tmp_path, n_axes):
    cfg = load_config()
    specs = ["release.spin_rate_hz=0.2:0.3:3", "budget.end_of_scale_m=1e-7:1e-6:2", "modes.flag_within_bins=1:2:2"]
    axes, sw = scan_sweep(cfg, specs[:n_axes])
    cases = [{"result": {"modes": {"closest_bins": float(i), "paper_closest_bins": 1.0, "lambda_over_fs": 0.28,
                                   "common_torsion_hz": None}}} for i, _ in enumerate(sw.cases)]
    SC._figure(cfg, axes, cases, ("modes",), tmp_path / "scan.png")
    assert (tmp_path / "scan.png").stat().st_size > 0
