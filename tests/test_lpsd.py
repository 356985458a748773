"""The log-frequency PSD (eptest_drake.analysis.lpsd) against scipy.signal.welch, white noise of a known level
and a sinusoid of a known power."""

import numpy as np
import pytest
from scipy.signal import welch

from eptest_drake.analysis.lpsd import lpsd, segment_psd


def test_lpsd_is_welch_where_the_segments_agree():
    """At a frequency whose segment length L puts it on an integer bin, LPSD is Welch's estimate with the same
    L, window, detrending and overlap (to rounding)."""
    rng = np.random.default_rng(3)
    fs, n = 100.0, 2800
    x = rng.normal(size=n) + 0.3 * np.sin(2 * np.pi * 0.3 * np.arange(n) / fs)
    res = lpsd(x, fs, n_freq=60)
    compared = 0
    for j in (5, 25, 45):
        L = int(res["segment_length"][j])
        fw, P = welch(x, fs=fs, window="hann", nperseg=L, noverlap=L - int(round(L / 2)), detrend="constant")
        k = int(round(res["f_hz"][j] * L / fs))
        psd, K = segment_psd(x, fs, k * fs / L, L)
        assert psd == pytest.approx(P[k], rel=1e-9) and K == (n - L) // (L - int(round(L / 2))) + 1
        # and lpsd's own estimate at f_j lies between its neighbouring bins' Welch values (the line aside)
        assert min(P[k - 1:k + 2]) / 3 < res["psd"][j] < 3 * max(P[k - 1:k + 2])
        compared += 1
    assert compared == 3


def test_lpsd_of_white_noise_is_its_level_and_of_a_line_its_power():
    rng = np.random.default_rng(5)
    fs, n, sigma = 100.0, 2800, 2e-3
    x = sigma * rng.normal(size=n)
    res = lpsd(x, fs, n_freq=80)
    level = 2 * sigma ** 2 / fs
    # each estimate averages K segments: its relative scatter is about 1/sqrt(K); the mean over 80 points is tight
    assert np.mean(res["psd"]) == pytest.approx(level, rel=0.1)
    assert np.all(res["psd"] < level * (1 + 6 / np.sqrt(res["averages"])))
    assert res["segment_length"][0] > 10 * res["segment_length"][-1]       # long segments at the low end
    assert res["f_hz"][0] == pytest.approx(2 * fs / n) and np.all(np.diff(np.log(res["f_hz"])) > 0)
    # a sinusoid of amplitude a at f0: the PSD integrated over the line is its power a²/2 (Hann: bandwidth 1.5 r)
    a, f0 = 1e-2, 0.3
    y = a * np.sin(2 * np.pi * f0 * np.arange(n) / fs)
    L = 1000                                                   # 0.3 Hz on bin 3 of 10 s segments
    psd, _ = segment_psd(y, fs, f0, L)
    assert psd * 1.5 * fs / L == pytest.approx(a ** 2 / 2, rel=0.02)
