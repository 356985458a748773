"""What a fall record says: its spectrum, the lines the linear analysis predicts and which peak is which, and
the EP estimate (the analysis behind ``eptest-drake simulate``, also used by the budget)."""

from __future__ import annotations

from typing import Callable, List, Optional

from .accelerometer import accelerometer_response
from .ep_estimate import estimate_eta
from .linear_analysis import linear_analysis
from .lines import Line, combination_lines, elastic_lines, elastic_sidebands, harmonics, precession_combinations
from .spectra import amplitude_spectrum

__all__ = ["analyse_record", "identify_lines", "candidate_lines", "REPORT_REL"]

#: Lines reported: at least this fraction of the strongest fitted line (and 3 σ).
REPORT_REL = 1e-4


def candidate_lines(f_s: float, lam_hz: float, elastic, *, order: int = 3) -> List[Line]:
    """Lines the linear analysis predicts in the spinning frame: harmonics k f_s (k ≤ 4), |n f_s + m λ|
    (|n| + |m| ≤ ``order``, :func:`~eptest_drake.analysis.lines.combination_lines`), and each elastic mode f_i
    (at spin, body frame) with ±λ, ±f_s.  ``elastic``: ``[(label, f_hz)]``; frequencies in Hz.  Returns
    :class:`~eptest_drake.analysis.lines.Line` s.

    Source: paper "Numerical cases" (the lines of Figures 11 and 12: precession, elastic modes, their
    combinations with the spin).
    Tested in: tests/test_lines.py::test_peaks_are_labelled_with_the_lowest_order_line_near_them
    """

    out = harmonics(f_s, 4) + combination_lines(f_s, lam_hz, order=order)
    for mode in elastic_lines(elastic):
        out.append(mode)
        out += elastic_sidebands(mode, f_s, lam_hz)
    return out


def identify_lines(peaks, candidates: List[Line], T: float) -> List[dict]:
    """Label each peak ``{"frequency_hz"}`` with the predicted line nearest in frequency within
    max(0.5/T, 2e-3 f) (the lowest order among those within it; ``candidates``: :func:`candidate_lines`;
    ``T``: the record length [s]).  Returns per peak ``{"label", "linear_frequency_hz", "rel_frequency_diff"}``
    (label ``"unidentified"`` when none is near).

    Tested in: tests/test_lines.py::test_peaks_are_labelled_with_the_lowest_order_line_near_them
    """
    out = []
    for p in peaks:
        f = p["frequency_hz"]
        tol = max(0.5 / T, 2e-3 * f)
        near = [c for c in candidates if abs(c.frequency_hz - f) <= tol]
        if not near:
            out.append({"label": "unidentified", "linear_frequency_hz": None, "rel_frequency_diff": None})
            continue
        best = min(near, key=lambda c: (c.order, abs(c.frequency_hz - f)))
        out.append({"label": best.name, "linear_frequency_hz": best.frequency_hz,
                    "rel_frequency_diff": (f - best.frequency_hz) / best.frequency_hz})
    return out


def analyse_record(cfg, rec, *, modes=None, response=None, progress: Optional[Callable] = None) -> dict:
    """Spectrum, identified peaks, EP estimate of a :class:`~eptest_drake.analysis.fall.FallRecord`.

    ``modes``: the result of :func:`eptest_drake.analysis.linear_analysis.linear_analysis` (computed if None);
    ``response``: :func:`~eptest_drake.analysis.accelerometer.accelerometer_response` at f_s (computed if None).
    ``peaks``: the fitted lines (:func:`~eptest_drake.analysis.ep_estimate.estimate_eta`'s model) at least
    :data:`REPORT_REL` of the strongest and 3 σ, each labelled with the linear-analysis line it is
    (``label``, ``linear_frequency_hz``, ``rel_frequency_diff``); ``signal``: the fitted f_s line (the EP fit).
    Returns ``{"f", "A", "peaks", "signal", "estimate", "lam_linear_hz", "elastic", "response", "modes"}``
    (``f`` [Hz] and ``A`` [m]: the 4-term Nuttall amplitude spectrum of the measured y_A − y_B; amplitudes in m;
    the signal line's amplitude is |η̂| |H_y| g_local, the EP template's at f_s).

    Tested in: tests/test_simulate.py::test_simulated_lines_match_linear_analysis_short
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
    f, A = amplitude_spectrum(rec.measured[:, 2], fs, win="nuttall_c1")  # Figures 11/12 (lines: the fit's)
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
    """Line name → frequency from the linear analysis (λ from the linearised detector, elastic modes at spin),
    for the names :func:`~eptest_drake.analysis.ep_estimate.estimate_eta` gives its lines.

    Tested in: tests/test_lines.py::test_linear_frequencies_name_every_fitted_line
    """

    lines = harmonics(f_s, 2)[1:] + precession_combinations(f_s, lam, 4) + elastic_lines(elastic)
    return {ln.name: ln.frequency_hz for ln in lines}
