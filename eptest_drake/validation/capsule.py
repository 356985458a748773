"""Validation of the capsule's detail (caps, rings), the interior map, the allowed volume, the compensation
candidates and the capsule's motion, with the check that the detector's path stays inside the capsule.

Each check raises :class:`~eptest_drake.schema.sections.ConfigError` with a one-line message naming the field; they are
called by :func:`eptest_drake.config.validate` (the one validation home, at load time).
"""

from __future__ import annotations

import math

import numpy as np

from eptest_drake.capsule.motion import ATMOSPHERE_RANGE_M, capsule_motion, detector_path
from eptest_drake.capsule.parts import cap_masses, ring_lumps
from eptest_drake.capsule.placement import check_inside
from eptest_drake.shapes.arguments import nonnegative, positive, vector
from eptest_drake.model.field_kernel import nearest_lump_distance
from eptest_drake.schema.sections import MOTION_PROFILES, ConfigError, pair_proof_masses
from eptest_drake.schema.capsule import ALLOWED_VOLUMES, CANDIDATE_KINDS, COMPENSATION_OBJECTIVES, ENVELOPES
from eptest_drake.shapes import bounding_radius

__all__ = ["validate_capsule_detail", "validate_map", "validate_motion", "validate_compensation",
           "check_path", "map_grid_size", "MAX_MAP_POINTS", "MAX_RING_LUMPS", "MAX_SLOW_RATE_RAD_S"]

#: Resource bounds: grid points of the interior map (≈ 0.4 ms each), lumps per ring, layers per cap; the raised
#: series order near the walls (the bodies' integrals at order 16 take seconds) and the brute force's nodes per
#: axis (n³ nodes per body × lumps × angles per point).
MAX_MAP_POINTS = 500_000
MAX_WALL_SERIES_ORDER = 16
MAX_BRUTE_FORCE_NODES = 24
MAX_RING_LUMPS = 100_000
MAX_CAP_LAYERS = 64
#: The capsule's rotation is slow (the Diagram's pose is interpolated on 0.05 s knots) [rad/s].
MAX_SLOW_RATE_RAD_S = 1.0


def _finite(name, v):
    if not (isinstance(v, (int, float)) and math.isfinite(v)):
        raise ConfigError(f"{name}: must be a finite number, got {v}")


def validate_capsule_detail(c) -> None:
    """``gravity.capsule``'s caps and rings (``c`` a CapsuleConfig)."""
    for name in ("top_cap", "bottom_cap"):
        cap = getattr(c, name)
        nonnegative(f"gravity.capsule.{name}.areal_density_kg_m2", cap.areal_density_kg_m2)
        nonnegative(f"gravity.capsule.{name}.thickness_m", cap.thickness_m)
        if not 1 <= cap.layers <= MAX_CAP_LAYERS:
            raise ConfigError(f"gravity.capsule.{name}.layers: must be in 1..{MAX_CAP_LAYERS}, got {cap.layers}")
    if c.top_cap.thickness_m + c.bottom_cap.thickness_m >= c.height_m:
        raise ConfigError(f"gravity.capsule.top_cap.thickness_m, gravity.capsule.bottom_cap.thickness_m: the caps' thicknesses ({c.top_cap.thickness_m:g} + "
                          f"{c.bottom_cap.thickness_m:g} m) fill the capsule's height {c.height_m:g} m")
    cap_masses(c)
    for i, r in enumerate(c.rings):
        f = f"gravity.capsule.rings[{i}]"
        positive(f"{f}.mass_kg", r.mass_kg)
        positive(f"{f}.radius_m", r.radius_m)
        _finite(f"{f}.z_m", r.z_m)
        _finite(f"{f}.phase_deg", r.phase_deg)
        if not 3 <= r.n_lumps <= MAX_RING_LUMPS:
            raise ConfigError(f"{f}.n_lumps: must be in 3..{MAX_RING_LUMPS}, got {r.n_lumps}")
        if r.radius_m > c.radius_m * (1 + 1e-12):
            raise ConfigError(f"{f}.radius_m: a ring of the capsule lies within its radius ({c.radius_m:g} m), got "
                              f"{r.radius_m:g} m")
        if abs(r.z_m) > 0.5 * c.height_m * (1 + 1e-12):
            raise ConfigError(f"{f}.z_m: a ring of the capsule lies within its height (|z| <= H/2 = "
                              f"{0.5 * c.height_m:g} m), got {r.z_m:g} m")


def map_grid_size(g) -> int:
    """Grid points of the interior map before the reachability mask (``g`` a GravityConfig)."""
    c, h = g.capsule, g.map.spacing_m
    ns = 2 * int(c.radius_m / h) + 1
    nz = 2 * int(0.5 * c.height_m / h) + 1
    return len(g.map.axial_planes_deg) * ns * nz + len(g.map.cross_heights_m) * ns * ns


def validate_map(g) -> None:
    """``gravity.map`` and ``gravity.allowed_volume`` (``g`` a GravityConfig)."""
    m, c = g.map, g.capsule
    positive("gravity.map.spacing_m", m.spacing_m)
    for v in m.axial_planes_deg:
        _finite("gravity.map.axial_planes_deg", v)
    for v in m.cross_heights_m:
        _finite("gravity.map.cross_heights_m", v)
        if not abs(v) < 0.5 * c.height_m:
            raise ConfigError(f"gravity.map.cross_heights_m: {v} m is outside the capsule (|z| < {0.5 * c.height_m:g} m)")
    if not (m.axial_planes_deg or m.cross_heights_m):
        raise ConfigError("gravity.map.axial_planes_deg: the map needs at least one slice (or set enabled: false)")
    if not (isinstance(m.max_series_ratio, (int, float)) and 0 < m.max_series_ratio < 1):
        raise ConfigError(f"gravity.map.max_series_ratio: must be in (0, 1) (1 is the series' convergence limit), "
                          f"got {m.max_series_ratio}")
    if m.enabled and map_grid_size(g) > MAX_MAP_POINTS:
        raise ConfigError(f"gravity.map.spacing_m: {m.spacing_m:g} m gives {map_grid_size(g)} grid points, more than "
                          f"{MAX_MAP_POINTS}; use a coarser spacing")
    _integer_in("gravity.map.max_series_order", m.max_series_order, g.max_order, MAX_WALL_SERIES_ORDER,
                f"gravity.max_order = {g.max_order}")
    if not (isinstance(m.series_tolerance, (int, float)) and 1e-12 <= m.series_tolerance < 1):
        raise ConfigError(f"gravity.map.series_tolerance: must be in [1e-12, 1), got {m.series_tolerance}")
    _integer_in("gravity.map.brute_force_nodes", m.brute_force_nodes, 2, MAX_BRUTE_FORCE_NODES)
    e = m.envelope
    if e.kind not in ENVELOPES:
        raise ConfigError(f"gravity.map.envelope.kind: must be {' or '.join(ENVELOPES)}, got {e.kind!r}")
    if e.kind == "cylinder":
        positive("gravity.map.envelope.radius_m", e.radius_m)
        positive("gravity.map.envelope.height_m", e.height_m)
        if not (e.radius_m < c.radius_m and e.height_m < c.height_m):
            raise ConfigError(f"gravity.map.envelope.radius_m: a {e.radius_m:g} m x {e.height_m:g} m cylinder does "
                              f"not fit in the capsule ({c.radius_m:g} m x {c.height_m:g} m)")
    a = g.allowed_volume
    if a.kind not in ALLOWED_VOLUMES:
        raise ConfigError(f"gravity.allowed_volume.kind: must be {' or '.join(ALLOWED_VOLUMES)}, got {a.kind!r}")
    if a.kind == "cylinder":
        positive("gravity.allowed_volume.radius_m", a.radius_m)
        if a.radius_m > c.radius_m:
            raise ConfigError(f"gravity.allowed_volume.radius_m: {a.radius_m:g} m exceeds the capsule's radius "
                              f"{c.radius_m:g} m")
        _finite("gravity.allowed_volume.z_min_m", a.z_min_m)
        _finite("gravity.allowed_volume.z_max_m", a.z_max_m)
        if not -0.5 * c.height_m <= a.z_min_m < a.z_max_m <= 0.5 * c.height_m:
            raise ConfigError(f"gravity.allowed_volume.z_min_m: need -H/2 <= z_min_m < z_max_m <= H/2 "
                              f"(H = {c.height_m:g} m), got {a.z_min_m:g} .. {a.z_max_m:g}")


#: The largest release speed of the detector relative to the capsule that the path analysis accepts [m/s]: the
#: capsule is a few metres tall, so faster the detector leaves it within a fraction of the fall.
MAX_RELEASE_SPEED_M_S = 10.0


def validate_motion(cfg) -> None:
    """``simulation.capsule_motion`` (the profile, its table or ballistic data, the release velocity, the
    rotation)."""
    sim = cfg.simulation
    mc = sim.capsule_motion
    f = "simulation.capsule_motion"
    if mc.profile not in MOTION_PROFILES:
        raise ConfigError(f"{f}.profile: must be one of {', '.join(MOTION_PROFILES)}, got {mc.profile!r}")
    if mc.profile != "constant" and any(v != 0 for v in sim.capsule_accel_W_m_s2):
        raise ConfigError(f"simulation.capsule_accel_W_m_s2: must be zero with {f}.profile {mc.profile!r} "
                          f"(the profile gives the acceleration)")
    if mc.profile == "table":
        t = list(mc.table_times_s)
        if not t:
            raise ConfigError(f"{f}.table_times_s: the table profile needs at least one time")
        for v in t:
            _finite(f"{f}.table_times_s", v)
        if t[0] != 0.0:
            raise ConfigError(f"{f}.table_times_s: must start at 0 (the release), got {t[0]}")
        if any(b <= a for a, b in zip(t, t[1:])):
            raise ConfigError(f"{f}.table_times_s: must be strictly increasing, got {t}")
        if t[-1] < sim.duration_s:
            raise ConfigError(f"{f}.table_times_s: must reach simulation.duration_s ({sim.duration_s:g} s), "
                              f"ends at {t[-1]:g} s")
        if len(mc.table_accel_W_m_s2) != len(t):
            raise ConfigError(f"{f}.table_accel_W_m_s2: needs one 3-vector per time ({len(t)}), "
                              f"got {len(mc.table_accel_W_m_s2)}")
        for i, a in enumerate(mc.table_accel_W_m_s2):
            vector(f"{f}.table_accel_W_m_s2[{i}]", a)
    elif mc.table_times_s or mc.table_accel_W_m_s2:
        raise ConfigError(f"{f}.table_times_s: a table is given but {f}.profile is {mc.profile!r}")
    if mc.profile == "ballistic":
        positive(f"{f}.ballistic_coefficient_kg_m2", mc.ballistic_coefficient_kg_m2)
        _finite(f"{f}.capsule_velocity_at_release_m_s", mc.capsule_velocity_at_release_m_s)
        if not ATMOSPHERE_RANGE_M[0] <= sim.altitude_m <= ATMOSPHERE_RANGE_M[1]:
            raise ConfigError(f"simulation.altitude_m: the ballistic profile's standard atmosphere covers "
                              f"{ATMOSPHERE_RANGE_M[0]:g} … {ATMOSPHERE_RANGE_M[1]:g} m, got {sim.altitude_m:g}")
    vector(f"{f}.release_velocity_K_m_s", mc.release_velocity_K_m_s)
    v = math.hypot(*mc.release_velocity_K_m_s)
    if v > MAX_RELEASE_SPEED_M_S:
        raise ConfigError(f"{f}.release_velocity_K_m_s: {v:g} m/s would carry the detector across the capsule in "
                          f"well under a second (at most {MAX_RELEASE_SPEED_M_S:g} m/s)")
    vector(f"{f}.angular_velocity_W_rad_s", mc.angular_velocity_W_rad_s)
    w = math.hypot(*mc.angular_velocity_W_rad_s)
    if w > MAX_SLOW_RATE_RAD_S:
        raise ConfigError(f"{f}.angular_velocity_W_rad_s: the capsule's rotation must be slow "
                          f"(|ω| <= {MAX_SLOW_RATE_RAD_S:g} rad/s), got {w:g} rad/s")


def _pair_radii(cfg) -> dict:
    return {f"detector.{n}.shape": bounding_radius(pm, f"detector.{n}.shape")
            for n, pm in pair_proof_masses(cfg.detector).items()}


def check_path(cfg, lumps) -> None:
    """The detector's path must stay inside the capsule: at every sample both proof masses clear of the walls,
    caps, rings and point masses, and the multipole series convergent (bounding radius below the distance to
    the nearest lump).  No-op when the capsule is at rest relative to the detector (the release location is
    checked on its own)."""
    motion = capsule_motion(cfg)
    if motion.at_rest:
        return
    # the fields that set the path: the constant drag acceleration, or the motion profile
    src = ("simulation.capsule_accel_W_m_s2, simulation.capsule_motion" if cfg.simulation.capsule_motion.profile ==
           "constant" and any(v != 0 for v in cfg.simulation.capsule_accel_W_m_s2) else "simulation.capsule_motion")
    try:
        t, p = detector_path(cfg, motion)
    except ConfigError as e:
        raise ConfigError(f"{src}: {str(e).split(': ', 1)[1]}") from None
    d = nearest_lump_distance(lumps.p_KL_K, p)
    radii = sorted(_pair_radii(cfg).items(), key=lambda kv: -kv[1])        # the largest body first
    for j in range(t.size):
        for name, r in radii:
            where = (f"{src} (the detector's path at t = {t[j]:.4g} s, p_KB = "
                     f"{np.round(p[j], 4).tolist()} m, {name})")
            check_inside(cfg.gravity.capsule, p[j], r, field=where)
            if d[j] <= r:
                raise ConfigError(f"{where}: the multipole series cannot converge there: the bounding radius "
                                  f"{r:.4g} m reaches the nearest lump at {d[j]:.4g} m")


def validate_compensation(cfg, lumps) -> None:
    """``gravity.compensation``: the objective, each candidate's kind, place and mass bounds (no negative bound
    unless ``allow_negative_masses``), and every candidate clear of the detector's path (the series must
    converge with the candidate in place)."""
    cp = cfg.gravity.compensation
    if cp.objective not in COMPENSATION_OBJECTIVES:
        raise ConfigError(f"gravity.compensation.objective: must be {' or '.join(COMPENSATION_OBJECTIVES)}, "
                          f"got {cp.objective!r}")
    if not cp.candidates:
        return
    _, path = detector_path(cfg)
    reach = max(_pair_radii(cfg).values())
    for i, c in enumerate(cp.candidates):
        f = f"gravity.compensation.candidates[{i}]"
        if c.kind not in CANDIDATE_KINDS:
            raise ConfigError(f"{f}.kind: must be {' or '.join(CANDIDATE_KINDS)}, got {c.kind!r}")
        _finite(f"{f}.mass_min_kg", c.mass_min_kg)
        _finite(f"{f}.mass_max_kg", c.mass_max_kg)
        if c.mass_min_kg > c.mass_max_kg:
            raise ConfigError(f"{f}.mass_min_kg: must be <= mass_max_kg ({c.mass_max_kg:g}), got {c.mass_min_kg:g}")
        if c.mass_min_kg < 0 and not cp.allow_negative_masses:
            raise ConfigError(f"{f}.mass_min_kg: must be >= 0 (set gravity.compensation.allow_negative_masses to "
                              f"allow removing mass), got {c.mass_min_kg:g}")
        if c.kind == "ring":
            positive(f"{f}.radius_m", c.radius_m)
            _finite(f"{f}.z_m", c.z_m)
            if not 3 <= c.n_lumps <= MAX_RING_LUMPS:
                raise ConfigError(f"{f}.n_lumps: must be in 3..{MAX_RING_LUMPS}, got {c.n_lumps}")
            pts = ring_lumps(1.0, c.z_m, c.radius_m, c.n_lumps).p_KL_K
        else:
            vector(f"{f}.p_KM_K_m", c.p_KM_K_m)
            pts = np.asarray(c.p_KM_K_m, dtype=float).reshape(1, 3)
        d = float(nearest_lump_distance(pts, path).min())
        if d <= reach:
            raise ConfigError(f"{f}: reaches the detector's path ({d:.4g} m from it; the proof masses' bounding "
                              f"radius is {reach:.4g} m)")


def _integer_in(field: str, v, lo: int, hi: int, lo_text: str | None = None) -> None:
    """Raise :class:`ConfigError` naming ``field`` unless ``v`` is an integer (not a bool) in [lo, hi]."""
    if isinstance(v, bool) or not isinstance(v, int) or not lo <= v <= hi:
        raise ConfigError(f"{field}: must be an integer in [{lo_text or lo}, {hi}], got {v!r}")
