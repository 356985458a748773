"""Proof-mass shapes: closed-form inertia integrals, exact imperfections, equal-moment sizing, brute-force
quadrature clouds and the adapters from a :class:`~eptest_drake.config.ProofMassConfig` — one import path.

Frame and units (SI throughout): every body is expressed in its own body frame B with the origin Bo at the
body's geometric centre and the symmetry (spin) axis along Bx.  Lengths in m, masses in kg, densities in
kg/m³; the integrals J[p,q,r] = ∫ x^p y^q z^r dm are in kg·m^(p+q+r) (see :mod:`eptest_drake.model.inertia`).

The work is done in one module per concern; this module re-exports their public names:

- :mod:`eptest_drake.shapes.integrals`: closed forms per shape (``solid_cylinder``, ``hollow_cylinder``,
  ``dumbbell``, ``box``, ``sphere``, ``uniform_body``) and volumes;
- :mod:`eptest_drake.shapes.imperfections`: ``stretched`` (ΔL/L, ΔR/R), ``with_density_gradient`` (ΔM/M);
- :mod:`eptest_drake.shapes.sizing`: ``size_equal_moments``, ``equal_moment_length_error``;
- :mod:`eptest_drake.shapes.quadrature`: ``quadrature``, the independent point clouds;
- :mod:`eptest_drake.shapes.from_config`: ``body_parameters``, ``body_from_config``, ``bounding_radius``,
  ``quadrature_from_config``;
- :mod:`eptest_drake.shapes.arguments`: the argument checks and ``KINDS``.

Each formula's source and test are named in the docstring of the function that implements it.
"""

from eptest_drake.shapes.arguments import KINDS
from eptest_drake.shapes.from_config import body_from_config, body_parameters, bounding_radius, quadrature_from_config
from eptest_drake.shapes.imperfections import stretched, with_density_gradient
from eptest_drake.shapes.integrals import (
    box,
    box_volume,
    dumbbell,
    dumbbell_volume,
    hollow_cylinder,
    hollow_cylinder_volume,
    solid_cylinder,
    solid_cylinder_volume,
    sphere,
    sphere_volume,
    uniform_body,
    volume,
)
from eptest_drake.shapes.quadrature import quadrature
from eptest_drake.shapes.sizing import equal_moment_length_error, size_equal_moments

__all__ = [
    "KINDS",
    "solid_cylinder", "hollow_cylinder", "dumbbell", "box", "sphere",
    "solid_cylinder_volume", "hollow_cylinder_volume", "dumbbell_volume", "box_volume", "sphere_volume",
    "volume", "uniform_body",
    "stretched", "with_density_gradient",
    "size_equal_moments", "equal_moment_length_error",
    "body_parameters", "body_from_config", "bounding_radius",
    "quadrature", "quadrature_from_config",
]
