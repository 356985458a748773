"""CI regression: the headline numbers against the golden file; the comparison itself is checked too."""

import copy
import json

import pytest

from eptest_drake.app.golden import DEFAULT_PATH, compare_to_golden, headline_numbers


@pytest.fixture(scope="module")
def golden():
    return json.loads(DEFAULT_PATH.read_text())


@pytest.fixture(scope="module")
def current():
    return headline_numbers()


def test_headline_numbers_match_the_golden_file(current, golden):
    msgs = compare_to_golden(current, golden)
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
    assert compare_to_golden(missing, golden) == ["hexadecapole P1 accel, 1 kg equal-moment cylinder: no longer computed"]
