"""Proof-mass bodies from a :class:`~eptest_drake.config.ProofMassConfig`: resolved sizes and imperfections, the
exact inertia integrals, the bounding radius, and the matching brute-force point cloud.

Frame B about Bo (Bx the symmetry/spin axis, By the sensitive axis), SI.  The steps, each exact:
size (the config's sizes, or :func:`~eptest_drake.shapes.sizing.size_equal_moments`) → stretch by ΔL/L, ΔR/R
(:func:`~eptest_drake.shapes.imperfections.stretched`) → linear density gradient ΔM/M
(:func:`~eptest_drake.shapes.imperfections.with_density_gradient`) → rigid offset
(:meth:`~eptest_drake.model.inertia.InertiaIntegrals.translated`).  :func:`quadrature_from_config` builds the same body
independently of the closed forms.
"""

from __future__ import annotations

import numpy as np

from eptest_drake.model.inertia import InertiaIntegrals
from eptest_drake.schema.sections import ProofMassConfig
from eptest_drake.shapes.arguments import AXES, check_dims, check_order, validate_proof_mass
from eptest_drake.shapes.imperfections import stretched, with_density_gradient
from eptest_drake.shapes.integrals import extent, uniform_integrals, volume
from eptest_drake.shapes.quadrature import check_n_per_axis, mapped_cloud
from eptest_drake.shapes.sizing import size_equal_moments

__all__ = ["body_parameters", "body_from_config", "bounding_radius", "quadrature_from_config"]


def _config_dims(pm: ProofMassConfig) -> dict:
    if pm.kind == "solid_cylinder":
        return {"radius_m": pm.radius_m, "length_m": pm.length_m}
    if pm.kind == "hollow_cylinder":
        return {"radius_m": pm.radius_m, "inner_radius_m": pm.inner_radius_m, "length_m": pm.length_m}
    if pm.kind == "dumbbell":
        return {"radius_m": pm.radius_m, "length_m": pm.length_m, "rod_radius_m": pm.rod_radius_m,
                "rod_length_m": pm.rod_length_m}
    if pm.kind == "box":
        return {"size_m": list(pm.box_size_m)}
    return {"radius_m": pm.radius_m}


def body_parameters(pm: ProofMassConfig, name: str = "proof_mass") -> dict:
    """The resolved description of the body :func:`body_from_config` builds (validated; SI).

    Keys: ``kind``; ``nominal_dims`` (before ΔL/L, ΔR/R; the equal-moment solution when equalizing);
    ``dims`` (after them); ``density_kg_m3`` (the uniform/mean density actually used); ``nominal_mass_kg``
    (= ``pm.mass_kg``); ``mass_kg`` (= nominal × (1+ΔL/L)(1+ΔR/R)², the built body's mass); ``stretch``
    (sx, sy, sz); ``gradient_rel``, ``gradient_axis``, ``extent_m`` (the full extent along that axis of the
    stretched body); ``offset_m`` (the rigid translation of the geometric centre from Bo).

    Tested in: tests/test_shapes.py::test_config_body_matches_config_quadrature (the mass),
    tests/test_shapes.py::test_default_config_pair_is_equalised (the sizes and density).
    """
    validate_proof_mass(name, pm)        # ConfigError (a ValueError) naming the field
    if pm.equalize_second_moments:
        if pm.kind == "hollow_cylinder":
            ratios = {"inner_radius_ratio": pm.inner_radius_m / pm.radius_m}
        elif pm.kind == "dumbbell":
            ratios = {"rod_radius_ratio": pm.rod_radius_m / pm.radius_m,
                      "rod_length_ratio": pm.rod_length_m / pm.radius_m,
                      "end_length_ratio": pm.length_m / pm.radius_m, "free": "axial_scale"}
        else:
            ratios = {}
        sized = size_equal_moments(pm.kind, pm.mass_kg, pm.density_kg_m3, **ratios)
        if pm.kind == "box":
            sized = {"size_m": sized["box_size_m"]}
        nominal = check_dims(pm.kind, sized)
    else:
        nominal = check_dims(pm.kind, _config_dims(pm))
    V = volume(pm.kind, **nominal)
    density = pm.mass_kg / V
    sx, sr = 1.0 + pm.delta_length_rel, 1.0 + pm.delta_radius_rel
    stretch = (sx, sr, sr)
    if pm.kind == "box":
        a, b, c = nominal["size_m"]
        dims = {"size_m": [a * sx, b * sr, c * sr]}
    else:
        dims = {k: v * (sx if k in ("length_m", "rod_length_m") else sr) for k, v in nominal.items()}
    if pm.kind == "sphere":
        ext = (2 * nominal["radius_m"] * sx, 2 * nominal["radius_m"] * sr, 2 * nominal["radius_m"] * sr)
    else:
        ext = extent(pm.kind, dims)
    axis = pm.density_gradient_axis
    return {
        "kind": pm.kind, "nominal_dims": nominal, "dims": dims, "density_kg_m3": density,
        "nominal_mass_kg": float(pm.mass_kg), "mass_kg": density * V * sx * sr * sr, "stretch": stretch,
        "gradient_rel": float(pm.density_gradient_rel), "gradient_axis": axis, "extent_m": ext[AXES[axis]],
        "offset_m": [float(v) for v in pm.p_BoBcm_B_m],
    }


def bounding_radius(pm: ProofMassConfig, name: str = "proof_mass") -> float:
    """Radius of the smallest sphere about Bo that holds the body described by ``pm`` [m] (after sizing,
    imperfections and offset).  Used for the series-convergence and inside-the-capsule checks.

    Axisymmetric bodies: the rim corner √((L/2)² + R²); box: half its diagonal; spheroid: its largest semi-axis;
    plus |offset|.  Source: closed form (geometry).
    Tested in: tests/test_shapes.py::test_bounding_radius_bounds_a_fine_quadrature_tightly.
    """
    bp = body_parameters(pm, name)
    if bp["kind"] == "sphere":            # a spheroid once stretched: the nominal radius times each stretch
        ext = 2 * bp["nominal_dims"]["radius_m"] * np.array(bp["stretch"])
    else:
        ext = np.array(extent(bp["kind"], bp["dims"]), dtype=float)
    if bp["kind"] == "sphere":
        half = ext.max() / 2
    elif bp["kind"] == "box":
        half = float(np.linalg.norm(ext / 2))
    else:  # axisymmetric about x: the rim corner (±L/2, R)
        half = float(np.hypot(ext[0] / 2, ext[1] / 2))
    return float(half + np.linalg.norm(bp["offset_m"]))


def body_from_config(pm: ProofMassConfig, order: int, name: str = "proof_mass") -> InertiaIntegrals:
    """Exact inertia integrals (to ``order``) of the proof mass described by ``pm``, in its body frame B about Bo.

    How mass, density and size interact:

    - ``equalize_second_moments`` false: the geometry is the config's sizes and the nominal mass is
      ``mass_kg``; the density used is mass_kg / V.  ``density_kg_m3`` is then informational only (0 or not).
    - ``equalize_second_moments`` true: ``mass_kg`` and ``density_kg_m3`` (> 0) fix the volume and
      :func:`~eptest_drake.shapes.sizing.size_equal_moments` the sizes (hollow cylinder: keeps inner_radius_m / radius_m; dumbbell:
      keeps rod_radius_m / radius_m and rod_length_m / length_m and solves the axial scale; box: a cube;
      the config's absolute sizes are otherwise unused).

    Imperfections, applied in this order, each exactly:

    1. ``delta_length_rel`` (ΔL/L), ``delta_radius_rel`` (ΔR/R): the body is stretched by 1+ΔL/L along x
       (cylinder and dumbbell lengths, box edge a, sphere → spheroid) and by 1+ΔR/R along y and z (all radii,
       box edges b, c) at fixed density, so the mass becomes mass_kg (1+ΔL/L)(1+ΔR/R)².
    2. ``density_gradient_rel`` = ΔM/M along ``density_gradient_axis``: ρ(s) = ρ0 (1 + (ΔM/M) s / E), E the
       full extent of the stretched body along that axis (cylinder: L or 2R; dumbbell: 2 L_e + L_rod or 2 R_e);
       mass unchanged, CM moved by (ΔM/M/E) ∫s² dm / m (solid cylinder along x: ΔM/M · L/12).
    3. ``p_BoBcm_B_m``: the body translated rigidly by this vector (its geometric centre moves there; for a
       uniform body that is the CM offset; with a gradient the CM is offset further by step 2's shift).

    Raises ValueError (:class:`~eptest_drake.config.ConfigError`) naming ``{name}.<field>`` for bad input.

    Source: closed forms (:mod:`eptest_drake.shapes.integrals`, :mod:`eptest_drake.shapes.imperfections`); the
    imperfections are those of the paper's "Minimizing the higher-order effects" (ΔL/L, ΔM/M).
    Tested in: tests/test_shapes.py::test_config_body_matches_config_quadrature,
    tests/test_shapes.py::test_density_gradient_mass_and_cm, tests/test_shapes.py::test_offset_moves_cm.
    """
    n = check_order(order)
    bp = body_parameters(pm, name)
    g = bp["gradient_rel"]
    n_build = n + 1 if g != 0.0 else n
    body = uniform_integrals(bp["kind"], bp["nominal_dims"], bp["density_kg_m3"], n_build)
    if bp["stretch"] != (1.0, 1.0, 1.0):
        body = stretched(body, bp["stretch"])
    if g != 0.0:
        body = with_density_gradient(body, g, bp["gradient_axis"], bp["extent_m"])
    if any(bp["offset_m"]):
        body = body.translated(bp["offset_m"])
    return body


def quadrature_from_config(pm: ProofMassConfig, n_per_axis: int, name: str = "proof_mass"):
    """Point cloud of the proof mass :func:`body_from_config` describes (same sizing, ΔL/L and ΔR/R stretch,
    density gradient, offset), built by brute-force quadrature of the nominal shape mapped through the
    stretch.  Returns ``(points (N, 3) [m] in B from Bo, weights (N,) [kg])``.

    Tested in: tests/test_shapes.py::test_config_body_matches_config_quadrature.
    """
    n = check_n_per_axis(n_per_axis)
    bp = body_parameters(pm, name)
    ext = [0.0, 0.0, 0.0]
    ext[AXES[bp["gradient_axis"]]] = bp["extent_m"]
    return mapped_cloud(bp["kind"], bp["nominal_dims"], bp["density_kg_m3"], n, bp["stretch"], bp["gradient_rel"],
                        bp["gradient_axis"], ext, bp["offset_m"])
