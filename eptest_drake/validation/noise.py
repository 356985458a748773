"""Load-time checks of the ``noise`` and ``campaign`` sections (called by :func:`eptest_drake.config.validate`,
the one validation home; each refusal one line naming the field).

Limits (registered here, beside the checks that use them): :data:`MAX_TEMPERATURE_K`,
:data:`MAX_CAMPAIGN_FALLS`, :data:`MAX_FALLS_SEARCH`; the campaign's CPU time is part of the resource
estimate (:func:`eptest_drake.validation.resources.estimate`).
"""

from __future__ import annotations

import math

import numpy as np

from eptest_drake.capsule.placement import check_inside
from eptest_drake.shapes.arguments import nonnegative, vector
from eptest_drake.model.multipole import check_convergence
from eptest_drake.schema.sections import Config, ConfigError
from eptest_drake.schema.noise import DISTRIBUTIONS, LOSS_MODELS

__all__ = ["validate_noise", "validate_campaign", "draw_extent", "MAX_TEMPERATURE_K", "MAX_CAMPAIGN_FALLS",
           "MAX_FALLS_SEARCH", "DRAW_NAMES"]

#: A suspension hotter than this is no instrument's (a cryogenic detector runs at a few K) [K].
MAX_TEMPERATURE_K = 1000.0
#: Resource bound on a campaign (each fall is a full Diagram fall).
MAX_CAMPAIGN_FALLS = 10_000
#: The largest N the η_95(N) curve and the falls-needed search consider (closed forms, no falls run).
MAX_FALLS_SEARCH = 10 ** 9
#: The campaign's draws (``campaign.<name>``).
DRAW_NAMES = ("rate_error_deg_s", "rate_error_direction_deg", "cm_offset_m", "spin_phase_deg", "release_position_m")


def draw_extent(d) -> float:
    """The largest |value| a :class:`~eptest_drake.schema.noise.DistributionConfig` plausibly draws: |mean| for
    ``fixed``, |mean| + 6 width for ``normal``, |mean| + width for ``uniform``, 6 width for ``rayleigh``."""
    return {"fixed": abs(d.mean), "normal": abs(d.mean) + 6.0 * d.width, "uniform": abs(d.mean) + d.width,
            "rayleigh": 6.0 * d.width}[d.kind]


def validate_noise(cfg: Config, f_modes) -> None:
    """The ``noise`` section: levels >= 0, a known loss model, temperatures in (0, 1000] K, quality factors that
    leave every elastic mode (``f_modes`` [Hz] at rest) at most critically damped (stiffness-proportional
    damping: Q_k = Q f_1/f_k >= 0.5), and, when active, the readout noise and the damping stated once (the
    ``sensor`` white level and the suspensions' damping fields 0)."""
    n = cfg.noise
    nonnegative("noise.readout_white_m_per_rthz", n.readout_white_m_per_rthz)
    nonnegative("noise.readout_flicker_corner_hz", n.readout_flicker_corner_hz)
    sigma = n.readout_white_m_per_rthz * math.sqrt(0.5 * cfg.simulation.sample_rate_hz)
    if sigma >= cfg.sensor.gap_m:
        raise ConfigError(f"noise.readout_white_m_per_rthz: {n.readout_white_m_per_rthz:g} m/sqrt(Hz) is {sigma:.3g} m "
                          f"rms over the band, more than the gap sensor.gap_m")
    if n.loss not in LOSS_MODELS:
        raise ConfigError(f"noise.loss: must be one of {', '.join(LOSS_MODELS)}, got {n.loss!r}")
    vector("noise.temperature_K", n.temperature_K, 2)
    for T in n.temperature_K:
        if not 0 < T <= MAX_TEMPERATURE_K:
            raise ConfigError(f"noise.temperature_K: each proof mass's temperature must be > 0 and at most "
                              f"{MAX_TEMPERATURE_K:g} K, got {n.temperature_K}")
    vector("noise.quality_factor", n.quality_factor, 2)
    f = np.asarray(f_modes, float)
    q_min = 0.5 * float(f.max() / f.min())
    for Q in n.quality_factor:
        if not Q >= q_min:
            raise ConfigError(f"noise.quality_factor: must be >= {q_min:.3g} (Q at the {f.min():.4g} Hz mode; the "
                              f"{f.max():.4g} Hz mode then has Q >= 0.5, at most critical damping), got "
                              f"{n.quality_factor}")
    if not n.active:
        return
    if cfg.sensor.white_noise_m_per_rthz != 0:
        raise ConfigError("sensor.white_noise_m_per_rthz: with noise.active the readout noise is "
                          "noise.readout_white_m_per_rthz; set this one to 0 (one home)")
    for P in ("A", "B"):
        s = getattr(cfg.detector, f"suspension_{P}")
        if any(s.spring_damping_N_s_per_m) or any(s.torsion_damping_Nm_s_per_rad):
            raise ConfigError(f"detector.suspension_{P}.spring_damping_N_s_per_m, "
                              f"detector.suspension_{P}.torsion_damping_Nm_s_per_rad: with noise.active the damping "
                              f"is set by noise.quality_factor; set these to 0 (one home)")


def validate_campaign(cfg: Config, lumps, body_radius_m: float, case_axes, w_max: float) -> None:
    """The ``campaign`` section: 1 <= falls <= :data:`MAX_CAMPAIGN_FALLS`, |η| < 1, seed >= 0, durations >= 0,
    known distributions with widths >= 0, and the draws' extents (:func:`draw_extent`) plausible: the rate error
    below ``w_max`` [rad/s] with the spin, CM offsets inside the case C (``case_axes`` [m]), the release
    position's sphere of ``body_radius_m`` [m] inside the capsule with the gravity series convergent there."""
    c = cfg.campaign
    if not 1 <= c.falls <= MAX_CAMPAIGN_FALLS:
        raise ConfigError(f"campaign.falls: must be an integer from 1 to {MAX_CAMPAIGN_FALLS}, got {c.falls}")
    if not 1 <= c.max_falls <= MAX_FALLS_SEARCH:
        raise ConfigError(f"campaign.max_falls: must be an integer from 1 to {MAX_FALLS_SEARCH}, got {c.max_falls}")
    if not abs(c.eta) < 1:
        raise ConfigError(f"campaign.eta: the EP violation is a fraction of g, |eta| < 1, got {c.eta}")
    if c.seed < 0:
        raise ConfigError(f"campaign.seed: must be an integer >= 0, got {c.seed}")
    nonnegative("campaign.duration_s", c.duration_s)
    if c.duration_s > 0 and c.duration_s * cfg.simulation.sample_rate_hz < 16:
        raise ConfigError(f"campaign.duration_s: {c.duration_s:g} s records fewer than 16 samples")
    nonnegative("campaign.goal_eta", c.goal_eta)
    if not c.goal_eta < 1:
        raise ConfigError(f"campaign.goal_eta: a fraction of g, < 1, got {c.goal_eta}")
    for name in DRAW_NAMES:
        d = getattr(c, name)
        if d.kind not in DISTRIBUTIONS:
            raise ConfigError(f"campaign.{name}.kind: unknown distribution {d.kind!r} (known: "
                              f"{', '.join(DISTRIBUTIONS)})")
        nonnegative(f"campaign.{name}.width", d.width)
        if not math.isfinite(d.mean):
            raise ConfigError(f"campaign.{name}.mean: must be a finite number, got {d.mean}")
    for name in ("rate_error_direction_deg", "spin_phase_deg"):
        d = getattr(c, name)
        if not (abs(d.mean) <= 360.0 and d.width <= 360.0):
            raise ConfigError(f"campaign.{name}: an angle, mean within [-360, 360] deg and width at most 360 deg, "
                              f"got mean {d.mean}, width {d.width}")
    a = c.attitude
    if not abs(a.spin_phase_error_deg) <= 360.0:
        raise ConfigError(f"campaign.attitude.spin_phase_error_deg: an angle within [-360, 360] deg, got "
                          f"{a.spin_phase_error_deg}")
    if not abs(a.tilt_deg) <= 90.0:
        raise ConfigError(f"campaign.attitude.tilt_deg: a tilt of the vertical within [-90, 90] deg, got {a.tilt_deg}")
    if not abs(a.rate_error_rad_s) < 2 * math.pi * cfg.release.spin_rate_hz:
        raise ConfigError(f"campaign.attitude.rate_error_rad_s, release.spin_rate_hz: the rate-knowledge error must be "
                          f"smaller than the spin rate ({2 * math.pi * cfg.release.spin_rate_hz:.4g} rad/s), got "
                          f"{a.rate_error_rad_s}")
    rate = math.hypot(2 * math.pi * cfg.release.spin_rate_hz, draw_extent(c.rate_error_deg_s) * math.pi / 180)
    if rate > w_max:
        raise ConfigError(f"campaign.rate_error_deg_s: draws up to {draw_extent(c.rate_error_deg_s):.4g} deg/s give "
                          f"{rate:.4g} rad/s with the spin, not well below the lowest elastic mode (at most "
                          f"{w_max:.4g} rad/s)")
    cm = draw_extent(c.cm_offset_m)
    for P in ("A", "B"):
        top = math.hypot(*getattr(cfg.detector, P).p_BoBcm_B_m) + math.sqrt(3.0) * cm
        if top >= float(np.min(case_axes)):
            raise ConfigError(f"campaign.cm_offset_m: draws up to {cm:.4g} m per component put detector.{P}'s CM "
                              f"outside the case C (smallest semi-axis {float(np.min(case_axes)):.4g} m)")
    spread = math.sqrt(3.0) * draw_extent(c.release_position_m)
    where = "campaign.release_position_m (the drawn release positions)"
    try:
        check_inside(cfg.gravity.capsule, cfg.gravity.p_KB_K_m, body_radius_m + spread, field=where)
        check_convergence(lumps.p_KL_K, cfg.gravity.p_KB_K_m, body_radius_m + spread, field=where)
    except ConfigError:
        raise
    except ValueError as e:
        raise ConfigError(" ".join(str(e).split())) from None
