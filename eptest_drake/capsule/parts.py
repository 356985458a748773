"""The capsule's parts beyond the uniform thin shell: end caps with their own areal density or thickness, rings
of mass at chosen heights, point masses — and the lumps of the whole capsule from its configuration.

Frame K (origin Ko at the shell's centre, Kz its axis), SI.  The shell's parts come from the cubature of
:mod:`eptest_drake.capsule.shell` taken with unit areal density (the lump weights are areas), then scaled:

- side wall σ_w, each cap σ_c (its ``areal_density_kg_m2``, or σ_w when 0), with the shell's mass
  M = σ_w (A_wall + n₀ A_cap) + Σ_given σ_c A_cap (n₀ the caps of density 0) solved for σ_w;
- a cap of thickness t > 0 is the same surface rule repeated on ``layers`` Gauss–Legendre layers
  z = ±(H/2 − t/2 + (t/2) x_l), weights w_l/2 (the slab's mass is its areal density times its area);
- a ring (mass M_r, radius r, height z) is n equal lumps at φ_j = φ₀ + 2πj/n: the trapezoid rule on the
  circle, exact for the ring's azimuthal harmonics below n.

With both caps at their defaults and no rings the lumps are exactly those of
:func:`eptest_drake.capsule.shell.shell_lumps` (the paper's case is unchanged).

Source: the paper's "Overview" (a hollow cylinder covered by two flat caps, lumped masses); the cubatures are
textbook.  Tested in: tests/test_capsule_parts.py::test_caps_rings_and_masses_add_up_and_sit_where_configured,
tests/test_capsule_parts.py::test_thick_cap_field_matches_its_layers_integral.
"""

from __future__ import annotations

import math

import numpy as np

from eptest_drake.capsule.shell import Lumps, gauss_legendre, shell_area, shell_lumps
from eptest_drake.schema.sections import ConfigError

__all__ = ["capsule_lumps", "ring_lumps", "cap_masses", "has_detail", "cap_inner_faces"]


def has_detail(cfg) -> bool:
    """True when the capsule ``cfg`` (a CapsuleConfig) has anything beyond the uniform thin shell and its point
    masses: a cap with its own density or thickness, or a ring."""
    return bool(cfg.rings) or any(c.areal_density_kg_m2 != 0.0 or c.thickness_m != 0.0
                                  for c in (cfg.top_cap, cfg.bottom_cap))


def cap_masses(cfg) -> dict:
    """The shell's areal densities and masses: ``{"wall_sigma_kg_m2", "top_sigma_kg_m2", "bottom_sigma_kg_m2",
    "wall_kg", "top_kg", "bottom_kg"}``.  Raises ConfigError naming the cap when the caps' own masses exceed
    ``mass_kg``.

    Source: the module docstring (the shell's mass shared between its parts).
    Tested in: tests/test_capsule_parts.py::test_caps_rings_and_masses_add_up_and_sit_where_configured.
    """
    a_wall, a_cap = shell_area(cfg.radius_m, cfg.height_m)
    given = [(n, c.areal_density_kg_m2) for n, c in (("top_cap", cfg.top_cap), ("bottom_cap", cfg.bottom_cap))]
    n_free = sum(1 for _, s in given if s == 0.0)
    rest = cfg.mass_kg - sum(s * a_cap for _, s in given)
    if rest <= 0.0:
        name = next(n for n, s in given if s > 0.0)
        raise ConfigError(f"gravity.capsule.{name}.areal_density_kg_m2: the caps' own masses "
                          f"({cfg.mass_kg - rest:.6g} kg) leave nothing of the shell's mass_kg {cfg.mass_kg:g} kg "
                          f"for the side wall")
    sw = rest / (a_wall + n_free * a_cap)
    st, sb = (s if s > 0.0 else sw for _, s in given)
    return {"wall_sigma_kg_m2": sw, "top_sigma_kg_m2": st, "bottom_sigma_kg_m2": sb,
            "wall_kg": sw * a_wall, "top_kg": st * a_cap, "bottom_kg": sb * a_cap}


def cap_inner_faces(cfg) -> tuple:
    """Heights [m] of the caps' inner faces: (H/2 − t_top, −H/2 + t_bottom)."""
    h = 0.5 * cfg.height_m
    return h - cfg.top_cap.thickness_m, -h + cfg.bottom_cap.thickness_m


def ring_lumps(mass_kg: float, z_m: float, radius_m: float, n_lumps: int, phase_deg: float = 0.0) -> Lumps:
    """A coaxial ring as ``n_lumps`` equal lumps at equally spaced azimuths from ``phase_deg`` (frame K, SI).

    Tested in: tests/test_capsule_parts.py::test_ring_on_axis_matches_the_closed_form.
    """
    phi = math.radians(phase_deg) + 2.0 * math.pi * np.arange(int(n_lumps)) / int(n_lumps)
    p = np.column_stack([radius_m * np.cos(phi), radius_m * np.sin(phi), np.full(phi.size, float(z_m))])
    return Lumps(p_KL_K=p, mass_kg=np.full(phi.size, float(mass_kg) / int(n_lumps)))


def _layers(cap_p, cap_w, z_outer, inward, thickness, layers):
    """A cap's surface rule repeated on Gauss–Legendre layers through its thickness (weights: areas × w_l/2)."""
    if thickness == 0.0:
        return cap_p, cap_w
    x, w = gauss_legendre(int(layers))
    ps, ws = [], []
    for xl, wl in zip(x, w):
        z = z_outer + inward * 0.5 * thickness * (1.0 - xl)
        q = cap_p.copy()
        q[:, 2] = z
        ps.append(q)
        ws.append(cap_w * 0.5 * wl)
    return np.concatenate(ps), np.concatenate(ws)


def capsule_lumps(cfg) -> Lumps:
    """Lumps of the capsule ``cfg`` (a CapsuleConfig): the shell (wall, top cap, bottom cap, each with its own
    density and thickness), then the rings, then the extra point masses.

    Tested in: tests/test_capsule_parts.py::test_caps_rings_and_masses_add_up_and_sit_where_configured,
    tests/test_capsule.py::test_capsule_lumps_uses_config_fields.
    """
    if not has_detail(cfg):
        shell = shell_lumps(cfg.radius_m, cfg.height_m, cfg.mass_kg, cfg.n_nodes, cfg.discretization)
        parts_p, parts_m = [shell.p_KL_K], [shell.mass_kg]
    else:
        a_wall, a_cap = shell_area(cfg.radius_m, cfg.height_m)
        unit = shell_lumps(cfg.radius_m, cfg.height_m, a_wall + 2.0 * a_cap, cfg.n_nodes, cfg.discretization)
        h = 0.5 * cfg.height_m
        z = unit.p_KL_K[:, 2]
        top, bottom = z == h, z == -h
        wall = ~(top | bottom)
        s = cap_masses(cfg)
        tp, tw = _layers(unit.p_KL_K[top], unit.mass_kg[top], h, -1.0, cfg.top_cap.thickness_m,
                         cfg.top_cap.layers)
        bp, bw = _layers(unit.p_KL_K[bottom], unit.mass_kg[bottom], -h, 1.0, cfg.bottom_cap.thickness_m,
                         cfg.bottom_cap.layers)
        parts_p = [unit.p_KL_K[wall], tp, bp]
        parts_m = [unit.mass_kg[wall] * s["wall_sigma_kg_m2"], tw * s["top_sigma_kg_m2"],
                   bw * s["bottom_sigma_kg_m2"]]
        for r in cfg.rings:
            ring = ring_lumps(r.mass_kg, r.z_m, r.radius_m, r.n_lumps, r.phase_deg)
            parts_p.append(ring.p_KL_K)
            parts_m.append(ring.mass_kg)
    extras = list(cfg.extra_point_masses)
    if extras:
        parts_p.append(np.array([list(map(float, e.p_KM_K_m)) for e in extras], dtype=float).reshape(-1, 3))
        parts_m.append(np.array([float(e.mass_kg) for e in extras], dtype=float))
    if len(parts_p) == 1:
        return Lumps(p_KL_K=parts_p[0], mass_kg=parts_m[0])
    return Lumps(p_KL_K=np.ascontiguousarray(np.concatenate(parts_p)), mass_kg=np.concatenate(parts_m))
