"""What a fall record says: its spectrum, the lines the linear analysis predicts and which peak is which, and
the EP estimate (the analysis behind ``eptest-drake simulate``, also used by the budget)."""

from __future__ import annotations

from typing import Callable, List, Optional

from pydrake.systems.analysis import SimulatorConfig

from eptest_drake.config import ConfigError, intermediate_axis_message

from .accelerometer import template_response
from .ep_estimate import estimate_eta
from .fall_checks import DAMPING_WARN, integrator_damping
from .linear_analysis import linear_analysis
from .lines import Line, fall_lines
from .spectra import amplitude_spectrum

__all__ = ["analyse_record", "identify_lines", "REPORT_REL", "min_record_length",
           "record_length_refusal", "precession_line_hz"]

#: Lines reported: at least this fraction of the strongest fitted line (and 3 σ).
REPORT_REL = 1e-4


def min_record_length(f_s: float, lam_hz: float) -> float:
    """The shortest record [s] that tells the precession line λ from the spin line f_s: 2/|f_s − λ| (two
    resolution bins between them; below it λ and f_s blend and neither the line labels nor the EP estimate mean
    anything).  Frequencies in Hz.

    Source: textbook (a record of length T resolves lines 1/T apart; two bins keep the fit of both
    well conditioned).
    Tested in: tests/test_estimator.py::test_short_records_are_refused_and_far_labels_flagged
    """
    return 2.0 / abs(float(f_s) - float(lam_hz))


def precession_line_hz(cfg, modes) -> float:
    """λ [Hz] of the elastic detector's linearisation (the line the fits and labels are built on); a
    :class:`~eptest_drake.config.ConfigError` naming ``detector.C.inertia_kg_m2`` for a package without one (a
    spin about its intermediate principal axis)."""
    el = modes["precession"].get("linearized_elastic_detector")
    if el is None:
        raise ConfigError(f"{intermediate_axis_message(cfg)}: a fall's lines and EP estimate need a precession line")
    return float(el["body_frame_hz"])


def record_length_refusal(cfg, T: float, lam_hz: float):
    """None if a record of ``T`` [s] separates λ from f_s (:func:`min_record_length`), else a one-line reason
    naming ``simulation.duration_s``."""
    f_s = float(cfg.release.spin_rate_hz)
    need = min_record_length(f_s, lam_hz)
    if T >= need:
        return None
    return (f"simulation.duration_s: a {T:g} s record cannot tell the precession line λ = {lam_hz:.4g} Hz from "
            f"f_s = {f_s:g} Hz (needs 2/(f_s − λ) = {need:.3g} s)")


def check_estimable(cfg, section: str, purpose: str, la: Optional[dict] = None) -> dict:
    """The linear analysis (``la`` if given) after refusing, in one line before any fall, a package with no
    precession line (``purpose``: what needs it) and a record too short to tell λ from f_s: the record is
    ``<section>.duration_s`` when positive, else ``simulation.duration_s``, and the refusal names that field."""
    msg = intermediate_axis_message(cfg)
    if msg:
        raise ConfigError(f"{msg}: {purpose} need a precession line")
    la = linear_analysis(cfg) if la is None else la
    own = float(getattr(cfg, section).duration_s)
    why = record_length_refusal(cfg, own if own > 0 else cfg.simulation.duration_s, precession_line_hz(cfg, la))
    if why:
        raise ConfigError((f"{section}.duration_s" if own > 0 else "simulation.duration_s")
                          + why.split("simulation.duration_s", 1)[1])
    return la


def identify_lines(peaks, candidates: List[Line], T: float) -> List[dict]:
    """Label each peak ``{"frequency_hz"}`` with the predicted line nearest in frequency within
    max(0.5/T, 2e-3 f) (the lowest order among those within it; ``candidates``: a :class:`~eptest_drake.analysis.lines.FallLines`' ``candidates``;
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
    ``response``: :func:`~eptest_drake.analysis.accelerometer.template_response` at f_s and its precession
    sidebands (computed if None).
    ``peaks``: the fitted lines (:func:`~eptest_drake.analysis.ep_estimate.estimate_eta`'s model) at least
    :data:`REPORT_REL` of the strongest and 3 σ, each labelled with the linear-analysis line it is
    (``label``, ``linear_frequency_hz``, ``rel_frequency_diff``); ``signal``: the fitted f_s line (the EP fit).
    Returns ``{"f", "A", "peaks", "signal", "estimate", "lam_linear_hz", "elastic", "response", "modes",
    "refusal", "lines_identified", "warnings", "integrator_damping"}`` (``f`` [Hz] and ``A`` [m]: the 4-term
    Nuttall amplitude spectrum of the measured y_A − y_B; amplitudes in m; the signal line's amplitude is
    |η̂| |H_y| g_local, the EP template's at f_s).  A record shorter than 2/(f_s − λ) is refused
    (``refusal``: why; every peak ``"unidentified"``); a labelled peak a bin or more from its prediction is
    ``flagged``; ``integrator_damping``: :func:`record_integrator_damping`; ``warnings``: one line for each of
    these and for every elastic mode the integrator damps (or amplifies) by more than 1 % over the record.

    Tested in: tests/test_simulate.py::test_simulated_lines_match_linear_analysis_short
    """

    f_s = float(cfg.release.spin_rate_hz)
    if modes is None:
        if progress:
            progress("simulate: linear analysis (modes, precession) for the line labels")
        modes = linear_analysis(cfg)
    lam = precession_line_hz(cfg, modes)
    elastic = [(m.label, m.frequency_hz) for m in modes["spin"] if m.kind == "elastic"]
    if response is None:
        response = template_response(cfg, f_s, lam)
    lines = fall_lines(f_s, lam, elastic)
    est = estimate_eta(rec, response, f_s, lam, elastic=elastic, lines=lines)
    T = rec.t[-1] - rec.t[0]
    fs = (rec.t.size - 1) / T
    f, A = amplitude_spectrum(rec.measured[:, 2], fs, win="nuttall_c1")  # Figures 11/12 (lines: the fit's)
    lin_f, cands = lines.linear, list(lines.candidates)
    big = max(a for _, _, a, _, _ in est.named_lines)
    refusal = record_length_refusal(cfg, T, lam)
    warnings = [refusal + ": lines not identified, the EP estimate means nothing"] if refusal else []
    if est.unresolved and not refusal:
        names = ", ".join(f"{n} ({b:+.2f} bins)" for n, _, b in est.unresolved)
        warnings.append(f"lines of the model within a bin of f_s in this {T:g} s record, left out of the fit and so "
                        f"part of the EP estimate: {names}")
    peaks = []
    for name, fr, amp, sig, kind in est.named_lines:
        if amp < REPORT_REL * big or amp < 3.0 * sig:
            continue
        if refusal:
            name, lf = "unidentified", None
        elif kind == "extra":
            lab = identify_lines([{"frequency_hz": fr}], cands, T)[0]
            name, lf = lab["label"], lab["linear_frequency_hz"]
        else:
            lf = lin_f.get(name)
        off = (fr - lf) * T if lf else None
        # a fitted frequency searches ±1 bin about its prediction: one at (or past) that edge is not the line
        flagged = off is not None and abs(off) >= 0.99
        if flagged:
            warnings.append(f"line {name!r} at {fr:.6g} Hz is {off:+.2f} bins from its prediction {lf:.6g} Hz")
        peaks.append({"frequency_hz": fr, "amplitude_m": amp, "amplitude_sigma_m": sig, "label": name,
                      "kind": kind, "linear_frequency_hz": lf,
                      "rel_frequency_diff": (fr / lf - 1.0) if lf else None,
                      "off_prediction_bins": off, "flagged": bool(flagged)})
    amp_fs = abs(est.eta) * abs(response["y"]) * rec.g_local
    signal = {"frequency_hz": f_s, "amplitude_m": amp_fs,
              "amplitude_sigma_m": est.sigma * abs(response["y"]) * rec.g_local, "label": "f_s (EP signal fit)"}
    peaks.sort(key=lambda p: p["frequency_hz"])
    damping = record_integrator_damping(cfg, rec, elastic)
    bad = [d for d in damping if abs(d["amplitude_change"]) > DAMPING_WARN]
    if bad:
        lo, hi = bad[0], bad[-1]
        warnings.append(f"the integrator ({rec.integrator['name']}, {1e3 * rec.integrator['step_s']:g} ms) changes "
                        f"the amplitude of {len(bad)} of the {len(damping)} elastic modes by more than "
                        f"{100 * DAMPING_WARN:g} % over the {T:g} s record, from {100 * lo['amplitude_change']:+.3g} % "
                        f"({lo['frequency_hz']:.4g} Hz) to {100 * hi['amplitude_change']:+.3g} % "
                        f"({hi['frequency_hz']:.4g} Hz): their lines are damped numerically, not physically "
                        f"(integrator_damping in the JSON)")
    return {"f": f, "A": A, "peaks": peaks, "signal": signal, "estimate": est, "lam_linear_hz": lam,
            "elastic": elastic, "response": response, "modes": modes, "refusal": refusal,
            "lines_identified": refusal is None, "warnings": warnings, "integrator_damping": damping}


def record_integrator_damping(cfg, rec, elastic) -> list:
    """:func:`~eptest_drake.analysis.fall_checks.integrator_damping` of the elastic modes ``[(label, f_hz)]``
    with the integrator the record ``rec`` was made with (its scheme, step and error control), over its length:
    ``[{"mode", "frequency_hz", "amplitude_change"}]``.

    Tested in: tests/test_estimator.py::test_integrator_damping_against_the_stability_polynomial
    """
    info = rec.integrator
    sc = SimulatorConfig(integration_scheme=info["name"], max_step_size=float(info["step_s"]),
                         use_error_control=not info["fixed_step"],
                         accuracy=float(info["accuracy"]) if info.get("accuracy") else 1e-10)
    T = float(rec.t[-1] - rec.t[0])
    out = integrator_damping(cfg, [f for _, f in elastic], duration_s=T, simulator_config=sc)
    return [{"mode": lab, **d} for (lab, _), d in zip(elastic, out)]
