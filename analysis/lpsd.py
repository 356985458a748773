"""Log-frequency power spectral density (LPSD, Tröbs and Heinzel): a Welch estimate whose segment length
changes with frequency, so the lowest frequencies of a short record are resolved (one or two long segments) and
the high ones averaged over many short ones, on log-spaced frequencies (what LTPDA's ``lpsd`` gives).

At each frequency f_j the segment length is L_j = round(fs / r_j) with the resolution r_j = max(f_j (g − 1),
r_avg), g the ratio of neighbouring frequencies and r_avg the resolution that still leaves ``min_averages``
segments of 50 % overlap in the record; the periodograms of the segments (mean removed, Hann window) are taken at
the one (non-integer) bin m_j = f_j / r_j and averaged.
"""

from __future__ import annotations

import numpy as np
from scipy.signal import get_window

__all__ = ["lpsd", "segment_psd"]


def segment_psd(x: np.ndarray, fs: float, f: float, L: int, overlap: float = 0.5):
    """Welch's one-sided PSD of ``x`` at the one frequency ``f`` [Hz] (any, not only a bin) from segments of
    ``L`` samples (mean removed, periodic Hann window, ``overlap``): ``(psd [u²/Hz], number of segments)``.

    Tested in: tests/test_lpsd.py::test_lpsd_is_welch_where_the_segments_agree
    """
    w = get_window("hann", L)
    step = max(1, int(round(L * (1.0 - overlap))))
    starts = np.arange(0, x.size - L + 1, step)
    phasor = np.exp(-2j * np.pi * (f * L / fs) * np.arange(L) / L)
    segs = x[starts[:, None] + np.arange(L)[None, :]]
    segs = segs - segs.mean(axis=1, keepdims=True)
    X = (segs * w) @ phasor
    return 2.0 * float(np.mean(np.abs(X) ** 2)) / (fs * float(np.sum(w * w))), int(starts.size)


def lpsd(x, fs: float, *, f_min: float | None = None, f_max: float | None = None, n_freq: int = 120,
         min_averages: int = 3, overlap: float = 0.5) -> dict:
    """The one-sided PSD of the samples ``x`` (shape (N,), any unit u) at ``fs`` [Hz] on ``n_freq`` log-spaced
    frequencies from ``f_min`` (default: the lowest a 2-bin segment of the whole record resolves, 2 fs/N) to
    ``f_max`` (default fs/2 / 1.1).

    Returns ``{"f_hz": (J,), "psd": (J,) [u²/Hz], "asd": (J,) [u/√Hz], "segment_length": (J,) int,
    "averages": (J,) int, "resolution_hz": (J,) (the equivalent bandwidth of each estimate is 1.5 × it,
    Hann)}``.  With one segment length at an integer bin the estimate is exactly scipy.signal.welch's
    (``window="hann"``, ``detrend="constant"``, the same overlap).

    Source: M. Tröbs and G. Heinzel, "Improved spectrum estimation from digitized time series on a logarithmic
    frequency axis", Measurement 39 (2006) 120 (the LPSD algorithm; LTPDA's ``lpsd``).
    Tested in: tests/test_lpsd.py::test_lpsd_is_welch_where_the_segments_agree
    Tested in: tests/test_lpsd.py::test_lpsd_of_white_noise_is_its_level_and_of_a_line_its_power
    """
    x = np.asarray(x, dtype=float).reshape(-1)
    n = x.size
    if n < 16:
        raise ValueError(f"x: needs at least 16 samples, got {n}")
    if not (0.0 < overlap < 1.0):
        raise ValueError(f"overlap: must be in (0, 1), got {overlap}")
    f_min = 2.0 * fs / n if f_min is None else float(f_min)
    f_max = 0.5 * fs / 1.1 if f_max is None else float(f_max)
    if not (0.0 < f_min < f_max <= 0.5 * fs):
        raise ValueError(f"f_min, f_max: need 0 < f_min < f_max <= fs/2, got {f_min}, {f_max}")
    f = np.geomspace(f_min, f_max, n_freq)
    g = f[1] / f[0] if n_freq > 1 else 2.0
    r_avg = fs / n * (1.0 + (1.0 - overlap) * (max(min_averages, 1) - 1))
    psd = np.empty(n_freq)
    length = np.empty(n_freq, dtype=int)
    averages = np.empty(n_freq, dtype=int)
    res = np.empty(n_freq)
    for j, fj in enumerate(f):
        r = max(fj * (g - 1.0), r_avg, fs / n)
        L = int(min(n, max(8, round(fs / r))))
        psd[j], averages[j] = segment_psd(x, fs, fj, L, overlap)
        length[j], res[j] = L, fs / L
    return {"f_hz": f, "psd": psd, "asd": np.sqrt(psd), "segment_length": length, "averages": averages,
            "resolution_hz": res}
