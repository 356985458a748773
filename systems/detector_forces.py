"""Every force the free-fall Diagram adds to the detector plant, in one LeafSystem computed from the plant's state
(paper "Elastic Forces", "Elastic torques", "Gravitational Model"; "Introduction" for the EP force and the
tidal field at the release altitude).

One Python callback per derivative evaluation gives the plant's ``applied_generalized_force`` input: the
suspension springs of A and B (from their joint coordinates, :mod:`eptest_drake.systems.suspension`), the
capsule's gravity on A, B and C (the core's :class:`~eptest_drake.capsule.field.WrenchEvaluator`, the same
numbers as :class:`~eptest_drake.systems.multipole_gravity.MultipoleGravity`), Earth's tidal field (the wrench
of :class:`~eptest_drake.systems.earth_gradient.EarthGravityGradient`) and the EP force on A
(:class:`~eptest_drake.systems.ep_violation.EpViolation`).  The separate systems remain the reference each part
is tested against; this one exists for speed (no abstract ports, no per-body Python objects) and precision (the
springs never see world poses).

Frames and state (Drake monogram notation, SI): C's QuaternionFloatingJoint in W (q_WC wxyz, p_WCo_W;
w_WC_W, v_WCo_W) and each proof mass P's RpyFloatingJoint in C (rpy_CP, p_CoPo_C; w_CP_C, v_CoPo_C).  The
poses in W are R_WC (from the normalised quaternion), R_WP = R_WC R_CP, p_WPo = p_WCo + R_WC p_CoPo_C.

Generalized forces of a wrench (τ about Bo, f), both in W, on body B (power τ·w_WB + f·v_WBo):

    on C's velocities (w_WC_W, v_WCo_W):  (τ + (p_WBo − p_WCo) × f,  f)     for B = C, A, B;
    on P's velocities (w_CP_C, v_CoPo_C): (R_WCᵀ τ,  R_WCᵀ f)               for B = P;

and the springs' wrench on P about Po in C goes to P's velocities directly (a joint force: the reaction on C is
implied).

Source: textbook virtual power (generalized forces of a floating-base tree); the force laws of the systems named
above.
Tested in: tests/test_detector_forces.py::test_generalized_forces_match_the_separate_systems_through_drake
"""

from __future__ import annotations

from typing import Optional, Sequence

import numpy as np
from pydrake.autodiffutils import AutoDiffXd
from pydrake.common.eigen_geometry import Quaternion_
from pydrake.math import RotationMatrix_
from pydrake.systems.framework import BasicVector_, LeafSystem_, NumericParameterIndex
from scipy.spatial.transform import Rotation

from eptest_drake.capsule.field import WrenchEvaluator

from .capacitive_sensor import rotation_minus_identity
from .earth_gradient import second_moments_about_origin, tidal_tensor
from .forces_kernel import CompiledForces
from .leaf_helpers import template_system
from .multipole_gravity import vector12_to_pose
from .suspension import spring_law_from_config, spring_wrench

__all__ = ["DetectorForces_", "DetectorForces", "TidalBodies", "tidal_bodies", "spring_laws",
           "detector_forces_layout", "add_joint_springs"]


class TidalBodies:
    """Mass properties of the bodies in Earth's tidal field: ``Gamma_W`` (3, 3) [1/s²]; per body (in the order
    C, A, B) the mass m [kg], first moment m c (3,) [kg m] and second moments S_B about Bo in B (3, 3) [kg m²]."""

    def __init__(self, Gamma_W, masses, first_moments, second_moments):
        self.Gamma = np.asarray(Gamma_W, float).reshape(3, 3)
        self.m = np.asarray(masses, float).reshape(3)
        self.mc = np.asarray(first_moments, float).reshape(3, 3)
        self.S = np.asarray(second_moments, float).reshape(3, 3, 3)


def tidal_bodies(cfg, altitude_m: float) -> TidalBodies:
    """The :class:`TidalBodies` of the configured detector (C, A, B: masses, CM offsets, central principal
    inertias) in the tidal field at ``altitude_m`` [m] (:func:`~eptest_drake.systems.earth_gradient.tidal_tensor`,
    :func:`~eptest_drake.systems.earth_gradient.second_moments_about_origin`)."""
    m, mc, S = [], [], []
    for k in ("C", "A", "B"):
        rb = getattr(cfg.detector, k)
        m.append(float(rb.mass_kg))
        mc.append(float(rb.mass_kg) * np.asarray(rb.p_BoBcm_B_m, float))
        S.append(second_moments_about_origin(rb.mass_kg, rb.p_BoBcm_B_m, np.diag(rb.inertia_kg_m2)))
    return TidalBodies(tidal_tensor(altitude_m), m, mc, S)


def spring_laws(detector_cfg) -> dict:
    """``{"A": SpringLaw, "B": SpringLaw}`` of the detector's suspensions
    (:func:`~eptest_drake.systems.suspension.spring_law_from_config`)."""
    return {k: spring_law_from_config(getattr(detector_cfg, f"suspension_{k}")) for k in ("A", "B")}


def add_joint_springs(builder, dp):
    """Add to ``builder`` the :class:`DetectorForces` that applies the suspension springs (only) from the joint
    coordinates to ``dp`` (a :class:`~eptest_drake.systems.plant.DetectorPlant` built with ``springs="joint"`` in
    ``builder``), wired to the plant's state and ``applied_generalized_force``; returns the system.  With it the
    plant is the detector of :func:`~eptest_drake.systems.plant.build_detector_plant` with the bushings' law
    applied without world poses (e.g. to linearise: ``linearize_detector(dp, x0, system=builder.Build())``)."""
    if dp.springs != "joint":
        raise ValueError("add_joint_springs: the plant must be built with springs='joint'")
    forces = builder.AddSystem(DetectorForces(detector_forces_layout(dp), spring_laws(dp.config), None, None, None))
    forces.set_name("suspension_springs")
    builder.Connect(dp.plant.get_state_output_port(), forces.get_plant_state_input_port())
    builder.Connect(forces.get_generalized_forces_output_port(), dp.plant.get_applied_generalized_force_input_port())
    return forces


def detector_forces_layout(dp) -> dict:
    """The joint layout :class:`DetectorForces` reads the plant state with, from a
    :class:`~eptest_drake.systems.plant.DetectorPlant` (detector 0): ``nq``, ``nv``, C's (q_start, v_start), each
    proof mass's (q_start, v_start, kind), and the gravity evaluator's body order (A, B, C, as
    :func:`~eptest_drake.systems.diagram.build_fall_diagram` adds the capsule gravity)."""
    plant = dp.plant
    out = {"nq": plant.num_positions(), "nv": plant.num_velocities(), "gravity_bodies": ("A", "B", "C")}
    for b in dp.joint_blocks():
        if b.detector != 0:
            continue
        if b.body == "C":
            if b.kind != "quaternion":
                raise ValueError("DetectorForces: C must float in W on a quaternion joint")
            out["C"] = (b.q_start, b.v_start)
        else:
            out[b.body] = (b.q_start, b.v_start, b.kind)
    return out


def _quat_to_R(q):
    """R (3, 3) of a quaternion (w, x, y, z), normalised first: scipy's for floats, Drake's RotationMatrix for
    AutoDiffXd (object arrays; the normalisation is differentiated)."""
    if np.asarray(q).dtype != object:
        return Rotation.from_quat(np.asarray(q, float), scalar_first=True).as_matrix()
    q = np.asarray(q)
    u = q / np.sqrt(q @ q)
    return RotationMatrix_[AutoDiffXd](Quaternion_[AutoDiffXd](*u)).matrix()


@template_system("DetectorForces_")
def DetectorForces_(T):
    """The detector's applied forces as generalized forces from the plant state (TemplateSystem: float,
    AutoDiffXd).

    .. pydrake_system::

        name: DetectorForces
        input_ports:
        - plant_state
        - capsule_pose
        output_ports:
        - generalized_forces

    Construction: ``DetectorForces(layout, springs, evaluator, tidal, ep)`` with

    - ``layout``: ``{"nq", "nv", "C": (q_start, v_start), "A": (q_start, v_start, kind), "B": ...}`` of the
      plant's joints (C a quaternion floating joint in W; A and B floating joints in C, ``kind`` ``"rpy"`` or
      ``"quaternion"``) and ``"gravity_bodies"``: the evaluator's body order (names, default C, A, B);
    - ``springs``: ``{"A": SpringLaw, "B": SpringLaw}`` or None (the plant then has its own bushings);
    - ``evaluator``: a :class:`~eptest_drake.capsule.field.WrenchEvaluator` for the bodies (C, A, B) in that
      order, or None (no capsule gravity; the ``capsule_pose`` input is then unused);
    - ``tidal``: a :class:`TidalBodies` or None;
    - ``ep``: ``(mass_kg, p_BoBcm_B (3,), eta, g_m_s2, down_W (3,))`` of the EP force on A (None: none); η is a
      numeric parameter (index 0) that :meth:`set_eta` changes in a Context.

    - ``capsule_pose`` (keyword): a fixed X_WK 12-vector for a capsule at rest in W (the ``capsule_pose`` input
      is then neither needed nor read), or None (read the input).

    Input ports: ``plant_state`` (the plant's x = [q; v]); ``capsule_pose`` (12-vector X_WK, the
    :func:`~eptest_drake.systems.multipole_gravity.pose_to_vector12` layout; read only with capsule gravity and no
    fixed pose).  Output port ``generalized_forces`` (nv,) for the plant's ``applied_generalized_force`` input.
    """

    class Impl(LeafSystem_[T]):
        def _construct(self, layout, springs: Optional[dict], evaluator: Optional[WrenchEvaluator],
                       tidal: Optional[TidalBodies], ep: Sequence, capsule_pose=None, converter=None):
            LeafSystem_[T].__init__(self, converter)
            self._fixed_pose = None if capsule_pose is None else np.asarray(capsule_pose, float).reshape(12)
            self._layout = dict(layout)
            self._springs = None if springs is None else dict(springs)
            self._evaluator = evaluator
            self._tidal = tidal
            m, c, eta, g, down = (0.0, (0.0, 0.0, 0.0), 0.0, 0.0, (0.0, 0.0, -1.0)) if ep is None else ep
            self._ep = (float(m), np.asarray(c, float).reshape(3), float(eta), float(g),
                        np.asarray(down, float).reshape(3) / np.linalg.norm(down))
            nq, nv = int(layout["nq"]), int(layout["nv"])
            self._nq, self._nv = nq, nv
            self._qC, self._vC = layout["C"]
            # (name, q_start, v_start, kind) of each proof mass's joint
            self._P = [(name,) + tuple(layout[name][:2]) + ((layout[name][2] if len(layout[name]) > 2 else "rpy"),)
                       for name in ("A", "B") if name in layout]
            if self._springs is not None and any(k != "rpy" for *_, k in self._P):
                raise ValueError("DetectorForces: springs from joint coordinates need roll-pitch-yaw joints")
            self._gravity_rows = None
            if evaluator is not None:
                names = ["C"] + [P[0] for P in self._P]
                self._gravity_rows = [names.index(n) for n in layout.get("gravity_bodies", names)]
            self._eta_index = self.DeclareNumericParameter(BasicVector_[T]([self._ep[2]]))
            self._state_port = self.DeclareVectorInputPort("plant_state", nq + nv)
            self._capsule_pose_port = self.DeclareVectorInputPort("capsule_pose", 12)
            tickets = {self.input_port_ticket(self._state_port.get_index()),
                       self.numeric_parameter_ticket(NumericParameterIndex(self._eta_index))}
            if evaluator is not None and self._fixed_pose is None:
                tickets.add(self.input_port_ticket(self._capsule_pose_port.get_index()))
            self._forces_port = self.DeclareVectorOutputPort("generalized_forces", nv, self.CalcGeneralizedForces,
                                                             prerequisites_of_calc=tickets)
            self._compiled = CompiledForces(self) if T is float else None
            self._held_eta = None

        def _construct_copy(self, other, converter=None):
            Impl._construct(self, other._layout, other._springs, other._evaluator, other._tidal, other._ep,
                            other._fixed_pose, converter=converter)

        # ---- ports
        def get_plant_state_input_port(self):
            return self._state_port

        def get_capsule_pose_input_port(self):
            return self._capsule_pose_port

        def get_generalized_forces_output_port(self):
            return self._forces_port

        # ---- η
        def eta(self, context):
            """The η held in ``context`` (this system's context)."""
            return context.get_numeric_parameter(self._eta_index).GetAtIndex(0)

        def set_eta(self, context, eta: float) -> None:
            """Set η in ``context`` (this system's context)."""
            context.get_mutable_numeric_parameter(self._eta_index).SetAtIndex(0, eta)

        def hold_eta(self, eta: Optional[float]) -> None:
            """Use ``eta`` for every evaluation until released (None): the fall runner reads η from its context
            once per fall and holds it, instead of the forces reading the parameter at every derivative."""
            self._held_eta = None if eta is None else float(eta)

        @property
        def g_m_s2(self) -> float:
            return self._ep[3]

        # ---- calculation
        def body_poses_W(self, x):
            """Poses of (C, A, B) in W from the plant state ``x``: ``(R_WB (3, 3, 3), p_WBo (3, 3))`` [m]."""
            qC = self._qC
            R_WC = _quat_to_R(x[qC:qC + 4])
            p_WC = x[qC + 4:qC + 7]
            Rs, ps = [R_WC], [p_WC]
            for _, q0, _, kind in self._P:
                nr = 3 if kind == "rpy" else 4
                R_CP = rotation_minus_identity(kind, x[q0:q0 + nr]) + np.eye(3)
                Rs.append(R_WC @ R_CP)
                ps.append(p_WC + R_WC @ x[q0 + nr:q0 + nr + 3])
            return np.array(Rs), np.array(ps)

        def body_wrenches_W(self, x, X_WK=None, eta=0.0):
            """Poses and external wrenches of (C, A, B) in W from the plant state ``x``: ``(R_WB (3, 3, 3),
            p_WBo (3, 3), tau (3, 3), f (3, 3))`` [m, N m about Bo, N] (capsule gravity with ``X_WK = (R_WK,
            p_WKo_W)``, Earth's tidal field, the EP force with ``eta``; the springs excluded)."""
            R, p = self.body_poses_W(x)
            tau = np.zeros((R.shape[0], 3), dtype=R.dtype)
            f = np.zeros((R.shape[0], 3), dtype=R.dtype)
            if self._evaluator is not None:
                R_WK, p_WK = X_WK
                rows = self._gravity_rows
                R_KB = np.einsum("ji,bjk->bik", R_WK, R[rows])
                p_KB = (p[rows] - p_WK) @ R_WK
                F_K, t_K = self._evaluator.wrenches(R_KB, p_KB)
                f[rows] = f[rows] + F_K @ R_WK.T
                tau[rows] = tau[rows] + t_K @ R_WK.T
            td = self._tidal
            if td is not None:
                G = td.Gamma
                mc_W = np.einsum("bij,bj->bi", R, td.mc)
                Gp = p @ G
                f = f + td.m[:, None] * Gp + mc_W @ G
                M = np.einsum("bij,bjk,blk,lm->bim", R, td.S, R, G)
                tau = tau + np.cross(mc_W, Gp) + np.stack([M[:, 1, 2] - M[:, 2, 1], M[:, 2, 0] - M[:, 0, 2],
                                                           M[:, 0, 1] - M[:, 1, 0]], axis=1)
            if len(self._P):
                m, c, _, g, down = self._ep
                F = (eta * m * g) * down
                f[1] = f[1] + F
                tau[1] = tau[1] + np.cross(R[1] @ c, F)
            return R, p, tau, f

        def generalized_forces(self, x, X_WK=None, eta=0.0):
            """The generalized forces (nv,) of every applied force at the plant state ``x`` (module docstring)."""
            R, p, tau, f = self.body_wrenches_W(x, X_WK, eta)
            nq = self._nq
            out = np.zeros(self._nv, dtype=R.dtype)
            vC = self._vC
            arm = p - p[0]
            out[vC:vC + 3] = tau.sum(axis=0) + np.cross(arm, f).sum(axis=0)
            out[vC + 3:vC + 6] = f.sum(axis=0)
            R_WC = R[0]
            for i, (name, q0, v0, _) in enumerate(self._P, start=1):
                gt = tau[i] @ R_WC
                gf = f[i] @ R_WC
                if self._springs is not None:
                    st, sf = spring_wrench(self._springs[name], list(x[q0:q0 + 6]),
                                           list(x[nq + v0:nq + v0 + 6]))
                    gt = gt + np.array(st)
                    gf = gf + np.array(sf)
                out[v0:v0 + 3] = gt
                out[v0 + 3:v0 + 6] = gf
            return out

        def capsule_pose_vector(self, context):
            """The 12-vector X_WK in use: the fixed pose given at construction, else the ``capsule_pose`` input."""
            return self._fixed_pose if self._fixed_pose is not None else self._capsule_pose_port.Eval(context)

        def CalcGeneralizedForces(self, context, output):
            x = self._state_port.Eval(context)
            pose = self.capsule_pose_vector(context) if self._evaluator is not None else None
            eta = self._held_eta if self._held_eta is not None else self.eta(context)
            if T is float and self._compiled.forces(x, pose, eta, output.get_mutable_value()):
                return                                  # the compiled kernel wrote the forces in place
            X_WK = None if pose is None else vector12_to_pose(pose)
            output.SetFromVector(self.generalized_forces(x, X_WK, eta))

    return Impl


DetectorForces = DetectorForces_[None]


