"""What a capsule designer reads from the gravity engine: the interior map and its worst location, the term along
the detector's path, the largest release speed relative to the capsule, and the compensation masses.

Frames and units: K the capsule; positions [m], accelerations [g], masses [kg].  Each part is computed by the
core (:mod:`eptest_drake.capsule.interior_map`, :mod:`eptest_drake.capsule.compensation`) and by
:mod:`eptest_drake.analysis.capsule_path`; this module assembles them into plain data for ``gravity --json``
and keeps the arrays the figures need.

Compensation samples (``gravity.compensation.objective``): ``"path"``, the path's samples (a single point for a
detector at rest in the capsule); ``"allowed_volume"``, a grid of step 4 × ``gravity.map.spacing_m`` over the
accessible volume (the detector's envelope inside the allowed volume) where the map trusts the series.

Source: the modules above.  Tested in: tests/test_capsule_design.py::test_design_reports_map_path_and_compensation.
"""

from __future__ import annotations

import time

import numpy as np

from eptest_drake.capsule import capsule_lumps
from eptest_drake.capsule.motion import capsule_motion
from eptest_drake.capsule.compensation import compensate, unit_responses
from eptest_drake.capsule.interior_map import (
    goal_accel_g,
    in_allowed_volume,
    interior_map,
    map_bodies,
    pair_p1,
    reachable,
    worst_location_checks,
)
from eptest_drake.model.p1_field import p1_at

from .capsule_path import max_release_speed, path_fit, path_p1, path_term

__all__ = ["capsule_design", "map_summary", "volume_samples"]


def volume_samples(cfg, lumps, r_max, factor: int = 4) -> np.ndarray:
    """(P, 3) grid points [m] of step ``factor`` × the map spacing inside the accessible volume where the map
    trusts the series."""
    c, h = cfg.gravity.capsule, factor * cfg.gravity.map.spacing_m
    s = h * np.arange(-int(c.radius_m / h), int(c.radius_m / h) + 1)
    z = h * np.arange(-int(0.5 * c.height_m / h), int(0.5 * c.height_m / h) + 1)
    P = np.stack(np.meshgrid(s, s, z, indexing="ij"), axis=-1).reshape(-1, 3)
    ok, _ = reachable(cfg, P, r_max, lumps, cfg.gravity.map.max_series_ratio)
    return P[ok & in_allowed_volume(cfg, P)]


def map_summary(m: dict) -> dict:
    """The JSON part of an interior map (no arrays): counts, worst and assumed locations, per-slice maxima."""
    out = {k: v for k, v in m.items() if k != "slices"}
    out["slices"] = []
    for sl in m["slices"]:
        v = sl["differential_P1_g"]
        j = np.unravel_index(int(np.nanargmax(v)), v.shape)
        d = {"kind": sl["kind"], "n_points": int(sl["mapped"].sum()),
             "max_differential_P1_accel_g": float(v[j]), "argmax_m": [float(x) for x in sl["points_K"][j]]}
        d.update({"azimuth_deg": sl["azimuth_deg"]} if sl["kind"] == "axial" else {"z_m": sl["z_m"]})
        out["slices"].append(d)
    out["ratio_worst_to_assumed"] = m["worst_differential_P1_accel_g"] / m["assumed_differential_P1_accel_g"]
    return out


def _compensation(cfg, lumps, bodies, m, progress):
    cp = cfg.gravity.compensation
    weights = {k: v[0] for k, v in bodies.items()}
    K = cfg.gravity.max_order
    r_max = max(v[1] for v in bodies.values())
    pp = path_p1(cfg, lumps, bodies)
    R = capsule_motion(cfg).R_WK(pp["t"]) if capsule_motion(cfg).rotates else None
    if cp.objective == "path":
        P, C0, Rs = pp["p_KB"], pp["C1"], R
    else:
        P = volume_samples(cfg, lumps, r_max)
        C0, Rs = pair_p1(p1_at(lumps.p_KL_K, lumps.mass_kg, P, weights, K)), None
    progress(f"compensation: {len(cp.candidates)} candidates over {P.shape[0]} samples ({cp.objective})")
    r = compensate(cfg, C0, P, weights, R_WK=Rs)
    mass = np.array(r["masses_kg"])
    # the path's EP-fit term before and after
    Up = r["U"] if cp.objective == "path" else unit_responses(cp.candidates, pp["p_KB"], weights, K, R_WK=R)
    fit0 = path_fit(cfg, pp["t"], pp["C1"])
    fit1 = path_fit(cfg, pp["t"], pp["C1"] + Up @ mass)
    goal = goal_accel_g(cfg)
    after_map = None
    if m is not None:
        after_map = []
        for sl in m["slices"]:
            Pm = sl["points_K"][sl["mapped"]]
            a = np.full(sl["mapped"].shape, np.nan)
            a[sl["mapped"]] = np.abs(sl["pair_C1_g"][sl["mapped"]] + unit_responses(cp.candidates, Pm, weights, K)
                                     @ mass)
            after_map.append(a)
    additions = {"rings": [], "extra_point_masses": []}
    for c, mk in zip(cp.candidates, mass):
        if c.kind == "ring":
            additions["rings"].append({"mass_kg": float(mk), "z_m": c.z_m, "radius_m": c.radius_m,
                                       "n_lumps": c.n_lumps})
        else:
            additions["extra_point_masses"].append({"mass_kg": float(mk), "p_KM_K_m": list(c.p_KM_K_m)})
    described = [{"kind": "ring", "z_m": c.z_m, "radius_m": c.radius_m} if c.kind == "ring"
                 else {"kind": "point", "p_KM_K_m": list(c.p_KM_K_m)} for c in cp.candidates]
    out = {"objective": cp.objective, "n_samples": int(P.shape[0]), "candidates": described,
           "masses_kg": r["masses_kg"],
           "bounds_kg": r["bounds_kg"], "before": r["before"], "after": r["after"],
           "path_accel_g_before": fit0["accel_g"], "path_accel_g_after": fit1["accel_g"],
           "margin_gain_max": r["before"]["max_g"] / max(r["after"]["max_g"], 1e-300),
           "margin_gain_rms": r["before"]["rms_g"] / max(r["after"]["rms_g"], 1e-300),
           "margin_gain_path": fit0["accel_g"] / max(fit1["accel_g"], 1e-300),
           "goal_accel_g": goal, "goal_over_max_before": goal / r["before"]["max_g"],
           "goal_over_max_after": goal / max(r["after"]["max_g"], 1e-300),
           "goal_over_path_before": goal / fit0["accel_g"], "goal_over_path_after": goal / max(fit1["accel_g"], 1e-300),
           "capsule_additions": additions}
    if after_map is not None:
        out["map_worst_on_grid_after_g"] = float(max(np.nanmax(np.where(sl["allowed"], a, np.nan))
                                                      for sl, a in zip(m["slices"], after_map)))
        out["map_worst_on_grid_before_g"] = m["worst_on_grid_differential_P1_accel_g"]
    arrays = {"t_s": pp["t"], "before_g": np.abs(pp["C1"]), "after_g": np.abs(pp["C1"] + Up @ mass),
              "after_map": after_map}
    return out, arrays


def capsule_design(cfg, lumps=None, progress=lambda m: None) -> dict:
    """``{"map", "map_checks", "path", "max_release_speed", "compensation"}`` (plain data; ``map`` None when
    ``gravity.map.enabled`` is false, ``compensation`` None without candidates) and ``"_arrays"``: the map's
    slices and the compensation's path and map arrays for the figures (not JSON)."""
    lumps = capsule_lumps(cfg.gravity.capsule) if lumps is None else lumps
    bodies = map_bodies(cfg)
    out, arrays = {}, {}
    m = None
    if cfg.gravity.map.enabled:
        progress(f"interior map: slices every {cfg.gravity.map.spacing_m:g} m")
        t0 = time.perf_counter()
        m = interior_map(cfg, lumps, bodies)
        out["map"] = {**map_summary(m), "wall_time_s": time.perf_counter() - t0}
        out["map_checks"] = worst_location_checks(cfg, m["worst_location_m"], lumps)
        arrays["map"] = m
    else:
        out["map"] = out["map_checks"] = None
    progress("the detector's path through the capsule and the largest release speed")
    out["path"] = path_term(cfg, lumps, bodies)
    out["max_release_speed"] = max_release_speed(cfg, lumps=lumps, bodies=bodies)
    out["compensation"] = None
    if cfg.gravity.compensation.candidates:
        out["compensation"], arrays["compensation"] = _compensation(cfg, lumps, bodies, m, progress)
    out["_arrays"] = arrays
    return out
