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
from .lines import F_S, LAMBDA, elastic_lines, harmonics, precession_combinations
from .spectra import amplitude_spectrum, find_peaks, fit_lines, local_floor, window

__all__ = ["ep_template", "EtaEstimate", "estimate_eta", "noise_sigma_mc"]


def ep_template(rec: FallRecord, response_y: float, response_z: float = 0.0, down_W=(0.0, 0.0, -1.0)) -> np.ndarray:
    """The expected y_A − y_B per unit η (n,) [m]: the EP acceleration g·down_W (unit vector in W; default
    −Wz) seen in C, a_C(t) = g R_WC(t)ᵀ down_W [m/s²] with ``rec.R_WC`` (n, 3, 3) and g = ``rec.g_local``,
    through the accelerometer's response at the spin frequency to an acceleration of A along Cy
    (``response_y`` [s²]) and along Cz (``response_z`` [s²]): s(t) = H_y a_Cy(t) + H_z a_Cz(t).

    Source: paper "Introduction" (the violation is η g fixed in the inertial frame; the spinning sensor sees it
    at the spin frequency) and "Detector Dynamics" (displacement to acceleration through the transfer function).
    Tested in: tests/test_simulate.py::test_ep_template_amplitude_and_phase
    """
    d = np.asarray(down_W, float)
    a_C = rec.g_local * np.einsum("nji,j->ni", rec.R_WC, d)
    return response_y * a_C[:, 1] + response_z * a_C[:, 2]



@dataclass
class EtaEstimate:
    """The EP estimate from one fall.  ``eta``: estimated η; ``sigma``: its uncertainty (see
    :func:`estimate_eta`), from ``sigma_floor`` (the residual's floor around f_s) and ``eta_quadrature`` (the
    same fit for a horizontal Wy force, in quadrature with the EP signal: junk at f_s);
    ``sigma_formal``: the least-squares sandwich value; ``response``:
    the accelerometer response used [s²]; ``lines``: the nuisance lines fitted (``[(f_hz, amplitude_m,
    tied)]``); ``named_lines``: ``[(name, f_hz, amplitude_m, amplitude_sigma_m, kind)]`` with kind
    ``lambda``/``comb``/``fixed``/``elastic``/``extra``; ``precession_hz``: λ refined from the record;
    ``residual_floor_m``: the residual's amplitude floor near f_s; ``fit``: the final LineFit."""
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

    def to_dict(self) -> dict:
        return {"eta": self.eta, "sigma": self.sigma, "sigma_formal": self.sigma_formal,
                "sigma_floor": self.sigma_floor, "eta_quadrature": self.eta_quadrature,
                "response_s2": [self.response.real, self.response.imag], "precession_hz": self.precession_hz,
                "residual_floor_m": self.residual_floor_m,
                "nuisance_lines": [{"frequency_hz": f, "amplitude_m": a, "combination_of_fs_and_lambda": fx}
                                   for f, a, fx in self.lines]}


def estimate_eta(rec: FallRecord, response: Dict[str, complex], f_s: float, lam_hz: float, *,
                 elastic: Sequence = (), signal: Optional[np.ndarray] = None, win: str = "hann2",
                 comb_order: int = 4, poly: int = 2, extra_rel: float = 1e-6,
                 band_hz: Optional[float] = None, resolve: float = 1.0) -> EtaEstimate:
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
    away).  ``signal``: the record to fit (default ``rec.measured[:, 2]``, the bridge reading with its readout
    noise).  A second template, the response to a *horizontal* force (along Wy, in quadrature with the EP
    signal at f_s), is fitted too: no EP violation puts anything there, so its coefficient ``eta_quadrature``
    measures the coherent junk at f_s that a line fit cannot separate from the signal (the spin-phase-locked
    rounding of the plant's relative poses; the capsule's horizontal differential pull).

    Uncertainty: ``sigma = hypot(max(sigma_floor, sigma_formal), eta_quadrature)``.  ``sigma_floor`` is the
    residual's amplitude floor around f_s (:func:`~eptest_drake.analysis.spectra.local_floor`, ±8 bins) divided
    by √2 |s|, the per-quadrature error of a line fit in noise at that floor; ``sigma_formal`` is the
    least-squares sandwich value (it counts residual power anywhere, including far lines the window rejects).
    The local floor is read after the lines next to f_s were fitted, which also removed part of any noise
    there, so the formal value is its lower limit.  Shapes and units: ``rec.t`` (n,) [s], ``signal`` (n,) [m],
    ``response`` [s²], ``f_s``, ``lam_hz``, ``band_hz`` [Hz]; η and its σ are dimensionless.

    Source: textbook closed forms (window-weighted linear least squares; the error of one quadrature of a line
    fitted in noise of amplitude floor A_n is A_n/√2); the lines are the paper's ("Detector Dynamics",
    "Numerical cases": precession, elastic modes, their combinations).
    Tested in: tests/test_simulate.py::test_eta_recovery_end_to_end_short (η moves by the injected amount) and
    tests/test_budget.py::test_noise_monte_carlo_matches_falls_with_the_sensors_noise (σ against the scatter).
    """

    t = rec.t
    y = rec.measured[:, 2] if signal is None else np.asarray(signal, float)
    T = t[-1] - t[0]
    fs = (t.size - 1) / T
    b = 1.0 / T
    band = 2 * f_s + 12 * b if band_hz is None else float(band_hz)
    s = ep_template(rec, response["y"].real, response["z"].real)
    # the same signal for a force along the horizontal Wy: in quadrature with the EP signal at f_s.  An EP
    # violation cannot put anything there; what the fit finds there measures the coherent junk at f_s
    # (numerical rounding that follows the spin phase, the capsule's horizontal differential pull)
    sq = ep_template(rec, response["y"].real, response["z"].real, down_W=(0.0, 1.0, 0.0))
    tmpl = [s, sq]

    # lines as (name, kind, n, m, f): frequency |n f_s + m λ| for λ and its combinations, f otherwise
    lines = [(LAMBDA, "lambda", 0, 1, lam_hz)]
    for ln in precession_combinations(f_s, lam_hz, comb_order):
        n_, m_ = ln.coefficient(F_S), ln.coefficient(LAMBDA)
        if ln.frequency_hz <= band and (n_, m_) != (0, 1):
            lines.append((ln.name, "comb", n_, m_, ln.frequency_hz))
    two_fs = harmonics(f_s, 2)[1]
    lines.append((two_fs.name, "fixed", 2, 0, two_fs.frequency_hz))
    for ln in elastic_lines(elastic):
        lines.append((ln.name, "elastic", 0, 0, ln.frequency_hz))
    kept = []
    for ln in lines:                       # drop unresolved lines: within `resolve` bins of f_s or of a kept line
        if ln[4] < 0.5 * b or abs(ln[4] - f_s) < resolve * b or any(abs(ln[4] - o[4]) < resolve * b for o in kept):
            continue
        kept.append(ln)
    lines = kept
    f, A = amplitude_spectrum(y, fs, win="nuttall_c1")
    pk = find_peaks(f, A, min_rel=extra_rel, max_peaks=60, win="nuttall_c1", n_samples=t.size,
                    min_separation_hz=1.5 * b, fmin=0.5 * b)
    # a peak is a line only well above the spectrum's broadband floor (the median over the band: readout noise
    # when there is some, the numerical floor otherwise); noise peaks fitted as lines would absorb the noise
    inband = (f > 0.5 * b) & (f < band)
    broadband = float(np.median(A[inband])) if np.any(inband) else 0.0
    for p in pk:
        if p.amplitude < 5.0 * broadband:
            continue
        if abs(p.frequency_hz - f_s) > 1.5 * b and all(abs(p.frequency_hz - ln[4]) > 1.5 * b for ln in lines):
            lines.append((f"unexplained {p.frequency_hz:.4f} Hz", "extra", 0, 0, p.frequency_hz))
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
    eta = float(fit.templates[0])
    eta_q = float(fit.templates[1])
    wts = window(win, t.size)
    smag = float(np.sqrt(2.0 * np.sum(wts * s * s) / np.sum(wts)))
    floor = local_floor(t, fit.residual, f_s, halfwidth_bins=8.0, win=win)
    sigma_floor = floor / np.sqrt(2.0) / max(smag, 1e-300)
    # the local floor is read from the residual after the lines near f_s were fitted, which also removed part
    # of any noise there: never report less than the fit's formal (sandwich) error
    sigma = float(np.hypot(max(sigma_floor, float(fit.template_sigma[0])), eta_q))
    out_lines = [(name, float(fr), float(a), float(sa), kind)
                 for (name, fr, kind), a, sa in zip(final, fit.amplitudes, fit.amplitude_sigma)]
    est = EtaEstimate(eta=eta, sigma=sigma, sigma_formal=float(fit.template_sigma[0]),
                      response=response["y"], lines=[(l[1], l[2], l[4] == "comb") for l in out_lines],
                      precession_hz=lam, residual_floor_m=floor, fit=fit, eta_quadrature=eta_q,
                      sigma_floor=float(sigma_floor))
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
