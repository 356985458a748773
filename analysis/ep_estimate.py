"""The EP estimate from one fall: the EP template (the signal η = 1 would give in y_A − y_B), the least-squares
estimator that fits it together with the known lines, and the readout-noise Monte Carlo through that estimator
(paper "Introduction": the violation signal is modulated at the spin frequency; "Detector Dynamics" and
"Numerical cases": the lines of the detector dynamics the fit has to model; "Conclusions": the signal must be
told apart from them).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Dict, Optional, Sequence

import numpy as np
from scipy.optimize import least_squares

from eptest_drake.systems.capacitive_sensor import readout_noise

from .fall import FallRecord
from .lines import F_S, LAMBDA, FallLines, fall_lines
from .spectra import amplitude_spectrum, find_peaks, fit_lines, local_floor, window

__all__ = ["ep_template", "EtaEstimate", "estimate_eta", "noise_sigma_mc", "local_noise_ratio"]


def ep_template(rec: FallRecord, response_y: float, response_z: float = 0.0, down_W=(0.0, 0.0, -1.0), *,
                lines=None) -> np.ndarray:
    """The expected y_A − y_B per unit η (n,) [m]: the EP acceleration g·down_W (unit vector in W; default
    −Wz) seen in C, a_C(t) = g R_WC(t)ᵀ down_W [m/s²] with ``rec.R_WC`` (n, 3, 3) and g = ``rec.g_local``,
    through the accelerometer's response to an acceleration of A along Cy and along Cz.

    Without ``lines``: s(t) = H_y a_Cy(t) + H_z a_Cz(t) with the real responses ``response_y``, ``response_z``
    [s²] at the spin frequency.  With ``lines`` ``[(f, H_y(f), H_z(f))]`` (complex [s²],
    :func:`~eptest_drake.analysis.accelerometer.template_response`): each component of a_C is fitted (plain least
    squares) with cosines and sines at those frequencies, c_f e^{2πift} + c.c., each line goes through its own
    response, s = Σ_f Re(H(f) ĉ_f e^{2πift}) with ĉ_f = a_f − i b_f, and what the lines leave (of relative size θ³
    for the nutation half-angle θ) through ``response_y``/``response_z``.

    Source: paper "Introduction" (the violation is η g fixed in the inertial frame; the spinning sensor sees it
    at the spin frequency) and "Detector Dynamics" (displacement to acceleration through the transfer function);
    textbook superposition of a linear system's steady-state responses.
    Tested in: tests/test_simulate.py::test_ep_template_amplitude_and_phase,
    tests/test_simulate.py::test_eta_recovery_end_to_end_short
    """
    d = np.asarray(down_W, float)
    a_C = rec.g_local * np.einsum("nji,j->ni", rec.R_WC, d)
    if not lines:
        return response_y * a_C[:, 1] + response_z * a_C[:, 2]
    t = rec.t
    f = np.array([ln[0] for ln in lines], float)
    ph = 2.0 * np.pi * np.outer(t, f)
    X = np.concatenate([np.cos(ph), np.sin(ph)], axis=1)
    coef, *_ = np.linalg.lstsq(X, a_C[:, 1:3], rcond=None)                 # (2 nf, 2): y and z
    out = np.zeros(t.size)
    for j, (H0, col) in enumerate(((response_y, 1), (response_z, 2))):
        resid = a_C[:, col] - X @ coef[:, j]
        Hf = np.array([ln[1 + j] for ln in lines], complex)
        chat = coef[:f.size, j] - 1j * coef[f.size:, j]
        out += np.real(H0) * resid + np.real((Hf * chat)[None, :] * np.exp(1j * ph)).sum(axis=1)
    return out


@dataclass
class EtaEstimate:
    """The EP estimate from one fall.  ``eta``: estimated η; ``sigma``: its uncertainty (see
    :func:`estimate_eta`), from ``sigma_noise`` (the noise at f_s) and ``eta_quadrature`` (the same fit for a
    horizontal Wy force, in quadrature with the EP signal: junk at f_s); ``sigma_floor``: the residual's floor
    around f_s as a lone line's error;
    ``sigma_formal``: the least-squares sandwich value; ``response``:
    the accelerometer response used [s²]; ``lines``: the nuisance lines fitted (``[(f_hz, amplitude_m,
    tied)]``); ``named_lines``: ``[(name, f_hz, amplitude_m, amplitude_sigma_m, kind)]`` with kind
    ``lambda``/``comb``/``fixed``/``elastic``/``extra``; ``precession_hz``: λ refined from the record;
    ``residual_floor_m``: the residual's amplitude floor near f_s; ``fit``: the final LineFit; ``unresolved``:
    the model's lines left out for lying within a bin of f_s ``[(name, f_hz, bins)]``."""
    eta: float
    sigma: float
    sigma_formal: float
    response: complex
    lines: list
    precession_hz: float
    residual_floor_m: float
    fit: object = None
    named_lines: list = field(default_factory=list)
    eta_quadrature: float = 0.0
    sigma_floor: float = 0.0
    sigma_noise: float = 0.0
    unresolved: list = field(default_factory=list)

    def to_dict(self) -> dict:
        return {"eta": self.eta, "sigma": self.sigma, "sigma_formal": self.sigma_formal,
                "sigma_noise": self.sigma_noise,
                "sigma_floor": self.sigma_floor, "eta_quadrature": self.eta_quadrature,
                "response_s2": [self.response.real, self.response.imag], "precession_hz": self.precession_hz,
                "residual_floor_m": self.residual_floor_m,
                "nuisance_lines": [{"frequency_hz": f, "amplitude_m": a, "combination_of_fs_and_lambda": fx}
                                   for f, a, fx in self.lines]}


def estimate_eta(rec: FallRecord, response: Dict[str, complex], f_s: float, lam_hz: float, *,
                 elastic: Sequence = (), signal: Optional[np.ndarray] = None, win: str = "hann2",
                 comb_order: int = 4, poly: int = 2, extra_rel: float = 1e-6,
                 band_hz: Optional[float] = None, resolve: float = 1.0,
                 pinned: Optional["EtaEstimate"] = None, lines: Optional[FallLines] = None) -> EtaEstimate:
    """Least-squares estimate of η from y_A − y_B in one fall, fitting the known lines with it.

    Model (weights: the window ``win``):  ``y(t) = η s(t) + Σ_k (a_k cos + b_k sin)(2π f_k t) + P(t)`` with

    - ``s(t)``: the EP template (:func:`ep_template`: g·down_W seen in C through the accelerometer response
      ``response`` at f_s — the signal at f_s with the exact spin phase and the nutation of the spin axis);
    - the precession λ (frequency fitted from ``lam_hz``, the linear prediction) and every combination
      |n f_s + m λ| (|n| + |m| ≤ ``comb_order``, m ≠ 0) up to ``band_hz`` (default 2 f_s + 12/T), at
      frequencies tied to f_s and the fitted λ — the rigid-body lines, among them those next to f_s;
    - 2 f_s (Earth's gradient on the CM offsets) and the ``elastic`` mode lines ``[(label, f_hz)]`` at spin
      (frequencies fitted when the line is clearly present);
    - every other spectral peak above ``extra_rel`` × the strongest and clear of the lines above ("unexplained",
      frequency fitted);
    - a Legendre polynomial of degree ``poly`` (slow drifts).

    Lines closer than ``resolve``/T to f_s or to a line already in the model (listed in that order: λ, then the
    combinations by order, 2 f_s, the elastic modes) are left out: they cannot be told apart in one record and
    would make the fit degenerate (for the 28 s fall the nearest kept to f_s are 4λ and 3λ, 1.1 and 1.3 bins
    away); those dropped for being near f_s are listed in ``unresolved`` (name, f [Hz], bins from f_s): their
    content lands in η̂.  ``signal``: the record to fit (default ``rec.measured[:, 2]``, the bridge reading with its readout
    noise).  A second template, the response to a *horizontal* force (along Wy, in quadrature with the EP
    signal at f_s), is fitted too: no EP violation puts anything there, so its coefficient ``eta_quadrature``
    measures the coherent junk at f_s that a line fit cannot separate from the signal (the spin-phase-locked
    rounding of the plant's relative poses; the capsule's horizontal differential pull).

    Uncertainty: ``sigma = hypot(sigma_noise, eta_quadrature)``.  ``sigma_noise`` is the noise at f_s: the
    least-squares sandwich error ``sigma_formal`` (which counts residual power anywhere in the band the same,
    including far lines the window rejects, e.g. a relaxed release's 42 Hz ringing) scaled by
    :func:`local_noise_ratio`, the residual's spectral level around f_s over its whole-band level; for a white
    residual the two agree.  ``sigma_floor`` (the residual's amplitude floor around f_s, ±8 bins, over √2 |s|:
    the error of a lone line fit at that floor) is reported beside it.  Shapes and units: ``rec.t`` (n,) [s],
    ``signal`` (n,) [m], ``response`` [s²], ``f_s``, ``lam_hz``, ``band_hz`` [Hz]; η and its σ are
    dimensionless.

    ``lines``: the fall's :class:`~eptest_drake.analysis.lines.FallLines` (built here from ``f_s``, ``lam_hz``,
    ``elastic`` and ``comb_order`` when None).
    ``pinned``: the estimate of another fall (the dynamics fall of the budget) whose fitted lines are used at
    their fitted frequencies, none refined: for a *difference* of two falls, which holds no λ line to place λ
    with (refined on it, λ moves until 4λ nears f_s and the fit degenerates).  Peaks of this record clear of
    those lines are added at their peak frequencies.  The σ of such a fit is ``sigma_noise`` alone: a source's
    component in quadrature with the EP signal (``eta_quadrature``) is part of that source, which the fit
    separates from the EP phase, not junk left at f_s.

    Source: textbook closed forms (window-weighted linear least squares; the error of one quadrature of a line
    fitted in noise of amplitude floor A_n is A_n/√2); the lines are the paper's ("Detector Dynamics",
    "Numerical cases": precession, elastic modes, their combinations).
    Tested in: tests/test_simulate.py::test_eta_recovery_end_to_end_short (η moves by the injected amount) and
    tests/test_budget.py::test_noise_monte_carlo_matches_falls_with_the_sensors_noise (σ against the scatter).
    """

    t = rec.t
    y = rec.measured[:, 2] if signal is None else np.asarray(signal, float)
    T = t[-1] - t[0]
    b = 1.0 / T
    band = 2 * f_s + 12 * b if band_hz is None else float(band_hz)
    lines_H = response.get("lines")
    s = ep_template(rec, response["y"].real, response["z"].real, lines=lines_H)
    # the same signal for a force along the horizontal Wy: in quadrature with the EP signal at f_s.  An EP
    # violation cannot put anything there; what the fit finds there measures the coherent junk at f_s
    # (numerical rounding that follows the spin phase, the capsule's horizontal differential pull)
    sq = ep_template(rec, response["y"].real, response["z"].real, down_W=(0.0, 1.0, 0.0), lines=lines_H)
    tmpl = [s, sq]

    if pinned is not None:
        return _pinned_fit(rec, y, s, tmpl, f_s, pinned, response, win=win, poly=poly, extra_rel=extra_rel,
                           band=band)
    # lines as (name, kind, n, m, f): frequency |n f_s + m λ| for λ and its combinations, f otherwise
    fl = fall_lines(f_s, lam_hz, elastic, comb_order=comb_order) if lines is None else lines
    lines = [(LAMBDA, "lambda", 0, 1, lam_hz)]
    for ln in fl.precession:
        n_, m_ = ln.coefficient(F_S), ln.coefficient(LAMBDA)
        if ln.frequency_hz <= band and (n_, m_) != (0, 1):
            lines.append((ln.name, "comb", n_, m_, ln.frequency_hz))
    two_fs = fl.two_fs
    lines.append((two_fs.name, "fixed", 2, 0, two_fs.frequency_hz))
    for ln in fl.elastic:
        lines.append((ln.name, "elastic", 0, 0, ln.frequency_hz))
    kept, unresolved = [], []
    for ln in lines:                       # drop unresolved lines: within `resolve` bins of f_s or of a kept line
        if abs(ln[4] - f_s) < resolve * b:
            unresolved.append((ln[0], float(ln[4]), float((ln[4] - f_s) * T)))
            continue
        if ln[4] < 0.5 * b or any(abs(ln[4] - o[4]) < resolve * b for o in kept):
            continue
        kept.append(ln)
    lines = kept
    for fp in _unexplained_peaks(t, y, f_s, [ln[4] for ln in lines], extra_rel=extra_rel, band=band):
        lines.append((f"unexplained {fp:.4f} Hz", "extra", 0, 0, fp))
    fit0 = fit_lines(t, y, [ln[4] for ln in lines], templates=tmpl, poly=poly, win=win)
    big = max(fit0.amplitudes.max(), 1e-300)
    # parameters: λ, and the frequency of every clearly present elastic/unexplained line
    free = [i for i, ln in enumerate(lines) if ln[1] in ("elastic", "extra")
            and fit0.amplitudes[i] > max(1e-7 * big, 30 * fit0.amplitude_sigma[i])]

    def freqs_of(p):
        out = []
        for i, (_, kind, n_, m_, f0) in enumerate(lines):
            if kind in ("lambda", "comb"):
                out.append(abs(n_ * f_s + m_ * p[0]))
            elif i in free:
                out.append(p[1 + free.index(i)])
            else:
                out.append(f0)
        return out

    sw = np.sqrt(window(win, t.size))
    scale = max(np.abs(y).max(), 1e-300)

    def resid(p):
        return fit_lines(t, y, freqs_of(p), templates=tmpl, poly=poly, win=win).residual * sw / scale


    p0 = np.array([lam_hz] + [lines[i][4] for i in free])
    sol = least_squares(resid, p0, bounds=(p0 - b, p0 + b), x_scale=np.full(p0.size, 0.01 * b),
                        xtol=1e-15, ftol=1e-15, gtol=1e-15, diff_step=1e-9, max_nfev=30 * (p0.size + 1))
    lam = float(sol.x[0])
    final = [(ln[0], fr, ln[1]) for ln, fr in zip(lines, freqs_of(sol.x))]
    fit = fit_lines(t, y, [ln[1] for ln in final], templates=tmpl, poly=poly, win=win)
    est = _estimate(rec, s, fit, final, f_s, lam, response, win)
    est.unresolved = unresolved
    return est


def _unexplained_peaks(t, y, f_s: float, known_hz, *, extra_rel: float, band: float) -> list:
    """Frequencies [Hz] of the peaks of ``y``'s spectrum that no known line explains, in the order found: well
    above the spectrum's broadband floor (5 × its median over 0.5/T to ``band``: readout noise when there is
    some, the numerical floor otherwise; noise peaks fitted as lines would absorb the noise) and more than
    1.5 bins from f_s, from every frequency of ``known_hz`` and from every peak already taken."""
    T = t[-1] - t[0]
    b = 1.0 / T
    f, A = amplitude_spectrum(y, (t.size - 1) / T, win="nuttall_c1")
    pk = find_peaks(f, A, min_rel=extra_rel, max_peaks=60, win="nuttall_c1", n_samples=t.size,
                    min_separation_hz=1.5 * b, fmin=0.5 * b)
    inband = (f > 0.5 * b) & (f < band)
    broadband = float(np.median(A[inband])) if np.any(inband) else 0.0
    taken, out = list(known_hz), []
    for p in pk:
        if p.amplitude >= 5.0 * broadband and abs(p.frequency_hz - f_s) > 1.5 * b and \
                all(abs(p.frequency_hz - k) > 1.5 * b for k in taken):
            taken.append(p.frequency_hz)
            out.append(p.frequency_hz)
    return out


def _pinned_fit(rec, y, s, tmpl, f_s, pinned, response, *, win, poly, extra_rel, band) -> "EtaEstimate":
    """The fit of a difference of falls: every line of ``pinned`` (the dynamics fall's estimate) at its fitted
    frequency, held fixed, plus any peak of this record clear of them (at its peak frequency); no frequency is
    refined, since a difference record holds too little of λ to place it."""
    t = rec.t
    final = [(name, fr, kind) for name, fr, _, _, kind in pinned.named_lines]
    for fp in _unexplained_peaks(t, y, f_s, [ln[1] for ln in final], extra_rel=extra_rel, band=band):
        final.append((f"unexplained {fp:.4f} Hz", fp, "extra"))
    fit = fit_lines(t, y, [ln[1] for ln in final], templates=tmpl, poly=poly, win=win)
    # a source's own component in quadrature with the EP signal is part of that source (the EP fit separates it),
    # not junk the fit leaves: here σ is the noise at f_s alone
    return _estimate(rec, s, fit, final, f_s, pinned.precession_hz, response, win, quadrature_in_sigma=False)


def local_noise_ratio(t, residual, f_s: float, line_hz, *, win: str = "hann2", halfwidth_bins: float = 8.0) -> float:
    """How much of the residual's weighted RMS is noise at f_s: the RMS of its windowed amplitude spectrum over
    f_s ± ``halfwidth_bins`` (without ±1 bin about f_s and about every fitted line in ``line_hz``, where the fit
    removed it, when that leaves a quarter of the band), divided by the RMS amplitude white noise of the
    residual's weighted variance would show, 2 σ_r √(Σw²)/Σw.  1 for a white residual; ≪ 1 when the residual is
    far lines (the 42 Hz ringing of a relaxed release) rather than noise near f_s.

    Source: textbook (the windowed spectrum of white noise of variance σ² has mean square amplitude
    4 σ² Σw²/(Σw)²).
    Tested in: tests/test_estimator.py::test_sigma_is_the_noise_at_fs_for_a_relaxed_release
    """
    t = np.asarray(t, float)
    r = np.asarray(residual, float)
    T = t[-1] - t[0]
    fsamp = (t.size - 1) / T
    w = window(win, t.size)
    sigma_r = float(np.sqrt(np.sum(w * r * r) / np.sum(w)))
    white = 2.0 * sigma_r * float(np.sqrt(np.sum(w * w))) / float(np.sum(w))
    if white <= 0.0:
        return 0.0
    f, A = amplitude_spectrum(r, fsamp, win=win)
    d = (f - f_s) * T
    sel = np.abs(d) <= halfwidth_bins
    keep = sel & (np.abs(d) > 1.0)
    for fl in line_hz:
        keep &= np.abs(f - fl) * T > 1.0
    use = keep if keep.sum() >= 0.25 * sel.sum() else sel
    return float(np.sqrt(np.mean(A[use] ** 2))) / white


def _estimate(rec, s, fit, final, f_s, lam, response, win, *, quadrature_in_sigma: bool = True) -> "EtaEstimate":
    """The :class:`EtaEstimate` of a finished line fit (η, its σ from the noise at f_s, the named lines)."""
    t = rec.t
    eta = float(fit.templates[0])
    eta_q = float(fit.templates[1])
    wts = window(win, t.size)
    smag = float(np.sqrt(2.0 * np.sum(wts * s * s) / np.sum(wts)))
    floor = local_floor(t, fit.residual, f_s, halfwidth_bins=8.0, win=win)
    sigma_floor = floor / np.sqrt(2.0) / max(smag, 1e-300)
    # the noise at f_s, not over the whole band: the formal (sandwich) error, which counts every residual the
    # same wherever it is, scaled by how much of the residual is noise near f_s
    sigma_formal = float(fit.template_sigma[0])
    ratio = local_noise_ratio(t, fit.residual, f_s, [fr for _, fr, _ in final], win=win)
    sigma_noise = sigma_formal * ratio
    sigma = float(np.hypot(sigma_noise, eta_q)) if quadrature_in_sigma else float(sigma_noise)
    out_lines = [(name, float(fr), float(a), float(sa), kind)
                 for (name, fr, kind), a, sa in zip(final, fit.amplitudes, fit.amplitude_sigma)]
    est = EtaEstimate(eta=eta, sigma=sigma, sigma_formal=sigma_formal,
                      response=response["y"], lines=[(l[1], l[2], l[4] == "comb") for l in out_lines],
                      precession_hz=lam, residual_floor_m=floor, fit=fit, eta_quadrature=eta_q,
                      sigma_floor=float(sigma_floor), sigma_noise=float(sigma_noise))
    est.named_lines = out_lines
    return est


def noise_sigma_mc(rec: FallRecord, response, f_s: float, lam_hz: float, asd_m_per_rthz: float, *,
                   elastic: Sequence = (), corner_hz: float = 0.0, n: int = 16, seed: int = 7919) -> float:
    """Standard deviation of :func:`estimate_eta` over ``n`` readout-noise realisations of one-sided ASD
    ``asd_m_per_rthz`` per electrode channel (1/f corner ``corner_hz``), added to the noise-free reading
    ``rec.gap[:, 2]`` as the sensor adds it (channel A minus channel B).  This is the noise error of *this*
    estimator, nuisance lines next to f_s included; the single-line formula of
    :func:`eptest_drake.analysis.budget.noise_sigma_amplitude` is its lower bound.  Returns σ_η [1]; the seeds
    are ``seed``, ``seed + 1``, … (the sensor's own generator,
    :func:`~eptest_drake.systems.capacitive_sensor.readout_noise`).

    Tested in: tests/test_budget.py::test_noise_monte_carlo_matches_falls_with_the_sensors_noise
    """

    fs = (rec.t.size - 1) / (rec.t[-1] - rec.t[0])
    etas = []
    for k in range(int(n)):
        N = readout_noise(rec.t.size, fs, asd_m_per_rthz, corner_hz, seed + k)
        y = rec.gap[:, 2] + N[:, 0] - N[:, 1]
        etas.append(estimate_eta(rec, response, f_s, lam_hz, elastic=elastic, signal=y).eta)
    return float(np.std(etas, ddof=1))
