"""Windowed amplitude spectra, peak finding, least-squares line fits, frequency refinement, lock-in."""

import numpy as np
import pytest
import scipy.signal.windows as sw
from threadpoolctl import threadpool_info

from eptest_drake.analysis import spectra
from eptest_drake.analysis.spectra import (
    NUTTALL_C1,
    WINDOWS,
    amplitude_spectrum,
    find_peaks,
    fit_lines,
    local_floor,
    lockin,
    refine_lines,
    sidelobe_envelope,
    window,
)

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
    f, A = amplitude_spectrum(y, FS, win="nuttall_c1", pad=16)
    (p,) = find_peaks(f, A, max_peaks=1)
    assert p.frequency_hz == pytest.approx(f0, abs=1e-4) and p.amplitude == pytest.approx(2e-12, rel=1e-3)


def test_side_lobes_are_not_peaks_but_weak_lines_are():
    y = _sig([(41.96, 2e-11, 0.0), (0.085, 7e-13, 0.3), (0.6, 1.2e-16, 1.0)])
    f, A = amplitude_spectrum(y, FS, win="nuttall_c1")
    pk = find_peaks(f, A, min_rel=1e-8, max_peaks=20, win="nuttall_c1", n_samples=y.size)
    got = sorted(round(p.frequency_hz, 2) for p in pk)
    assert got == [0.09, 0.6, 41.96]
    d, E = sidelobe_envelope("nuttall_c1", y.size)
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


#: The published cosine-sum coefficients (w = Σ_k (−1)^k a_k cos(2πk x), x = k/(n−1)): Harris 1978 (Hann,
#: Blackman, 4-term −92 dB Blackman-Harris), Nuttall 1981 (minimum 4-term), and scipy's flat top.
_COSINE_SUMS = {"rect": (1.0,), "hann": (0.5, 0.5), "blackman": (0.42, 0.5, 0.08),
                "blackmanharris": (0.35875, 0.48829, 0.14128, 0.01168),
                "nuttall": (0.3635819, 0.4891775, 0.1365995, 0.0106411),
                "flattop": (0.21557895, 0.41663158, 0.277263158, 0.083578947, 0.006947368)}
_SCIPY = {"rect": sw.boxcar, "hann": sw.hann, "blackman": sw.blackman, "blackmanharris": sw.blackmanharris,
          "nuttall": sw.nuttall, "flattop": sw.flattop}


def _cosine_sum(a, n):
    x = np.arange(n) / (n - 1)
    return sum((-1) ** k * ak * np.cos(2 * np.pi * k * x) for k, ak in enumerate(a))


@pytest.mark.parametrize("n", [2, 11, 101, 2801])
def test_window_shapes(n):
    """Every window against scipy's symmetric window of the same name and against its closed form (published
    coefficients) to 1e-15; sin⁴ is the Hann window squared; all symmetric, peak ≤ 1."""
    assert set(WINDOWS) == set(_SCIPY) | {"hann2", "nuttall_c1"}
    for name, ref in _SCIPY.items():
        w = window(name, n)
        assert w.shape == (n,)
        assert np.abs(w - ref(n, sym=True)).max() < 1e-15, name
        assert np.abs(w - _cosine_sum(_COSINE_SUMS[name], n)).max() < 2e-15, name
    assert np.abs(window("hann2", n) - sw.hann(n, sym=True) ** 2).max() < 1e-15
    assert np.abs(window("nuttall_c1", n) - _cosine_sum(NUTTALL_C1, n)).max() < 1e-15
    for name in WINDOWS:
        w = window(name, n)
        assert np.allclose(w, w[::-1], rtol=0, atol=1e-15) and w.max() <= 1.0 + 1e-8
    with pytest.raises(ValueError, match="window"):
        window("gauss", 10)
    with pytest.raises(ValueError, match="at least 2"):
        window("hann", 1)


def test_nuttall_c1_closed_form():
    """Nuttall's 4-term window with continuous first derivative: coefficients summing to 1 at the centre and
    to 0 at the ends (a_0 − a_1 + a_2 − a_3 = 0), so the periodic extension is continuous with its first
    derivative (a cosine sum's slope vanishes at the ends) but not its second (Σ (−1)^k k² a_k ≠ 0): side lobes
    fall as f⁻³, the highest −93.3 dB.  scipy's "nuttall" (minimum 4-term) is a different window: −98 dB,
    ends at 3.6e-4, side lobes falling as f⁻¹."""
    a = np.array(NUTTALL_C1)
    k = np.arange(4)
    assert a.sum() == pytest.approx(1.0, abs=1e-15)
    assert ((-1) ** k * a).sum() == pytest.approx(0.0, abs=1e-15)
    assert abs(((-1) ** k * k**2 * a).sum()) > 0.02
    n = 4001
    w = window("nuttall_c1", n)
    assert abs(w[0]) < 1e-15 and w[n // 2] == pytest.approx(1.0, abs=1e-15)
    # value and slope vanish at the ends, the curvature does not: w ∝ x² there (w[2]/w[1] → 4)
    assert w[2] / w[1] == pytest.approx(4.0, rel=1e-4) and w[-3] / w[-2] == pytest.approx(4.0, rel=1e-4)
    for name, peak_db, slope in (("nuttall_c1", -93.3, -3.0), ("nuttall", -98.2, -1.0)):
        d, E = sidelobe_envelope(name, n, pad=16, max_bins=2000)
        assert 20 * np.log10(E[np.searchsorted(d, 4.5)]) == pytest.approx(peak_db, abs=0.1), name
        i1, i2 = np.searchsorted(d, [100.0, 1000.0])
        assert np.log(E[i2] / E[i1]) / np.log(d[i2] / d[i1]) == pytest.approx(slope, abs=0.1), name
    assert sw.nuttall(n, sym=True)[0] == pytest.approx(3.628e-4, rel=1e-3)


def test_find_peaks_matches_greedy_brute_force():
    """On random spectra (no ties): the local maxima above the threshold, strongest first, each at least the
    separation from every stronger one kept, as an independent brute-force count does it."""
    rng = np.random.default_rng(3)
    for trial in range(20):
        f = np.arange(500) * 0.01
        A = rng.lognormal(sigma=2.0, size=f.size)
        sep, fmin, fmax = 0.01 * rng.integers(1, 30), 0.3, 4.5
        pk = find_peaks(f, A, min_rel=1e-2, max_peaks=25, min_separation_hz=sep, fmin=fmin, fmax=fmax)
        thr = 1e-2 * A[(f >= fmin) & (f <= fmax)].max()
        cand = [i for i in range(1, f.size - 1) if A[i] > A[i - 1] and A[i] > A[i + 1] and A[i] >= thr
                and fmin <= f[i] <= fmax]
        kept = []
        for i in sorted(cand, key=lambda i: -A[i]):
            if all(abs(f[i] - f[j]) >= sep for j in kept) and len(kept) < 25:
                kept.append(i)
        assert len(pk) == len(kept)
        for p, i in zip(pk, kept):                       # each refined within half a grid step of its sample
            assert abs(p.frequency_hz - f[i]) <= 0.5 * 0.01 + 1e-12


def test_fit_runs_blas_single_threaded(monkeypatch):
    """fit_lines runs its products with one BLAS thread (threadpoolctl) and restores the setting after."""
    before = [p["num_threads"] for p in threadpool_info() if p["user_api"] == "blas"]
    seen = []
    inner = spectra._fit_lines

    def spy(*a):
        seen.append([p["num_threads"] for p in threadpool_info() if p["user_api"] == "blas"])
        return inner(*a)

    monkeypatch.setattr(spectra, "_fit_lines", spy)
    fit_lines(T_, _sig([(0.3, 1.0, 0.0)]), [0.3])
    assert seen and all(n == 1 for n in seen[0])
    assert [p["num_threads"] for p in threadpool_info() if p["user_api"] == "blas"] == before
