"""The EP template from an estimated attitude (``campaign.attitude``, ``docs/noise.md``): the template of
:func:`~eptest_drake.analysis.ep_estimate.ep_template` is the EP acceleration seen in C through the case's
attitude R_WC(t); built from an attitude known only to a spin-phase error, a rate-knowledge error and a tilt of
the vertical, it differs from the signal, and η̂ moves.  :func:`attitude_bias` measures that move on a fall.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from .ep_estimate import estimate_eta

__all__ = ["estimated_attitude", "attitude_bias"]


def estimated_attitude(R_WC, t, spin_phase_error_deg: float, tilt_deg: float, rate_error_rad_s: float) -> np.ndarray:
    """R̂_WC (n, 3, 3) = R_Wy(τ) R_WC(t) R_Cx(δφ + δω t): the sampled attitudes ``R_WC`` (n, 3, 3) at times
    ``t`` (n,) [s] with a rotation about C's spin axis Cx by the phase error δφ [deg] plus δω t (δω the rate
    error [rad/s]) and the whole frame tilted about Wy by τ [deg].

    Source: composition of rotations (textbook; a body-fixed error multiplies on the right, a world-fixed one on
    the left).
    Tested in: tests/test_campaign.py::test_attitude_errors_bias_eta_as_closed_forms_say
    """
    R = np.asarray(R_WC, float)
    a = math.radians(spin_phase_error_deg) + float(rate_error_rad_s) * np.asarray(t, float)
    c, s = np.cos(a), np.sin(a)
    Rx = np.zeros((a.size, 3, 3))
    Rx[:, 0, 0] = 1.0
    Rx[:, 1, 1], Rx[:, 1, 2], Rx[:, 2, 1], Rx[:, 2, 2] = c, -s, s, c
    tau = math.radians(tilt_deg)
    Ry = np.array([[math.cos(tau), 0.0, math.sin(tau)], [0.0, 1.0, 0.0], [-math.sin(tau), 0.0, math.cos(tau)]])
    return np.einsum("ij,njk,nkl->nil", Ry, R, Rx)


def attitude_bias(rec, est, res, attitude) -> dict:
    """The EP estimate of the fall ``rec`` refitted with the template of the estimated attitude
    (:func:`estimated_attitude` with ``attitude``, a :class:`~eptest_drake.schema.noise.AttitudeKnowledgeConfig`),
    the same response, lines and record: ``{"eta_estimate_attitude", "attitude_bias_eta"}`` (the second minus
    ``est.eta``, the estimate with the true attitude).  ``res``: the fall's
    :func:`~eptest_drake.analysis.fall_analysis.analyse_record` result."""
    R_hat = estimated_attitude(rec.R_WC, rec.t, attitude.spin_phase_error_deg, attitude.tilt_deg,
                               attitude.rate_error_rad_s)
    f_s = float(res["signal"]["frequency_hz"])
    e = estimate_eta(dataclasses.replace(rec, R_WC=R_hat), res["response"], f_s, res["lam_linear_hz"],
                     elastic=res["elastic"], signal=rec.measured[:, 2])
    return {"eta_estimate_attitude": float(e.eta), "attitude_bias_eta": float(e.eta - est.eta)}
