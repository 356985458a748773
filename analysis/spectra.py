"""Spectra of sampled records: windowed amplitude spectra with amplitude scaling, peak finding, least-squares
line fits (with a template and nuisance lines), frequency refinement and a lock-in (paper Figures 11, 12).

Conventions.  ``y`` is sampled at ``fs`` [Hz], ``t = n/fs``.  A line is ``a cos(2π f t + φ)``; its *amplitude*
is ``a`` (same unit as y).  The amplitude spectrum is

    A(f) = 2 |Σ_n w_n y_n e^{−2πi f t_n}| / Σ_n w_n,

so a line of amplitude a that falls on a frequency of the grid reads exactly a (the window's coherent gain is
divided out); zero padding (``pad``) samples A(f) finer than 1/T so a peak's height can be read between bins,
and :func:`refine_lines` fits the exact amplitude and frequency by least squares.

Windows (``window``): ``"rect"``, ``"hann"``, ``"hann2"`` (sin⁴, continuous through its 3rd derivative:
side lobes fall as f⁻⁵, the default for fits in the presence of lines 10³ bins and 10⁷ times stronger),
``"blackman"``, ``"blackmanharris"`` (4-term, −92 dB), ``"nuttall"`` (scipy's: Nuttall's minimum 4-term, −98 dB),
``"nuttall_c1"`` (Nuttall's 4-term with continuous first derivative, −93 dB, falling as f⁻³: the spectra of the
fall), ``"flattop"`` (amplitude-accurate between bins).  All but sin⁴ and ``"nuttall_c1"`` come from
scipy.signal.windows.

Least squares (:func:`fit_lines`): ``y ≈ Σ_k (a_k cos + b_k sin)(2π f_k t) + Σ_j c_j P_j(t) + Σ_i η_i s_i(t)``
with the window as weights; the covariance is the sandwich ``σ² (XᵀWX)⁻¹ XᵀW²X (XᵀWX)⁻¹`` with σ² from the
weighted residuals (a formal uncertainty: residuals from unresolved deterministic lines are not white).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import lru_cache
from typing import Dict, List, Optional, Sequence

import numpy as np
from scipy.optimize import least_squares
from scipy.signal import find_peaks as local_maxima
from scipy.signal import get_window
from threadpoolctl import ThreadpoolController

from eptest_drake.config import SPECTRAL_WINDOWS

__all__ = ["window", "amplitude_spectrum", "find_peaks", "fit_lines", "LineFit", "refine_lines", "lockin",
           "Peak", "WINDOWS", "NUTTALL_C1", "sidelobe_envelope", "local_floor"]

WINDOWS = SPECTRAL_WINDOWS


@lru_cache(maxsize=None)
def _blas_pools() -> ThreadpoolController:
    """The BLAS thread pools loaded in the process (found once, at the first fit: a new search per call costs
    ~0.1 ms against fits called thousands of times in a frequency refinement)."""
    return ThreadpoolController()


#: Nuttall's 4-term cosine-sum window whose periodic extension has a continuous first derivative
#: (``a_0 − a_1 + a_2 − a_3 = 0``: it ends at zero), −93.3 dB highest side lobe, side lobes falling as f⁻³.
#: Not scipy's ``nuttall`` (Nuttall's minimum 4-term window, −98 dB, ends at 3.6e-4, side lobes falling as f⁻¹).
NUTTALL_C1 = (0.355768, 0.487396, 0.144232, 0.012604)

#: Window names here → scipy.signal.get_window names.
_SCIPY_WINDOWS = {"rect": "boxcar", "hann": "hann", "blackman": "blackman", "blackmanharris": "blackmanharris",
                  "nuttall": "nuttall", "flattop": "flattop"}


def window(name: str, n: int) -> np.ndarray:
    """The window ``name`` (see :data:`WINDOWS`) on n ≥ 2 samples, symmetric (``w[k] = w[n−1−k]``, the
    cosine-sum windows that vanish at the ends vanish at both end samples), shape (n,).

    With ``x = k/(n−1)``: ``"rect"`` 1; ``"hann"`` sin²(πx) and ``"blackman"`` (Harris 1978); ``"hann2"``
    sin⁴(πx) (the cos⁴ member of Harris 1978's cos^α family); ``"blackmanharris"`` the 4-term −92 dB window
    (Harris 1978); ``"nuttall"`` the minimum 4-term window (Nuttall 1981); ``"nuttall_c1"`` Nuttall's 4-term
    window with continuous first derivative, :data:`NUTTALL_C1` (Nuttall 1981); ``"flattop"`` scipy's 5-term
    flat top.  Every cosine-sum window is ``Σ_k (−1)^k a_k cos(2π k x)``; all but sin⁴ and ``"nuttall_c1"``
    (closed forms here) come from scipy.signal.get_window (``fftbins=False``: symmetric).

    Source: F. J. Harris, "On the use of windows for harmonic analysis with the discrete Fourier transform",
    Proc. IEEE 66 (1978) 51-83; A. H. Nuttall, "Some windows with very good sidelobe behavior", IEEE Trans.
    ASSP 29 (1981) 84-91.
    Tested in: tests/test_spectra.py::test_window_shapes, tests/test_spectra.py::test_nuttall_c1_closed_form
    """
    if n < 2:
        raise ValueError(f"window: need at least 2 samples, got {n}")
    if name in _SCIPY_WINDOWS:
        return get_window(_SCIPY_WINDOWS[name], n, fftbins=False)
    x = np.arange(n) / (n - 1)                     # 0 … 1
    if name == "hann2":
        return np.sin(np.pi * x) ** 4
    if name == "nuttall_c1":
        # the closed form evaluated as it always was: the EP fit's peak search starts from this spectrum, and
        # its frequency refinement carries a change in the last bit of the window into the budget at 1e-3
        w = np.zeros(n)
        for k, ak in enumerate(NUTTALL_C1):
            w += (-1) ** k * ak * np.cos(2 * np.pi * k * x)
        return w
    raise ValueError(f"window: must be one of {', '.join(WINDOWS)}, got {name!r}")


def amplitude_spectrum(y, fs: float, *, win: str = "hann", pad: int = 8, detrend: str = "mean"):
    """Windowed amplitude spectrum of ``y`` (n,) sampled at ``fs`` [Hz].

    ``pad``: zero-padding factor (the grid step is fs/(pad·n)); ``detrend``: ``"mean"`` (subtract the weighted
    mean), ``"none"``.  Returns ``(f (m,) [Hz], A (m,) [unit of y])`` with the scaling of the module docstring.
    """
    y = np.asarray(y, float).reshape(-1)
    n = y.size
    w = window(win, n)
    if detrend == "mean":
        y = y - np.sum(w * y) / np.sum(w)
    elif detrend != "none":
        raise ValueError(f"detrend: must be mean or none, got {detrend!r}")
    m = int(pad) * n
    Y = np.fft.rfft(w * y, m)
    f = np.fft.rfftfreq(m, 1.0 / fs)
    A = 2.0 * np.abs(Y) / np.sum(w)
    A[0] /= 2.0
    return f, A


@dataclass
class Peak:
    """A spectral line: ``frequency_hz``, ``amplitude`` (unit of the record), ``phase_rad`` (of the cosine at
    t = 0), and from a least-squares refinement ``frequency_sigma_hz``, ``amplitude_sigma``; ``label``."""
    frequency_hz: float
    amplitude: float
    phase_rad: float = 0.0
    frequency_sigma_hz: float = 0.0
    amplitude_sigma: float = 0.0
    label: str = ""

    def to_dict(self) -> dict:
        return {"frequency_hz": self.frequency_hz, "amplitude": self.amplitude, "phase_rad": self.phase_rad,
                "frequency_sigma_hz": self.frequency_sigma_hz, "amplitude_sigma": self.amplitude_sigma,
                "label": self.label}


def sidelobe_envelope(win: str, n: int, pad: int = 16, max_bins: float = 4000.0):
    """``(δ, E)``: the window's side-lobe envelope E(δ) = max_{|δ'| ≥ δ} |W(δ')|/W(0) against the offset δ in
    frequency bins (1/T), from its zero-padded transform; used to tell a weak line from a strong one's lobes."""
    w = window(win, n)
    m = 1 << int(np.ceil(np.log2(pad * n)))
    W = np.abs(np.fft.rfft(w, m)) / w.sum()
    d = np.arange(W.size) * n / m
    E = np.maximum.accumulate(W[::-1])[::-1]
    keep = d <= max_bins
    return d[keep], E[keep]


def find_peaks(f, A, *, min_rel: float = 1e-4, min_abs: float = 0.0, max_peaks: int = 40,
               min_separation_hz: float = 0.0, fmin: float = 0.0, fmax: Optional[float] = None,
               win: Optional[str] = None, n_samples: Optional[int] = None, lobe_margin: float = 10.0) -> List[Peak]:
    """Local maxima (scipy.signal.find_peaks: a sample above both neighbours; a flat top of exactly equal samples
    counts once, at its middle) of an amplitude spectrum above ``max(min_abs, min_rel · max A)``, at least
    ``min_separation_hz`` apart (the larger wins), within [fmin, fmax]; the strongest ``max_peaks`` first.
    With ``win`` and ``n_samples`` (the spectrum's window and record length) a maximum is dropped when it is
    below ``lobe_margin`` × the side-lobe envelope of a stronger kept peak at its offset (a lobe, not a line).
    The peak's frequency and height are refined by a parabola through log A at the three grid points."""
    f = np.asarray(f, float)
    A = np.asarray(A, float)
    env = None
    if win is not None and n_samples is not None:
        env = sidelobe_envelope(win, int(n_samples))
        bin_hz = float(f[-1]) * 2.0 / (n_samples - 1) if f[-1] > 0 else 1.0   # fs/n for an rfft grid
    sel = (f >= fmin) & (f <= (f[-1] if fmax is None else fmax))
    thr = max(min_abs, min_rel * A[sel].max()) if sel.any() else np.inf
    loc, _ = local_maxima(A, height=thr)
    loc = loc[sel[loc]]
    loc = loc[np.argsort(A[loc])[::-1]]
    kept: List[int] = []
    for j in loc:
        if not all(abs(f[j] - f[k]) >= min_separation_hz for k in kept):
            continue
        if env is not None and any(A[j] < lobe_margin * A[k] * np.interp(abs(f[j] - f[k]) / bin_hz, env[0], env[1],
                                                                          right=env[1][-1]) for k in kept):
            continue
        kept.append(j)
        if len(kept) >= max_peaks:
            break
    out = []
    df = f[1] - f[0]
    for j in kept:
        a, b, c = np.log(np.maximum(A[j - 1:j + 2], 1e-300))
        den = a - 2 * b + c
        delta = 0.5 * (a - c) / den if den < 0 else 0.0
        delta = float(np.clip(delta, -0.5, 0.5))
        out.append(Peak(frequency_hz=float(f[j] + delta * df), amplitude=float(np.exp(b - 0.25 * (a - c) * delta))))
    return out


@dataclass
class LineFit:
    """Result of :func:`fit_lines`.  ``frequencies_hz`` (k,); ``amplitudes`` (k,), ``phases_rad`` (k,) of
    ``a cos(2πft + φ)``, ``amplitude_sigma`` (k,); ``templates`` (i,) coefficients with ``template_sigma``;
    ``poly`` coefficients; ``residual`` (n,); ``sigma`` the weighted residual RMS; ``cov`` the full covariance;
    ``coef`` all coefficients in the column order [cos, sin per line..., poly..., templates...];
    ``quadratures`` (k, 2) the (cos, sin) coefficients; ``frequency_sigma_hz`` (k,) from :func:`refine_lines`."""
    frequencies_hz: np.ndarray
    amplitudes: np.ndarray
    phases_rad: np.ndarray
    amplitude_sigma: np.ndarray
    templates: np.ndarray
    template_sigma: np.ndarray
    poly: np.ndarray
    residual: np.ndarray
    sigma: float
    cov: np.ndarray
    coef: np.ndarray
    quadratures: np.ndarray = field(default=None)
    frequency_sigma_hz: np.ndarray = field(default=None)


def _design(t, freqs, poly, templates):
    t = np.asarray(t, float)
    T = t[-1] - t[0] if t.size > 1 else 1.0
    u = 2.0 * (t - t[0]) / T - 1.0                      # [-1, 1] for well-conditioned polynomials
    cols = []
    for f in freqs:
        ph = 2 * np.pi * f * t
        cols += [np.cos(ph), np.sin(ph)]
    for j in range(poly + 1 if poly >= 0 else 0):
        cols.append(np.polynomial.legendre.legval(u, [0] * j + [1]))
    for s in templates:
        cols.append(np.asarray(s, float))
    return np.stack(cols, axis=1) if cols else np.zeros((t.size, 0))


def fit_lines(t, y, freqs: Sequence[float], *, templates: Sequence[np.ndarray] = (), poly: int = 0,
              win: str = "hann2") -> LineFit:
    """Weighted least-squares fit of sinusoids at the given ``freqs`` [Hz], a Legendre polynomial of degree
    ``poly`` in time (−1: none) and the given ``templates`` (each (n,)) to ``y`` (n,); weights: the window
    ``win``.  Returns a :class:`LineFit` (see the module docstring for the covariance)."""
    # single-threaded BLAS (threadpoolctl): the fits are small (≤ 3000 × 250), and on a shared, loaded machine
    # a multi-threaded OpenBLAS spends 20-50× longer synchronising its threads than computing
    with _blas_pools().limit(limits=1, user_api="blas"):
        return _fit_lines(t, y, freqs, templates, poly, win)


def _fit_lines(t, y, freqs, templates, poly, win) -> LineFit:
    t = np.asarray(t, float)
    y = np.asarray(y, float)
    freqs = np.asarray(list(freqs), float)
    X = _design(t, freqs, poly, templates)
    w = window(win, t.size)
    sw = np.sqrt(w)
    Xw = X * sw[:, None]
    scale = np.linalg.norm(Xw, axis=0)
    scale[scale == 0] = 1.0
    Xs = Xw / scale
    # Normal equations of the column-scaled problem with iterative refinement on the full-precision residual:
    # each pass reduces the error by ~cond(XᵀWX)·ε, so three passes reach the accuracy of a QR solve without its
    # cost (a multi-threaded LAPACK QR is slow on a loaded machine; this needs two matrix products per pass).
    Gm = Xs.T @ Xs
    Gi = np.linalg.inv(Gm)
    ys = y * sw
    c = Gi @ (Xs.T @ ys)
    for _ in range(3):
        c = c + Gi @ (Xs.T @ (ys - Xs @ c))
    coef = c / scale
    r = y - X @ coef
    n, p = t.size, X.shape[1]
    sigma2 = float(np.sum(w * r * r) / np.sum(w)) * n / max(1.0, n - p)    # weighted residual variance
    XtWX_inv = Gi / np.outer(scale, scale)                               # (XᵀWX)⁻¹
    meat = (X * w[:, None]).T @ (X * w[:, None])
    cov = sigma2 * XtWX_inv @ meat @ XtWX_inv
    k = freqs.size
    a, b = coef[0:2 * k:2], coef[1:2 * k:2]
    amp = np.hypot(a, b)
    phase = np.arctan2(-b, a)
    sig_amp = np.zeros(k)
    for i in range(k):
        g = np.array([a[i], b[i]]) / amp[i] if amp[i] > 0 else np.array([1.0, 0.0])
        C2 = cov[2 * i:2 * i + 2, 2 * i:2 * i + 2]
        sig_amp[i] = float(np.sqrt(max(g @ C2 @ g, 0.0)))
    npoly = poly + 1 if poly >= 0 else 0
    ti = slice(2 * k + npoly, 2 * k + npoly + len(templates))
    return LineFit(frequencies_hz=freqs, amplitudes=amp, phases_rad=phase, amplitude_sigma=sig_amp,
                   templates=coef[ti], template_sigma=np.sqrt(np.maximum(np.diag(cov)[ti], 0.0)),
                   poly=coef[2 * k:2 * k + npoly], residual=r, sigma=float(np.sqrt(sigma2)), cov=cov, coef=coef,
                   quadratures=np.stack([a, b], axis=1))


def refine_lines(t, y, freqs: Sequence[float], *, templates: Sequence[np.ndarray] = (), poly: int = 0,
                 win: str = "hann2", fixed: Sequence[bool] = (), max_shift_hz: Optional[float] = None,
                 iterations: int = 20) -> LineFit:
    """Like :func:`fit_lines`, with the line frequencies also fitted (variable projection: Gauss-Newton on the
    frequencies, amplitudes by linear least squares at every step).  ``fixed[i]`` keeps line i's frequency;
    ``max_shift_hz`` bounds the move of each (default 1/T).  The returned fit's ``cov`` covers the linear
    coefficients; ``frequency_sigma_hz`` per line is estimated from the Gauss-Newton normal matrix."""

    t = np.asarray(t, float)
    y = np.asarray(y, float)
    f0 = np.asarray(list(freqs), float)
    fx = np.array(list(fixed) + [False] * (f0.size - len(fixed)), bool)
    free = np.where(~fx)[0]
    T = t[-1] - t[0]
    ms = 1.0 / T if max_shift_hz is None else float(max_shift_hz)
    sw = np.sqrt(window(win, t.size))

    def resid(p):
        f = f0.copy()
        f[free] = p
        return fit_lines(t, y, f, templates=templates, poly=poly, win=win).residual * sw

    if free.size:
        scale = max(np.abs(y).max(), 1e-300)
        sol = least_squares(lambda p: resid(p) / scale, f0[free], bounds=(f0[free] - ms, f0[free] + ms),
                            x_scale=np.full(free.size, 0.01 / T), max_nfev=iterations * (free.size + 1),
                            xtol=1e-15, ftol=1e-15, gtol=1e-15, diff_step=1e-9)
        f = f0.copy()
        f[free] = sol.x
        fit = fit_lines(t, y, f, templates=templates, poly=poly, win=win)
        try:
            J = sol.jac * scale                                   # ∂(√w r)/∂f
            cf = fit.sigma ** 2 * np.linalg.inv(J.T @ J)
            fsig = np.zeros(f0.size)
            fsig[free] = np.sqrt(np.maximum(np.diag(cf), 0.0))
        except np.linalg.LinAlgError:
            fsig = np.full(f0.size, np.nan)
        fit.frequency_sigma_hz = fsig
        return fit
    fit = fit_lines(t, y, f0, templates=templates, poly=poly, win=win)
    fit.frequency_sigma_hz = np.zeros(f0.size)
    return fit


def lockin(t, y, f: float, *, win: str = "hann2") -> Dict[str, float]:
    """Lock-in (windowed complex demodulation) at ``f`` [Hz]: ``Z = 2 Σ w y e^{−2πift} / Σ w``; returns
    ``{"amplitude": |Z|, "phase_rad": arg Z (of a cos(2πft + φ)), "in_phase": Re Z, "quadrature": −Im Z}``
    (in-phase: the cos component, quadrature: the sin component)."""
    t = np.asarray(t, float)
    y = np.asarray(y, float)
    w = window(win, t.size)
    Z = 2.0 * np.sum(w * y * np.exp(-2j * np.pi * f * t)) / np.sum(w)
    return {"amplitude": float(abs(Z)), "phase_rad": float(np.angle(Z)), "in_phase": float(Z.real),
            "quadrature": float(-Z.imag)}


def local_floor(t, r, f0: float, *, halfwidth_bins: float = 8.0, exclude_bins: float = 0.0, win: str = "hann2",
                pad: int = 8) -> float:
    """RMS of the amplitude spectrum of ``r`` over ``f0 ± halfwidth_bins`` (optionally without ``± exclude_bins``
    around f0): the typical amplitude a spurious line reads near f0 [unit of r].  For white noise the
    least-squares error of one quadrature of a line at f0 fitted with the same window is this floor / √2."""
    t = np.asarray(t, float)
    T = t[-1] - t[0]
    fs = (t.size - 1) / T
    f, A = amplitude_spectrum(r, fs, win=win, pad=pad)
    d = np.abs(f - f0) * T
    sel = (d <= halfwidth_bins) & (d >= exclude_bins)
    return float(np.sqrt(np.mean(A[sel] ** 2)))
