"""The capsule's gravity along the detector's path through it: the f_s differential of the A/B pair at every
moment of the fall, what the EP fit makes of it, and the largest release velocity relative to the capsule the
goal allows.

Frames and units: K the capsule, W the freely falling frame (the spin axis stays along Wx); accelerations [g].
The path p_KB(t) and the capsule's attitude R_WK(t) come from :mod:`eptest_drake.capsule.motion`.  At each
sample the pair's complex P1 coefficient C₁(t) (:mod:`eptest_drake.model.p1_field`; in W when the capsule turns) gives
the body-frame signal a_y(t) = Re(C₁(t) e^{iφ(t)}) g_n with φ = 2π f_s t (release phase 0).  The EP fit of a
fall (weights: the estimator's sin⁴ window, a Legendre polynomial of degree 2, the EP template −g sin φ and the
quadrature template g cos φ, :func:`eptest_drake.analysis.spectra.fit_lines`) applied to a_y gives the path's
term: its magnitude over both templates, in g.  For a detector at rest in the capsule this is |C₁(0)|, the
gravity command's ``differential_P1_accel_g`` (tested).

The largest release speed along a direction u is a requirement on the release: the path with
``release_velocity_K_m_s`` = s u must keep the detector's envelope in the accessible volume
(:mod:`eptest_drake.capsule.accessible`), and its term must not exceed its allocation (the goal, or in the budget
what the goal leaves after the other terms); s is found by bisection (the geometric bound first, then the
allocation within it), and ``limited_by`` says which binds first.  Where the path takes the bodies beyond the
series' trusted ratio the term is evaluated with the order raised or by brute force
(:mod:`eptest_drake.capsule.series_order`), so the model's trust limit is never reported as a speed.

Source: the gravity engine along a path (this module); the EP fit of :mod:`eptest_drake.analysis.simulate`.
Tested in: tests/test_capsule_path.py::test_path_term_at_rest_is_the_fixed_location_term,
tests/test_capsule_path.py::test_budget_capsule_term_along_a_moving_path_short,
tests/test_capsule_path.py::test_max_release_speed_is_where_the_path_leaves_the_volume_or_meets_the_goal.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from eptest_drake.capsule import capsule_lumps
from eptest_drake.capsule.motion import capsule_motion, path_times
from eptest_drake.capsule.interior_map import goal_accel_g, in_allowed_volume, map_bodies, pair_p1, reachable
from eptest_drake.capsule.series_order import WallSeries
from eptest_drake.model.p1_field import p1_at

from .spectra import fit_lines

__all__ = ["path_p1", "path_fit", "path_term", "max_release_speed", "DIRECTIONS_K"]

#: Release directions scanned for the largest release speed: ±Kx, ±Ky, ±Kz.
DIRECTIONS_K = ((1.0, 0.0, 0.0), (-1.0, 0.0, 0.0), (0.0, 1.0, 0.0), (0.0, -1.0, 0.0), (0.0, 0.0, 1.0),
                (0.0, 0.0, -1.0))


def _with_release(cfg, v_K):
    mc = dataclasses.replace(cfg.simulation.capsule_motion, release_velocity_K_m_s=[float(v) for v in v_K])
    return dataclasses.replace(cfg, simulation=dataclasses.replace(cfg.simulation, capsule_motion=mc))


def path_p1(cfg, lumps=None, bodies=None, rate_hz: float = 10.0) -> dict:
    """The pair's differential along the path: ``t`` (n,) [s], ``p_KB`` (n, 3) [m], ``C1`` (n,) complex [g],
    ``per_order`` (n, K+1) complex [g] (A − B per order); a detector at rest in the capsule gives one sample."""
    lumps = capsule_lumps(cfg.gravity.capsule) if lumps is None else lumps
    bodies = map_bodies(cfg) if bodies is None else bodies
    motion = capsule_motion(cfg)
    t = np.array([0.0]) if motion.at_rest else path_times(cfg.simulation.duration_s, rate_hz)
    p = motion.p_KB(t)
    R = motion.R_WK(t) if motion.rotates else None
    c = p1_at(lumps.p_KL_K, lumps.mass_kg, p, {k: v[0] for k, v in bodies.items()}, cfg.gravity.max_order, R_WK=R)
    C1 = pair_p1(c)
    # samples where the fixed-order series is not trusted but the bodies fit: the order raised (or brute force)
    r_pair = max(bodies[k][1] for k in ("A", "B"))
    trusted, _ = reachable(cfg, p, r_pair, lumps, cfg.gravity.map.max_series_ratio)
    fits, _ = reachable(cfg, p, r_pair, lumps, 1.0)
    wall = np.flatnonzero(fits & ~trusted)
    if wall.size:
        ws = WallSeries(cfg, lumps)
        for i in wall:
            v = ws.evaluate(p[i], None if R is None else R[i])["C1"]
            C1[i] = np.nan if v is None else v
    return {"t": t, "p_KB": p, "C1": C1, "per_order": c["A"] - c["B"], "at_rest": motion.at_rest,
            "n_wall_samples": int(wall.size)}


def path_fit(cfg, t, C1, sample_rate_hz: float | None = None) -> dict:
    """The EP fit of the path's signal (module docstring): ``{"in_phase_g", "quadrature_g", "accel_g"}`` [g]
    (in phase: along the EP template).  ``t``/``C1``: the path samples (one sample: a constant C₁)."""
    sim = cfg.simulation
    fs = float(sim.sample_rate_hz if sample_rate_hz is None else sample_rate_hz)
    tt = np.arange(int(np.floor(sim.duration_s * fs + 1e-9)) + 1) / fs
    c = np.full(tt.size, complex(C1[0])) if len(t) == 1 else (np.interp(tt, t, np.real(C1))
                                                               + 1j * np.interp(tt, t, np.imag(C1)))
    phi = 2.0 * np.pi * cfg.release.spin_rate_hz * tt
    y = np.real(c * np.exp(1j * phi))                         # [g]
    fit = fit_lines(tt, y, [], templates=[-np.sin(phi), np.cos(phi)], poly=2, win="hann2")
    a, b = float(fit.templates[0]), float(fit.templates[1])
    return {"in_phase_g": a, "quadrature_g": b, "accel_g": float(np.hypot(a, b))}


def path_term(cfg, lumps=None, bodies=None) -> dict:
    """The path's capsule term beside the fixed-location one: ``at_rest``, ``duration_s``, ``n_samples``,
    ``start_m``/``end_m`` [m], ``travel_m`` (largest distance from the start), ``fixed_location_accel_g``
    (|C₁| at release) and ``fixed_location_fit`` (:func:`path_fit` of that constant), ``max_along_path_accel_g``
    with its ``time_of_max_s`` and ``location_of_max_m``,
    ``path_fit`` (:func:`path_fit`), ``path_accel_g`` (its magnitude), ``within_allowed_volume``, the arrays
    ``t_s``, ``p_KB_m`` and ``accel_g`` (|C₁(t)|)."""
    lumps = capsule_lumps(cfg.gravity.capsule) if lumps is None else lumps
    bodies = map_bodies(cfg) if bodies is None else bodies
    pp = path_p1(cfg, lumps, bodies)
    amp = np.abs(pp["C1"])
    j = int(np.argmax(amp))
    fit = path_fit(cfg, pp["t"], pp["C1"])
    ok = in_allowed_volume(cfg, pp["p_KB"])
    return {"at_rest": bool(pp["at_rest"]), "profile": cfg.simulation.capsule_motion.profile,
            "duration_s": float(cfg.simulation.duration_s), "n_samples": int(pp["t"].size),
            "start_m": [float(v) for v in pp["p_KB"][0]], "end_m": [float(v) for v in pp["p_KB"][-1]],
            "travel_m": float(np.linalg.norm(pp["p_KB"] - pp["p_KB"][0], axis=1).max()),
            "fixed_location_accel_g": float(amp[0]), "max_along_path_accel_g": float(amp[j]),
            "fixed_location_fit": path_fit(cfg, pp["t"][:1], pp["C1"][:1]),
            "time_of_max_s": float(pp["t"][j]), "location_of_max_m": [float(v) for v in pp["p_KB"][j]],
            "path_fit": fit, "path_accel_g": fit["accel_g"], "within_allowed_volume": bool(np.all(ok)),
            "t_s": pp["t"].tolist(), "p_KB_m": pp["p_KB"].tolist(), "accel_g": amp.tolist()}


def _inside(cfg, v_K, rate_hz=2.0):
    """The path released at ``v_K`` keeps the detector's envelope in the allowed volume the whole fall."""
    c = _with_release(cfg, v_K)
    p = capsule_motion(c).p_KB(path_times(cfg.simulation.duration_s, rate_hz))
    return bool(np.all(in_allowed_volume(c, p)))


def _bisect(pred, lo, hi, rel=1e-3):
    """Largest s in [lo, hi] with pred(s) true, given pred(lo) true and pred(hi) false."""
    while hi - lo > rel * hi:
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if pred(mid) else (lo, mid)
    return lo


#: ``max_release_speed``'s ``limited_by``: the path's term reaches its allocation; the detector's envelope reaches
#: the accessible volume's boundary first; the term exceeds the allocation even with no release velocity.
LIMITS = ("allocation", "accessible-volume boundary", "at rest")


def max_release_speed(cfg, limit_g: float | None = None, lumps=None, bodies=None, directions=DIRECTIONS_K) -> dict:
    """The largest release speed relative to the capsule [m/s] along each direction of K (module docstring):
    ``{"limit_g", "directions": [{"direction_K", "speed_m_s", "limited_by", "path_accel_g"}],
    "min_speed_m_s", "worst_direction_K", "limited_by"}``; ``limited_by`` (:data:`LIMITS`) is ``"allocation"``
    (the path's f_s term reaches ``limit_g``, its allocation; default the η goal as an acceleration),
    ``"accessible-volume boundary"`` (the detector's envelope reaches the allowed volume's boundary first) or
    ``"at rest"`` (the term exceeds the allocation even without a release velocity).  The series' trust is not
    a limit: near the walls the path's term is evaluated with the order raised or by brute force."""
    lumps = capsule_lumps(cfg.gravity.capsule) if lumps is None else lumps
    bodies = map_bodies(cfg) if bodies is None else bodies
    limit = goal_accel_g(cfg) if limit_g is None else float(limit_g)
    c = cfg.gravity.capsule
    s_hi = 2.0 * max(c.radius_m, c.height_m) / cfg.simulation.duration_s
    v0 = np.asarray(cfg.simulation.capsule_motion.release_velocity_K_m_s, dtype=float)

    def term(v):
        cc = _with_release(cfg, v)
        pp = path_p1(cc, lumps, bodies, rate_hz=4.0)
        return path_fit(cc, pp["t"], pp["C1"])["accel_g"]

    out = []
    for u in directions:
        u = np.asarray(u, dtype=float)
        if not _inside(cfg, v0):
            out.append({"direction_K": u.tolist(), "speed_m_s": 0.0, "limited_by": "accessible-volume boundary",
                        "path_accel_g": None})
            continue
        s_geo = _bisect(lambda s: _inside(cfg, v0 + s * u), 0.0, s_hi)
        a_geo = term(v0 + s_geo * u)
        if a_geo <= limit:
            out.append({"direction_K": u.tolist(), "speed_m_s": float(s_geo),
                        "limited_by": "accessible-volume boundary", "path_accel_g": float(a_geo)})
        elif term(v0) > limit:
            out.append({"direction_K": u.tolist(), "speed_m_s": 0.0, "limited_by": "at rest",
                        "path_accel_g": float(term(v0))})
        else:
            s = _bisect(lambda s: term(v0 + s * u) <= limit, 0.0, s_geo)
            out.append({"direction_K": u.tolist(), "speed_m_s": float(s), "limited_by": "allocation",
                        "path_accel_g": float(term(v0 + s * u))})
    k = int(np.argmin([d["speed_m_s"] for d in out]))
    return {"limit_g": limit, "base_release_velocity_K_m_s": v0.tolist(), "directions": out,
            "min_speed_m_s": out[k]["speed_m_s"], "worst_direction_K": out[k]["direction_K"],
            "limited_by": out[k]["limited_by"]}
