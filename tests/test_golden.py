"""CI regression: the headline numbers against the golden file; the comparison itself is checked too."""

import copy
import json

import pytest

from eptest_drake.app.golden import DEFAULT_PATH, compare_to_golden, headline_numbers


@pytest.fixture(scope="module")
def golden():
    return json.loads(DEFAULT_PATH.read_text())


#: the commands of the default suite's golden check: every headline row but the campaign's (minutes of falls;
#: their rows are checked by the slow test below, the campaign's statistics by tests/test_campaign.py)
SHORT_NEEDS = ("gravity", "similarity", "modes", "simulate")
#: the campaign command's rows (the model noise it reports, its statistics)
CAMPAIGN_ROW = ("campaign:", "instrument noise")


def _short(golden):
    return [g for g in golden if not g["name"].startswith(CAMPAIGN_ROW)]


@pytest.fixture(scope="module")
def current():
    return headline_numbers(needs=SHORT_NEEDS)


def test_headline_numbers_match_the_golden_file(current, golden):
    """Every golden row but the campaign's, recomputed on the default configuration."""
    names = {r["name"] for r in current}
    assert not any(n.startswith(CAMPAIGN_ROW) for n in names) and len(names) >= 8
    msgs = compare_to_golden(current, _short(golden))
    assert not msgs, "headline numbers drifted:\n" + "\n".join(msgs)


@pytest.mark.slow
def test_all_headline_numbers_with_the_campaign_match_the_golden_file(golden):
    msgs = compare_to_golden(headline_numbers(), golden)
    assert not msgs, "headline numbers drifted:\n" + "\n".join(msgs)


def test_every_golden_entry_is_complete(golden):
    for g in golden:
        assert {"name", "unit", "ours", "drift_rel", "paper", "paper_check", "paper_tol", "source"} <= set(g)
        assert g["drift_rel"] > 0 and g["source"]


def test_drift_and_paper_band_violations_are_named(current, golden):
    bad = copy.deepcopy(current)
    for r in bad:
        if r["name"] == "common torsion mode":
            r["ours"] *= 1.01
    msgs = compare_to_golden(bad, golden)
    assert any(m.startswith("common torsion mode: ") and "drifted" in m for m in msgs)
    assert any(m.startswith("common torsion mode: ") and "paper" in m for m in msgs)
    missing = [r for r in current if r["name"] != "hexadecapole P1 accel, 1 kg equal-moment cylinder"]
    golden = _short(golden)
    assert compare_to_golden(missing, golden) == ["hexadecapole P1 accel, 1 kg equal-moment cylinder: no longer computed"]


def test_an_integer_row_is_compared_within_its_allowed_range(golden):
    """The falls-needed row is held to [low, high] (the falls needed with the per-fall σ moved by its allowed
    drift), not to its exact value: inside passes, outside is named."""
    row = next(g for g in golden if g["name"] == "campaign: falls the goal needs")
    lo, hi = row["allowed_range"]
    assert lo <= row["ours"] <= hi
    for ours, ok in ((lo, True), (hi, True), (hi + 1, False), (lo - 1, False)):
        msgs = compare_to_golden([dict(row, ours=ours)], [row])
        assert (not msgs) is ok, msgs
        if not ok:
            assert msgs[0].startswith("campaign: falls the goal needs: ") and "outside the golden range" in msgs[0]
    # 0 stands for "no number of falls reaches the goal", and is said so
    reachable = dict(row, allowed_range=[max(lo, 1.0), max(hi, 1.0)])
    msgs = compare_to_golden([dict(row, ours=0.0)], [reachable])
    assert msgs and msgs[0].startswith("campaign: falls the goal needs: unreachable (0) is outside")


def test_the_falls_range_follows_the_closed_form():
    """falls_needed_range: ⌈(Z95 σ(1 ± d)/(goal − |b|))²⌉ at both ends (closed form, computed here by hand)."""
    import math

    from eptest_drake.analysis.campaign_stats import Z95
    from eptest_drake.app.golden import falls_needed_range

    cp = {"statistical": {"per_fall_sigma_eta": 4.2e-15}, "systematic": {"eta_bias": 2.3e-16}, "goal_eta": 5e-15}
    want = [float(math.ceil((Z95 * 4.2e-15 * f / (5e-15 - 2.3e-16)) ** 2)) for f in (0.85, 1.15)]
    assert falls_needed_range(cp, 0.15) == want


@pytest.mark.slow
def test_campaign_rows_hold_under_a_rounding_level_perturbation(tmp_path):
    """The campaign's statistical rows move by well under their allowance when the drawn rate errors are
    perturbed by 1e-15 relative (measured 1.2-1.3 %): a second machine's rounding is of that kind."""
    from eptest_drake.app.commands.campaign import run as run_campaign
    from eptest_drake.app.golden import CAMPAIGN_STAT_DRIFT
    from eptest_drake.config import default_config

    vals = []
    for k in (0, 2):
        cfg = default_config()
        cfg.campaign.rate_error_deg_s.mean *= 1.0 + k * 1e-15
        cp = run_campaign(cfg, tmp_path / f"o{k}", progress=None)
        vals.append((cp["statistical"]["per_fall_sigma_eta"], cp["eta_95"]))
    for a, b in zip(*vals):
        assert abs(a / b - 1) < CAMPAIGN_STAT_DRIFT / 3
