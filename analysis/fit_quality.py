"""How well the line fit explains a record: χ² of its residual against the readout-noise model, and the
residual's spectrum.

The residual r (n,) of the least-squares line fit (lines, polynomial, templates: p parameters) is compared with
the noise model's one-sided PSD S(f) [m²/Hz] bin by bin: with the periodogram P_k = 2 |R_k|² / (fs n) of r
(rectangular window, R the DFT) at the bins 0 < f_k < fs/2, each 2 P_k / S(f_k) of Gaussian noise is χ² with
2 degrees of freedom, so χ² = Σ 2 P_k / S(f_k) has 2K − p degrees of freedom for K bins.  χ²/dof ≈ 1 says the
residual is the noise; ≫ 1, a line or a trend the model misses (or noise above the model).  With no noise model
(a noise-free simulation) there is no χ², only the residual's RMS and spectrum.
"""

from __future__ import annotations

import numpy as np
from scipy import stats

__all__ = ["chi_square", "readout_psd"]


def readout_psd(f_hz, white_m_per_rthz: float, corner_hz: float = 0.0, channels: int = 2) -> np.ndarray:
    """One-sided PSD [m²/Hz] at ``f_hz`` of the difference of ``channels`` independent readouts, each of white
    level w [m/√Hz] with 1/f corner f_c [Hz]: channels · w² (1 + f_c/f).

    Source: the readout model of eptest_drake.systems.capacitive_sensor.readout_noise (per channel w² (1 + f_c/f));
    independent channels' PSDs add.
    Tested in: tests/test_fit_quality.py::test_chi_square_of_white_and_flicker_noise_is_its_dof
    """
    f = np.asarray(f_hz, float)
    return channels * white_m_per_rthz ** 2 * (1.0 + corner_hz / f)


def chi_square(residual, fs_hz: float, n_parameters: int, psd) -> dict:
    """χ² of ``residual`` (n,) [m] sampled at ``fs_hz`` against the one-sided noise PSD ``psd`` (a callable of
    f [Hz] giving m²/Hz) after a fit of ``n_parameters``: ``{"chi2", "dof", "chi2_reduced", "p_value"}``
    (``p_value``: the probability of a χ² at least this large if the residual were the modelled noise).

    Source: the periodogram of Gaussian noise, 2 P_k / S(f_k) ~ χ²₂ at each bin 0 < f_k < fs/2 (Percival and
    Walden, Spectral Analysis for Physical Applications, 1993, ch. 6); p parameters fitted remove p dof.
    Tested in: tests/test_fit_quality.py::test_chi_square_of_white_and_flicker_noise_is_its_dof
    """
    r = np.asarray(residual, float)
    n = r.size
    R = np.fft.rfft(r)
    f = np.fft.rfftfreq(n, 1.0 / fs_hz)
    k = (f > 0) & (f < fs_hz / 2)
    P = 2.0 * np.abs(R[k]) ** 2 / (fs_hz * n)
    chi2 = float(np.sum(2.0 * P / psd(f[k])))
    dof = int(2 * k.sum() - n_parameters)
    return {"chi2": chi2, "dof": dof, "chi2_reduced": chi2 / dof, "p_value": float(stats.chi2.sf(chi2, dof))}
