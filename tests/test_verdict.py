"""The report's verdict: the combination rule, the binding term and the unmet requirements, on hand-made
results (the numbers recomputed here by the rule the docstring states)."""

from eptest_drake.app.verdict import verdict


def _results(tilt95=3e-15, stat_eta95=2.5e-15, bias=2e-16, paper=True):
    terms = [{"key": "capsule_engine", "eta_equiv": 2.4e-16, "eta_95_over_releases": 2.4e-16},
             {"key": "earth_gradient_tilt", "eta_equiv": 0.0, "eta_95_over_releases": tilt95},
             {"key": "noise", "eta_equiv": 0.0, "eta_95_over_releases": 0.0}]
    b = {"goal_eta": 5e-15, "terms": terms, "total_eta": 2.4e-16, "total_95_over_releases_eta": tilt95 + 2.4e-16,
         "total_upper_95_eta": tilt95 + 3e-16, "ok": tilt95 + 3e-16 < 5e-15}
    cp = {"n_falls": 8, "eta_95": bias + stat_eta95, "systematic": {"eta_bias": bias}}
    modes = {"commensurability": {"closest_bins": 1.5 if paper else 0.3, "flag_within_bins": 1.0,
                                  "paper_condition": paper}}
    return {"budget": b, "campaign": cp, "modes": modes}


def test_verdict_adds_the_parts_and_names_the_binding_term():
    v = verdict(_results())
    assert v["eta_95"] == 3e-15 + 2.4e-16 + 2.5e-15
    assert v["statistical_eta_95"] == 2.5e-15 and v["falls"] == 8
    assert v["binding_term"] == "earth_gradient_tilt"
    assert v["met"] is False and [r["name"] for r in v["unmet_requirements"]] == [
        "systematic + statistical eta at 95 %"]


def test_verdict_met_only_when_every_requirement_is():
    v = verdict(_results(tilt95=1e-15, stat_eta95=3.2e-15))
    assert v["met"] and not v["unmet_requirements"] and v["binding_term"] == "statistical"
    v = verdict(_results(tilt95=1e-15, stat_eta95=1e-15, paper=False))
    assert not v["met"] and v["unmet_requirements"][0]["name"].startswith("commensurability")


def test_verdict_lists_the_common_mode_matching_requirements():
    """With the budget's common-mode section, the term's 95 % against its allocation and each mismatch's 95 %
    spread against the mismatch that alone takes the allocation are requirements (a zero-sensitivity mismatch,
    allowed null, is none); one too wide is unmet."""
    r = _results(tilt95=1e-15, stat_eta95=1e-15)
    reqs = [{"name": "torsion_stiffness", "unit": "1", "spread_95": 2e-4, "allowed": 6e-4},
            {"name": "damping", "unit": "1", "spread_95": 2e-2, "allowed": None},
            {"name": "cm_offset_m", "unit": "m", "spread_95": 5e-5, "allowed": 4e-5}]
    r["budget"]["common_mode"] = {"eta_95": 8e-16, "allocation_eta": 1e-15, "requirements": reqs}
    v = verdict(r)
    cm = [x for x in v["requirements"] if x["name"].startswith("common mode")]
    assert [(x["value"], x["limit"], x["met"]) for x in cm] == [(8e-16, 1e-15, True), (2e-4, 6e-4, True),
                                                                 (5e-5, 4e-5, False)]
    assert [x["name"] for x in v["unmet_requirements"]] == ["common mode: B-vs-A cm_offset_m mismatch (95 %)"]
    assert cm[2]["unit"] == "m" and not v["met"]
