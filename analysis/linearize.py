"""Drake linearisation of the detector plant, reduced to minimal coordinates, in the inertial or spinning frame.

Drake (``FirstOrderTaylorApproximation``, i.e. AutoDiffXd) gives the Jacobian ``A_x = ∂ẋ/∂x`` of the plant's
time derivatives in its own state ``x = [q; v]``.  Two reductions follow, both exact at first order:

1. **Minimal coordinates.**  Each floating joint's orientation coordinates (a quaternion, 4 numbers, or
   roll-pitch-yaw) are replaced by a rotation-vector perturbation ``dθ_F`` expressed in the joint's parent frame
   F, so every joint contributes (dθ_F, dp_F) [rad, m] to the position part and (w_F, v_F) [rad/s, m/s] to the
   velocity part.  Minimal position coordinates are ordered like the plant's velocities ``v``, so ``z = [dθ,dp
   per joint (v order); v]``.  With ``x = T z`` (``T`` the tangent map; for a unit quaternion
   ``dq = ½ [0, dθ_F] ⊗ q``) the reduced Jacobian is ``A_z = T⁺ A_x T``: the quaternion's norm direction, along
   which the dynamics do not change, is dropped.

2. **Spinning frame.**  The steady spin about Wx is not an equilibrium, and in these coordinates ``A_z``
   depends on the spin phase φ: C's blocks (F = W) rotate with φ while A's and B's (F = C) do not.  The whole
   problem is invariant under rotation about Wx, so ``A_z(φ) = D(φ) A_z(0) D(φ)⁻¹`` with ``D`` rotating C's
   W-expressed blocks.  Writing C's perturbations in C-aligned axes, ``δz = D(ω_s t) ξ``, gives the constant
   ``A_body = A_z(0) − ω_s G_W`` (``G_W``: ``[x̂]×`` on the four 3-vectors of each W-parented joint), whose
   eigenvalues are the spectrum seen in the spinning case (what the sensor sees); rotating A's and B's blocks
   to W instead gives ``A_inertial = A_z(0) + ω_s G_C`` (the spectrum seen from W).

Units of z: rad and m (positions), rad/s and m/s (velocities); the Jacobians are in 1/s, s⁻² etc. accordingly.
Source of the detector model: the paper's "Equations of motion" (six DOF per body, Euler's equations).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import List, Optional

import numpy as np
from pydrake.systems.framework import InputPortSelection, OutputPortSelection
from pydrake.systems.primitives import FirstOrderTaylorApproximation

__all__ = [
    "LinearizedDetector", "drake_jacobian", "finite_difference_jacobian", "tangent_map", "linearize_detector",
    "skew",
]


def skew(a) -> np.ndarray:
    """The 3×3 cross-product matrix ``[a]×`` (``[a]× b = a × b``) of a 3-vector ``a``.  Source: textbook."""
    a = np.asarray(a, float)
    return np.array([[0.0, -a[2], a[1]], [a[2], 0.0, -a[0]], [-a[1], a[0], 0.0]])


def drake_jacobian(system, context) -> np.ndarray:
    """``∂ẋ/∂x`` (nx × nx) of a continuous ``system`` at ``context`` by Drake's AutoDiffXd
    ``FirstOrderTaylorApproximation`` (no input and no output port: the plant's first input port is abstract,
    and the steady spin is not an equilibrium, so ``Linearize`` would refuse it).

    Tested in: tests/test_modes.py::test_autodiff_matches_finite_differences
    """

    affine = FirstOrderTaylorApproximation(system, context, InputPortSelection.kNoInput,
                                           OutputPortSelection.kNoOutput)
    return np.array(affine.A())


def finite_difference_jacobian(plant, x0, *, rel_step: float = 1e-6) -> np.ndarray:
    """Central finite differences of the plant's time derivatives about the state ``x0`` (nx × nx); the step
    for coordinate i is ``rel_step · max(1, |x0_i|)``.  Independent check of :func:`drake_jacobian`.

    Source: textbook (central differences, error O(h²)).
    Tested in: tests/test_modes.py::test_autodiff_matches_finite_differences
    """
    ctx = plant.CreateDefaultContext()
    x0 = np.asarray(x0, float)
    n = x0.size
    J = np.zeros((n, n))
    for i in range(n):
        h = rel_step * max(1.0, abs(x0[i]))
        xp, xm = x0.copy(), x0.copy()
        xp[i] += h
        xm[i] -= h
        plant.SetPositionsAndVelocities(ctx, xp)
        fp = plant.EvalTimeDerivatives(ctx).CopyToVector()
        plant.SetPositionsAndVelocities(ctx, xm)
        fm = plant.EvalTimeDerivatives(ctx).CopyToVector()
        J[:, i] = (fp - fm) / (2 * h)
    return J


def _quat_tangent(q):
    """4×3 map dθ_F → dq for q_FM = (w, x, y, z): dq = ½ [0, dθ] ⊗ q, and its left inverse (3×4).

    Source: textbook closed form (quaternion kinematics).
    Tested in: tests/test_modes.py::test_quaternion_proof_mass_joints_give_the_same_modes
    """
    q = np.asarray(q, float)
    n2 = float(q @ q)
    w, v = q[0], q[1:]
    T = 0.5 * np.vstack([-v[None, :], w * np.eye(3) - skew(v)])
    return T, 4.0 * T.T / n2


def _rpy_rate_map(rpy):
    """``E(rpy)`` (3×3): rpy rates [rad/s] → angular velocity in the parent F, for Drake's R = Rz(y) Ry(p) Rx(r).

    Source: textbook closed form (body-fixed roll-pitch-yaw rates).
    Tested in: tests/test_modes.py::test_quaternion_proof_mass_joints_give_the_same_modes
    """
    r, p, y = (float(a) for a in rpy)
    cp, sp, cy, sy = np.cos(p), np.sin(p), np.cos(y), np.sin(y)
    return np.array([[cy * cp, -sy, 0.0], [sy * cp, cy, 0.0], [-sp, 0.0, 1.0]])


def _rpy_rate_map_dot(rpy, rpy_dot):
    """Time derivative of :func:`_rpy_rate_map` along ``rpy_dot`` [rad/s] (3×3, in 1/s).  Source: textbook
    (differentiating E(rpy)).  Tested in: tests/test_modes.py::test_spin_mode_frequency_by_nonlinear_simulation"""
    r, p, y = (float(a) for a in rpy)
    _, pd, yd = (float(a) for a in rpy_dot)
    cp, sp, cy, sy = np.cos(p), np.sin(p), np.cos(y), np.sin(y)
    return np.array([[-sy * yd * cp - cy * sp * pd, -cy * yd, 0.0],
                     [cy * yd * cp - sy * sp * pd, -sy * yd, 0.0],
                     [-cp * pd, 0.0, 0.0]])


def _rpy_tangent(rpy):
    """3×3 map dθ_F → d(rpy) (= E⁻¹, E the map from rpy rates to the angular velocity in F) and its inverse."""
    E = _rpy_rate_map(rpy)
    return np.linalg.inv(E), E


def tangent_map(dp, x0, xdot0=None):
    """``(T, T_plus, T_plus_dot)``: the tangent map ``T`` (nx × nz) from minimal coordinates ``z`` to plant-state
    perturbations at ``x0``, a left inverse ``T_plus`` (nz × nx, ``T_plus @ T = I``), and the rate of change of
    ``T_plus`` along the motion ``ẋ0 = xdot0`` (zeros if ``xdot0`` is None).  Because ``z = T⁺(x0(t)) δx``,
    the reduced Jacobian is ``T⁺ A_x T + (dT⁺/dt) T``; the second term is what makes the kinematics read
    ``dθ̇ = δw + w0 × dθ`` at spin.  See module doc.

    Tested in: tests/test_modes.py::test_spin_mode_frequency_by_nonlinear_simulation (maps the nonlinear state to
    z and back) and tests/test_modes.py::test_quaternion_proof_mass_joints_give_the_same_modes
    """
    plant = dp.plant
    nq, nv = plant.num_positions(), plant.num_velocities()
    x0 = np.asarray(x0, float)
    xd = np.zeros_like(x0) if xdot0 is None else np.asarray(xdot0, float)
    T = np.zeros((nq + nv, 2 * nv))
    Tp = np.zeros((2 * nv, nq + nv))
    Tpd = np.zeros((2 * nv, nq + nv))
    for b in dp.joint_blocks():
        qs, vs = b.q_start, b.v_start
        if b.kind == "quaternion":
            q = x0[qs:qs + 4]
            t, tp = _quat_tangent(q)
            qd = xd[qs:qs + 4]                           # T is linear in q; |q| = 1 is kept by the motion
            td = 0.5 * np.vstack([-qd[None, 1:], qd[0] * np.eye(3) - skew(qd[1:])])
            T[qs:qs + 4, vs:vs + 3] = t
            Tp[vs:vs + 3, qs:qs + 4] = tp
            Tpd[vs:vs + 3, qs:qs + 4] = 4.0 * td.T / float(q @ q)
            nrot = 4
        else:
            t, tp = _rpy_tangent(x0[qs:qs + 3])
            T[qs:qs + 3, vs:vs + 3] = t
            Tp[vs:vs + 3, qs:qs + 3] = tp
            Tpd[vs:vs + 3, qs:qs + 3] = _rpy_rate_map_dot(x0[qs:qs + 3], xd[qs:qs + 3])
            nrot = 3
        T[qs + nrot:qs + nrot + 3, vs + 3:vs + 6] = np.eye(3)
        Tp[vs + 3:vs + 6, qs + nrot:qs + nrot + 3] = np.eye(3)
    T[nq:, nv:] = np.eye(nv)
    Tp[nv:, nq:] = np.eye(nv)
    return T, Tp, Tpd


@dataclass
class LinearizedDetector:
    """First-order model of the detector about a (steady-spin or rest) state.

    ``A``: nz × nz Jacobian in minimal coordinates at spin phase 0 (C's blocks in W, A's and B's in C);
    ``A_body``: the same in the spinning frame (constant along the steady spin, see module doc);
    ``A_inertial``: every block W-aligned.  ``x0``: plant state linearised about; ``spin_rate_rad_s`` and
    ``spin_axis_W`` (unit): C's angular velocity at x0; ``names``: the nz coordinate names;
    ``mass_matrix``: nv × nv plant mass matrix at x0 (in v, which is also the minimal-velocity basis);
    ``A_x``: the raw nx × nx Drake Jacobian; ``world_mask``: boolean nv mask of coordinates whose frame is W;
    ``keys``: ``(detector, body, quantity)`` per entry of z; ``num_dof``: nv (z has 2 nv entries);
    ``detector_config``: the :class:`~eptest_drake.config.DetectorConfig` of the plant; ``package_bodies``:
    the bodies of one detector (welded or not).
    """
    A: np.ndarray
    A_body: np.ndarray
    A_inertial: np.ndarray
    x0: np.ndarray
    spin_rate_rad_s: float
    spin_axis_W: np.ndarray
    names: List[str]
    mass_matrix: np.ndarray
    A_x: np.ndarray
    world_mask: np.ndarray
    num_dof: int
    keys: List[tuple]
    detector_config: object = None
    package_bodies: tuple = ("C", "A", "B")

    def frame(self, which: str) -> np.ndarray:
        """``A_body`` for ``"body"``, ``A_inertial`` for ``"inertial"``, the raw minimal Jacobian for ``"mixed"``."""
        return {"body": self.A_body, "inertial": self.A_inertial, "mixed": self.A}[which]


def _rotation_generators(dp, axis):
    """``(G_W, G_C)``: nz × nz generators of a rotation about ``axis`` (unit 3-vector) acting on the W-parented
    and the C-parented joints' 3-vector blocks (dθ, dp, w, v) respectively: ``[axis]×`` on each block.

    Source: textbook (d/dφ of R(φ) v is [axis]× v).
    Tested in: tests/test_modes.py::test_spinning_frame_jacobian_is_phase_invariant
    """
    nv = dp.plant.num_velocities()
    S = skew(axis)
    GW = np.zeros((2 * nv, 2 * nv))
    GC = np.zeros((2 * nv, 2 * nv))
    for b in dp.joint_blocks():
        G = GW if b.parent_is_world else GC
        for off in (b.v_start, b.v_start + 3, nv + b.v_start, nv + b.v_start + 3):
            G[off:off + 3, off:off + 3] = S
    return GW, GC


POSITION_QUANTITIES = ("theta_x", "theta_y", "theta_z", "p_x", "p_y", "p_z")
VELOCITY_QUANTITIES = ("w_x", "w_y", "w_z", "v_x", "v_y", "v_z")


def minimal_keys(dp) -> List[tuple]:
    """``(detector, body, quantity)`` for each entry of ``z`` (positions by the plant's velocity index, then
    velocities); quantities are ``theta_*``, ``p_*`` (position part) and ``w_*``, ``v_*`` (velocity part)."""
    nv = dp.plant.num_velocities()
    keys = [None] * (2 * nv)
    for b in dp.joint_blocks():
        for i in range(6):
            keys[b.v_start + i] = (b.detector, b.body, POSITION_QUANTITIES[i])
            keys[nv + b.v_start + i] = (b.detector, b.body, VELOCITY_QUANTITIES[i])
    return keys


def minimal_names(dp) -> List[str]:
    """Coordinate names of ``z`` (e.g. ``A.theta_x``; ``d3.A.theta_x`` if the plant holds several detectors)."""
    multi = len(dp.detectors) > 1
    return [(f"d{d}." if multi else "") + f"{b}.{q}" for d, b, q in minimal_keys(dp)]


def linearize_detector(dp, x0, *, jacobian: Optional[np.ndarray] = None, system=None) -> LinearizedDetector:
    """Linearise the detector plant ``dp`` (a :class:`~eptest_drake.systems.plant.DetectorPlant`) about the
    plant state ``x0`` (e.g. from :func:`~eptest_drake.systems.plant.steady_spin_state`, spin phase 0).

    The spin rate and axis are read from detector 0's C angular velocity ``w_WC_W`` in ``x0``.  ``jacobian``:
    an already computed ``∂ẋ/∂x`` (else Drake's AutoDiff one).  ``system``: a Diagram holding ``dp.plant``
    (built with ``build_detector_plant(cfg, builder)``) whose continuous state is the plant's; the Jacobian is
    then taken of the whole Diagram (every system in it must support AutoDiffXd).
    Returns a :class:`LinearizedDetector` with ``A_body = A_z − ω_s G_W`` and ``A_inertial = A_z + ω_s G_C``.

    Source: textbook (a problem invariant under rotation about the spin axis has a constant Jacobian in the
    co-rotating frame).
    Tested in: tests/test_modes.py::test_spinning_frame_jacobian_is_phase_invariant,
    tests/test_modes.py::test_diagram_linearisation_equals_plant and
    tests/test_modes.py::test_six_rigid_body_modes_at_rest (at rest: 12 zero eigenvalues, ±iω for the rest)
    """
    plant = dp.plant
    ctx = plant.CreateDefaultContext()
    x0 = np.asarray(x0, float)
    plant.SetPositionsAndVelocities(ctx, x0)
    if jacobian is None and system is not None:
        root = system.CreateDefaultContext()
        plant.SetPositionsAndVelocities(plant.GetMyMutableContextFromRoot(root), x0)
        if root.num_continuous_states() != x0.size:
            raise ValueError(f"system: its continuous state has {root.num_continuous_states()} entries, the "
                             f"plant's {x0.size}; linearise a Diagram whose only continuous state is the plant's")
        jacobian = drake_jacobian(system, root)
    Ax = drake_jacobian(plant, ctx) if jacobian is None else np.asarray(jacobian, float)
    xdot0 = plant.EvalTimeDerivatives(ctx).CopyToVector()
    T, Tp, Tpd = tangent_map(dp, x0, xdot0)
    Az = Tp @ Ax @ T + Tpd @ T
    nq, nv = plant.num_positions(), plant.num_velocities()
    jC = dp.detectors[0].joints["C"]
    w = x0[nq + jC.velocity_start(): nq + jC.velocity_start() + 3]
    ws = float(np.linalg.norm(w))
    axis = w / ws if ws > 0 else np.array([1.0, 0.0, 0.0])
    GW, GC = _rotation_generators(dp, axis)
    world_mask = np.zeros(nv, bool)
    for b in dp.joint_blocks():
        if b.parent_is_world:
            world_mask[b.v_start:b.v_start + 6] = True
    M = np.array(plant.CalcMassMatrix(ctx))
    return LinearizedDetector(A=Az, A_body=Az - ws * GW, A_inertial=Az + ws * GC, x0=x0, spin_rate_rad_s=ws,
                              spin_axis_W=axis, names=minimal_names(dp), mass_matrix=M, A_x=Ax,
                              world_mask=world_mask, num_dof=nv,
                              keys=minimal_keys(dp), detector_config=dp.config,
                              package_bodies=("C",) + tuple(dp.proof_masses))
