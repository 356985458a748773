"""Spectral lines as integer combinations of f_s, λ and the elastic modes: the value type, the sets against brute
force and hand enumeration, names read back to their frequencies, and the peak labels built on them."""

import dataclasses
import itertools
import math
import re

import pytest

from eptest_drake.analysis.fall_analysis import identify_lines
from eptest_drake.analysis.lines import fall_lines
from eptest_drake.analysis.lines import (
    Line,
    combination_lines,
    combinations,
    elastic_lines,
    elastic_names,
    elastic_sidebands,
    harmonics,
    precession_combinations,
)
from eptest_drake.validation.common import combination_line_count
from eptest_drake.config import ConfigError, load_config

_TERM = re.compile(r"([+-]?)(\d*)(f_s|λ|f\[[^\]]*\]|[a-z])")


def _read(name, values):
    """The signed sum a line's name writes, read independently of the code: ``"-(…)"`` negates."""
    sign = 1.0
    if name.startswith("-("):
        assert name.endswith(")")
        sign, name = -1.0, name[2:-1]
    pos, total, coeffs = 0, 0.0, []
    for m in _TERM.finditer(name):
        assert m.start() == pos, name                     # the name is nothing but terms
        assert m.group(1) or pos == 0, name               # every term but the first carries its sign
        n = (-1 if m.group(1) == "-" else 1) * (int(m.group(2)) if m.group(2) else 1)
        total += n * values[m.group(3)]
        coeffs.append((n, m.group(3)))
        pos = m.end()
    assert pos == len(name), name
    return sign * total, coeffs


def test_combination_set_by_brute_force():
    """f_s = 1, bases a, b, order 3: every integer vector (n_0, n_a, n_b) with Σ|n| ≤ 3 and (n_a, n_b) ≠ 0,
    one per ± pair; each name reads back to +frequency, in base order, with the order Σ|n|."""
    f_s, vals = 1.0, {"a": 0.113, "b": 0.371}
    values = {"f_s": f_s, **vals}
    expect = {}
    for v in itertools.product(range(-3, 4), repeat=3):
        if sum(map(abs, v)) > 3 or v[1:] == (0, 0):
            continue
        key = max(v, tuple(-c for c in v))                 # one of each ± pair
        expect[key] = (abs(v[0] * f_s + v[1] * vals["a"] + v[2] * vals["b"]), sum(map(abs, v)))
    lines = combinations(f_s, list(vals.items()), 3)
    assert len(lines) == len(expect)
    assert sorted((round(l.frequency_hz, 12), l.order) for l in lines) == sorted(
        (round(f, 12), o) for f, o in expect.values())
    for l in lines:
        total, coeffs = _read(l.name, values)
        assert total == pytest.approx(l.frequency_hz, abs=1e-12) and total >= 0
        assert [b for _, b in coeffs] == [b for b in ("f_s", "a", "b") if b in dict((b, n) for n, b in coeffs)]
        assert l.order == sum(abs(n) for n, _ in coeffs)
    with pytest.raises(ConfigError, match="modes.combination_order"):
        combinations(f_s, list(vals.items()), 3, max_lines=10)


def test_precession_combinations_by_hand():
    """f_s = 1, λ = 0.3, order 3, in enumeration order (m = 1, 2, 3; n rising): the EP fit's names put λ first
    when the f_s term is negative."""
    got = [(l.name, round(l.frequency_hz, 12), l.order) for l in precession_combinations(1.0, 0.3, 3)]
    assert got == [("λ-2f_s", 1.7, 3), ("λ-f_s", 0.7, 2), ("λ", 0.3, 1), ("f_s+λ", 1.3, 2), ("2f_s+λ", 2.3, 3),
                   ("2λ-f_s", 0.4, 3), ("2λ", 0.6, 2), ("f_s+2λ", 1.6, 3), ("3λ", 0.9, 3)]
    for l in precession_combinations(0.3, 0.085, 4):
        total, _ = _read(l.name, {"f_s": 0.3, "λ": 0.085})
        assert abs(total) == pytest.approx(l.frequency_hz, abs=1e-15)
        assert l.coefficient("λ") >= 1 and l.order <= 4


def test_combination_lines_bracketed_sorted_and_deduplicated():
    """The figure's names: ``n f_s + m λ`` in base order, ``"-(…)"`` when negative; sorted by frequency; the
    window around a frequency; at λ = f_s/2 the line at 0 Hz is dropped and λ = f_s − λ is listed once."""
    got = [(l.name, round(l.frequency_hz, 12)) for l in combination_lines(1.0, 0.3, order=2)]
    assert got == [("λ", 0.3), ("2λ", 0.6), ("-(-f_s+λ)", 0.7), ("f_s+λ", 1.3)]
    near = combination_lines(1.0, 0.3, order=2, around_hz=0.65, halfwidth_hz=0.06)
    assert [l.name for l in near] == ["2λ", "-(-f_s+λ)"]
    half = [(l.name, l.frequency_hz) for l in combination_lines(1.0, 0.5, order=2)]
    assert half == [("-(-f_s+λ)", 0.5), ("2λ", 1.0), ("f_s+λ", 1.5)]
    for l in combination_lines(0.3, 0.085, order=4):
        total, _ = _read(l.name, {"f_s": 0.3, "λ": 0.085})
        assert total == pytest.approx(l.frequency_hz, abs=1e-15)


def test_line_value_type():
    """Frozen, hashable, order Σ|n|, coefficients by base, non-zero integer coefficients only."""
    l = Line(((1, "f_s"), (-2, "λ")), 0.13)
    assert l.name == "f_s-2λ" and l.order == 3 and l.coefficients == {"f_s": 1, "λ": -2}
    assert l.coefficient("λ") == -2 and l.coefficient("f[x]") == 0
    assert Line(((1, "f_s"), (-2, "λ")), 0.13) == l and len({l, Line(((1, "f_s"), (-2, "λ")), 0.13)}) == 1
    with pytest.raises(dataclasses.FrozenInstanceError):
        l.frequency_hz = 1.0
    for bad in ((), ((0, "λ"),), ((1.5, "λ"),)):
        with pytest.raises(ValueError, match="Line"):
            Line(bad, 0.1)
    assert [h.name for h in harmonics(0.3, 3)] == ["f_s", "2f_s", "3f_s"]
    assert [h.frequency_hz for h in harmonics(0.3, 3)] == [0.3, 2 * 0.3, 3 * 0.3]


def test_elastic_names_and_sidebands():
    """A split pair gets its frequencies in the name; each mode's ±λ, ±f_s lines are |f ± b|, order 2."""
    elastic = [("torsion", 3.0), ("rocking", 13.0), ("rocking", 13.3)]
    assert elastic_names(elastic) == ["f[torsion]", "f[rocking 13.000 Hz]", "f[rocking 13.300 Hz]"]
    modes = elastic_lines(elastic)
    assert [(m.name, m.frequency_hz, m.order) for m in modes][0] == ("f[torsion]", 3.0, 1)
    sb = elastic_sidebands(modes[0], 0.3, 0.085)
    assert [l.name for l in sb] == ["f[torsion]+λ", "f[torsion]-λ", "f[torsion]+f_s", "f[torsion]-f_s"]
    assert [l.frequency_hz for l in sb] == pytest.approx([3.085, 2.915, 3.3, 2.7], abs=1e-15)
    assert all(l.order == 2 for l in sb)
    low = elastic_sidebands(Line(((1, "f[soft]"),), 0.05), 0.3, 0.085)
    assert [l.frequency_hz for l in low] == pytest.approx([0.135, 0.035, 0.35, 0.25], abs=1e-15)


def test_peaks_are_labelled_with_the_lowest_order_line_near_them():
    """Each peak takes the lowest-order predicted line within max(0.5/T, 2e-3 f), the nearest among equals;
    none near: unidentified."""
    T = 28.0
    f_s, lam = 0.3, 0.1001                                    # 3λ = 0.3003: 1e-2 bins from f_s
    cands = list(fall_lines(f_s, lam, [("torsion", 3.0)]).candidates)
    peaks = [{"frequency_hz": f} for f in (0.3003, 0.4002, 0.1998, 3.001, 2.9, 7.3)]
    got = [(p["label"], p["linear_frequency_hz"]) for p in identify_lines(peaks, cands, T)]
    assert got[0] == ("f_s", 0.3)                            # f_s (order 1) before 3λ (order 3), though farther
    assert got[1][0] == "f_s+λ" and got[1][1] == pytest.approx(0.4001, abs=1e-15)
    assert got[2][0] == "-(-f_s+λ)" and got[2][1] == pytest.approx(0.1999, abs=1e-15)
    assert got[3] == ("f[torsion]", 3.0)
    assert got[4][0] == "f[torsion]-λ"
    assert got[5] == ("unidentified", None)
    r = identify_lines([{"frequency_hz": 0.4002}], cands, T)[0]["rel_frequency_diff"]
    assert r == pytest.approx((0.4002 - 0.4001) / 0.4001, rel=1e-9)
    assert sorted({c.order for c in cands}) == [1, 2, 3, 4]


def test_linear_frequencies_name_every_fitted_line():
    """The EP fit's line names (λ combinations to order 4, 2 f_s, the elastic modes) map to |n f_s + m λ| and
    to the mode frequencies, by brute force over (n, m)."""
    f_s, lam = 0.3, 0.085
    lin = fall_lines(f_s, lam, [("torsion", 2.9995)]).linear
    brute = {}
    for m in range(1, 5):
        for n in range(-(4 - m), 4 - m + 1):
            brute[(n, m)] = abs(n * f_s + m * lam)
    assert len(lin) == len(brute) + 2 and lin["2f_s"] == 2 * f_s and lin["f[torsion]"] == 2.9995
    for name, f in lin.items():
        if name in ("2f_s", "f[torsion]"):
            continue
        total, coeffs = _read(name, {"f_s": f_s, "λ": lam})
        d = dict((b, n) for n, b in coeffs)
        assert f == brute[(d.get("f_s", 0), d["λ"])] and abs(total) == pytest.approx(f, abs=1e-15)


@pytest.mark.parametrize("n_bases, order", [(1, 1), (1, 4), (2, 3), (3, 2), (4, 3), (13, 2)])
def test_combination_line_count_matches_the_enumeration(n_bases, order):
    """The closed-form count (used to refuse an explosive ``modes.combination_order`` at load time) against the
    lines the builder actually enumerates (incommensurate bases, so no two lines coincide)."""
    bases = [(f"b{k}", math.sqrt(2.0 + k)) for k in range(n_bases)]
    assert combination_line_count(n_bases, order) == len(combinations(0.3, bases, order))


def test_an_explosive_combination_order_is_refused_at_load_time():
    with pytest.raises(ConfigError, match=r"^modes.combination_order: 8 gives more than"):
        load_config(text="modes: {combination_order: 8}")
    assert load_config(text="modes: {combination_order: 4}").modes.combination_order == 4
