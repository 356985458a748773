"""Spin harmonics: amplitudes of known trigonometric polynomials, including the Nyquist term."""

import numpy as np
import pytest

from eptest_drake.model.harmonics import harmonic_amplitudes, harmonic_coefficients, spin_angles


def test_amplitudes_of_a_known_series():
    phi = spin_angles(36)
    q = 0.7 + 2.0 * np.cos(phi) - 1.5 * np.sin(phi) + 0.25 * np.sin(3 * phi + 0.4) + 1e-3 * np.cos(8 * phi)
    A = harmonic_amplitudes(q, 9)
    expect = np.zeros(9)
    expect[[0, 1, 3, 8]] = [0.7, np.hypot(2.0, 1.5), 0.25, 1e-3]
    np.testing.assert_allclose(A, expect, atol=1e-14)
    C = harmonic_coefficients(q, 2)
    assert C[1] == pytest.approx(2.0 + 1.5j, abs=1e-14)  # C_h = a_h − i b_h


def test_nyquist_term_and_batch_axes():
    phi = spin_angles(16)
    q = np.stack([np.cos(8 * phi), -np.cos(8 * phi) * 3], axis=1)
    A = harmonic_amplitudes(q)
    assert A.shape == (9, 2)
    np.testing.assert_allclose(A[8], [1.0, 3.0], atol=1e-14)
    with pytest.raises(ValueError, match="n_harmonics"):
        harmonic_amplitudes(q, 12)
    with pytest.raises(ValueError, match="spin_angles"):
        spin_angles(1)
