"""Adding the capsule's gravity to a MultibodyPlant in one call, and the consistency check of the gravity bodies
against the plant.

:func:`add_capsule_gravity` adds a :class:`~eptest_drake.systems.multipole_gravity.MultipoleGravity` and the
capsule-pose source to a user's own ``DiagramBuilder`` and plant, wires the plant's ``body_poses`` into it and
(by default) its ``spatial_forces`` into the plant's ``applied_spatial_force`` input.  That input takes one
connection: when other force sources must reach it too, pass ``connect=False`` and feed
``CapsuleGravity.spatial_forces_output_port`` with the others through an
``ExternallyAppliedSpatialForceMultiplexer`` (as :func:`eptest_drake.systems.diagram.build_fall_diagram` does).

Frames (Drake monogram notation): W the plant's world frame, K the capsule (lump positions ``p_KL_K``), B each
body (integrals ``J_B`` about Bo, in B).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Optional, Sequence

import numpy as np
from pydrake.math import RigidTransform
from pydrake.systems.primitives import ConstantVectorSource, TrajectorySource

from eptest_drake.capsule.field import CapsuleField

from .multipole_gravity import CapsulePoseSource, GravityBody, MultipoleGravity, pose_to_vector12

__all__ = ["CapsuleGravity", "add_capsule_gravity", "check_gravity_bodies", "MASS_CM_RTOL"]

#: Relative tolerance of the mass and CM agreement between a gravity body and its plant body.
MASS_CM_RTOL = 1e-12


def check_gravity_bodies(plant, bodies: Sequence[GravityBody], rtol: float = MASS_CM_RTOL) -> None:
    """Check that each gravity body's mass and CM (``J_B`` orders 0 and 1) are its plant body's.

    Mass: ``|m_J − m| ≤ rtol·|m|`` with ``m = plant.get_body(i).default_mass()``; CM (when ``J_B`` holds order 1):
    ``|c_J − c| ≤ rtol·ℓ`` with ``c = default_com()`` (p_BoBcm_B) and ℓ the body's RMS radius about Bo,
    ``√(tr G_BBo_B / 2)`` from its default unit inertia (a length no smaller than |c|).  Raises ``ValueError``
    with a one-line message naming the body on a mismatch.

    Source: textbook (tr I_BBo = 2 ∫|ρ|² dm, so ℓ² = ∫|ρ|² dm / m ≥ |∫ρ dm / m|² = |c|²).
    Tested in: tests/test_systems_gravity.py::test_gravity_body_mass_or_cm_mismatch_names_the_body
    """
    for b in bodies:
        body = plant.get_body(b.body_index)
        m = float(body.default_mass())
        mJ = float(b.J_B.mass)
        if not abs(mJ - m) <= rtol * abs(m):
            raise ValueError(f"gravity body {b.name!r}: mass {mJ!r} kg differs from the plant body "
                             f"{body.name()!r}'s {m!r} kg (relative tolerance {rtol:g})")
        if b.J_B.order < 1 or m == 0.0:
            continue
        c = np.asarray(body.default_com(), dtype=float).reshape(3)
        cJ = np.asarray(b.J_B.com, dtype=float)
        ell = float(np.sqrt(0.5 * np.trace(body.default_unit_inertia().CopyToFullMatrix3())))
        if not np.linalg.norm(cJ - c) <= rtol * ell:
            raise ValueError(f"gravity body {b.name!r}: CM {cJ.tolist()} m differs from the plant body "
                             f"{body.name()!r}'s default CoM {c.tolist()} m (tolerance {rtol:g} × {ell:.3g} m)")


@dataclass(frozen=True)
class CapsuleGravity:
    """What :func:`add_capsule_gravity` added: ``gravity`` (the MultipoleGravity system) and
    ``capsule_pose_source`` (a ConstantVectorSource, a CapsulePoseSource when the capsule moves with a constant
    acceleration, or a TrajectorySource along a configured motion)."""
    gravity: object
    capsule_pose_source: object

    @property
    def spatial_forces_output_port(self):
        """The gravity's ``spatial_forces`` output (for the plant's applied_spatial_force input)."""
        return self.gravity.get_spatial_forces_output_port()


def _as_field(capsule, max_order: int, extra_orders: int, lattice_m: float, anchor_K) -> CapsuleField:
    if isinstance(capsule, CapsuleField):
        return capsule
    if hasattr(capsule, "p_KL_K") and hasattr(capsule, "mass_kg"):
        p_KL_K, mass_kg = capsule.p_KL_K, capsule.mass_kg
    else:
        p_KL_K, mass_kg = capsule
    return CapsuleField(p_KL_K, mass_kg, max_order + 1, extra_orders=extra_orders, lattice_m=lattice_m,
                        anchor_K=anchor_K)


def add_capsule_gravity(builder, plant, bodies, capsule, max_order: int = 4, *, X_WK: Optional[RigidTransform] = None,
                        v_WK_W=(0.0, 0.0, 0.0), a_WK_W=(0.0, 0.0, 0.0), extra_orders: int = 5,
                        lattice_m: float = 0.01, anchor_K=None, connect: bool = True,
                        name: str = "multipole_gravity", pose_trajectory=None) -> CapsuleGravity:
    """Add the capsule's gravity on ``bodies`` of ``plant`` (already in ``builder``) and wire it.

    ``bodies``: a sequence of :class:`~eptest_drake.systems.multipole_gravity.GravityBody`, or a mapping from
    plant body name to its InertiaIntegrals ``J_B`` (about Bo, in B, to order ≥ ``max_order``).
    ``capsule``: a :class:`~eptest_drake.capsule.field.CapsuleField` (its own order, lattice and anchor are used),
    an :class:`eptest_drake.capsule.Lumps`, or a pair ``(p_KL_K (N, 3) [m], mass_kg (N,))``.
    ``X_WK``: the capsule pose at t = 0 (default identity); ``v_WK_W`` [m/s] and ``a_WK_W`` [m/s²]: its constant
    velocity and acceleration in W (both zero: a ConstantVectorSource, else a CapsulePoseSource);
    ``pose_trajectory``: instead, X_WK(t) as a 12-row Drake trajectory in the layout of ``pose_to_vector12``
    (:func:`eptest_drake.systems.capsule_motion_source.capsule_pose_trajectory`), fed by a TrajectorySource.
    ``extra_orders``, ``lattice_m``, ``anchor_K``: the field's shift margin, lattice step [m] and anchor in K
    (default: Wo expressed in K, i.e. where a detector released at Wo starts).
    ``connect``: connect the forces to ``plant.get_applied_spatial_force_input_port()``; ``ValueError`` if that
    input is already connected (then pass ``connect=False`` and multiplex ``spatial_forces_output_port``).

    Checks the bodies' mass and CM against the plant (:func:`check_gravity_bodies`).  Returns
    :class:`CapsuleGravity`.
    """
    n = int(max_order)
    if isinstance(bodies, Mapping):
        bodies = [GravityBody(plant.GetBodyByName(k).index(), k, J) for k, J in bodies.items()]
    bodies = list(bodies)
    check_gravity_bodies(plant, bodies)
    X_WK = RigidTransform() if X_WK is None else X_WK
    anchor = X_WK.inverse().translation() if anchor_K is None else anchor_K
    field = _as_field(capsule, n, extra_orders, lattice_m, anchor)
    forces_in = plant.get_applied_spatial_force_input_port()
    if connect and builder.IsConnectedOrExported(forces_in):
        raise ValueError("plant applied_spatial_force input is already connected: call add_capsule_gravity with "
                         "connect=False and multiplex its spatial_forces_output_port with the other sources")
    gravity = builder.AddSystem(MultipoleGravity(field, bodies, n))
    gravity.set_name(name)
    v, a = np.asarray(v_WK_W, float).reshape(3), np.asarray(a_WK_W, float).reshape(3)
    if pose_trajectory is not None:
        source = builder.AddSystem(TrajectorySource(pose_trajectory))
        port = source.get_output_port()
    elif np.any(a != 0) or np.any(v != 0):
        source = builder.AddSystem(CapsulePoseSource(X_WK.rotation().matrix(), X_WK.translation(), v, a))
        port = source.get_capsule_pose_output_port()
    else:                                   # at rest in W: a constant (C++) source, no Python per step
        source = builder.AddSystem(ConstantVectorSource(pose_to_vector12(X_WK)))
        port = source.get_output_port()
    source.set_name("capsule_pose")
    builder.Connect(plant.get_body_poses_output_port(), gravity.get_body_poses_input_port())
    builder.Connect(port, gravity.get_capsule_pose_input_port())
    if connect:
        builder.Connect(gravity.get_spatial_forces_output_port(), forces_in)
    return CapsuleGravity(gravity=gravity, capsule_pose_source=source)
