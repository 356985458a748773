"""The capsule as lumped point masses: a thin closed cylindrical shell (plus optional extra point masses) — one
import path for its discretisation, fields, continuous reference, convergence and placement check.

Geometry (frame K): origin Ko at the shell's geometric centre, Kz its symmetry axis.  The shell has radius R,
height H and a uniform areal density σ = M / (2πRH + 2πR²) over the side wall and both flat end caps.  All
lengths [m], masses [kg], accelerations [m/s²].

The work is done in one module per concern; this module re-exports their public names:

- :mod:`eptest_drake.capsule.shell`: ``Lumps``, ``shell_lumps`` (``"gauss-legendre"`` or ``"equal-cells"``),
  ``gauss_legendre``, ``shell_area``;
- :mod:`eptest_drake.capsule.parts`: ``capsule_lumps`` (from a CapsuleConfig: caps with their own density or
  thickness, rings, point masses), ``ring_lumps``, ``cap_masses``;
- :mod:`eptest_drake.capsule.lump_fields`: ``lump_potential``, ``lump_acceleration``,
  ``lump_gravity_gradient``, ``min_distance`` (sign conventions there);
- :mod:`eptest_drake.capsule.reference`: ``shell_field_reference``, ``shell_gradient_reference``,
  ``shell_potential_reference``, the continuous shell without lumps;
- :mod:`eptest_drake.capsule.convergence`: ``convergence_table``, ``fit_loglog_slope``;
- :mod:`eptest_drake.capsule.placement`: ``check_inside``.

Each formula's source and test are named in the docstring of the function that implements it.
"""

from eptest_drake.capsule.convergence import convergence_table, fit_loglog_slope
from eptest_drake.capsule.lump_fields import lump_acceleration, lump_gravity_gradient, lump_potential, min_distance
from eptest_drake.capsule.parts import cap_masses, capsule_lumps, ring_lumps
from eptest_drake.capsule.placement import check_inside
from eptest_drake.capsule.reference import shell_field_reference, shell_gradient_reference, shell_potential_reference
from eptest_drake.capsule.shell import METHODS, SPLITS, Lumps, gauss_legendre, shell_area, shell_lumps

__all__ = [
    "Lumps", "METHODS", "SPLITS", "shell_lumps", "gauss_legendre", "capsule_lumps", "shell_area", "ring_lumps",
    "cap_masses",
    "lump_potential", "lump_acceleration", "lump_gravity_gradient",
    "shell_field_reference", "shell_gradient_reference", "shell_potential_reference",
    "convergence_table", "fit_loglog_slope", "check_inside", "min_distance",
]
