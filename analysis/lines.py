"""Spectral lines of the spinning detector as integer combinations of base lines: one value type, its name, and
the sets of lines the analyses enumerate (the commensurability table, the EP fit's nuisance lines, the peak
labels and the figures).

Base lines, all as seen in the spinning frame where the sensor is: the spin ``f_s``, the body-frame precession
``λ``, and the elastic modes at spin, named ``f[label]`` (:func:`elastic_names`).  A *line* is the combination
``Σ_k n_k b_k`` with integer ``n_k``; its frequency is ``|Σ_k n_k b_k|`` [Hz] and its order ``Σ_k |n_k|``.
The line's name is written from its terms in the order they are held: ``"f_s"``, ``"2f_s"``, ``"f_s-2λ"``,
``"f[common torsion]+λ"`` (a coefficient ±1 is not written, a leading ``+`` neither).

Each set keeps the way of writing its names that its outputs have always used:

- :func:`combinations` (commensurability): one line per ± pair, written with a positive sum, terms in base
  order (``f_s`` first): ``"f_s-λ"``, ``"-f[a]+f[b]"``;
- :func:`precession_combinations` (the EP fit's lines ``|n f_s + m λ|``, m ≥ 1): the λ term first when the
  f_s term is negative: ``"λ-f_s"``, ``"f_s+2λ"``;
- :func:`combination_lines` (figure labels, peak candidates): the same lines written ``n f_s + m λ`` in base
  order, as ``"-(…)"`` when that sum is negative: ``"-(-f_s+λ)"``;
- :func:`elastic_sidebands`: the mode first: ``"f[differential torsion]-λ"``.

Source: closed form (linear combinations of the base frequencies; the spinning frame's lines as in the paper's
"Numerical cases").
Tested in: tests/test_lines.py::test_combination_set_by_brute_force
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Dict, List, Optional, Sequence, Tuple

import numpy as np

from eptest_drake.config import MAX_COMBINATION_LINES, ConfigError

__all__ = ["F_S", "LAMBDA", "Line", "format_terms", "combinations", "precession_combinations",
           "combination_lines", "harmonics", "elastic_names", "elastic_lines", "elastic_sidebands", "FallLines",
           "fall_lines"]

#: Name of the spin line.
F_S = "f_s"
#: Name of the body-frame precession line.
LAMBDA = "λ"


def format_terms(terms: Sequence[Tuple[int, str]]) -> str:
    """The sum ``Σ n_k b_k`` written out: ``((1, "f_s"), (-2, "λ"))`` → ``"f_s-2λ"``."""
    s = ""
    for n, base in terms:
        s += ("-" if n < 0 else ("+" if s else "")) + ("" if abs(n) == 1 else str(abs(n))) + base
    return s


@dataclass(frozen=True)
class Line:
    """A spectral line ``Σ_k n_k b_k``.

    ``terms``: ``((n_k, base name), ...)`` with every ``n_k ≠ 0``, in the order they are written;
    ``frequency_hz``: ``|Σ n_k b_k|`` [Hz] (≥ 0); ``bracketed``: the name is written ``"-(…)"`` (the terms as
    listed sum to ``−frequency_hz``).  ``order`` is ``Σ |n_k|``; ``name`` is generated from the terms.
    """
    terms: Tuple[Tuple[int, str], ...]
    frequency_hz: float
    bracketed: bool = False

    def __post_init__(self):
        if not self.terms or any(int(n) != n or n == 0 for n, _ in self.terms):
            raise ValueError(f"Line: every coefficient must be a non-zero integer, got {self.terms!r}")

    @property
    def order(self) -> int:
        """``Σ |n_k|``."""
        return sum(abs(n) for n, _ in self.terms)

    @property
    def coefficients(self) -> Dict[str, int]:
        """``{base name: n_k}`` in the written order."""
        return {base: n for n, base in self.terms}

    def coefficient(self, base: str) -> int:
        """``n_k`` of the base line ``base`` (0 when absent)."""
        return self.coefficients.get(base, 0)

    @property
    def name(self) -> str:
        """The terms written out (see the module docstring), e.g. ``"f_s-2λ"``."""
        s = format_terms(self.terms)
        return f"-({s})" if self.bracketed else s


def elastic_names(elastic) -> List[str]:
    """Base-line names ``f[label]`` of the elastic modes ``[(label, f_hz)]``, with the frequency added where a
    label repeats (a split pair: ``f[common rocking 14.411 Hz]``)."""
    labels = [lab for lab, _ in elastic]
    return [f"f[{lab}]" if labels.count(lab) == 1 else f"f[{lab} {f:.3f} Hz]" for lab, f in elastic]


def harmonics(f_s: float, kmax: int) -> List[Line]:
    """The spin and its harmonics ``k f_s`` (k = 1 … ``kmax``): ``"f_s"``, ``"2f_s"``, …"""
    return [Line(((k, F_S),), k * f_s) for k in range(1, kmax + 1)]


def elastic_lines(elastic) -> List[Line]:
    """One order-1 line per elastic mode ``[(label, f_hz)]``, named by :func:`elastic_names`."""
    return [Line(((1, name),), float(f)) for name, (_, f) in zip(elastic_names(elastic), elastic)]


def elastic_sidebands(mode: Line, f_s: float, lam_hz: float) -> List[Line]:
    """The order-2 lines ``|f_i ± λ|``, ``|f_i ± f_s|`` of an elastic mode line (order 1), in that order."""
    (n, name), = mode.terms
    f = mode.frequency_hz
    out = []
    for base, fb in ((LAMBDA, lam_hz), (F_S, f_s)):
        for sign in (1, -1):
            out.append(Line(((n, name), (sign, base)), abs(f + sign * fb)))
    return out


def combinations(f_s: float, bases: Sequence[Tuple[str, float]], order: int, *,
                 max_lines: int = MAX_COMBINATION_LINES) -> List[Line]:
    """Every line ``|n_0 f_s + Σ_k n_k b_k|`` with ``Σ|n| ≤ order`` and some ``n_k ≠ 0`` (k ≥ 1), one per ± pair
    (the commensurability set: pure multiples of f_s are the signal and its harmonics, not lines).

    ``bases``: ``[(name, frequency_hz), ...]`` (λ first, then the elastic modes); ``f_s`` [Hz].  Enumerated with
    the first non-zero ``n_k`` (k ≥ 1) positive, then written with a positive sum, terms in base order (f_s
    first).  Raises :class:`~eptest_drake.config.ConfigError` beyond ``max_lines`` lines.
    """
    names = [n for n, _ in bases]
    freqs = np.array([f for _, f in bases], float)
    nb = len(bases)
    out: List[Line] = []

    def rec(k, remaining, coeffs):
        if k == nb:
            yield tuple(coeffs)
            return
        for c in range(-remaining, remaining + 1):
            coeffs.append(c)
            yield from rec(k + 1, remaining - abs(c), coeffs)
            coeffs.pop()

    for coeffs in rec(0, order, []):
        nz = [c for c in coeffs if c != 0]
        if not nz or nz[0] < 0:           # skip pure f_s multiples; keep one of each ± pair
            continue
        used = sum(abs(c) for c in coeffs)
        for n0 in range(-(order - used), order - used + 1):
            f = n0 * f_s + float(np.dot(coeffs, freqs))
            terms = [(n0, F_S)] if n0 else []
            terms += [(c, names[k]) for k, c in enumerate(coeffs) if c]
            if f < 0:
                terms = [(-c, nm) for c, nm in terms]
                f = -f
            out.append(Line(tuple(terms), float(f)))
            if len(out) > max_lines:
                raise ConfigError(f"modes.combination_order: {order} gives more than {max_lines} lines; lower it")
    return out


def _precession_coefficients(order: int) -> List[Tuple[int, int]]:
    """(n, m) with m ≥ 1, |n| + m ≤ order: one of each ± pair of the lines ``|n f_s + m λ|``."""
    return [(n, m) for m in range(1, order + 1) for n in range(-(order - m), order - m + 1)]


def precession_combinations(f_s: float, lam_hz: float, order: int) -> List[Line]:
    """The lines ``|n f_s + m λ|`` (m ≥ 1, |n| + m ≤ ``order``; λ itself first), in the order m = 1 … order,
    n = −(order − m) … order − m; written f_s first when n > 0 and λ first when n < 0 (``"f_s+λ"``,
    ``"λ-f_s"``, ``"2λ"``).  ``f_s``, ``lam_hz`` [Hz]."""
    out = []
    for n, m in _precession_coefficients(order):
        if n > 0:
            terms = ((n, F_S), (m, LAMBDA))
        elif n < 0:
            terms = ((m, LAMBDA), (n, F_S))
        else:
            terms = ((m, LAMBDA),)
        out.append(Line(terms, abs(n * f_s + m * lam_hz)))
    return out


def combination_lines(f_s: float, lam_hz: float, *, order: int = 4, around_hz: Optional[float] = None,
                      halfwidth_hz: float = np.inf) -> List[Line]:
    """The lines ``|n f_s + m λ|`` (|n| + |m| ≤ ``order``, m ≥ 1) written ``n f_s + m λ`` in base order and as
    ``"-(…)"`` when that sum is negative, without those below 1e-9 Hz and, of lines at the same frequency
    (to 1e-12 Hz), all but the first; optionally only those within ``halfwidth_hz`` of ``around_hz``.  Sorted
    by frequency."""
    out = {}
    for n, m in _precession_coefficients(order):
        v = n * f_s + m * lam_hz
        f = abs(v)
        if around_hz is not None and abs(f - around_hz) > halfwidth_hz:
            continue
        if f < 1e-9:
            continue
        terms = ((n, F_S), (m, LAMBDA)) if n else ((m, LAMBDA),)
        out.setdefault(round(f, 12), Line(terms, f, bracketed=v < 0))
    return sorted(out.values(), key=lambda ln: ln.frequency_hz)


@dataclass(frozen=True)
class FallLines:
    """The lines of one fall's linear analysis, enumerated once and handed to the estimator and the peak labels.

    ``precession``: :func:`precession_combinations` up to ``comb_order`` (λ first; the EP fit's nuisance lines);
    ``two_fs``: the 2 f_s harmonic (Earth's gradient); ``elastic``: :func:`elastic_lines`; ``candidates``: the
    peak-label candidates (harmonics k f_s, k ≤ 4; :func:`combination_lines` to ``label_order``; each elastic
    mode with its :func:`elastic_sidebands`); ``linear``: line name → frequency [Hz] for the names the EP fit
    gives its lines (2 f_s, the precession combinations, the elastic modes).
    """

    f_s: float
    lam_hz: float
    precession: tuple
    two_fs: Line
    elastic: tuple
    candidates: tuple
    linear: dict


def fall_lines(f_s: float, lam_hz: float, elastic, *, comb_order: int = 4, label_order: int = 3) -> FallLines:
    """:class:`FallLines` of a fall at spin ``f_s`` and precession ``lam_hz`` [Hz] with the elastic modes
    ``elastic`` ``[(label, f_hz)]`` at spin.

    Source: closed form (the lines of the paper's "Numerical cases", as in the module docstring).
    Tested in: tests/test_lines.py::test_peaks_are_labelled_with_the_lowest_order_line_near_them,
    tests/test_lines.py::test_linear_frequencies_name_every_fitted_line
    """
    prec = tuple(precession_combinations(f_s, lam_hz, comb_order))
    two_fs = harmonics(f_s, 2)[1]
    el = tuple(elastic_lines(elastic))
    cands = harmonics(f_s, 4) + combination_lines(f_s, lam_hz, order=label_order)
    for mode in el:
        cands.append(mode)
        cands += elastic_sidebands(mode, f_s, lam_hz)
    linear = {ln.name: ln.frequency_hz for ln in (two_fs,) + prec + el}
    return FallLines(float(f_s), float(lam_hz), prec, two_fs, el, tuple(cands), linear)

