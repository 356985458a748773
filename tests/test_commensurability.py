"""Lines, distances to f_s / 2 f_s in resolution bins, flags, exact rational relations, the default verdict."""

import dataclasses

import numpy as np
import pytest

from eptest_drake.analysis.commensurability import commensurability, rational_relation
from eptest_drake.analysis.lines import combinations
from eptest_drake.config import ConfigError, ModesConfig, default_config


def test_lines_enumerated_by_hand():
    """f_s = 1, λ = 0.3, order 2: λ, 2λ, f_s − λ, f_s + λ — and no pure multiple of f_s."""
    lines = combinations(1.0, [("λ", 0.3)], 2)
    got = sorted((round(l.frequency_hz, 12), l.order) for l in lines)
    assert got == [(0.3, 1), (0.6, 2), (0.7, 2), (1.3, 2)]
    names = {l.name for l in lines}
    assert names == {"λ", "2λ", "f_s-λ", "f_s+λ"}


def test_two_bases_order_two_count():
    """Two bases a, b and f_s, order 2: a, b, 2a, 2b, a±b, a±f_s, b±f_s → 10 lines."""
    lines = combinations(1.0, [("a", 0.11), ("b", 0.37)], 2)
    assert len(lines) == 10
    assert sorted(round(l.frequency_hz, 12) for l in lines) == sorted(
        [0.11, 0.37, 0.22, 0.74, 0.48, 0.26, 1.11, 0.89, 1.37, 0.63])


def test_bins_and_flag_threshold():
    """A base line 1.5 bins above f_s (T = 28 s) is flagged with a 2-bin threshold, not with a 1-bin one."""
    m = ModesConfig(record_length_s=28.0, combination_order=1, flag_within_bins=2.0)
    f_s, f = 0.3, 0.3 + 1.5 / 28.0
    res = commensurability(f_s, 0.05, [("test mode", f)], m)
    line = next(l for l in res["lines"] if l["name"] == "f[test mode]")
    assert line["bins_fs"] == pytest.approx(1.5, rel=1e-12)
    assert line["dist_fs_hz"] == pytest.approx(1.5 / 28.0, rel=1e-12)
    assert line["flagged"] and not res["ok"] and not res["paper_condition"]
    res1 = commensurability(f_s, 0.05, [("test mode", f)], dataclasses.replace(m, flag_within_bins=1.0))
    assert res1["ok"]
    # Distance to 2 f_s is measured too: a line at 2 f_s − 0.5 bin is flagged against 2 f_s.
    res2 = commensurability(f_s, 0.05, [("m2", 0.6 - 0.5 / 28.0)], m)
    l2 = next(l for l in res2["lines"] if l["name"] == "f[m2]")
    assert l2["closest"] == "2f_s" and l2["bins_2fs"] == pytest.approx(0.5, rel=1e-9)


def test_rational_relation():
    assert rational_relation(0.51 / 1.80, 100, 1e-9) == (17, 60)
    assert rational_relation(np.sqrt(2) / 5, 100, 1e-9) is None
    assert rational_relation(0.5 + 1e-6, 100, 1e-9) is None
    assert rational_relation(0.5 + 1e-12, 100, 1e-9) == (1, 2)


def test_commensurate_precession_is_flagged():
    """λ = f_s/2 exactly: 2λ sits on f_s (0 bins) — flagged, the paper's condition fails, 1/2 is reported."""
    m = ModesConfig()
    res = commensurability(0.3, 0.15, [], m)
    assert not res["ok"] and not res["paper_condition"]
    assert res["closest_bins"] == pytest.approx(0.0, abs=1e-9)
    assert res["closest_line"]["name"] in ("2λ", "f_s-λ", "λ")
    assert res["rational"][0]["p"] == 1 and res["rational"][0]["q"] == 2


def test_bad_modes_config():
    with pytest.raises(ConfigError, match="modes.rational_max_denominator"):
        commensurability(0.3, 0.085, [], ModesConfig(rational_max_denominator=0))


@pytest.fixture(scope="module")
def default_result():
    from eptest_drake.analysis.linear_analysis import linear_analysis as analyse

    return analyse(default_config())


def test_default_design_verdict(default_result):
    """Default design, order 2, 2 bins, T = 28 s.  Paper's condition: the precession lines closest to f_s are
    f_s ± λ at λ·T = 0.085·28 = 2.38 bins — not flagged.  The full order-2 set flags the difference tone of the
    gyroscopically split differential-rocking doublet: two modes at ω₀ coupled gyroscopically by ≈ ω_s split to
    √(Δ² + f_s²) apart, here 0.332 Hz, 0.03 Hz (< 1 bin) from f_s."""
    c = default_result["commensurability"]
    assert c["paper_condition"] is True
    lam = 0.3 * 0.51 / 1.80
    assert c["paper_closest_bins"] == pytest.approx(lam * 28.0, rel=1e-4)
    assert c["paper_closest_line"]["name"] in ("f_s-λ", "f_s+λ")
    spin = default_result["spin"]
    rock = sorted(m.frequency_hz for m in spin if m.label == "differential rocking")
    diff_tone = rock[1] - rock[0]
    assert c["ok"] is False
    assert c["closest_bins"] == pytest.approx(abs(diff_tone - 0.3) * 28.0, rel=1e-9)
    rest = sorted(m.frequency_hz for m in default_result["rest"] if m.label.startswith("differential rocking"))
    assert diff_tone == pytest.approx(np.hypot(rest[1] - rest[0], 0.3), rel=0.05)
    rat = {r["line"]: (r["p"], r["q"]) for r in c["rational"]}
    assert rat["λ"] == (17, 60)


def test_precession_line_uses_body_frame_value(default_result):
    """The λ line is the spinning-frame precession of the elastic detector, within 1e-4 of the formula."""
    c = default_result["commensurability"]
    lam_line = next(l for l in c["lines"] if l["name"] == "λ")
    assert lam_line["frequency_hz"] == pytest.approx(0.3 * 0.51 / 1.80, rel=1e-4)
