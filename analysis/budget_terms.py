"""The error budget's building blocks: closed forms (leakage of a line into a lock-in, the noise of a line fit,
Earth's gradient bound, local gravity), the gravity engine's differential P1 of the pair with its truncation
error, and the budget's term records (value, uncertainty, 95 % upper bound).  The budget itself is
:mod:`eptest_drake.analysis.budget`.
"""


import dataclasses

import numpy as np

from eptest_drake.capsule import capsule_lumps
from eptest_drake.config import pair_proof_masses
from eptest_drake.model.constants import EARTH_GM, EARTH_RADIUS, STANDARD_GRAVITY
from eptest_drake.engines.gravity import capsule_field, differential_P1, proof_mass_gravity
from eptest_drake.systems.ep_violation import local_gravity

from .campaign_stats import Z95
from .spectra import window

__all__ = ["leakage_factor", "noise_sigma_amplitude", "earth_gradient_estimate", "g_local", "pair_differential",
           "make_term", "TERM_KEYS", "Z95"]

#: The budget's terms, in their JSON order (``terms[i].key``).
TERM_KEYS = ("capsule_engine", "capsule_diagram", "dynamics", "earth_gradient", "earth_gradient_tilt", "noise",
             "common_mode")


def g_local(altitude_m: float) -> float:
    """Earth's gravity GM/(R+h)² at the release altitude ``altitude_m`` [m], in m/s² (the EpViolation system's
    own value).

    Source: textbook closed form (Newton's law of gravitation).
    Tested in: tests/test_budget.py::test_earth_gradient_numbers
    """

    return local_gravity(altitude_m)


def leakage_factor(delta_f_hz, T_s: float, win: str = "hann", n: int = 4096) -> np.ndarray:
    """Fraction of a line's amplitude that a lock-in at f with window ``win`` over ``T_s`` picks up from a line
    at f + Δf: |Σ w_k e^{i 2π Δf t_k}| / Σ w_k (1 at Δf = 0), with n samples of the window over [0, T_s].
    ``delta_f_hz`` [Hz]: scalar or (m,); returns the same shape [1].

    Source: textbook closed form (spectral leakage of a window; continuous limits |sinc(ΔfT)| for the
    rectangular window, |sinc(d)|/|1 − d²| for Hann).
    Tested in: tests/test_budget.py::test_leakage_factor_closed_forms
    """

    w = window(win, n)
    t = np.linspace(0.0, T_s, n)
    d = np.atleast_1d(np.asarray(delta_f_hz, dtype=float))
    val = np.abs(np.exp(2j * np.pi * d[:, None] * t[None, :]) @ w) / w.sum()
    return val if np.ndim(delta_f_hz) else float(val[0])


def noise_sigma_amplitude(asd: float, sample_rate_hz: float, T_s: float, win: str = "hann2") -> float:
    """Standard error of one quadrature amplitude of a windowed least-squares sinusoid fit to white noise of
    one-sided ASD ``asd`` [unit/√Hz] sampled at ``sample_rate_hz`` [Hz] over ``T_s`` [s]: sqrt(S fs Σw²)/Σw
    [unit], S = asd² the one-sided PSD, w the window's n = T_s fs + 1 weights.

    Source: textbook closed form (covariance of weighted least squares in white noise).
    Tested in: tests/test_budget.py::test_noise_sigma_matches_monte_carlo
    """

    n = int(round(T_s * sample_rate_hz)) + 1
    w = window(win, n)
    return float(np.sqrt(asd**2 * sample_rate_hz * np.sum(w**2)) / np.sum(w))


def earth_gradient_estimate(cfg, package_I_x: float, package_I_t: float) -> dict:
    """Upper bound of the Earth-gradient content at f_s, 3 (GM/r³)|Δp_AB| sin θ [m/s²], with Δp_AB the CM
    separation of A and B and tan θ = I_t |ω_⊥| / (I_x ω_s) the nutation half-angle of the spin axis; also the
    2 f_s line's acceleration 1.5 (GM/r³)|Δp_⊥| (Δp_⊥: the part of Δp_AB across the spin axis).
    ``package_I_x``, ``package_I_t`` [kg m²]: the package moments about its CM; Δp_AB from the configured CM
    offsets in C [m]; ω_⊥ from ``release.rate_error_rad_s``.  Returns the numbers in SI (``theta`` in rad).

    Source: textbook closed form (the tidal tensor (GM/r³)(3 ẑẑᵀ − 1) of a point mass; the nutation
    half-angle of a torque-free axisymmetric body).
    Tested in: tests/test_budget.py::test_earth_gradient_numbers,
    tests/test_budget.py::test_earth_gradient_response_at_2fs_matches_closed_form (the 2 f_s line from two falls)
    and tests/test_budget.py::test_budget_short_fall_is_consistent (the fitted Earth term stays below the bound).
    """
    r = EARTH_RADIUS + cfg.simulation.altitude_m
    gm_r3 = EARTH_GM / r**3
    dp = np.asarray(cfg.detector.A.p_BoBcm_B_m) - np.asarray(cfg.detector.B.p_BoBcm_B_m)
    ws = 2 * np.pi * cfg.release.spin_rate_hz
    w_perp = float(np.hypot(cfg.release.rate_error_rad_s[1], cfg.release.rate_error_rad_s[2]))
    theta = float(np.arctan2(package_I_t * w_perp, package_I_x * ws))
    bound = 3.0 * gm_r3 * float(np.linalg.norm(dp)) * np.sin(theta)
    return {"gradient_1_per_s2": gm_r3, "cm_separation_m": float(np.linalg.norm(dp)), "nutation_angle_rad": theta,
            "accel_m_s2": bound, "accel_2fs_m_s2": 1.5 * gm_r3 * float(np.hypot(dp[1], dp[2]))}


def make_term(key: str, name: str, eta: float, gl: float, source: str, *, fit_sigma=None, numerical=None,
              sigma=None) -> dict:
    """One budget term: its ``key`` (:data:`TERM_KEYS`), ``term`` (description), ``eta_equiv`` η̂ [1] (and the
    acceleration a = η̂ g_local in m/s² and g), ``sigma_eta`` σ = hypot(fit σ, numerical error) unless ``sigma``
    is given, its parts ``fit_sigma_eta`` and ``numerical_error_eta``, ``resolved`` (|η̂| ≥ 3σ) and
    ``upper_95_eta`` = |η̂| + 1.96 σ (the 95 % upper bound of |η|, the term's value when it is not resolved).

    Source: textbook (a Gaussian estimate x̂ ± σ bounds |x| by |x̂| + 1.96 σ at 95 %; independent errors add in
    quadrature).
    Tested in: tests/test_budget.py::test_budget_short_fall_is_consistent
    """
    parts = [v for v in (fit_sigma, numerical) if v is not None]
    s = float(sigma) if sigma is not None else float(np.hypot(*parts)) if len(parts) == 2 else \
        float(parts[0]) if parts else 0.0
    eta = float(eta)
    return {"key": key, "term": name, "accel_m_s2": eta * gl, "accel_g": eta * gl / STANDARD_GRAVITY,
            "eta_equiv": eta, "sigma_eta": s, "fit_sigma_eta": None if fit_sigma is None else float(fit_sigma),
            "numerical_error_eta": None if numerical is None else float(numerical),
            "resolved": bool(abs(eta) >= 3.0 * s) if s > 0 else True, "upper_95_eta": abs(eta) + Z95 * s,
            "source": source}


def pair_differential(cfg, max_order=None) -> dict:
    """The gravity engine's differential A − B P1 of the configured pair, as the gravity command reports it
    (``{"differential_P1_accel_g"}`` in g; :func:`eptest_drake.engines.gravity.differential_P1`), to ``max_order``
    (default ``gravity.max_order``).

    Tested in: tests/test_budget.py::test_budget_short_fall_is_consistent
    """
    g = cfg.gravity if max_order is None else dataclasses.replace(cfg.gravity, max_order=int(max_order))
    lumps = capsule_lumps(g.capsule)
    T = capsule_field(g, lumps)
    pair = pair_proof_masses(cfg.detector)
    a = proof_mass_gravity(g, pair["A"], "detector.A.shape", lumps, T)
    b = proof_mass_gravity(g, pair["B"], "detector.B.shape", lumps, T)
    return {"differential_P1_accel_g": differential_P1(a, b)[0]}
