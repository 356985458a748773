"""What a fall record says: its spectrum, the lines the linear analysis predicts and which peak is which, and
the EP estimate (the analysis behind ``eptest-drake simulate``, also used by the budget)."""

from __future__ import annotations

import re
from typing import Callable, List, Optional

from .linear_analysis import linear_analysis
from .simulate import (
    _comb_name,
    _combination_coefficients,
    accelerometer_response,
    combination_lines,
    elastic_names,
    estimate_eta,
)
from .spectra import amplitude_spectrum

__all__ = ["analyse_record", "identify_lines", "candidate_lines", "REPORT_REL"]

#: Lines reported: at least this fraction of the strongest fitted line (and 3 σ).
REPORT_REL = 1e-4


def candidate_lines(f_s: float, lam_hz: float, elastic, *, order: int = 3) -> List[dict]:
    """Lines the linear analysis predicts in the spinning frame: harmonics k f_s (k ≤ 4), |n f_s + m λ|
    (|n| + |m| ≤ ``order``), and each elastic mode f_i (at spin, body frame) with ±λ, ±f_s.
    ``elastic``: ``[(label, f_hz)]``.  Returns ``[{"name", "frequency_hz", "order"}]``."""

    out = [{"name": ("f_s" if k == 1 else f"{k}f_s"), "frequency_hz": k * f_s, "order": k} for k in range(1, 5)]
    for name, f in combination_lines(f_s, lam_hz, order=order):
        n_ord = _order_of(name)
        out.append({"name": name, "frequency_hz": f, "order": n_ord})

    for name, (lab, f) in zip(elastic_names(elastic), elastic):
        out.append({"name": name, "frequency_hz": f, "order": 1})
        for dn, df in (("+λ", lam_hz), ("-λ", -lam_hz), ("+f_s", f_s), ("-f_s", -f_s)):
            out.append({"name": f"{name}{dn}", "frequency_hz": abs(f + df), "order": 2})
    return out


def _order_of(name: str) -> int:
    total = 0
    for m in re.finditer(r"(\d*)(f_s|λ)", name):
        total += int(m.group(1)) if m.group(1) else 1
    return max(total, 1)


def identify_lines(peaks, candidates, T: float) -> List[dict]:
    """Label each peak with the predicted line nearest in frequency within max(0.5/T, 2e-3 f) (the lowest order
    among those within it).  Returns per peak ``{"label", "linear_frequency_hz", "rel_frequency_diff"}``
    (label ``"unidentified"`` when none is near)."""
    out = []
    for p in peaks:
        f = p["frequency_hz"]
        tol = max(0.5 / T, 2e-3 * f)
        near = [c for c in candidates if abs(c["frequency_hz"] - f) <= tol]
        if not near:
            out.append({"label": "unidentified", "linear_frequency_hz": None, "rel_frequency_diff": None})
            continue
        best = min(near, key=lambda c: (c["order"], abs(c["frequency_hz"] - f)))
        out.append({"label": best["name"], "linear_frequency_hz": best["frequency_hz"],
                    "rel_frequency_diff": (f - best["frequency_hz"]) / best["frequency_hz"]})
    return out


def analyse_record(cfg, rec, *, modes=None, response=None, progress: Optional[Callable] = None) -> dict:
    """Spectrum, identified peaks, EP estimate of a :class:`~eptest_drake.analysis.simulate.FallRecord`.

    ``modes``: the result of :func:`eptest_drake.analysis.linear_analysis.linear_analysis` (computed if None);
    ``response``: :func:`~eptest_drake.analysis.simulate.accelerometer_response` at f_s (computed if None).
    ``peaks``: the fitted lines (:func:`~eptest_drake.analysis.simulate.estimate_eta`'s model) at least
    :data:`REPORT_REL` of the strongest and 3 σ, each labelled with the linear-analysis line it is
    (``label``, ``linear_frequency_hz``, ``rel_frequency_diff``); ``signal``: the fitted f_s line (the EP fit).
    Returns ``{"f", "A", "peaks", "signal", "estimate", "lam_linear_hz", "elastic", "response", "modes"}``.
    """

    f_s = float(cfg.release.spin_rate_hz)
    if modes is None:
        if progress:
            progress("simulate: linear analysis (modes, precession) for the line labels")
        modes = linear_analysis(cfg)
    lam = float(modes["precession"]["linearized_elastic_detector"]["body_frame_hz"])
    elastic = [(m.label, m.frequency_hz) for m in modes["spin"] if m.kind == "elastic"]
    if response is None:
        response = accelerometer_response(cfg, f_s)
    est = estimate_eta(rec, response, f_s, lam, elastic=elastic)
    T = rec.t[-1] - rec.t[0]
    fs = (rec.t.size - 1) / T
    f, A = amplitude_spectrum(rec.measured[:, 2], fs, win="nuttall")  # Figures 11/12 (lines: the fit's)
    lin_f = _linear_frequencies(f_s, lam, elastic)
    cands = candidate_lines(f_s, lam, elastic)
    big = max(a for _, _, a, _, _ in est.named_lines)
    peaks = []
    for name, fr, amp, sig, kind in est.named_lines:
        if amp < REPORT_REL * big or amp < 3.0 * sig:
            continue
        if kind == "extra":
            lab = identify_lines([{"frequency_hz": fr}], cands, T)[0]
            name, lf = lab["label"], lab["linear_frequency_hz"]
        else:
            lf = lin_f.get(name)
        peaks.append({"frequency_hz": fr, "amplitude_m": amp, "amplitude_sigma_m": sig, "label": name,
                      "kind": kind, "linear_frequency_hz": lf,
                      "rel_frequency_diff": (fr / lf - 1.0) if lf else None})
    amp_fs = abs(est.eta) * abs(response["y"]) * rec.g_local
    signal = {"frequency_hz": f_s, "amplitude_m": amp_fs,
              "amplitude_sigma_m": est.sigma * abs(response["y"]) * rec.g_local, "label": "f_s (EP signal fit)"}
    peaks.sort(key=lambda p: p["frequency_hz"])
    return {"f": f, "A": A, "peaks": peaks, "signal": signal, "estimate": est, "lam_linear_hz": lam,
            "elastic": elastic, "response": response, "modes": modes}


def _linear_frequencies(f_s, lam, elastic) -> dict:
    """Line name → frequency from the linear analysis (λ from the linearised detector, elastic modes at spin)."""

    out = {"2f_s": 2 * f_s}
    for n_, m_ in _combination_coefficients(4):
        out[_comb_name(n_, m_)] = abs(n_ * f_s + m_ * lam)

    for name, (_, fe) in zip(elastic_names(elastic), elastic):
        out[name] = float(fe)
    return out
