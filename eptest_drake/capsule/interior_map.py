"""The f_s error over the capsule's interior: the differential P1 acceleration of the A/B pair (and, per order,
of the single proof mass) on slices through the capsule axis and across it, and the worst location.

Frames and units: K the capsule (Ko its centre, Kz its axis); positions [m]; accelerations [g].  The spin axis
is Bx along Kx at every point (the attitude of :mod:`eptest_drake.engines.gravity`).

Slices (``gravity.map``): an *axial* slice at azimuth ψ holds Kz and the horizontal direction
u = (cos ψ, sin ψ, 0), points s u + z ẑ on a square grid of step h (s = k h, z = j h); a *cross* slice at
height z₀ holds (i h, j h, z₀).  A grid point is mapped when every proof mass (the single one and the pair)
fits inside the capsule there (clear of the walls, the caps' inner faces, rings and point masses) and its
bounding radius is at most ``max_series_ratio`` of the distance to the nearest lump, where the truncated
series is trusted.  The worst location is searched where the detector can be: the centres at which its
envelope (the case C, or a configured cryostat) lies inside the allowed volume
(:mod:`eptest_drake.capsule.accessible`).  It is the largest differential there: the mapped points refined off
the slices by scipy's SLSQP under the same constraints (kept only if larger), and the accessible points where the
bodies fit but the fixed-order series is not trusted, evaluated with the order raised until it converges or by
the brute-force sum (:mod:`eptest_drake.capsule.series_order`).  ``limited_by`` says what bounds it: a
constraint of the accessible volume binding at the worst point (for a grid point: a neighbour one step away is not
accessible), the series' trust surface (where neither the raised order nor the brute force is available), or
neither ("field maximum").

Source: the gravity engine (:mod:`eptest_drake.model.p1_field`, :mod:`eptest_drake.model.field_kernel`) evaluated on a grid.
Tested in: tests/test_interior_map.py::test_map_points_match_brute_force_quadrature,
tests/test_interior_map.py::test_map_marks_reachable_points_and_finds_the_worst_in_the_allowed_volume.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
from scipy.optimize import minimize

from eptest_drake.capsule.accessible import accessible, envelope, margins
from eptest_drake.capsule.field import shift_coefficients
from eptest_drake.capsule.parts import cap_inner_faces, capsule_lumps
from eptest_drake.capsule.series_order import WallSeries
from eptest_drake.model.constants import EARTH_GM, EARTH_RADIUS, STANDARD_GRAVITY
from eptest_drake.model.field_kernel import coefficients_at, nearest_lump_distance
from eptest_drake.model.p1_field import p1_at, p1_from_coefficients, p1_weights
from eptest_drake.schema.sections import pair_proof_masses
from eptest_drake.shapes import body_from_config, bounding_radius

__all__ = ["map_bodies", "slice_grids", "reachable", "in_allowed_volume", "interior_map", "pair_p1",
           "goal_accel_g", "worst_location_checks"]


def goal_accel_g(cfg) -> float:
    """The η goal as an acceleration [g]: η_goal · GM/(R_E + h)² / g_n (the EP signal at the release altitude)."""
    r = EARTH_RADIUS + cfg.simulation.altitude_m
    return cfg.budget.eta_goal * EARTH_GM / (r * r) / STANDARD_GRAVITY


def map_bodies(cfg, max_order: int | None = None) -> dict:
    """``{"A", "B", "proof_mass"}`` → (P1 weights W, bounding radius [m]) of the pair (centred) and of the single
    proof mass, at ``max_order`` (default ``gravity.max_order``)."""
    g = cfg.gravity
    K = g.max_order if max_order is None else int(max_order)
    n_ang = max(g.spin_angles, 2 * (K + 2))
    out = {}
    bodies = {"A": ("detector.A.shape", pair_proof_masses(cfg.detector)["A"]),
              "B": ("detector.B.shape", pair_proof_masses(cfg.detector)["B"]),
              "proof_mass": ("gravity.proof_mass", g.proof_mass)}
    for key, (name, pm) in bodies.items():
        out[key] = (p1_weights(body_from_config(pm, K, name=name), K, n_ang), bounding_radius(pm, name))
    return out


def pair_p1(c: dict) -> np.ndarray:
    """The pair's complex differential C₁ (P,) [g] from :func:`~eptest_drake.model.p1_field.p1_at` output."""
    return (c["A"] - c["B"]).sum(axis=1)


def slice_grids(cfg) -> list:
    """The map's slices: dicts with ``kind`` (``"axial"``/``"cross"``), ``azimuth_deg`` or ``z_m``, the grid
    coordinates ``u_m`` (nu,) and ``v_m`` (nv,) [m] (axial: s and z; cross: x and y) and ``points_K``
    (nv, nu, 3) [m]."""
    g = cfg.gravity
    c, h = g.capsule, g.map.spacing_m
    s = h * np.arange(-int(c.radius_m / h), int(c.radius_m / h) + 1)
    z = h * np.arange(-int(0.5 * c.height_m / h), int(0.5 * c.height_m / h) + 1)
    out = []
    for psi in g.map.axial_planes_deg:
        u = np.array([math.cos(math.radians(psi)), math.sin(math.radians(psi)), 0.0])
        u[np.abs(u) < 1e-15] = 0.0
        S, Z = np.meshgrid(s, z)
        P = S[..., None] * u + Z[..., None] * np.array([0.0, 0.0, 1.0])
        out.append({"kind": "axial", "azimuth_deg": float(psi), "u_m": s, "v_m": z, "points_K": P})
    for z0 in g.map.cross_heights_m:
        X, Y = np.meshgrid(s, s)
        P = np.stack([X, Y, np.full(X.shape, float(z0))], axis=-1)
        out.append({"kind": "cross", "z_m": float(z0), "u_m": s, "v_m": s, "points_K": P})
    return out


def reachable(cfg, points_K, radius_m: float, lumps, max_ratio: float) -> tuple:
    """(mask (P,), d (P,)): points where a ball of ``radius_m`` lies inside the capsule clear of walls, caps'
    inner faces, rings and point masses, with ``radius_m`` ≤ ``max_ratio`` × the distance d to the nearest
    lump [m]."""
    c = cfg.gravity.capsule
    P = np.asarray(points_K, dtype=float).reshape(-1, 3)
    rho = np.hypot(P[:, 0], P[:, 1])
    top, bottom = cap_inner_faces(c)
    ok = (c.radius_m - rho > radius_m) & (top - P[:, 2] > radius_m) & (P[:, 2] - bottom > radius_m)
    for r in c.rings:
        ok &= np.hypot(rho - r.radius_m, P[:, 2] - r.z_m) > radius_m
    for e in c.extra_point_masses:
        ok &= np.linalg.norm(P - np.asarray(e.p_KM_K_m, dtype=float), axis=1) > radius_m
    d = np.full(P.shape[0], np.nan)
    if np.any(ok):
        d[ok] = nearest_lump_distance(lumps.p_KL_K, P[ok])
        ok[ok] = radius_m <= max_ratio * d[ok]
    return ok, d


def in_allowed_volume(cfg, points_K) -> np.ndarray:
    """(P,) bool: the detector's centre at which its envelope (``gravity.map.envelope``) lies inside the
    capsule's allowed volume (``gravity.allowed_volume``): :func:`eptest_drake.capsule.accessible.accessible`."""
    return accessible(cfg, points_K)


def _refine(cfg, lumps, weights, K, r_max, x0, extra_orders: int = 8):
    """The largest |differential C₁| within ±one grid step of x0 under the mapping and allowed-volume
    constraints (SLSQP).  The field there is the exact Taylor shift of coefficients to order K + 1 +
    ``extra_orders`` about x0 (truncation ~ (h/d)^(extra + 1), 1e-6 relative at the trusted distance)."""
    c, m = cfg.gravity.capsule, cfg.gravity.map
    h = m.spacing_m
    top, bottom = cap_inner_faces(c)
    x0 = np.asarray(x0, float)
    C = coefficients_at(lumps.p_KL_K, lumps.mass_kg, x0[None], K + 1 + extra_orders)[0]
    d0 = float(nearest_lump_distance(lumps.p_KL_K, x0[None])[0])
    near = lumps.p_KL_K[np.linalg.norm(lumps.p_KL_K - x0, axis=1) <= d0 + 4.0 * h]

    def value(x):
        A = shift_coefficients(C, x - x0, K + 1)[None]
        return float(abs(pair_p1(p1_from_coefficients(A, weights, K))[0]))

    cons = [("fit", lambda x: c.radius_m - r_max - math.hypot(x[0], x[1])), ("fit", lambda x: top - r_max - x[2]),
            ("fit", lambda x: x[2] - bottom - r_max),
            ("series trust", lambda x: m.max_series_ratio * float(np.linalg.norm(near - x, axis=1).min()) - r_max)]
    for r in c.rings:
        cons.append(("fit", lambda x, r=r: math.hypot(math.hypot(x[0], x[1]) - r.radius_m, x[2] - r.z_m) - r_max))
    for e in c.extra_point_masses:
        cons.append(("fit", lambda x, e=e: float(np.linalg.norm(x - np.asarray(e.p_KM_K_m, float))) - r_max))
    env = envelope(cfg)
    for key in margins(cfg, x0[None], env):          # the envelope inside the allowed volume
        cons.append(("accessible-volume boundary", lambda x, key=key: float(margins(cfg, x[None], env)[key][0])))
    v0 = value(x0)
    scale = max(v0, 1e-300)
    res = minimize(lambda x: -value(x) / scale, x0, method="SLSQP", bounds=[(v - h, v + h) for v in x0],
                   constraints=[{"type": "ineq", "fun": f} for _, f in cons],
                   options={"maxiter": 100, "ftol": 1e-12, "eps": 1e-7})
    x = np.clip(np.asarray(res.x, float), x0 - h, x0 + h)

    def feasible(y):
        return all(f(y) >= 0.0 for _, f in cons)
    if not feasible(x):                     # SLSQP may end a hair outside a kink: back off towards x0
        lo, hi = 0.0, 1.0
        for _ in range(40):
            mid = 0.5 * (lo + hi)
            lo, hi = (mid, hi) if feasible(x0 + mid * (x - x0)) else (lo, mid)
        x = x0 + lo * (x - x0)
    v = value(x)
    if v <= v0:
        x, v = x0, v0
    return x, v, {name for name, f in cons if f(x) <= ACTIVE_M}


#: A constraint whose margin is below this at the worst location binds it [m].
ACTIVE_M = 1e-6


def _wall_points(cfg, slices, r_max, lumps) -> dict:
    """The accessible grid points of ``slices`` that the fixed-order series does not map but where the bodies fit
    in the capsule, each evaluated by :class:`~eptest_drake.capsule.series_order.WallSeries`:
    ``{"points": [(3,)], "values": [WallSeries.evaluate dicts]}``."""
    pts = []
    for sl in slices:
        P = sl["points_K"][sl["allowed"] & ~sl["mapped"]]
        if P.shape[0]:
            fits, _ = reachable(cfg, P, r_max, lumps, 1.0)
            pts += list(P[fits])
    if not pts:
        return {"points": [], "values": []}
    ws = WallSeries(cfg, lumps)
    return {"points": pts, "values": [ws.evaluate(p) for p in pts]}


def interior_map(cfg, lumps=None, bodies=None) -> dict:
    """The map of ``cfg`` (module docstring).  Returns plain data and arrays:

    ``slices``: the :func:`slice_grids` dicts, each with ``mapped`` (nv, nu) bool, ``allowed`` (nv, nu) bool,
    ``differential_P1_g`` (nv, nu) (NaN where not mapped), ``differential_P1_per_order_g`` and
    ``proof_mass_P1_per_order_g`` (K+1, nv, nu), ``pair_C1_g`` (nv, nu) complex; ``n_points`` mapped points;
    ``n_grid_points``; ``worst_location_m``, ``worst_differential_P1_accel_g`` (refined),
    ``worst_on_grid_m``, ``worst_on_grid_differential_P1_accel_g``; ``assumed_location_m``,
    ``assumed_differential_P1_accel_g``; ``series_ratio_at_worst``; ``limited_by`` (``"field maximum"``,
    ``"accessible-volume boundary"`` or ``"series trust"``), ``series_order_at_worst`` (None: brute force),
    ``method_at_worst``, ``n_wall_points`` (accessible points beyond the trusted ratio) and how many of them
    needed the brute force; ``envelope``; ``bounding_radius_m``; ``goal_accel_g``;
    ``proof_mass_worst_P1_per_order_g`` (K+1,).
    """
    g = cfg.gravity
    K = g.max_order
    lumps = capsule_lumps(g.capsule) if lumps is None else lumps
    bodies = map_bodies(cfg) if bodies is None else bodies
    weights = {k: v[0] for k, v in bodies.items()}
    r_max = max(v[1] for v in bodies.values())
    slices = slice_grids(cfg)
    dists = []
    for sl in slices:
        P = sl["points_K"].reshape(-1, 3)
        ok, d = reachable(cfg, P, r_max, lumps, g.map.max_series_ratio)
        sl["mapped"] = ok.reshape(sl["points_K"].shape[:2])
        sl["allowed"] = in_allowed_volume(cfg, P).reshape(sl["mapped"].shape)
        dists.append(d[ok])
    allP = np.concatenate([sl["points_K"][sl["mapped"]] for sl in slices])
    c = p1_at(lumps.p_KL_K, lumps.mass_kg, allP, weights, K, nearest_m=np.concatenate(dists))
    dpair = c["A"] - c["B"]
    start = 0
    for sl in slices:
        n = int(sl["mapped"].sum())
        shape = sl["mapped"].shape
        sl["pair_C1_g"] = np.full(shape, np.nan + 0j)
        sl["differential_P1_g"] = np.full(shape, np.nan)
        sl["differential_P1_per_order_g"] = np.full((K + 1,) + shape, np.nan)
        sl["proof_mass_P1_per_order_g"] = np.full((K + 1,) + shape, np.nan)
        sel = slice(start, start + n)
        sl["pair_C1_g"][sl["mapped"]] = dpair[sel].sum(axis=1)
        sl["differential_P1_g"][sl["mapped"]] = np.abs(dpair[sel].sum(axis=1))
        for k in range(K + 1):
            sl["differential_P1_per_order_g"][k][sl["mapped"]] = np.abs(dpair[sel, k])
            sl["proof_mass_P1_per_order_g"][k][sl["mapped"]] = np.abs(c["proof_mass"][sel, k])
        start += n
    cand = [(sl["differential_P1_g"][sl["mapped"] & sl["allowed"]], sl["points_K"][sl["mapped"] & sl["allowed"]])
            for sl in slices]
    vals = np.concatenate([v for v, _ in cand])
    pts = np.concatenate([p for _, p in cand])
    # accessible points where the bodies fit but the fixed-order series is not trusted: the raised order or the
    # brute force (series_order.WallSeries)
    wall = _wall_points(cfg, slices, r_max, lumps)
    if vals.size == 0 and not wall["values"]:
        raise ValueError("gravity.allowed_volume: no mapped grid point lies in it (a finer gravity.map.spacing_m "
                         "or a larger volume is needed)")
    j = int(np.argmax(vals)) if vals.size else -1
    worst_p, worst_v = (pts[j], float(vals[j])) if vals.size else (None, -1.0)
    grid_p, grid_v = (worst_p.copy(), worst_v) if vals.size else (None, -1.0)
    worst = {"method": "series", "series_order": K, "active": set()}
    if g.map.refine_worst and vals.size:
        order = np.argsort(vals)[::-1]
        starts = [pts[order[0]]] + [pts[i] for i in order[1:200]
                                    if np.linalg.norm(pts[i] - pts[order[0]]) > 5 * g.map.spacing_m][:2]
        for x0 in starts:
            x, v, active = _refine(cfg, lumps, weights, K, r_max, x0)
            if v > worst_v:
                worst_p, worst_v, worst["active"] = x, v, active
    for p, ev in zip(wall["points"], wall["values"]):
        if ev["C1"] is not None and abs(ev["C1"]) > max(worst_v, grid_v):
            worst_p, worst_v = p, float(abs(ev["C1"]))
            grid_p, grid_v = p.copy(), worst_v
            worst = {"method": ev["method"], "series_order": ev["series_order"], "active": set()}
    h = g.map.spacing_m
    if not worst["active"]:             # a grid point: bound by the volume when a neighbour is not accessible
        nb = worst_p + h * np.vstack([np.eye(3), -np.eye(3)])
        if not np.all(in_allowed_volume(cfg, nb)):
            worst["active"] = {"accessible-volume boundary"}
        elif worst["method"] is None:
            worst["active"] = {"series trust"}
    limited_by = ("accessible-volume boundary" if "accessible-volume boundary" in worst["active"] else
                  "series trust" if "series trust" in worst["active"] or "fit" in worst["active"] else
                  "field maximum")
    p_assumed = np.asarray(g.p_KB_K_m, dtype=float)
    c0 = p1_at(lumps.p_KL_K, lumps.mass_kg, p_assumed[None], weights, K)
    d_worst = float(nearest_lump_distance(lumps.p_KL_K, worst_p[None])[0])
    pm_per = [float(np.nanmax(np.concatenate([sl["proof_mass_P1_per_order_g"][k][sl["mapped"] & sl["allowed"]]
                                              for sl in slices]))) for k in range(K + 1)]
    return {
        "slices": slices, "n_points": int(allP.shape[0]),
        "n_grid_points": int(sum(sl["mapped"].size for sl in slices)),
        "spacing_m": float(g.map.spacing_m), "max_series_ratio": float(g.map.max_series_ratio),
        "bounding_radius_m": float(r_max),
        "worst_location_m": [float(v) for v in worst_p], "worst_differential_P1_accel_g": worst_v,
        "worst_on_grid_m": [float(v) for v in grid_p], "worst_on_grid_differential_P1_accel_g": grid_v,
        "series_ratio_at_worst": r_max / d_worst, "limited_by": limited_by,
        "series_order_at_worst": worst["series_order"], "method_at_worst": worst["method"],
        "n_wall_points": len(wall["points"]),
        "n_wall_points_brute_force": sum(ev["method"] == "brute force" for ev in wall["values"]),
        "assumed_location_m": [float(v) for v in p_assumed],
        "assumed_differential_P1_accel_g": float(abs(pair_p1(c0)[0])),
        "goal_accel_g": goal_accel_g(cfg),
        "proof_mass_worst_P1_per_order_g": pm_per,
        "allowed_volume": dataclasses.asdict(g.allowed_volume), "envelope": envelope(cfg),
    }


def worst_location_checks(cfg, worst_m, lumps=None, node_factor: int = 4, extra_orders: int = 2) -> dict:
    """How much the worst location's differential changes with ``node_factor`` × the capsule's lumps (the
    discretisation) and with ``extra_orders`` more orders of the series (its truncation): relative changes."""
    g = cfg.gravity
    p = np.asarray(worst_m, dtype=float)[None]
    lumps = capsule_lumps(g.capsule) if lumps is None else lumps
    w0 = {k: v[0] for k, v in map_bodies(cfg).items()}
    v0 = abs(pair_p1(p1_at(lumps.p_KL_K, lumps.mass_kg, p, w0, g.max_order))[0])
    fine = capsule_lumps(dataclasses.replace(g.capsule, n_nodes=node_factor * g.capsule.n_nodes))
    v_fine = abs(pair_p1(p1_at(fine.p_KL_K, fine.mass_kg, p, w0, g.max_order))[0])
    K2 = g.max_order + extra_orders
    w2 = {k: v[0] for k, v in map_bodies(cfg, K2).items()}
    v_ord = abs(pair_p1(p1_at(lumps.p_KL_K, lumps.mass_kg, p, w2, K2))[0])
    return {"n_nodes_fine": node_factor * g.capsule.n_nodes, "value_fine_g": float(v_fine),
            "discretisation_rel_change": float(abs(v_fine - v0) / v0),
            "max_order_check": K2, "value_higher_order_g": float(v_ord),
            "truncation_rel_change": float(abs(v_ord - v0) / v0)}

