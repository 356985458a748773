"""Capsule gravity on the detector bodies as a Drake LeafSystem, order by order (paper "Gravitational Model",
"Analysis of Higher-order Mass Moments"), and the capsule's pose as a source.

Frames and units (SI, Drake monogram notation): W the freely falling world frame; K the capsule (origin Ko at
its geometric centre, Kz its symmetry axis); B any detector body (origin Bo, the frame the plant's body frame
uses).  Forces [N], torques [N m] about Bo.

The numerics live in the core (:mod:`eptest_drake.capsule.field`: the field about lattice centres, its exact
Taylor shift and the one wrench evaluator; :mod:`eptest_drake.model.moment_points`: the bodies' integrals as signed
point masses, rotated exactly).  :class:`MultipoleGravity` forms each body's pose in K from the plant's body
poses and the capsule pose, calls that evaluator (summed for the force output, order by order for the
diagnostic output) and expresses the result in W or B.  Every step is numpy arithmetic, so the same code runs for
float and for AutoDiffXd (object arrays): the systems are :class:`~pydrake.systems.scalar_conversion.TemplateSystem` s.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import List, Sequence

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.math import RigidTransform_
from pydrake.multibody.plant import ExternallyAppliedSpatialForce_
from pydrake.multibody.tree import BodyIndex
from pydrake.systems.framework import LeafSystem_

from eptest_drake.capsule.field import CapsuleField, WrenchEvaluator
from eptest_drake.model.inertia import InertiaIntegrals
from eptest_drake.model.moment_points import moment_point_set

from .leaf_helpers import make_spatial_force, template_system

__all__ = [
    "GravityBody", "MultipoleGravity_", "MultipoleGravity", "CapsulePoseSource_", "CapsulePoseSource",
    "pose_to_vector12", "vector12_to_pose",
]


# ============================================================================================ pose vectors
def pose_to_vector12(X) -> np.ndarray:
    """A RigidTransform X_WK as the 12-vector Drake's ``GetAsMatrix34()`` gives, flattened row-major:
    ``[R00 R01 R02 p0, R10 R11 R12 p1, R20 R21 R22 p2]`` (R = R_WK, p = p_WKo_W [m]).

    Tested in: tests/test_systems_gravity.py::test_pose_vector_round_trip
    """
    return np.asarray(X.GetAsMatrix34()).reshape(-1)


def vector12_to_pose(v):
    """Inverse of :func:`pose_to_vector12`: ``(R (3, 3), p (3,))`` as numpy arrays (any scalar type)."""
    M = np.asarray(v).reshape(3, 4)
    return M[:, :3], M[:, 3]


# ============================================================================================ bodies
@dataclass(frozen=True)
class GravityBody:
    """A plant body the capsule's gravity acts on.

    ``body_index``: the body's BodyIndex in the MultibodyPlant; ``name``: a label (diagnostics, messages);
    ``J_B``: its :class:`~eptest_drake.model.inertia.InertiaIntegrals` about Bo, expressed in B, to at least the
    gravity order.  Its mass and CM (orders 0 and 1) must be the plant body's
    (:func:`eptest_drake.systems.capsule_gravity.check_gravity_bodies`).
    """
    body_index: BodyIndex
    name: str
    J_B: InertiaIntegrals

    def __post_init__(self):
        if not isinstance(self.J_B, InertiaIntegrals):
            raise TypeError(f"GravityBody {self.name!r}: J_B must be InertiaIntegrals, got {type(self.J_B).__name__}")
        if not isinstance(self.body_index, BodyIndex):
            object.__setattr__(self, "body_index", BodyIndex(int(self.body_index)))


# ============================================================================================ systems
@template_system("MultipoleGravity_")
def MultipoleGravity_(T):
    """Capsule gravity on a set of plant bodies, to a configurable order (TemplateSystem: float, AutoDiffXd).

    .. pydrake_system::

        name: MultipoleGravity
        input_ports:
        - body_poses
        - capsule_pose
        output_ports:
        - spatial_forces
        - per_order

    Input ports:

    - ``body_poses``: the plant's ``body_poses`` output (``List[RigidTransform_[T]]`` X_WB, indexed by BodyIndex).
    - ``capsule_pose``: 12-vector X_WK (:func:`pose_to_vector12` layout: 3×4 ``[R_WK | p_WKo_W]`` row-major).

    Output ports (each depends on the two inputs only):

    - ``spatial_forces``: ``List[ExternallyAppliedSpatialForce_[T]]``, one per body, applied at Bo with
      ``F_Bo_W`` = (torque about Bo, force), both expressed in W [N m, N] — for the plant's
      ``applied_spatial_force`` input (through a multiplexer when there are other sources).
    - ``per_order``: diagnostics, the body-frame wrench per body and per order: a vector of
      ``num_bodies × (max_order + 1) × 6`` entries laid out ``[body][order][τx τy τz fx fy fz]`` with torque
      about Bo and force, both expressed in B [N m, N] (monopole … max order).

    Construction: ``MultipoleGravity(field, bodies, max_order)`` with ``field`` a
    :class:`~eptest_drake.capsule.field.CapsuleField` (order ≥ max_order + 1) and ``bodies`` a sequence of
    :class:`GravityBody`.  Both outputs come from one :class:`~eptest_drake.capsule.field.WrenchEvaluator`
    (the keyword ``evaluator`` passes an existing one: the scalar-converted copies share it and its caches).

    Frame changes around the evaluator (which works in K, with each body's pose X_KB):

        R_KB = R_WKᵀ R_WB,   p_KBo_K = R_WKᵀ (p_WBo_W − p_WKo_W);   F_W = R_WK F_K, τ_W = R_WK τ_K;
        per order: F_B = R_KBᵀ F_K, τ_B = R_KBᵀ τ_K.

    Source: the multipole expansion of the mutual potential (paper "Gravitational Model", "Analysis of
    Higher-order Mass Moments"; the core's evaluator) and textbook rigid-transform algebra for the frames.
    Tested in: tests/test_systems_gravity.py::test_multipole_gravity_frame_changes_with_a_rotated_capsule,
    tests/test_systems_gravity.py::test_diagram_gravity_matches_standalone_engine_at_the_same_pose,
    tests/test_systems_gravity.py::test_autodiff_gravity_values_and_gradient
    """

    class Impl(LeafSystem_[T]):
        def _construct(self, field: CapsuleField, bodies: Sequence[GravityBody], max_order: int, converter=None,
                       *, evaluator: WrenchEvaluator = None):
            LeafSystem_[T].__init__(self, converter)
            n = int(max_order)
            if field.order < n + 1:
                raise ValueError(f"field.order: {field.order} < max_order + 1 = {n + 1}")
            bodies = tuple(bodies)
            for b in bodies:
                if not isinstance(b, GravityBody):
                    raise TypeError(f"bodies: expected GravityBody, got {type(b).__name__}")
            self._field, self._n, self._bodies = field, n, bodies
            self._evaluator = evaluator if evaluator is not None else WrenchEvaluator(
                field, [moment_point_set(b.J_B, n) for b in bodies], n)
            self._indices = [int(b.body_index) for b in bodies]
            self._zero = np.zeros(3)
            self._body_poses_port = self.DeclareAbstractInputPort(
                "body_poses", AbstractValue.Make([RigidTransform_[T]()]))
            self._capsule_pose_port = self.DeclareVectorInputPort("capsule_pose", 12)
            inputs = {self.input_port_ticket(self._body_poses_port.get_index()),
                      self.input_port_ticket(self._capsule_pose_port.get_index())}
            self._spatial_forces_port = self.DeclareAbstractOutputPort(
                "spatial_forces", lambda: AbstractValue.Make([ExternallyAppliedSpatialForce_[T]()]),
                self.CalcSpatialForces, prerequisites_of_calc=inputs)
            self._per_order_port = self.DeclareVectorOutputPort(
                "per_order", len(bodies) * (n + 1) * 6, self.CalcPerOrder, prerequisites_of_calc=inputs)

        def _construct_copy(self, other, converter=None):
            Impl._construct(self, other._field, other._bodies, other._n, converter=converter,
                            evaluator=other._evaluator)

        # ---- ports
        def get_body_poses_input_port(self):
            return self._body_poses_port

        def get_capsule_pose_input_port(self):
            return self._capsule_pose_port

        def get_spatial_forces_output_port(self):
            return self._spatial_forces_port

        def get_per_order_output_port(self):
            return self._per_order_port

        # ---- properties
        @property
        def max_order(self) -> int:
            return self._n

        @property
        def field(self) -> CapsuleField:
            return self._field

        @property
        def bodies(self) -> tuple:
            """The :class:`GravityBody` descriptions, in output order."""
            return self._bodies

        @property
        def evaluator(self) -> WrenchEvaluator:
            return self._evaluator

        def body_names(self) -> List[str]:
            return [b.name for b in self._bodies]

        # ---- calculations
        def body_states(self, context):
            """(R_WK (3, 3), R_KB (B, 3, 3), p_KBo_K (B, 3) [m]) of the bodies in the context (the rows of
            ``(p_WBo − p_WKo) @ R_WK`` are R_WKᵀ (p_WBo − p_WKo))."""
            poses = self._body_poses_port.Eval(context)
            R_WK, p_WK = vector12_to_pose(self._capsule_pose_port.Eval(context))
            M = np.array([poses[i].GetAsMatrix34() for i in self._indices])      # (B, 3, 4)
            R_KB = R_WK.T @ M[:, :, :3]
            p_KB = (M[:, :, 3] - p_WK) @ R_WK
            return R_WK, R_KB, p_KB

        def CalcSpatialForces(self, context, output):
            R_WK, R_KB, p_KB = self.body_states(context)
            F, tau = self._evaluator.wrenches(R_KB, p_KB)
            F_W, tau_W = F @ R_WK.T, tau @ R_WK.T
            output.set_value([make_spatial_force(T, b.body_index, self._zero, tau_W[i], F_W[i])
                              for i, b in enumerate(self._bodies)])

        def per_order(self, R_KB, p_KB):
            """The ``per_order`` output for the bodies at ``R_KB`` (..., B, 3, 3) and ``p_KB`` (..., B, 3) [m]
            in K: (..., B (n+1) 6), per body and order the torque about Bo and the force, both in the body frame
            [N m, N].  Leading axes batch several samples into one evaluation (the per-order diagnostics of a
            whole fall, computed after it from the states recorded at its samples)."""
            R_KB, p_KB = np.asarray(R_KB), np.asarray(p_KB)
            lead, B = R_KB.shape[:-3], R_KB.shape[-3]
            R = R_KB.reshape(-1, 3, 3)
            rows = None if not lead else np.tile(np.arange(B), R.shape[0] // B)
            F, tau = self._evaluator.wrenches(R, p_KB.reshape(-1, 3), per_order=True, rows=rows)   # in K
            F_B, tau_B = F @ R, tau @ R                                                 # each row: R_KB^T v
            return np.concatenate([tau_B, F_B], axis=2).reshape(*lead, B * (self._n + 1) * 6)

        def CalcPerOrder(self, context, output):
            _, R_KB, p_KB = self.body_states(context)
            output.SetFromVector(self.per_order(R_KB, p_KB))

    return Impl


MultipoleGravity = MultipoleGravity_[None]


@template_system("CapsulePoseSource_")
def CapsulePoseSource_(T):
    """The capsule's pose in W as a function of time (TemplateSystem: float, AutoDiffXd).

    .. pydrake_system::

        name: CapsulePoseSource
        output_ports:
        - capsule_pose

    ``X_WK(t) = [R_WK0 | p_WK0 + v_WK0 t + ½ a_WK t²]``: the capsule keeps its attitude and moves with a constant
    relative acceleration ``a_WK_W`` [m/s²] (zero: at rest relative to W; a drag deceleration of the capsule
    shows in W as an upward ``a``).  Output port ``capsule_pose`` (depends on time only): the 12-vector of
    :func:`pose_to_vector12`.

    Construction: ``CapsulePoseSource(R_WK0 (3, 3), p_WK0 (3,) [m], v_WK0 (3,) [m/s], a_WK (3,) [m/s²])``.

    Source: textbook uniformly accelerated translation.
    Tested in: tests/test_systems_gravity.py::test_capsule_pose_source_is_uniformly_accelerated
    """

    class Impl(LeafSystem_[T]):
        def _construct(self, R_WK0, p_WK0, v_WK0=(0.0, 0.0, 0.0), a_WK=(0.0, 0.0, 0.0), converter=None):
            LeafSystem_[T].__init__(self, converter)
            self._R = np.asarray(R_WK0, dtype=float).reshape(3, 3)
            self._p = np.asarray(p_WK0, dtype=float).reshape(3)
            self._v = np.asarray(v_WK0, dtype=float).reshape(3)
            self._a = np.asarray(a_WK, dtype=float).reshape(3)
            self._capsule_pose_port = self.DeclareVectorOutputPort(
                "capsule_pose", 12, self.CalcCapsulePose, prerequisites_of_calc={self.time_ticket()})

        def _construct_copy(self, other, converter=None):
            Impl._construct(self, other._R, other._p, other._v, other._a, converter=converter)

        def get_capsule_pose_output_port(self):
            return self._capsule_pose_port

        def p_WK(self, t):
            """Capsule origin in W at time t [m] (3,)."""
            return self._p + self._v * t + 0.5 * self._a * t * t

        def CalcCapsulePose(self, context, output):
            t = context.get_time()
            p = self.p_WK(t)
            M = np.concatenate([self._R.astype(object if not isinstance(t, float) else float), p.reshape(3, 1)],
                               axis=1)
            output.SetFromVector(M.reshape(-1))

    return Impl


CapsulePoseSource = CapsulePoseSource_[None]
