"""Design exploration (analysis/margin.py, analysis/design.py, analysis/design_space.py, analysis/design_confirm.py,
eptest_drake/app/commands/design.py).

Independent checks: the commensurability enumeration of ``modes`` (lines.combinations) for the line set; the
margin ``modes`` reports for the default design; a reduced problem whose optimum is a closed form (the mediant of
two adjacent resonances); the exact λ/f_s = p/q resonance, where a line of the precession family sits on f_s;
the default design kept as a candidate.  The optimiser runs with small budgets here (a few hundred designs).
"""

import json
import math

import numpy as np
import pytest

from eptest_drake.analysis import margin as M
from eptest_drake.analysis.design import (
    DesignPoint,
    default_point,
    design_config,
    evaluate_design,
    optimise_design,
    validate_design_config,
)
from eptest_drake.analysis.design_space import design_space_map, inertia_for_ratio
from eptest_drake.analysis.linear_analysis import linear_analysis
from eptest_drake.analysis.lines import combinations, precession_combinations
from eptest_drake.app.cli import main
from eptest_drake.validation.common import combination_line_count
from eptest_drake.config import load_config

SMALL = "design: {maxiter: 3, popsize: 4, polish_evaluations: 0, map_points: [6, 7], map_nodes: [4, 4]}\n"


def test_line_set_is_the_commensurability_enumeration():
    rng = np.random.default_rng(3)
    f_s, lam = 0.3, 0.085
    elastic = list(rng.uniform(2.0, 50.0, 4))
    bases = [("λ", lam)] + [(f"f[m{i}]", f) for i, f in enumerate(elastic)]
    for order in (1, 2, 3):
        ref = combinations(f_s, bases, order)
        ls = M.line_set(4, order, 1, precession=False)
        assert len(ls) == len(ref) == combination_line_count(5, order)
        b = np.array([f_s, lam] + elastic)
        np.testing.assert_allclose(np.sort(ls.frequencies(b)), sorted(ln.frequency_hz for ln in ref), rtol=1e-12)
        names = {ls.line(i, b, [f"m{k}" for k in range(4)]).name for i in range(len(ls))}
        assert names == {ln.name for ln in ref}
    # the precession family is the EP fit's set of lines |n f_s + m λ|
    fam = M.line_set(0, 1, 5, combinations=False)
    np.testing.assert_allclose(np.sort(fam.frequencies(np.array([f_s, lam]))),
                               sorted(ln.frequency_hz for ln in precession_combinations(f_s, lam, 5)), rtol=1e-12)


def test_margin_of_one_line_in_closed_form():
    # the precession family to order 2 at λ = f_s/3: 2λ and f_s − λ sit at 2/3 f_s, f_s + λ at 4/3 f_s, each f_s/3
    # from f_s (λ itself is 2/3 f_s away): the margin is f_s/3
    ls = M.line_set(0, 1, 2, combinations=False)
    m = M.margin(ls, [0.3, 0.1])
    assert m.hz == pytest.approx(0.1, rel=1e-12) and m.bins(28.0) == pytest.approx(2.8, rel=1e-12)
    assert M.rational_resonances(4, 0.0, 1.0) == [(1, 4), (1, 3), (1, 2), (2, 3)]


def test_default_margin_equals_what_modes_reports():
    cfg = load_config()
    comm = linear_analysis(cfg)["commensurability"]
    # with the precession family no longer than the combination order the two line sets are the same
    same = load_config(text=f"design: {{precession_order: {cfg.modes.combination_order}}}")
    ev = evaluate_design(same, default_point(same))
    assert ev.margin_bins == pytest.approx(comm["closest_bins"], rel=1e-12)
    assert ev.closest_line["name"] == comm["closest_line"]["name"]
    assert ev.paper_margin_bins == pytest.approx(min(comm["paper_closest_bins"], ev.paper_margin_bins), rel=1e-12)
    # the configured precession order adds |n f_s + m λ| up to order 4: a brute-force loop over them
    ev4 = evaluate_design(cfg, default_point(cfg))
    f_s, lam, T = cfg.release.spin_rate_hz, ev4.precession_hz, cfg.modes.record_length_s
    extra = min(min(abs(abs(n * f_s + m * lam) - k * f_s) for k in (1, 2))
                for m in range(1, 5) for n in range(-(4 - m), 4 - m + 1))
    assert ev4.margin_bins == pytest.approx(min(comm["closest_bins"], extra * T), rel=1e-12)
    assert ev4.margin_bins == pytest.approx(0.8865640050346488, rel=1e-9)     # the value of modes.json


def test_optimiser_finds_the_closed_form_optimum_of_a_reduced_problem():
    """Spin fixed at 0.3 Hz, C's transverse moments fixed, I_x free; lines: the harmonics mλ (m ≤ 4) only.
    The distance of mλ to k f_s is m |r − k/m| f_s T with r = λ/f_s; between the adjacent resonances 1/3
    (slope 3) and 1/2 (slope 2) the maximin is where 3 (r − 1/3) = 2 (1/2 − r): the mediant r* = 2/5, margin
    f_s T / 5.  For an axisymmetric package r = 1 − I_x/I_t, so C's I_x* = (3/5) I_t − (I_x of A and B).  (2/5 is
    itself a fifth-order resonance, 5λ = 2 f_s, and 2λ is 1.68 bins from f_s: the exclusion and the paper
    condition are relaxed here, the problem being the optimiser's.)"""
    cfg = load_config(text="""
modes: {flag_within_bins: 1.0}
design:
  resonance_exclusion_bins: 0.0
  tie_tolerance_rel: 0.0
  spin_rate_hz_range: [0.3, 0.3]
  inertia_C_min_kg_m2: [0.6, 1.46, 1.46]
  inertia_C_max_kg_m2: [0.85, 1.46, 1.46]
  maxiter: 12
  popsize: 8
  polish_evaluations: 60
""")
    harmonics = M.LineSet.of([(0, m) + (0,) * 12 for m in range(1, 5)], 12)
    res = optimise_design(cfg, lines=harmonics, paper_lines=harmonics, objective="margin")
    d = cfg.detector
    parallel = sum(b.mass_kg * (b.p_BoBcm_B_m[1] ** 2 + b.p_BoBcm_B_m[2] ** 2) for b in (d.A, d.B))
    I_t = 1.46 + 0.5 * (d.A.inertia_kg_m2[1] + d.A.inertia_kg_m2[2] + d.B.inertia_kg_m2[1] + d.B.inertia_kg_m2[2])
    rest_x = d.A.inertia_kg_m2[0] + d.B.inertia_kg_m2[0] + parallel
    expected = 0.6 * I_t - rest_x
    got = res["chosen"]
    assert res["free"] == ["I_x"] and not res["default_within_bounds"]
    assert got.point.inertia_C_kg_m2[0] == pytest.approx(expected, abs=2e-4)
    assert got.margin_bins == pytest.approx(0.3 * 28.0 / 5, abs=2e-3)
    assert got.precession_hz / 0.3 == pytest.approx(0.4, abs=1e-4)


def test_returned_design_is_never_worse_than_the_default():
    res0 = optimise_design(load_config(text=SMALL))
    assert res0["default"].feasible and res0["chosen"].feasible
    assert res0["chosen"].leaked_eta <= res0["default"].leaked_eta
    assert res0["nfev"] <= 4 * 3 * 4 + 1
    # every returned design passes the modes' paper condition and keeps clear of the order-6 resonances
    for e in res0["alternatives"]:
        la = linear_analysis(design_config(load_config(text=SMALL), e.point))
        assert la["commensurability"]["paper_condition"]
        r = e.precession_hz / e.point.spin_rate_hz
        T = 28.0
        assert all(abs(m * r - round(m * r)) * e.point.spin_rate_hz * T >= 1.0 for m in range(1, 7))


def test_resonant_designs_are_excluded_and_ties_follow_the_rule():
    cfg = load_config()
    # the two optima a bin-margin search returned on two machines: 5λ = 2 f_s and 5λ = f_s
    for p in (DesignPoint(0.22001067704001087, (0.8039913046892512, 1.5664845022190486, 1.5664845022190486)),
              DesignPoint(0.2204, (1.382, 1.812, 1.812))):
        ev = evaluate_design(cfg, p)
        assert "resonance" in ev.violations and not ev.feasible
    from eptest_drake.analysis.design import tie_break
    a = evaluate_design(cfg, default_point(cfg))
    b = evaluate_design(cfg, DesignPoint(0.3, (0.9, 1.46, 1.46)))
    assert (tie_break(a) > tie_break(b)) == (min(a.torsion_hz) > min(b.torsion_hz))


def test_search_under_a_rounding_level_perturbation_returns_the_same_design():
    cfg = load_config(text=SMALL)
    a, b = optimise_design(cfg), optimise_design(cfg, perturb=1e-12)
    assert a["chosen"].point == b["chosen"].point
    assert [e.point for e in a["alternatives"]] == [e.point for e in b["alternatives"]]
    assert b["chosen"].leaked_eta == pytest.approx(a["chosen"].leaked_eta, rel=1e-4)


def test_leakage_objective_in_closed_form():
    # one line, λ alone: its leaked η is a_λ L(λ − f_s) / |R_y| / g; a second-order line carries one more depth
    from eptest_drake.analysis.budget_terms import g_local, leakage_factor
    from eptest_drake.analysis.line_leakage import leaked_eta, line_amplitudes

    cfg = load_config()
    one = M.LineSet.of([(0, 1)], 0)
    out = leaked_eta(cfg, one, np.array([0.3, 0.085]), [1e-18, 2e-12], [1e-15, 5e-3], 2.8e-3)
    L = leakage_factor(0.085 - 0.3, 28.0, cfg.budget.leakage_window, n=1024)
    assert out["eta"] == pytest.approx(2e-12 * L / 2.8e-3 / g_local(cfg.simulation.altitude_m), rel=1e-12)
    two = M.LineSet.of([(0, 2), (1, 1)], 0)
    amp = line_amplitudes(two, [1e-18, 2e-12], [1e-15, 5e-3])
    np.testing.assert_allclose(sorted(amp), sorted([2e-12 * 5e-3, 2e-12 * 1e-15]), rtol=1e-12)


def test_search_is_reproducible_with_its_seed():
    cfg = load_config(text=SMALL)
    a, b = optimise_design(cfg), optimise_design(cfg)
    assert [e.point for e in a["evaluations"]] == [e.point for e in b["evaluations"]]
    assert a["chosen"].point == b["chosen"].point and a["history"] == b["history"]
    c = optimise_design(load_config(text=SMALL.replace("maxiter", "seed: 7, maxiter")))
    assert c["evaluations"][1].point != a["evaluations"][1].point


def test_constraints_make_a_design_infeasible():
    cfg = load_config()
    major = evaluate_design(cfg, DesignPoint(0.3, (1.8, 1.46, 1.46)))      # I_x above I_t: a major-axis package
    assert not major.feasible and "minor_axis" in major.violations and major.objective() > 1
    tors = evaluate_design(load_config(text="design: {min_torsion_hz: 3.2}"), default_point(cfg))
    assert "torsion_above_min" in tors.violations          # the differential torsion is at 3.0 Hz
    assert evaluate_design(cfg, DesignPoint(0.3, (3.0, 1.46, 1.46))).violations.get("C_triangle_inequality", 0) > 0


def test_design_space_map_agrees_with_the_exact_evaluation():
    cfg = load_config()
    # a ratio grid through λ/f_s = 1/3 exactly (r = 2/3): there 3λ = f_s, a valley of zero margin at every spin,
    # resonant and so excluded as the exact evaluation excludes it
    m = design_space_map(cfg, [1.46, 1.46], spin_range=[0.25, 0.35], ratios=[0.6, 4 / 3 - 0.6], points=[5, 3],
                         nodes=[4, 4])
    assert m["ratio"][1] == pytest.approx(2 / 3, rel=1e-15)
    assert (1, 3) in m["resonances"]
    assert np.all(m["paper_margin_bins"][:, 1] < 1e-9) and np.all(m["paper_margin_bins"][:, [0, 2]] > 0.1)
    assert m["resonant"][:, 1].all() and not m["feasible"][:, 1].any()
    # around the default design (f_s = 0.3 Hz, I_x/I_t = 0.717): the map's feasibility is the exact evaluation's
    # at every point checked, and where feasible the interpolated elastic modes give its margins (measured:
    # within 2e-3 bins, the paper margins within 3e-4)
    r0 = 0.95 + 0.34
    r0 /= 1.46 + 0.34
    m = design_space_map(cfg, [1.46, 1.46], spin_range=[0.28, 0.32], ratios=[r0 - 0.02, r0 + 0.02], points=[5, 9],
                         nodes=[4, 4])
    assert 0 < m["feasible"].sum() < m["feasible"].size       # both kinds of points
    compared = 0
    for i, j in ((0, 0), (0, 3), (1, 4), (2, 2), (2, 6), (3, 3), (4, 2), (4, 5), (4, 8)):
        ev = evaluate_design(cfg, DesignPoint(m["spin_rate_hz"][i], (m["inertia_C_x_kg_m2"][j], 1.46, 1.46)))
        assert ev.package["ratio"] == pytest.approx(m["ratio"][j], rel=1e-12)
        assert bool(m["feasible"][i, j]) == ev.feasible, (i, j, ev.violations)
        if ev.feasible:
            assert m["paper_margin_bins"][i, j] == pytest.approx(ev.paper_margin_bins, abs=2e-3)
            assert m["margin_bins"][i, j] == pytest.approx(ev.margin_bins, abs=0.05)
            compared += 1
    assert compared >= 4
    # C's I_x for a ratio, against the package inertia summed by hand: I_x = I_Cx + 0.34, I_t = 1.46 + 0.34
    assert inertia_for_ratio(cfg, 0.5, [1.46, 1.46]) == pytest.approx(0.5 * 1.80 - 0.34, abs=1e-9)


# Slow; in the default suite, the report's design step confirms its design with a fall and its budget
# (tests/test_report.py, the reduced report).
@pytest.mark.slow
def test_design_command_json_confirms_with_a_fall_and_its_budget(tmp_path, capsys):
    f = tmp_path / "c.yaml"
    f.write_text(SMALL + "simulation: {duration_s: 15.0}\ngravity: {spin_angles: 32, capsule: {n_nodes: 2000}}\n")
    assert main(["--config", str(f), "--out", str(tmp_path / "o"), "--json", "-q", "design"]) == 0
    out = json.loads(capsys.readouterr().out)
    for k in ("spin_rate_hz", "inertia_kg_m2", "margin_bins", "default_margin_bins", "confirmed"):
        assert k in out
    assert len(out["inertia_kg_m2"]) == 3 and out["leaked_eta"] <= out["default_leaked_eta"]
    assert out["alternatives"][0]["spin_rate_hz"] == out["spin_rate_hz"] and out["ties"]["rule"]
    assert all(a["leaked_eta"] <= out["leaked_eta"] * (1 + out["ties"]["tolerance_rel"]) for a in out["alternatives"])
    conf = out["confirmed"]
    assert math.isfinite(conf["eta_estimate"]) and conf["eta_uncertainty"] > 0
    assert conf["duration_s"] == pytest.approx(15.0, abs=0.02) and conf["budget"]["total_linear_eta"] > 0
    # the design's line set holds the modes' one: its margin is at most the one modes reports for the design
    assert out["margin_bins"] <= conf["modes"]["closest_bins"] + 1e-12
    # the linearised elastic detector precesses prograde: the minor-axis constraint as Drake's dynamics see it
    assert conf["modes"]["direction"] == "prograde" and conf["modes"]["spinner"] == "minor-axis"
    for name in ("fig_design_space.png", "fig_design_cuts.png", "design.json", "design.csv", "design_space.csv",
                 "design_config.yaml", "config.yaml"):
        assert (tmp_path / "o" / name).stat().st_size > 0, name
    # the partial configuration it writes reproduces the chosen design
    chosen = load_config(text=(tmp_path / "o" / "design_config.yaml").read_text() + SMALL)
    ev = evaluate_design(chosen, default_point(chosen))
    assert ev.margin_bins == pytest.approx(out["margin_bins"], rel=1e-12)
    rows = (tmp_path / "o" / "design.csv").read_text().strip().splitlines()
    assert len(rows) - 1 == out["optimiser"]["n_designs"]


def test_design_without_confirmation_and_its_config_errors(tmp_path, capsys, cli_errors):
    f = tmp_path / "c.yaml"
    f.write_text(SMALL)
    assert main(["--config", str(f), "--out", str(tmp_path / "o"), "--json", "-q", "design", "--no-confirm"]) == 0
    assert json.loads(capsys.readouterr().out)["confirmed"] is None
    for text, field in (("design: {spin_rate_hz_range: [0.5, 0.2]}", "design.spin_rate_hz_range"),
                        ("design: {inertia_C_min_kg_m2: [0.5, 1.0, 1.2]}", "design.inertia_C_min_kg_m2"),
                        ("design: {inertia_C_max_kg_m2: [0.4, 2.0, 2.0]}", "design.inertia_C_max_kg_m2"),
                        ("design: {record_lengths_s: [20.0, -1.0]}", "design.record_lengths_s"),
                        ("design: {popsize: 1}", "design.popsize"),
                        ("design: {map_nodes: [3, 7]}", "design.map_nodes"),
                        ("design: {precession_order: 0}", "design.precession_order")):
        lines = cli_errors(text, "design")
        assert len(lines) == 1 and lines[0].startswith(f"error: {field}:"), lines


def test_design_config_is_validated_without_the_sweep_grid():
    cfg = load_config()
    big = design_config(cfg, DesignPoint(0.3, (1.45, 1.46, 1.46)))   # 2 x 1.45 > I_y + I_z: the sweep grid's
    validate_design_config(big)                                        # factor 2 would refuse it
    assert cfg.detector.C.inertia_kg_m2 == [0.95, 1.46, 1.46]


@pytest.mark.slow
def test_full_search_improves_the_paper_default():
    """The default search (seed, 40 generations): the chosen design leaks less than the default, passes the
    paper condition and keeps clear of the resonances."""
    cfg = load_config()
    res = optimise_design(cfg)
    c = res["chosen"]
    assert c.feasible and c.leaked_eta <= res["default"].leaked_eta


def test_a_confirming_budget_on_a_record_too_short_says_why():
    # a 2 s record cannot tell λ from f_s: the confirmation keeps its fall and records the budget's refusal
    from eptest_drake.analysis.design_confirm import confirm_design

    cfg = load_config(text="simulation: {duration_s: 2.0}\ngravity: {spin_angles: 32, capsule: {n_nodes: 2000}}\n")
    conf = confirm_design(cfg)
    assert math.isfinite(conf["eta_estimate"]) and conf["duration_s"] == pytest.approx(2.0, abs=0.02)
    assert conf["budget"]["refused"].startswith("simulation.duration_s: a 2 s record cannot tell")
