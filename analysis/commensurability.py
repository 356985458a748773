"""Commensurability of the detector's lines with the spin (signal) frequency (paper "Numerical cases" and
"Conclusions": the precession frequency must be non-commensurate with f_s and no elastic frequency may overlap
it).

Base lines (all as seen in the spinning frame, where the sensor is): the spin f_s, the body-frame precession λ,
and the elastic modes f_i at steady spin.  A *line* (:class:`~eptest_drake.analysis.lines.Line`) is a
combination ``Σ n_k b_k`` with integer n_k, ``Σ|n_k| ≤ order``, not a pure multiple of f_s (those are the signal
and its harmonics); its frequency is the absolute value (:func:`~eptest_drake.analysis.lines.combinations`).
For each line the distance to f_s and to 2 f_s is given in Hz and in frequency-resolution bins ``1/T`` of a
record of length T (paper: 28 s of free fall); a line within ``flag_within_bins`` bins of either is
flagged as commensurate.  The rigid-body translations and tilt seen at f_s in the spinning frame are not lines:
they move no proof mass relative to C, so the sensor cannot see them.

Exact relations: ``λ/f_s`` (and each elastic f_i/f_s) is reported as a rational p/q when a q up to
``rational_max_denominator`` matches to ``rational_rtol``; then the q-th harmonic of λ falls exactly on the
p-th harmonic of f_s, i.e. the combination ``q λ − (p − 1) f_s`` lands on f_s at order ``q + |p − 1|``
(tested in: tests/test_commensurability.py::test_commensurate_precession_is_flagged).
"""

from __future__ import annotations

from dataclasses import dataclass
from fractions import Fraction
from typing import Optional, Sequence, Tuple

import numpy as np

from eptest_drake.config import ConfigError

from .lines import F_S, LAMBDA, Line, combinations, elastic_names

__all__ = ["LineDistance", "commensurability", "rational_relation"]


@dataclass(frozen=True)
class LineDistance:
    """A line of the commensurability table: the :class:`~eptest_drake.analysis.lines.Line`, its distances to
    f_s and 2 f_s [Hz] and in bins of 1/T (``bins_fs``, ``bins_2fs``), ``closest`` (``"f_s"`` or ``"2f_s"``),
    ``flagged`` (within ``flag_within_bins`` of the closest)."""
    line: Line
    dist_fs_hz: float
    dist_2fs_hz: float
    bins_fs: float
    bins_2fs: float
    closest: str
    flagged: bool

    @classmethod
    def of(cls, line: Line, f_s: float, bin_hz: float, flag_within_bins: float) -> "LineDistance":
        """The distances ``|f − f_s|``, ``|f − 2 f_s|`` of ``line`` [Hz] and in bins of ``bin_hz`` (1/T), flagged
        within ``flag_within_bins`` of the closer.

        Source: the paper's "Numerical cases" (a line within the resolution 1/T of f_s cannot be told apart).
        Tested in: tests/test_commensurability.py::test_bins_and_flag_threshold
        """
        d1 = abs(line.frequency_hz - f_s)
        d2 = abs(line.frequency_hz - 2 * f_s)
        b1, b2 = d1 / bin_hz, d2 / bin_hz
        return cls(line=line, dist_fs_hz=d1, dist_2fs_hz=d2, bins_fs=b1, bins_2fs=b2,
                   closest="f_s" if b1 <= b2 else "2f_s", flagged=min(b1, b2) <= flag_within_bins)

    @property
    def bins(self) -> float:
        """Distance to the closer of f_s and 2 f_s, in bins."""
        return min(self.bins_fs, self.bins_2fs)

    def to_dict(self) -> dict:
        return {"name": self.line.name, "frequency_hz": self.line.frequency_hz, "order": self.line.order,
                "dist_fs_hz": self.dist_fs_hz, "dist_2fs_hz": self.dist_2fs_hz, "bins_fs": self.bins_fs,
                "bins_2fs": self.bins_2fs, "closest": self.closest, "flagged": self.flagged}


def rational_relation(ratio: float, max_denominator: int, rtol: float) -> Optional[Tuple[int, int]]:
    """``(p, q)`` with ``ratio ≈ p/q`` to relative tolerance ``rtol`` and ``q ≤ max_denominator``, else None
    (the best rational approximation, :meth:`fractions.Fraction.limit_denominator`).

    Tested in: tests/test_commensurability.py::test_rational_relation
    """
    if not np.isfinite(ratio) or ratio <= 0:
        return None
    fr = Fraction(ratio).limit_denominator(int(max_denominator))
    if abs(float(fr) - ratio) <= rtol * abs(ratio):
        return fr.numerator, fr.denominator
    return None


def _check(modes_cfg):
    if int(modes_cfg.rational_max_denominator) < 1:
        raise ConfigError(f"modes.rational_max_denominator: must be >= 1, got {modes_cfg.rational_max_denominator}")
    if not (modes_cfg.rational_rtol > 0):
        raise ConfigError(f"modes.rational_rtol: must be > 0, got {modes_cfg.rational_rtol}")


def commensurability(f_s: float, precession_hz: float, elastic: Sequence[Tuple[str, float]], modes_cfg, *,
                     exact_precession_hz: Optional[float] = None) -> dict:
    """The commensurability table and verdict.

    ``f_s`` [Hz]; ``precession_hz``: body-frame λ [Hz] used for the lines; ``elastic``: ``[(label, f_hz)]`` at
    spin in the spinning frame; ``modes_cfg``: :class:`~eptest_drake.config.ModesConfig`;
    ``exact_precession_hz``: the rigid-body formula value used for the rational relation (default λ).

    Returns a JSON-able dict: ``ok`` (no line within ``flag_within_bins`` of f_s or 2 f_s),
    ``paper_condition`` (the paper's narrower condition: no elastic mode, no harmonic of λ and no f_s ± nλ up
    to the order is flagged), ``closest_bins`` and ``closest_line`` (and ``paper_closest_*`` among the
    paper's lines), ``bin_hz``, ``flagged`` (lines),
    ``lines`` (all, sorted by distance in bins), ``rational`` (exact relations found).

    Source: paper "Conclusions" (the precession frequency non-commensurate with f_s, no elastic frequency on it).
    Tested in: tests/test_commensurability.py::test_default_design_verdict and
    tests/test_commensurability.py::test_commensurate_precession_is_flagged
    """
    _check(modes_cfg)
    T = float(modes_cfg.record_length_s)
    nbins = float(modes_cfg.flag_within_bins)
    order = int(modes_cfg.combination_order)
    bin_hz = 1.0 / T
    ename = elastic_names(elastic)
    bases = [(LAMBDA, float(precession_hz))] + [(nm, float(f)) for nm, (_, f) in zip(ename, elastic)]
    lines = [LineDistance.of(ln, f_s, bin_hz, nbins) for ln in combinations(f_s, bases, order)]
    lines.sort(key=lambda l: l.bins)
    flagged = [l for l in lines if l.flagged]

    def paper_kind(l):
        ks = [k for k in l.line.coefficients if k != F_S]
        return ks == [LAMBDA] or (len(ks) == 1 and l.line.order == 1)

    paper_flagged = [l for l in flagged if paper_kind(l)]
    closest = lines[0] if lines else None
    paper_lines = [l for l in lines if paper_kind(l)]
    paper_closest = paper_lines[0] if paper_lines else None

    rational = []
    lam_exact = float(exact_precession_hz if exact_precession_hz is not None else precession_hz)
    for name, f in [(LAMBDA, lam_exact)] + [(nm, f) for nm, (_, f) in zip(ename, elastic)]:
        pq = rational_relation(f / f_s, modes_cfg.rational_max_denominator, modes_cfg.rational_rtol)
        if pq:
            p, q = pq
            rational.append({"line": name, "ratio_to_fs": f / f_s, "p": p, "q": q,
                             "statement": f"{q}·{name} = {p}·f_s exactly: {q}{name}-{p - 1}f_s lands on f_s "
                                          f"at order {q + abs(p - 1)}"})
    return {
        "ok": not flagged,
        "paper_condition": not paper_flagged,
        "f_s_hz": f_s, "bin_hz": bin_hz, "record_length_s": T, "flag_within_bins": nbins,
        "combination_order": order, "num_lines": len(lines),
        "closest_bins": float(closest.bins) if closest else float("inf"),
        "closest_line": closest.to_dict() if closest else None,
        "paper_closest_bins": float(paper_closest.bins) if paper_closest else float("inf"),
        "paper_closest_line": paper_closest.to_dict() if paper_closest else None,
        "flagged": [l.to_dict() for l in flagged],
        "paper_flagged": [l.to_dict() for l in paper_flagged],
        "rational": rational,
        "lines": [l.to_dict() for l in lines],
    }
