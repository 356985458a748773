"""The budget's terms over the release distribution (the ``campaign`` section's draws), not at one release.

Structure used (the closed form of the release-tilt term guides it, :mod:`eptest_drake.model.earth_tilt`): a
simulated term depends on the release through the spin phase φ and the rate error's direction ψ only via the
vertical part of the rate error, |ω_⊥| sin(φ + ψ), to first harmonic, and is linear in |ω_⊥|; the release-tilt
part of Earth's gradient is also linear in the axial CM separation Δx.  So each term is

    η(φ_eff) = a0 + s (a1 cos φ_eff + b1 sin φ_eff),   φ_eff = φ + ψ − ψ_0,

with s = |ω_⊥|/|ω_⊥,0| (× Δx/Δx_0 for the tilt part), and a0, a1, b1 from three falls of the nominal release at
the phases φ_0, φ_0 + 120°, φ_0 + 240° (exact for a first harmonic).  Earth's gradient splits into its
phase-independent part ``earth_gradient`` (a0: the 2 f_s line's leakage and the nutation's) and the release-tilt
part ``earth_gradient_tilt`` (the first harmonic).  The distribution of every term is then evaluated on
``budget.release_draws`` draws of :func:`~eptest_drake.analysis.campaign.fall_draws` (the campaign's own
generator, draw i for i < N), without further falls.

Limits, stated: the surrogate carries the drawn CM offsets only through the tilt part's Δx, and the release
position not at all (both move the other terms by a few per cent of themselves; the capsule term by 6 % per µm of
A's z offset); tests compare it with full falls at other releases.

Source: the closed form's structure (module :mod:`eptest_drake.model.earth_tilt`); a first-harmonic fit from three
equally spaced samples (textbook discrete Fourier transform).
Tested in: tests/test_release_tilt.py::test_release_surrogate_against_a_full_fall_at_another_release,
tests/test_release_tilt.py::test_harmonic_fit_is_exact_for_a_first_harmonic
"""

from __future__ import annotations

import math

import numpy as np

from eptest_drake.model.constants import EARTH_GM, EARTH_RADIUS, STANDARD_GRAVITY
from eptest_drake.model.earth_tilt import (axial_separation, earth_tilt_eta, release_rate_error_C, spin_axis_tilt,
                                         tidal_k)
from eptest_drake.model.package import package_mass_properties

from .budget_terms import Z95
from .gradient_template import template_sigma

__all__ = ["PHASE_OFFSETS_DEG", "harmonic_fit", "release_draws", "term_over_releases", "nominal_direction_deg",
           "over_releases", "tilt_closed_form_over_releases", "distribution_summary", "SIMULATED",
           "tilt_requirement", "template_residual"]

#: The phases (relative to the configured one) of the three falls per term [deg].
PHASE_OFFSETS_DEG = (0.0, 120.0, 240.0)


def harmonic_fit(values) -> tuple:
    """(a0, a1, b1) of v(φ) = a0 + a1 cos φ + b1 sin φ from its values at φ = 0°, 120°, 240° (relative phases).

    Source: textbook (the three-point discrete Fourier transform).
    Tested in: tests/test_release_tilt.py::test_harmonic_fit_is_exact_for_a_first_harmonic
    """
    v = np.asarray(values, float)
    ph = np.radians(PHASE_OFFSETS_DEG)
    return float(v.mean()), float(2.0 / 3.0 * np.sum(v * np.cos(ph))), float(2.0 / 3.0 * np.sum(v * np.sin(ph)))


def nominal_direction_deg(cfg) -> float:
    """ψ_0 [deg]: the direction of the configured rate error in the Cy–Cz plane (from Cy towards Cz; 0 if zero)."""
    _, wy, wz = cfg.release.rate_error_rad_s
    return math.degrees(math.atan2(wz, wy)) if (wy or wz) else 0.0


def release_draws(cfg, n: int) -> dict:
    """The first ``n`` campaign draws as arrays: ``rate_error_rad_s`` (n,) magnitudes, ``direction_deg`` (n,),
    ``phase_deg`` (n,), ``p_A_C``/``p_B_C`` (n, 3) [m] the CM offsets (configured + drawn), ``rate_error_C``
    (n, 3) [rad/s]."""
    # Deferred: the campaign module imports the sweeps, whose measures import the budget that imports this module
    from .campaign import fall_draws

    d = [fall_draws(cfg, i) for i in range(int(n))]
    mag = np.radians([x["rate_error_deg_s"] for x in d])
    psi = np.array([x["rate_error_direction_deg"] for x in d])
    pA = np.asarray(cfg.detector.A.p_BoBcm_B_m, float) + np.array([x["cm_offset_A_m"] for x in d])
    pB = np.asarray(cfg.detector.B.p_BoBcm_B_m, float) + np.array([x["cm_offset_B_m"] for x in d])
    return {"rate_error_rad_s": mag, "direction_deg": psi, "phase_deg": np.array([x["spin_phase_deg"] for x in d]),
            "p_A_C": pA, "p_B_C": pB, "rate_error_C": release_rate_error_C(mag, psi)}


def term_over_releases(cfg, coeffs: tuple, draws: dict, *, tilt: bool = False) -> np.ndarray:
    """The term (n,) at each draw from its harmonic coefficients ``coeffs`` (a0, a1, b1) (module docstring);
    ``tilt``: scale the harmonic part by Δx/Δx_0 too (the release-tilt part of Earth's gradient)."""
    a0, a1, b1 = coeffs
    w0 = float(np.hypot(*cfg.release.rate_error_rad_s[1:]))
    s = draws["rate_error_rad_s"] / w0 if w0 > 0 else np.zeros_like(draws["rate_error_rad_s"])
    if tilt:
        dx0 = float(axial_separation(cfg))
        dx = axial_separation(cfg, draws["p_A_C"], draws["p_B_C"], draws["rate_error_C"])
        s = s * (dx / dx0 if dx0 != 0 else 0.0)
    ph = np.radians(draws["phase_deg"] + draws["direction_deg"] - nominal_direction_deg(cfg)
                    - float(cfg.release.spin_phase_deg))
    return a0 + s * (a1 * np.cos(ph) + b1 * np.sin(ph))


def tilt_closed_form_over_releases(cfg, draws: dict) -> np.ndarray:
    """η_tilt (n,) of :func:`~eptest_drake.model.earth_tilt.earth_tilt_eta` at every draw (the closed form on the
    same draws, to compare the surrogate's distribution with)."""
    return earth_tilt_eta(cfg, rate_error_C=draws["rate_error_C"], phase_deg=draws["phase_deg"],
                          p_A_C=draws["p_A_C"], p_B_C=draws["p_B_C"])


def distribution_summary(values: np.ndarray) -> dict:
    """``eta_95_over_releases`` (95 % quantile of |η|), ``eta_max_over_releases``, ``spread_over_releases``
    (standard deviation), ``n_releases``."""
    v = np.abs(np.asarray(values, float))
    return {"eta_95_over_releases": float(np.quantile(v, 0.95)), "eta_max_over_releases": float(v.max()),
            "spread_over_releases": float(np.std(values)), "n_releases": int(v.size)}


#: The simulated terms whose three-phase falls give their release dependence: key → the estimate's name in
#: :func:`~eptest_drake.analysis.budget._estimates`.
SIMULATED = {"capsule_diagram": "capsule", "dynamics": "dynamics", "earth_gradient": "earth"}


def over_releases(cfg, terms: list, E_ph: list, gl: float, mismatch_values=None) -> dict:
    """Every budget term over the release distribution (module docstring), in place: each term gains
    ``nominal_release_eta`` and :func:`distribution_summary`'s keys, and its ``sigma_eta`` becomes at least its
    spread over the releases; Earth's term becomes its phase-independent part and ``earth_gradient_tilt`` its
    release-tilt part.  ``E_ph``: the budget's estimates at the phases :data:`PHASE_OFFSETS_DEG`; ``gl`` the
    local gravity [m/s²]; ``mismatch_values``: the ``common_mode`` term's |η| (n,) at its own draws of the
    mismatch distributions (independent of the releases; :mod:`.common_mode`).  Returns ``{"summary",
    "tilt_closed_form", "draws", "values"}`` (``values``: key → (n,) the term at each draw).

    Tested in: tests/test_release_tilt.py::test_release_surrogate_against_a_full_fall_at_another_release
    """
    n = int(cfg.budget.release_draws)
    draws = release_draws(cfg, n)
    t = {x["key"]: x for x in terms}
    values = {}
    for key, name in SIMULATED.items():
        coeffs = harmonic_fit([e[name].eta for e in E_ph])
        if key == "earth_gradient":
            a0, a1, b1 = coeffs
            values[key] = term_over_releases(cfg, (a0, 0.0, 0.0), draws)
            raw = term_over_releases(cfg, (0.0, a1, b1), draws, tilt=True)
            values["earth_gradient_tilt"] = raw
            if cfg.estimator.gradient_template:      # the estimator subtracts it: only its residual is carried
                values["earth_gradient_tilt"] = Z95 * template_residual(cfg, raw, draws)
                t["earth_gradient_tilt"]["without_template"] = distribution_summary(raw)
            _set(t[key], a0, gl)
            _set(t["earth_gradient_tilt"], a1, gl, like=t[key])
            t["earth_gradient_tilt"]["harmonic_eta"] = {"a1_cos": a1, "b1_sin": b1}
            t[key]["harmonic_eta"] = {"a0": a0}
        else:
            values[key] = term_over_releases(cfg, coeffs, draws)
            t[key]["harmonic_eta"] = dict(zip(("a0", "a1_cos", "b1_sin"), coeffs))
    for key in ("capsule_engine", "noise"):          # not release-dependent in this model (stated)
        values[key] = np.full(n, t[key]["eta_equiv"])
    if "common_mode" in t:                           # over the mismatch draws, not the releases
        values["common_mode"] = np.asarray(mismatch_values, float).reshape(n)
    for key, x in t.items():
        x["sigma_eta_fit_and_numerical"] = x["sigma_eta"]
        x["nominal_release_eta"] = x["eta_equiv"]
        x.update(distribution_summary(values[key]))
        x["n_falls"] = 3 * len(PHASE_OFFSETS_DEG) if key in SIMULATED or key == "earth_gradient_tilt" else 0
        x["sigma_eta"] = max(x["sigma_eta"], x["spread_over_releases"])
        s = x["sigma_eta"]
        x["upper_95_eta"] = abs(x["eta_equiv"]) + Z95 * s
        x["resolved"] = bool(abs(x["eta_equiv"]) >= 3.0 * s) if s > 0 else True
        x["release_model"] = ("first harmonic in the spin phase and the rate-error direction, linear in the rate "
                              "error" + (" and in the axial CM separation" if key == "earth_gradient_tilt" else "")
                              if x["n_falls"] else "not release-dependent in this model")
    if "common_mode" in t:
        t["common_mode"]["release_model"] = ("not release-dependent; its distribution is over the common_mode."
                                             "mismatch draws (|eta|, a magnitude: the drag's phase is unknown)")
    if cfg.estimator.gradient_template:
        t["earth_gradient_tilt"]["release_model"] += ("; over the releases: the 95 % bound of what the estimator's "
                                                      "gradient template leaves (estimator.gradient_template)")
    cf = tilt_closed_form_over_releases(cfg, draws)
    w_C = np.asarray(cfg.release.rate_error_rad_s, float)
    phi = math.radians(float(cfg.release.spin_phase_deg))
    w_v = float(w_C[1] * math.sin(phi) + w_C[2] * math.cos(phi))
    theta = float(spin_axis_tilt(cfg))
    note = ("the nominal release's rate error is horizontal (its vertical part is 0), so the spin axis is not "
            "tilted (theta_v = 0) and the release-tilt term vanishes there; over the releases it does not"
            if abs(w_v) < 1e-15 * max(float(np.linalg.norm(w_C)), 1e-300) or w_v == 0 else
            f"the nominal release tilts the spin axis by {theta:.3g} rad")
    tilt_cf = {"nominal_eta": float(earth_tilt_eta(cfg)), "theta_v_rad": theta, "rate_error_vertical_rad_s": w_v,
               "axial_separation_m": float(axial_separation(cfg)), **distribution_summary(cf),
               "formula": "eta = -3 k dx sin(theta_v) / g, k = GM/r^3, tan(theta_v) = L_z / |L_xy|", "note": note}
    summary = {"n_releases": n, "n_falls": 3 * len(PHASE_OFFSETS_DEG), "phases_offset_deg": list(PHASE_OFFSETS_DEG),
               "source": "the campaign section's distributions, draws 0..n-1 of its generator"}
    return {"summary": summary, "tilt_closed_form": tilt_cf, "draws": draws, "values": values}


def _set(term: dict, eta: float, gl: float, like: dict = None) -> None:
    """Set a term's value (and its accelerations) to ``eta``, copying the σ parts of ``like`` when given."""
    if like is not None:
        for k in ("sigma_eta", "fit_sigma_eta", "numerical_error_eta"):
            term[k] = like[k]
    s = term["sigma_eta"]
    term.update({"eta_equiv": float(eta), "accel_m_s2": float(eta) * gl, "accel_g": float(eta) * gl / STANDARD_GRAVITY,
                 "resolved": bool(abs(eta) >= 3.0 * s) if s > 0 else True, "upper_95_eta": abs(eta) + Z95 * s})


def tilt_requirement(cfg) -> dict:
    """The joint requirement of the release-tilt term for its allocation A = ``budget.tilt_allocation_eta``:
    3 k Δx sin θ_v / g ≤ A, i.e. ``max_dx_sin_theta_m`` = A g/(3k) on the product, or with sin θ_v ≈ I_t ω_⊥,v /
    (I_x ω_s) ``max_dx_times_vertical_rate_m_rad_s`` = A g I_x ω_s/(3 k I_t) on Δx × the vertical rate error;
    beside it the one-at-a-time limits: ``max_axial_separation_m`` at the nominal rate error's magnitude, all of
    it vertical, and ``max_vertical_rate_error_rad_s`` at the nominal Δx (null when that Δx is zero).  I_x, I_t:
    the package's Cx moment and mean transverse moment about its CM [kg m²]; k = GM/r³, g = GM/r².

    Source: closed form (:mod:`eptest_drake.model.earth_tilt`).
    Tested in: tests/test_release_tilt.py::test_tilt_requirement_inverts_the_closed_form
    """
    A = float(cfg.budget.tilt_allocation_eta)
    h = float(cfg.simulation.altitude_m)
    k, g = tidal_k(h), EARTH_GM / (EARTH_RADIUS + h) ** 2
    pk = package_mass_properties(cfg.detector)
    ws = 2.0 * math.pi * float(cfg.release.spin_rate_hz)
    prod = A * g / (3.0 * k)
    w0 = float(np.hypot(*cfg.release.rate_error_rad_s[1:]))
    sin0 = math.sin(math.atan(pk.I_t * w0 / (pk.I_x * ws)))
    dx0 = abs(float(axial_separation(cfg)))
    s = prod / dx0 if dx0 > 0 else None
    return {"allocation_eta": A, "max_dx_sin_theta_m": prod,
            "max_dx_times_vertical_rate_m_rad_s": prod * pk.I_x * ws / pk.I_t,
            "max_axial_separation_m": prod / sin0 if sin0 > 0 else None,
            "max_vertical_rate_error_rad_s": (math.tan(math.asin(s)) * pk.I_x * ws / pk.I_t
                                              if s is not None and s < 1 else None),
            "nominal_axial_separation_m": dx0, "nominal_rate_error_rad_s": w0}


def template_residual(cfg, eta_tilt: np.ndarray, draws: dict) -> np.ndarray:
    """σ_res (n,) of the gradient template at each draw (:mod:`~eptest_drake.analysis.gradient_template`):
    (ε η)² + (3k/g)² [(sin θ_v σ_Δx)² + (Δx cos θ_v σ_θ)²] with θ_v and Δx of the draw, ε, σ_Δx from the
    ``estimator`` section and σ_θ from ``campaign.attitude`` (tilt, and the phase error's share θ_v δφ).

    Tested in: tests/test_release_tilt.py::test_gradient_template_removes_the_tilt_from_two_releases
    """
    theta = spin_axis_tilt(cfg, draws["rate_error_C"], draws["phase_deg"])
    dx = axial_separation(cfg, draws["p_A_C"], draws["p_B_C"], draws["rate_error_C"])
    return template_sigma(cfg, eta_tilt, theta, dx)

