"""Where the proof masses sit: each body the commands place at ``gravity.p_KB_K_m`` inside the capsule with the
multipole series convergent there, its shape buildable, and the detector's inertias those of their shapes
(unless said to differ).  Checks only: the shapes, the capsule's lumps and the convergence radius come from the
shapes, capsule and model folders."""

from __future__ import annotations

import numpy as np

from eptest_drake.capsule.parts import capsule_lumps
from eptest_drake.capsule.placement import check_inside
from eptest_drake.model.multipole import check_convergence
from eptest_drake.schema.sections import Config, ConfigError, pair_proof_masses
from eptest_drake.shapes import body_from_config, body_parameters, bounding_radius
from eptest_drake.validation.plausibility import MAX_DENSITY_KG_M3

__all__ = ["validate_placement", "check_inertia_matches_shape", "shape_call"]


def validate_placement(cfg: Config):
    """Each proof mass the commands place at ``gravity.p_KB_K_m`` (the single body of the gravity figures and the
    A/B pair of the differential and of the Diagram) lies inside the capsule, clear of its point masses, with
    the multipole series convergent there (bounding radius below the distance to the nearest lump).  Returns
    the capsule's lumps (for the checks of the path and of the compensation candidates)."""
    g = cfg.gravity
    bodies = {"gravity.proof_mass": g.proof_mass}
    bodies.update({f"detector.{n}.shape": pm for n, pm in pair_proof_masses(cfg.detector).items()})
    name = "gravity.capsule"
    try:
        lumps = capsule_lumps(g.capsule)
        for name, pm in bodies.items():
            body_from_config(pm, 0, name=name)          # the shape can be built (its sizing solved)
            rho = body_parameters(pm, name)["density_kg_m3"]
            if rho > MAX_DENSITY_KG_M3:
                mass = "gravity.proof_mass.mass_kg" if name == "gravity.proof_mass" else name[:-6] + ".mass_kg"
                raise ConfigError(f"{mass}, {name}: {pm.mass_kg:g} kg in this shape is {rho:.3g} kg/m^3, denser than "
                                  f"any material ({MAX_DENSITY_KG_M3:g} kg/m^3)")
            r = bounding_radius(pm, name)
            where = f"gravity.p_KB_K_m ({name})"
            check_inside(g.capsule, g.p_KB_K_m, r, field=where)
            check_convergence(lumps.p_KL_K, g.p_KB_K_m, r, field=where)
    except ConfigError:
        raise
    except ValueError as e:          # the shape and engine functions name the field in their messages
        raise ConfigError(" ".join(str(e).split())) from None
    except ArithmeticError as e:     # an overflow while sizing an absurd shape
        raise ConfigError(f"{name}: the shape cannot be built from these sizes ({type(e).__name__})") from None
    check_inertia_matches_shape(cfg)
    return lumps


def check_inertia_matches_shape(cfg: Config) -> None:
    for n in ("A", "B"):
        body = getattr(cfg.detector, n)
        if not body.inertia_differs_from_shape:
            J = body_from_config(body.proof_mass(centred=True), 2, name=f"detector.{n}.shape")
            S = J.second_moments - J.mass * np.outer(J.com, J.com)
            I_shape = np.diag(np.trace(S) * np.eye(3) - S)
            if not np.allclose(body.inertia_kg_m2, I_shape, rtol=1e-9, atol=0.0):
                raise ConfigError(f"detector.{n}.inertia_kg_m2: {list(body.inertia_kg_m2)} is not the shape's central "
                                  f"inertia {np.round(I_shape, 12).tolist()}; set detector.{n}.inertia_differs_from_shape "
                                  f"to true to say they differ")


def shape_call(name: str, fn, *args):
    """``fn(*args)`` of the shape functions, with an overflow while sizing an absurd shape as a one-line error."""
    try:
        return fn(*args)
    except ConfigError:
        raise
    except ValueError as e:
        raise ConfigError(" ".join(str(e).split())) from None
    except ArithmeticError as e:
        raise ConfigError(f"{name}: the shape cannot be built from these sizes ({type(e).__name__})") from None
