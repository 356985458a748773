"""Windowed amplitude spectra, peak finding, least-squares line fits, frequency refinement, lock-in."""

import numpy as np
import pytest

from eptest_drake.analysis.spectra import (WINDOWS, amplitude_spectrum, find_peaks, fit_lines, local_floor,
                                           lockin, refine_lines, sidelobe_envelope, window)

FS = 100.0
T_ = np.arange(2801) / FS           # 28 s, like the fall


def _sig(lines, t=T_):
    return sum(a * np.cos(2 * np.pi * f * t + ph) for f, a, ph in lines)


@pytest.mark.parametrize("win", WINDOWS)
def test_amplitude_scaling_on_a_bin(win):
    """A line on a grid frequency reads its amplitude (coherent gain divided out), for every window."""
    t = np.arange(4000) / FS
    f0 = 250 / 40.0                                # exactly on the grid of the padded spectrum
    f, A = amplitude_spectrum(3.7e-13 * np.cos(2 * np.pi * f0 * t + 0.4), FS, win=win, pad=8)
    i = np.argmin(abs(f - f0))
    assert A[i] == pytest.approx(3.7e-13, rel=1e-6)


def test_flattop_between_bins_and_peak_refinement():
    f0 = 7.31234
    y = 2e-12 * np.cos(2 * np.pi * f0 * T_)
    f, A = amplitude_spectrum(y, FS, win="flattop", pad=1)
    assert A.max() == pytest.approx(2e-12, rel=1e-2)          # flat-top: < 1 % scalloping
    f, A = amplitude_spectrum(y, FS, win="nuttall", pad=16)
    (p,) = find_peaks(f, A, max_peaks=1)
    assert p.frequency_hz == pytest.approx(f0, abs=1e-4) and p.amplitude == pytest.approx(2e-12, rel=1e-3)


def test_side_lobes_are_not_peaks_but_weak_lines_are():
    y = _sig([(41.96, 2e-11, 0.0), (0.085, 7e-13, 0.3), (0.6, 1.2e-16, 1.0)])
    f, A = amplitude_spectrum(y, FS, win="nuttall")
    pk = find_peaks(f, A, min_rel=1e-8, max_peaks=20, win="nuttall", n_samples=y.size)
    got = sorted(round(p.frequency_hz, 2) for p in pk)
    assert got == [0.09, 0.6, 41.96]
    d, E = sidelobe_envelope("nuttall", y.size)
    assert E[0] == pytest.approx(1.0, rel=1e-9) and np.all(np.diff(E) <= 0)
    assert E[np.searchsorted(d, 6.0)] < 1e-4                    # -93 dB class beyond the main lobe


def test_fit_lines_exact_and_template():
    tmpl = np.sin(2 * np.pi * 0.3 * T_) * (1 + 0.01 * np.cos(2 * np.pi * 0.215 * T_))
    y = _sig([(0.085, 7e-13, 0.3), (0.17, 3e-15, -1.0), (2.9995, 4e-16, 2.0)]) + 5e-18 * tmpl + 1e-14 * T_
    fit = fit_lines(T_, y, [0.085, 0.17, 2.9995], templates=[tmpl], poly=1)
    assert fit.templates[0] == pytest.approx(5e-18, rel=1e-6)
    assert fit.amplitudes == pytest.approx([7e-13, 3e-15, 4e-16], rel=1e-9)
    assert fit.phases_rad == pytest.approx([0.3, -1.0, 2.0], abs=1e-8)
    assert np.abs(fit.residual).max() < 1e-24


def test_fit_covariance_matches_monte_carlo():
    rng = np.random.default_rng(1)
    sig = 1e-15
    est = []
    for _ in range(300):
        y = _sig([(0.3, 1e-15, 0.5)]) + rng.normal(scale=sig, size=T_.size)
        fit = fit_lines(T_, y, [0.3], poly=0)
        est.append(fit.quadratures[0])
    est = np.array(est)
    assert est.std(axis=0).mean() == pytest.approx(np.sqrt(np.diag(fit.cov)[:2]).mean(), rel=0.15)
    # the local spectral floor / √2 is the same per-quadrature error
    floor = local_floor(T_, rng.normal(scale=sig, size=T_.size), 0.3)
    assert floor / np.sqrt(2) == pytest.approx(est.std(axis=0).mean(), rel=0.3)


def test_refine_lines_recovers_frequencies():
    lines = [(0.0850017, 7e-13, 0.3), (2.99957, 4e-16, 1.0), (42.70253, 2e-11, -0.5)]
    y = _sig(lines)
    fit = refine_lines(T_, y, [0.086, 2.9985, 42.71])
    assert fit.frequencies_hz == pytest.approx([l[0] for l in lines], rel=1e-9)
    assert fit.amplitudes == pytest.approx([l[1] for l in lines], rel=1e-6)
    fixed = refine_lines(T_, y, [0.0850017, 2.9985, 42.70253], fixed=[True, False, True])
    assert fixed.frequencies_hz[0] == 0.0850017 and fixed.frequencies_hz[1] == pytest.approx(2.99957, rel=1e-9)


def test_lockin_amplitude_and_phase():
    y = 3e-17 * np.cos(2 * np.pi * 0.3 * T_ - 0.7)
    r = lockin(T_, y, 0.3)
    assert r["amplitude"] == pytest.approx(3e-17, rel=1e-6)
    assert r["phase_rad"] == pytest.approx(-0.7, abs=1e-6)
    assert r["in_phase"] == pytest.approx(3e-17 * np.cos(0.7), rel=1e-6)
    assert r["quadrature"] == pytest.approx(3e-17 * np.sin(0.7), rel=1e-6)


def test_window_shapes():
    for name in WINDOWS:
        w = window(name, 101)
        assert np.allclose(w, w[::-1]) and w.max() <= 1.0 + 1e-8
    assert window("hann2", 11)[0] == 0.0 and window("hann2", 11)[5] == pytest.approx(1.0)
    with pytest.raises(ValueError, match="window"):
        window("gauss", 10)
