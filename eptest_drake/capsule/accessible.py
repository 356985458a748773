"""Where the detector can be inside the capsule: the centres at which its envelope (the case C, or a cryostat
around it) lies inside the capsule's allowed volume, clear of the walls, the caps' inner faces, the rings and
the point masses.

Frames and units: K the capsule (Ko its centre, Kz its axis); the spin axis along Kx; positions [m].

Envelopes (``gravity.map.envelope``):

- ``"case"``: C as the uniform ellipsoid of its mass m and principal moments (I_x, I_y, I_z) (its semi-axes from
  I_x = m (b_y² + b_z²)/5 and its two companions), swept about the spin axis: a spheroid of semi-axis a = b_x along
  Kx and b = max(b_y, b_z) across it.  Its horizontal reach from the axis Kz is the largest |p_⊥ + (a cos t, b sin
  t)| over the ellipse of its equator (sampled at :data:`N_RIM` angles; a convex function peaks on the rim), its
  vertical reach p_z ± b; a ring lump or point mass at q is clear when ((q − p)_x / a)² + |(q − p)_⊥x|² / b² > 1.
- ``"cylinder"``: a cryostat of radius ρ_c and height h coaxial with Kz: horizontal reach |p_⊥| + ρ_c, vertical
  p_z ± h/2; a ring lump or point mass q is clear when |q_z − p_z| > h/2 or |(q − p)_⊥z| > ρ_c.

:func:`margins` returns each constraint as a margin [m] (≥ 0 inside), so :func:`accessible` is all margins ≥ 0 and
the map's refinement uses the same functions as SLSQP constraints.

Source: closed form (the uniform ellipsoid's moments; the geometry of a spheroid and a cylinder in a cylinder).
Tested in: tests/test_interior_map.py::test_accessible_volume_keeps_the_case_inside_the_capsule.
"""

from __future__ import annotations

import numpy as np

from eptest_drake.capsule.parts import cap_inner_faces, ring_lumps

__all__ = ["envelope", "margins", "accessible", "N_RIM"]

#: Samples of the spheroid's equator for its horizontal reach.
N_RIM = 96


def envelope(cfg) -> dict:
    """``{"kind", "a_m", "b_m"}`` (case: the spheroid's semi-axes along and across Kx) or ``{"kind",
    "radius_m", "height_m"}`` (cylinder) [m]."""
    e = cfg.gravity.map.envelope
    if e.kind == "cylinder":
        return {"kind": "cylinder", "radius_m": float(e.radius_m), "height_m": float(e.height_m)}
    C = cfg.detector.C
    m = float(C.mass_kg)
    Ix, Iy, Iz = (float(v) for v in C.inertia_kg_m2)
    sq = lambda v: float(np.sqrt(max(v, 0.0)))                       # noqa: E731
    bx, by, bz = sq(2.5 * (Iy + Iz - Ix) / m), sq(2.5 * (Ix + Iz - Iy) / m), sq(2.5 * (Ix + Iy - Iz) / m)
    return {"kind": "case", "a_m": bx, "b_m": max(by, bz)}


def _obstacles(cfg) -> np.ndarray:
    c = cfg.gravity.capsule
    pts = [np.asarray(e.p_KM_K_m, float)[None] for e in c.extra_point_masses]
    pts += [ring_lumps(r.mass_kg, r.z_m, r.radius_m, r.n_lumps, r.phase_deg).p_KL_K for r in c.rings]
    return np.concatenate(pts) if pts else np.zeros((0, 3))


def margins(cfg, points_K, env: dict | None = None) -> dict:
    """Each constraint's margin [m] (≥ 0: satisfied) at the centres ``points_K`` (P, 3): ``"wall"``, ``"top"``,
    ``"bottom"``, ``"obstacles"`` (rings and point masses; for the spheroid a dimensionless level ((·/a)² + (·/b)²)
    − 1 times b) and, for a cylindrical ``gravity.allowed_volume``, ``"allowed_radius"``, ``"allowed_top"``,
    ``"allowed_bottom"``.  Each (P,)."""
    g = cfg.gravity
    env = envelope(cfg) if env is None else env
    c, a = g.capsule, g.allowed_volume
    P = np.asarray(points_K, float).reshape(-1, 3)
    top, bottom = cap_inner_faces(c)
    if env["kind"] == "case":
        ea, eb = env["a_m"], env["b_m"]
        t = np.linspace(0.0, 2 * np.pi, N_RIM, endpoint=False)
        rim = np.stack([ea * np.cos(t), eb * np.sin(t)], axis=1)                      # (N, 2) in (x, y)
        reach = np.linalg.norm(P[:, None, :2] + rim[None], axis=2).max(axis=1)
        half = eb
    else:
        reach = np.hypot(P[:, 0], P[:, 1]) + env["radius_m"]
        half = 0.5 * env["height_m"]
    out = {"wall": c.radius_m - reach, "top": top - (P[:, 2] + half), "bottom": (P[:, 2] - half) - bottom}
    Q = _obstacles(cfg)
    if Q.shape[0]:
        D = Q[None] - P[:, None]                                                       # (P, M, 3)
        if env["kind"] == "case":
            lev = (D[..., 0] / env["a_m"]) ** 2 + (D[..., 1] ** 2 + D[..., 2] ** 2) / env["b_m"] ** 2
            out["obstacles"] = env["b_m"] * (np.sqrt(lev.min(axis=1)) - 1.0)
        else:
            # a lump is clear when it is off the cylinder's side or beyond its ends (the larger of the two)
            side = np.hypot(D[..., 0], D[..., 1]) - env["radius_m"]
            out["obstacles"] = np.maximum(side, np.abs(D[..., 2]) - half).min(axis=1)
    if a.kind == "cylinder":
        out.update({"allowed_radius": a.radius_m - reach, "allowed_top": a.z_max_m - (P[:, 2] + half),
                    "allowed_bottom": (P[:, 2] - half) - a.z_min_m})
    return out


def accessible(cfg, points_K, env: dict | None = None) -> np.ndarray:
    """(P,) bool: centres at which the whole envelope lies in the allowed volume (every :func:`margins` ≥ 0)."""
    m = margins(cfg, points_K, env)
    return np.all(np.stack(list(m.values())) >= 0.0, axis=0)
