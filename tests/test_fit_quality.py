"""χ² of a line fit's residual against the noise model: noise alone gives χ²/dof ≈ 1 (within the χ²
distribution's own spread), a line left out of the fit gives χ²/dof ≫ 1 and a vanishing p-value."""

import numpy as np
import pytest

from eptest_drake.analysis.fit_quality import chi_square, readout_psd
from eptest_drake.analysis.spectra import fit_lines
from eptest_drake.systems.capacitive_sensor import readout_noise

FS, N, W = 100.0, 4000, 1e-11


def _record(corner, seed=3):
    t = np.arange(N) / FS
    noise = readout_noise(N, FS, W, corner, seed)
    return t, noise[:, 0] - noise[:, 1]


@pytest.mark.parametrize("corner", [0.0, 0.05])
def test_chi_square_of_white_and_flicker_noise_is_its_dof(corner):
    t, n = _record(corner)
    y = n + 3e-9 * np.cos(2 * np.pi * 1.3 * t + 0.4) + 1e-9 * np.sin(2 * np.pi * 7.1 * t)
    fit = fit_lines(t, y, [1.3, 7.1], poly=1, win="rect")
    q = chi_square(fit.residual, FS, fit.coef.size, lambda f: readout_psd(f, W, corner))
    assert q["dof"] == 2 * (N // 2 - 1) - fit.coef.size
    # χ²_dof has mean dof and standard deviation √(2 dof): within 4 of those
    assert abs(q["chi2"] - q["dof"]) < 4 * np.sqrt(2 * q["dof"])
    assert 1e-4 < q["p_value"] < 1 - 1e-4


def test_a_line_left_out_of_the_fit_shows_in_chi_square():
    t, n = _record(0.0)
    y = n + 3e-9 * np.cos(2 * np.pi * 1.3 * t) + 2e-10 * np.cos(2 * np.pi * 4.2 * t)
    fit = fit_lines(t, y, [1.3], poly=0, win="rect")
    q = chi_square(fit.residual, FS, fit.coef.size, lambda f: readout_psd(f, W))
    assert q["chi2_reduced"] > 2 and q["p_value"] < 1e-12


def test_readout_psd_is_the_sum_of_the_channels():
    assert readout_psd(2.0, 3.0, 4.0, channels=2) == pytest.approx(2 * 9 * 3)
