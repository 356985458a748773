"""Commensurability of the detector's lines with the spin (signal) frequency (paper "Numerical cases" and
"Conclusions": the precession frequency must be non-commensurate with f_s and no elastic frequency may overlap
it; DESIGN.md §4 "Lines and commensurability").

Base lines (all as seen in the spinning frame, where the sensor is): the spin f_s, the body-frame precession λ,
and the elastic modes f_i at steady spin.  A *line* is a combination ``Σ n_k b_k`` with integer n_k,
``Σ|n_k| ≤ order``, not a pure multiple of f_s (those are the signal and its harmonics); its frequency is the
absolute value.  For each line the distance to f_s and to 2 f_s is given in Hz and in frequency-resolution bins
``1/T`` of a record of length T (paper: 28 s of free fall); a line within ``flag_within_bins`` bins of either is
flagged as commensurate.  The rigid-body translations and tilt seen at f_s in the spinning frame are not lines:
they move no proof mass relative to C, so the sensor cannot see them.

Exact relations: ``λ/f_s`` (and each elastic f_i/f_s) is reported as a rational p/q when a q up to
``rational_max_denominator`` matches to ``rational_rtol``; then the q-th harmonic of λ falls exactly on the
p-th harmonic of f_s, i.e. the combination ``q λ − (p − 1) f_s`` lands on f_s at order ``q + |p − 1|``.
"""

from __future__ import annotations

from dataclasses import dataclass
from fractions import Fraction
from typing import Dict, List, Optional, Sequence, Tuple

import numpy as np

from eptest_drake.config import ConfigError

__all__ = ["Line", "build_lines", "commensurability", "rational_relation"]


@dataclass
class Line:
    """A spectral line.  ``name`` (e.g. ``"f_s-λ"``, ``"2λ"``, ``"f[common torsion]+λ"``), ``frequency_hz``,
    ``order`` (Σ|n_k|), ``coefficients`` ({base name: n_k}), distances to f_s and 2 f_s [Hz] and in bins
    (``bins_fs``, ``bins_2fs``), ``closest`` (``"f_s"`` or ``"2f_s"``), ``flagged``."""
    name: str
    frequency_hz: float
    order: int
    coefficients: Dict[str, int]
    dist_fs_hz: float = 0.0
    dist_2fs_hz: float = 0.0
    bins_fs: float = 0.0
    bins_2fs: float = 0.0
    closest: str = "f_s"
    flagged: bool = False

    def to_dict(self) -> dict:
        return {"name": self.name, "frequency_hz": self.frequency_hz, "order": self.order,
                "dist_fs_hz": self.dist_fs_hz, "dist_2fs_hz": self.dist_2fs_hz, "bins_fs": self.bins_fs,
                "bins_2fs": self.bins_2fs, "closest": self.closest, "flagged": self.flagged}


def _term(n: int, name: str) -> str:
    return (("" if abs(n) == 1 else str(abs(n))) + name)


def build_lines(f_s: float, bases: Sequence[Tuple[str, float]], order: int, *, max_lines: int = 500_000) -> List[Line]:
    """Every line ``|n_0 f_s + Σ n_k b_k|`` with ``Σ|n| ≤ order`` and some n_k ≠ 0 (k ≥ 1), one per ± pair.

    ``bases``: ``[(name, frequency_hz), ...]`` (λ first, then elastic modes); ``f_s`` [Hz].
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
            terms = [(n0, "f_s")] if n0 else []
            terms += [(c, names[k]) for k, c in enumerate(coeffs) if c]
            if f < 0:
                terms = [(-c, nm) for c, nm in terms]
                f = -f
            s = ""
            for c, nm in terms:
                s += ("-" if c < 0 else ("+" if s else "")) + _term(c, nm)
            out.append(Line(name=s, frequency_hz=float(f), order=used + abs(n0),
                            coefficients={nm: int(c) for c, nm in terms}))
            if len(out) > max_lines:
                raise ConfigError(f"modes.combination_order: {order} gives more than {max_lines} lines; lower it")
    return out


def rational_relation(ratio: float, max_denominator: int, rtol: float) -> Optional[Tuple[int, int]]:
    """``(p, q)`` with ``ratio ≈ p/q`` to relative tolerance ``rtol`` and ``q ≤ max_denominator``, else None."""
    if not np.isfinite(ratio) or ratio <= 0:
        return None
    fr = Fraction(ratio).limit_denominator(int(max_denominator))
    if abs(float(fr) - ratio) <= rtol * abs(ratio):
        return fr.numerator, fr.denominator
    return None


def _elastic_names(elastic):
    """Unique base names ``f[label]``, with the frequency added where a label repeats (split doublets)."""
    labels = [lab for lab, _ in elastic]
    return [f"f[{lab}]" if labels.count(lab) == 1 else f"f[{lab} {f:.3f} Hz]" for lab, f in elastic]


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
    """
    _check(modes_cfg)
    T = float(modes_cfg.record_length_s)
    nbins = float(modes_cfg.flag_within_bins)
    order = int(modes_cfg.combination_order)
    bin_hz = 1.0 / T
    ename = _elastic_names(elastic)
    bases = [("λ", float(precession_hz))] + [(nm, float(f)) for nm, (_, f) in zip(ename, elastic)]
    lines = build_lines(f_s, bases, order)
    for ln in lines:
        ln.dist_fs_hz = abs(ln.frequency_hz - f_s)
        ln.dist_2fs_hz = abs(ln.frequency_hz - 2 * f_s)
        ln.bins_fs = ln.dist_fs_hz / bin_hz
        ln.bins_2fs = ln.dist_2fs_hz / bin_hz
        ln.closest = "f_s" if ln.bins_fs <= ln.bins_2fs else "2f_s"
        ln.flagged = min(ln.bins_fs, ln.bins_2fs) <= nbins
    lines.sort(key=lambda l: min(l.bins_fs, l.bins_2fs))
    flagged = [l for l in lines if l.flagged]

    def paper_kind(l):
        ks = [k for k in l.coefficients if k != "f_s"]
        return ks == ["λ"] or (len(ks) == 1 and l.order == 1)

    paper_flagged = [l for l in flagged if paper_kind(l)]
    closest = lines[0] if lines else None
    paper_lines = [l for l in lines if paper_kind(l)]
    paper_closest = paper_lines[0] if paper_lines else None

    rational = []
    lam_exact = float(exact_precession_hz if exact_precession_hz is not None else precession_hz)
    for name, f in [("λ", lam_exact)] + [(nm, f) for nm, (_, f) in zip(ename, elastic)]:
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
        "closest_bins": float(min(closest.bins_fs, closest.bins_2fs)) if closest else float("inf"),
        "closest_line": closest.to_dict() if closest else None,
        "paper_closest_bins": float(min(paper_closest.bins_fs, paper_closest.bins_2fs)) if paper_closest
        else float("inf"),
        "paper_closest_line": paper_closest.to_dict() if paper_closest else None,
        "flagged": [l.to_dict() for l in flagged],
        "paper_flagged": [l.to_dict() for l in paper_flagged],
        "rational": rational,
        "lines": [l.to_dict() for l in lines],
    }
