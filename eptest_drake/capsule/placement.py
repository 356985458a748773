"""Placement check: a proof mass's bounding ball must lie strictly inside the capsule shell (clear of the caps'
inner faces when they have a thickness) and hold none of its extra point masses or rings.  Frame K, SI; errors are one-line :class:`~eptest_drake.config.ConfigError` naming the field.
"""

from __future__ import annotations

import math

from eptest_drake.schema.sections import ConfigError

__all__ = ["check_inside"]


def check_inside(cfg, p_K_m, radius_m: float, field: str = "gravity.p_KB_K_m") -> None:
    """Raise ValueError (:class:`~eptest_drake.config.ConfigError`) unless the sphere of ``radius_m`` [m] about
    ``p_K_m`` (3,) [m, in K] lies strictly inside the capsule shell ``cfg`` (a CapsuleConfig) and contains none
    of its extra point masses.  The one-line message names ``field``, e.g. ``"gravity.p_KB_K_m: proof mass
    (bounding radius 0.05 m) intersects the capsule wall (side wall 0.02 m from the centre)"``.

    The caps' inner faces are at z = ±(H/2 − thickness).  Touching counts as intersecting.
    Tested in: tests/test_capsule.py::test_check_inside_accepts_default_and_names_field.
    """

    p = [float(v) for v in p_K_m]
    what = f"{field}: proof mass (bounding radius {radius_m:g} m)"
    if len(p) != 3 or not all(math.isfinite(v) for v in p):
        raise ConfigError(f"{field}: must be 3 finite numbers, got {list(p_K_m)}")
    if not (math.isfinite(radius_m) and radius_m >= 0):
        raise ConfigError(f"{what}: the bounding radius must be >= 0")
    rho = math.hypot(p[0], p[1])
    d_wall = cfg.radius_m - rho
    top, bottom = 0.5 * cfg.height_m - cfg.top_cap.thickness_m, 0.5 * cfg.height_m - cfg.bottom_cap.thickness_m
    d_cap = (top - p[2]) if p[2] > 0 else (bottom + p[2])
    cap = "top end cap" if p[2] > 0 else "bottom end cap"
    if d_wall < 0 or d_cap < 0:
        raise ConfigError(f"{what} has its centre {p} outside the capsule "
                          f"(R = {cfg.radius_m:g} m, H = {cfg.height_m:g} m)")
    if d_wall <= radius_m:
        raise ConfigError(f"{what} intersects the capsule wall (side wall {d_wall:.6g} m from the centre)")
    if d_cap <= radius_m:
        raise ConfigError(f"{what} intersects the capsule wall ({cap} {d_cap:.6g} m from the centre)")
    for i, r in enumerate(cfg.rings):
        d = math.hypot(math.hypot(p[0], p[1]) - r.radius_m, p[2] - r.z_m)      # distance to the ring's circle
        if d <= radius_m:
            raise ConfigError(f"{what} reaches gravity.capsule.rings[{i}] ({d:.6g} m from the centre)")
    for i, e in enumerate(cfg.extra_point_masses):
        d = math.dist(p, [float(v) for v in e.p_KM_K_m])
        if d <= radius_m:
            raise ConfigError(f"{what} contains gravity.capsule.extra_point_masses[{i}] "
                              f"({d:.6g} m from the centre)")
