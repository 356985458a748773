"""The commensurability margin of a design: the distance, in frequency-resolution bins 1/T, from the signal
frequency f_s and from 2 f_s of the closest line of a line set, computed for many designs at once.

Bases (as in :mod:`~eptest_drake.analysis.lines`): ``b = (f_s, λ, f_1, …, f_n)`` [Hz], the spin, the body-frame
precession and the n elastic modes at spin.  A :class:`LineSet` holds the integer coefficient rows ``N`` (one per
line, columns in base order) of the lines ``|N b|``; it is built once and evaluated for any bases (one design or
an array of designs), so the margin costs a matrix product.  The sets:

- the commensurability set of ``eptest-drake modes`` (:func:`~eptest_drake.analysis.lines.combinations`):
  every ``|n_0 f_s + Σ_k n_k b_k|`` with ``Σ|n| ≤ order`` and some ``n_k ≠ 0`` (k ≥ 1), one row per ± pair;
- the precession family ``|n f_s + m λ|`` (m ≥ 1, ``|n| + m ≤ order``): the harmonics of λ and the sidebands
  f_s ± nλ, whose rational resonances λ/f_s = p/q put a line exactly on f_s or 2 f_s;
- the elastic modes themselves (order 1).

The margin of a set is ``min over lines of min(|f − f_s|, |f − 2 f_s|)`` [Hz]; in bins of a record of length T it
is that times T (so, for a given design, the shortest record is the one that binds).

Source: closed form (the lines are integer combinations of the base frequencies; the resolution of a record of
length T is 1/T, as in the paper's "Numerical cases").
Tested in: tests/test_design.py::test_line_set_is_the_commensurability_enumeration
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Iterable, List, Sequence, Tuple

import numpy as np

from .lines import F_S, LAMBDA, Line, elastic_names

__all__ = ["LineSet", "Margin", "combination_rows", "precession_rows", "elastic_rows", "line_set", "margin",
           "margin_many", "rational_resonances"]


def _vectors(nb: int, order: int) -> Iterable[Tuple[int, ...]]:
    """Integer vectors of length ``nb`` with ``Σ|c| ≤ order``."""
    if nb == 0:
        yield ()
        return
    for c in range(-order, order + 1):
        for rest in _vectors(nb - 1, order - abs(c)):
            yield (c,) + rest


def combination_rows(n_elastic: int, order: int) -> List[Tuple[int, ...]]:
    """Coefficient rows ``(n_0, n_λ, n_1 … n_n)`` of the commensurability set: ``Σ|n| ≤ order``, some non-f_s
    coefficient non-zero, the first non-zero one positive (one row per ± pair)."""
    rows = []
    for c in _vectors(1 + n_elastic, order):
        nz = [v for v in c if v]
        if not nz or nz[0] < 0:
            continue
        used = sum(abs(v) for v in c)
        for n0 in range(-(order - used), order - used + 1):
            rows.append((n0,) + c)
    return rows


def precession_rows(n_elastic: int, order: int) -> List[Tuple[int, ...]]:
    """Rows of the precession family ``|n f_s + m λ|``, m ≥ 1, ``|n| + m ≤ order``."""
    z = (0,) * n_elastic
    return [(n, m) + z for m in range(1, order + 1) for n in range(-(order - m), order - m + 1)]


def elastic_rows(n_elastic: int) -> List[Tuple[int, ...]]:
    """One row per elastic mode (the mode itself, order 1)."""
    return [(0, 0) + tuple(int(i == k) for i in range(n_elastic)) for k in range(n_elastic)]


@dataclass(frozen=True)
class LineSet:
    """Lines ``|N b|``: ``rows`` (m, 2 + n_elastic) integer coefficients over the bases (f_s, λ, f_1…f_n)."""
    rows: np.ndarray
    n_elastic: int

    @classmethod
    def of(cls, rows: Sequence[Sequence[int]], n_elastic: int) -> "LineSet":
        """The set of distinct rows (sorted, so the set does not depend on how it was assembled)."""
        uniq = sorted({tuple(int(v) for v in r) for r in rows})
        arr = np.array(uniq, dtype=float).reshape(-1, 2 + n_elastic)
        return cls(rows=arr, n_elastic=int(n_elastic))

    def __len__(self) -> int:
        return int(self.rows.shape[0])

    def frequencies(self, bases: np.ndarray) -> np.ndarray:
        """``|N b|`` [Hz]: ``bases`` (2 + n,) → (m,), or (2 + n, k) for k designs → (m, k)."""
        return np.abs(self.rows @ np.asarray(bases, float))

    def line(self, i: int, bases: np.ndarray, elastic_labels: Sequence[str]) -> Line:
        """Row ``i`` as a :class:`~eptest_drake.analysis.lines.Line`, written as the commensurability table writes
        it (f_s first, terms in base order, a positive sum)."""
        names = [F_S, LAMBDA] + elastic_names([(lab, f) for lab, f in zip(elastic_labels, np.asarray(bases)[2:])])
        coeffs = [int(v) for v in self.rows[i]]
        f = float(np.dot(coeffs, bases))
        sign = -1 if f < 0 else 1
        return Line(tuple((sign * c, nm) for c, nm in zip(coeffs, names) if c), abs(f))


def line_set(n_elastic: int, combination_order: int, precession_order: int, *, combinations: bool = True,
             precession: bool = True, elastic: bool = False) -> LineSet:
    """The union of the commensurability set at ``combination_order`` (``combinations``), the precession family
    at ``precession_order`` (``precession``) and the elastic modes alone (``elastic``)."""
    rows = []
    if combinations:
        rows += combination_rows(n_elastic, combination_order)
    if precession:
        rows += precession_rows(n_elastic, precession_order)
    if elastic:
        rows += elastic_rows(n_elastic)
    return LineSet.of(rows, n_elastic)


@dataclass(frozen=True)
class Margin:
    """The closest line of a set to f_s or 2 f_s: ``hz`` its distance [Hz], ``index`` its row, ``frequency_hz``,
    ``target`` (``"f_s"`` or ``"2f_s"``); :meth:`bins` the distance in bins of a record of length T."""
    hz: float
    index: int
    frequency_hz: float
    target: str

    def bins(self, record_length_s: float) -> float:
        return float(self.hz * record_length_s)


def margin(lines: LineSet, bases: Sequence[float]) -> Margin:
    """The margin of one design's ``bases`` = (f_s, λ, f_1 … f_n) [Hz] over ``lines``."""
    b = np.asarray(bases, float)
    f = lines.frequencies(b)
    d1, d2 = np.abs(f - b[0]), np.abs(f - 2.0 * b[0])
    d = np.minimum(d1, d2)
    i = int(np.argmin(d))
    return Margin(hz=float(d[i]), index=i, frequency_hz=float(f[i]), target="f_s" if d1[i] <= d2[i] else "2f_s")


def margin_many(lines: LineSet, bases: np.ndarray, *, chunk: int = 4096) -> np.ndarray:
    """The margin [Hz] of k designs at once: ``bases`` (2 + n, k) → (k,)."""
    b = np.asarray(bases, float)
    out = np.empty(b.shape[1])
    for s in range(0, b.shape[1], chunk):
        bb = b[:, s:s + chunk]
        f = lines.frequencies(bb)
        out[s:s + chunk] = np.minimum(np.abs(f - bb[0]), np.abs(f - 2.0 * bb[0])).min(axis=0)
    return out


def rational_resonances(order: int, lo: float, hi: float) -> List[Tuple[int, int]]:
    """``(p, q)`` in lowest terms with ``lo < p/q < hi`` where a line of the precession family of ``order`` lands
    exactly on f_s or 2 f_s (``|n + m p/q| ∈ {1, 2}`` for some m ≥ 1, ``|n| + m ≤ order``): the valleys of the
    margin over λ/f_s."""
    out = set()
    for m in range(1, order + 1):
        for n in range(-(order - m), order - m + 1):
            for k in (1, 2):
                for target in (k, -k):           # n + m r = ±k
                    num = target - n
                    if num <= 0:
                        continue
                    g = np.gcd(num, m)
                    p, q = num // g, m // g
                    if lo < p / q < hi:
                        out.add((int(p), int(q)))
    return sorted(out, key=lambda pq: pq[0] / pq[1])
