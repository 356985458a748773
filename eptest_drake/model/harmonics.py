"""Spin harmonics P0, P1, P2 … of quantities sampled over one turn of the spin angle φ.

A body-frame quantity q(φ) sampled at φ_j = 2π j / N (j = 0 … N−1) is written
q(φ) = c_0 + Σ_h [a_h cos hφ + b_h sin hφ]; the amplitude of harmonic P_h is |c_0| for h = 0 and
sqrt(a_h² + b_h²) for h ≥ 1 (computed with a real FFT: 2|Q_h|/N; exact for band-limited q with h < N/2).
The paper's "Minimizing the higher-order effects" calls the harmonic at the spin frequency P1 (period one); it is
the one that competes with the Equivalence Principle signal.
"""

import numpy as np

__all__ = ["spin_angles", "harmonic_amplitudes", "harmonic_coefficients"]


def spin_angles(n: int) -> np.ndarray:
    """N equally spaced spin angles φ_j = 2π j / N over one turn [rad], shape (n,)."""
    if n < 2:
        raise ValueError(f"spin_angles: need at least 2 samples, got {n}")
    return 2.0 * np.pi * np.arange(n) / n


def harmonic_coefficients(samples, n_harmonics: int | None = None) -> np.ndarray:
    """Complex Fourier coefficients along axis 0: C_h such that q(φ) = Re Σ_h C_h e^{i h φ}.

    ``samples``: (N, ...) values at :func:`spin_angles`; returns (n_harmonics, ...) with C_0 the mean
    and C_h = a_h − i b_h for h ≥ 1 (C_h = 2 Q_h / N with Q = :func:`numpy.fft.rfft`, the Nyquist term not doubled).

    Source: textbook discrete Fourier series.  Tested in: tests/test_harmonics.py::test_amplitudes_of_a_known_series,
    tests/test_harmonics.py::test_nyquist_term_and_batch_axes.
    """
    q = np.asarray(samples, dtype=float)
    N = q.shape[0]
    Q = np.fft.rfft(q, axis=0) / N
    Q[1:] *= 2.0
    if N % 2 == 0:
        Q[-1] /= 2.0  # Nyquist term is not doubled
    if n_harmonics is not None:
        if n_harmonics > Q.shape[0]:
            raise ValueError(f"n_harmonics: at most {Q.shape[0]} for {N} samples, got {n_harmonics}")
        Q = Q[:n_harmonics]
    return Q


def harmonic_amplitudes(samples, n_harmonics: int | None = None) -> np.ndarray:
    """Amplitudes |C_h| of P0, P1, … along axis 0 (same units as the samples), shape (n_harmonics, ...).

    Tested in: tests/test_harmonics.py::test_amplitudes_of_a_known_series.
    """
    return np.abs(harmonic_coefficients(samples, n_harmonics))
