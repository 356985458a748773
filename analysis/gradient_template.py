"""The release-tilt gradient template of the EP estimator: what a real analysis does with a modelled systematic.

Each fall's η̂ carries Earth's gradient on the axial CM separation Δx once the release tilts the spin axis,
η_tilt = −3 k Δx sin θ_v / g (:mod:`eptest_drake.model.earth_tilt`), with exactly the EP signal's shape, so no fit
can tell it from η.  What is known predicts it: θ_v from the fall's estimated attitude (the mean direction of the
spin axis Cx in W over the record, from the attitude known to ``campaign.attitude``'s errors) and Δx from the
construction, known to ``estimator.cm_separation_knowledge_m`` (one draw per fall of that error, from the fall's
own generator).  The estimate with the template is η̂ − η_tilt,predicted; what is left is carried as a systematic
with its predicted residual

    σ_res² = (ε η_pred)² + (3k/g)² [(sin θ_v σ_Δx)² + (Δx cos θ_v σ_θ)²]

(ε = ``estimator.template_model_error_rel``, σ_θ the attitude's tilt error plus the phase error's share).

Source: the closed form (:mod:`eptest_drake.model.earth_tilt`); first-order error propagation (textbook).
Tested in: tests/test_release_tilt.py::test_gradient_template_removes_the_tilt_from_two_releases
"""

from __future__ import annotations

import math

import numpy as np

from eptest_drake.model.constants import EARTH_GM, EARTH_RADIUS
from eptest_drake.model.earth_tilt import axial_separation, tidal_k

from .attitude_knowledge import estimated_attitude

__all__ = ["tilt_from_attitude", "gradient_template"]


def tilt_from_attitude(R_WC) -> float:
    """θ_v [rad]: the elevation above the horizontal (Wz up) of the spin axis Cx averaged over the record's
    attitudes ``R_WC`` (n, 3, 3) (the nutation averages out over whole nutation periods)."""
    x = np.asarray(R_WC, float)[:, :, 0].mean(axis=0)
    return float(math.asin(max(-1.0, min(1.0, x[2] / np.linalg.norm(x)))))


def gradient_template(cfg, rec, seed: int) -> dict:
    """The template of the fall ``rec`` (a :class:`~eptest_drake.analysis.fall.FallRecord` made with ``cfg``):
    ``{"template_eta": η_pred, "template_sigma_eta": σ_res, "template_theta_v_rad", "template_dx_m"}``; η_pred is 0
    (and σ_res too) when ``estimator.gradient_template`` is false."""
    est = cfg.estimator
    if not est.gradient_template:
        return {"template_eta": 0.0, "template_sigma_eta": 0.0, "template_theta_v_rad": None, "template_dx_m": None}
    att = cfg.campaign.attitude
    R_hat = estimated_attitude(rec.R_WC, rec.t, att.spin_phase_error_deg, att.tilt_deg, att.rate_error_rad_s)
    theta = tilt_from_attitude(R_hat)
    rng = np.random.default_rng(np.random.SeedSequence([int(seed), 7]))
    dx = float(axial_separation(cfg)) + float(est.cm_separation_knowledge_m) * float(rng.standard_normal())
    eta = -_gradient_per_tilt(cfg) * dx * math.sin(theta)
    sig = float(template_sigma(cfg, eta, theta, dx))
    return {"template_eta": eta, "template_sigma_eta": sig, "template_theta_v_rad": theta, "template_dx_m": dx}


def _gradient_per_tilt(cfg) -> float:
    """3k/g [1/m]: η per metre of axial CM separation per radian of tilt (small tilt), at the fall's altitude."""
    h = float(cfg.simulation.altitude_m)
    return 3.0 * tidal_k(h) / (EARTH_GM / (EARTH_RADIUS + h) ** 2)


def template_sigma(cfg, eta, theta, dx):
    """σ_res of the template (shape of the broadcast inputs): √[(ε η)² + (3k/g)² ((sin θ_v σ_Δx)² + (Δx cos θ_v
    σ_θ)²)] for the template's η ``eta``, the spin axis's tilt θ_v ``theta`` [rad] and the axial CM separation Δx
    ``dx`` [m]; ε and σ_Δx from the ``estimator`` section, σ_θ from ``campaign.attitude``: the attitude's tilt
    error and the phase error's share of θ_v (a phase error δφ turns the tilt by ≈ θ δφ).

    Source: first-order error propagation through η = −(3k/g) Δx sin θ_v (module docstring).
    Tested in: tests/test_release_tilt.py::test_gradient_template_removes_the_tilt_from_two_releases
    """
    est, att = cfg.estimator, cfg.campaign.attitude
    eta, theta, dx = (np.asarray(x, dtype=float) for x in (eta, theta, dx))
    s_theta = np.hypot(math.radians(att.tilt_deg), np.abs(theta) * math.radians(att.spin_phase_error_deg))
    return np.sqrt((est.template_model_error_rel * eta) ** 2 + _gradient_per_tilt(cfg) ** 2 * (
        (np.sin(theta) * est.cm_separation_knowledge_m) ** 2 + (dx * np.cos(theta) * s_theta) ** 2))
