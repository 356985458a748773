"""The checks of one campaign (or sweep) fall's draws on a configuration that was validated whole: the fields the
draws set and the conditions that involve them, not the whole tree again.

A fall's draws set the release rate error (``release.rate_error_rad_s``), the spin phase, η, the proof masses'
CM offsets (``detector.A|B.p_BoBcm_B_m``), the release position (``gravity.p_KB_K_m``), whether the instrument's
noise is on and the noise seed.  The conditions on them are the ones :func:`eptest_drake.config.validate` applies
to a sweep case: every drawn number finite; the phase within ±360 deg; a seed ≥ 0; the CM offsets inside the case
C's equivalent ellipsoid; the plausibility checks (|η| < 1, the release rates and the spin below the lowest
elastic mode, which the CM offsets move); the proof masses at the release position inside the capsule with the
multipole series convergent there, and along the detector's path; the package's mass properties.
"""

from __future__ import annotations

import math

import numpy as np

from eptest_drake.schema.sections import Config, ConfigError
from eptest_drake.shapes.arguments import vector
from eptest_drake.validation.capsule import check_path
from eptest_drake.validation.placement import validate_placement
from eptest_drake.validation.plausibility import check_case_body, check_cm_inside_ellipsoid, validate_plausibility
from eptest_drake.model.package import package_mass_properties

__all__ = ["DRAWN_FIELDS", "validate_draws"]

#: the configuration fields a fall's draws set (dotted paths)
DRAWN_FIELDS = ("release.rate_error_rad_s", "release.spin_phase_deg", "simulation.eta", "detector.A.p_BoBcm_B_m",
                "detector.B.p_BoBcm_B_m", "gravity.p_KB_K_m", "noise.active", "sensor.noise_seed")


def validate_draws(cfg: Config) -> None:
    """Check the drawn fields of ``cfg`` (:data:`DRAWN_FIELDS`) and the conditions that involve them, assuming
    the rest of ``cfg`` was validated (module docstring); raise :class:`ConfigError` naming the first bad field."""
    with np.errstate(all="ignore"):
        vector("release.rate_error_rad_s", cfg.release.rate_error_rad_s)
        phase = cfg.release.spin_phase_deg
        if not abs(phase) <= 360.0:
            raise ConfigError(f"release.spin_phase_deg: an angle within [-360, 360] deg, got {phase}")
        if not math.isfinite(cfg.simulation.eta):
            raise ConfigError(f"simulation.eta: must be a finite number, got {cfg.simulation.eta}")
        if int(cfg.sensor.noise_seed) < 0 or int(cfg.sensor.noise_seed) >= 2 ** 63:
            raise ConfigError(f"sensor.noise_seed: must be an integer >= 0 (a seed of NumPy's generator), got "
                              f"{cfg.sensor.noise_seed}")
        d, c = cfg.detector, cfg.gravity.capsule
        case_axes = check_case_body(d.C, c.radius_m, c.height_m)
        for name in ("A", "B"):
            p = getattr(d, name).p_BoBcm_B_m
            vector(f"detector.{name}.p_BoBcm_B_m", p)
            check_cm_inside_ellipsoid(f"detector.{name}.p_BoBcm_B_m", p, case_axes,
                                      "the case C's equivalent uniform ellipsoid")
        vector("gravity.p_KB_K_m", cfg.gravity.p_KB_K_m)
        validate_plausibility(cfg, case_axes, sweep_case=True)
        check_path(cfg, validate_placement(cfg))
        package_mass_properties(d)
