"""Fixed-step explicit integrators on an undamped mode: the stability polynomial R(z) of each of Drake's
explicit schemes, one step multiplying a mode y' = λ y by R(hλ), and the growth it gives over a fall.
"""

from __future__ import annotations

import math

import numpy as np

__all__ = ["STABILITY_POLYNOMIALS", "step_growth"]

#: Stability polynomials R(z) (coefficients of z^0, z^1, ...) of Drake's explicit schemes on y' = λ y: one step
#: multiplies a mode by R(hλ).  Schemes not listed (implicit, semi-explicit Euler) add no growth to an undamped
#: oscillator at a step that resolves it (semi-explicit Euler is symplectic: |R| = 1 for h ω < 2).
#: Source: the s-stage order-s Taylor polynomials for s ≤ 3 (explicit Euler, Heun/midpoint, Kutta's third-order
#: method; Bogacki–Shampine's third-order solution uses the same three-stage polynomial); Dormand–Prince 5(4):
#: the order-5 Taylor polynomial plus z^6/600 (Hairer, Nørsett & Wanner, Solving Ordinary Differential
#: Equations I, chapter II.4).
#: Tested in: tests/test_bad_input.py::test_stability_polynomials_match_drakes_integrators
STABILITY_POLYNOMIALS = {
    "explicit_euler": (1.0, 1.0),
    "runge_kutta2": (1.0, 1.0, 1 / 2),
    "runge_kutta3": (1.0, 1.0, 1 / 2, 1 / 6),
    "bogacki_shampine3": (1.0, 1.0, 1 / 2, 1 / 6),
    "runge_kutta5": (1.0, 1.0, 1 / 2, 1 / 6, 1 / 24, 1 / 120, 1 / 600),
}


def step_growth(scheme: str, h: float, f_elastic, duration_s: float) -> float:
    """Factor by which the fixed-step ``scheme`` amplifies the fastest-growing undamped elastic mode over
    ``duration_s``: max over the modes of |R(i h ω)|^(T/h) (1 for the schemes without a polynomial)."""
    coeffs = STABILITY_POLYNOMIALS.get(scheme)
    if coeffs is None:
        return 1.0
    z = 1j * h * 2 * math.pi * np.asarray(f_elastic, float)
    R = np.abs(np.polynomial.polynomial.polyval(z, coeffs))
    log_growth = float(np.max(np.log(R))) * duration_s / h
    return math.exp(min(log_growth, 700.0))
