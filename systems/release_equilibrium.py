"""The proof masses' quasi-static equilibrium at release (:func:`equilibrate_proof_masses`), for a
:class:`~eptest_drake.systems.diagram.FallDiagram` (re-exported there).

Source: quasi-static equilibrium of a slowly driven oscillator (textbook); Newton's method.
"""

from __future__ import annotations

import numpy as np

__all__ = ["equilibrate_proof_masses"]


def _rel_indices(fd):
    """For A and B: (JointBlock, indices in x of the 6 minimal position unknowns (rpy and p_CoPo_C, or the
    quaternion's vector part and p_CoPo_C), indices in x of the 6 relative velocities)."""
    plant = fd.plant
    nq = plant.num_positions()
    out = []
    for b in fd.relative_blocks():
        if b.kind == "rpy":
            qi = list(range(b.q_start, b.q_start + 6))
        else:                                   # quaternion: vector part (x, y, z) and p; w from the norm
            qi = list(range(b.q_start + 1, b.q_start + 4)) + list(range(b.q_start + 4, b.q_start + 7))
        vi = list(range(nq + b.v_start, nq + b.v_start + 6))
        out.append((b, qi, vi))
    return out


def equilibrate_proof_masses(fd, context, *, iterations: int = 3, dt: float = 2e-3) -> dict:
    """Move A and B (relative to C) to their quasi-static equilibrium at the context's state, in place.

    Unknowns: the 12 relative coordinates and the 12 relative velocities of A and B; equations: the relative
    accelerations v̇_rel = 0 and their rate of change along the flow d/dt v̇_rel = 0 (4th-order stencil at
    ±``dt``, ±2 ``dt`` along ẋ: truncation ~ dt⁴ ω_s⁵, rounding ~ ε_a/dt with ε_a the rounding of the relative
    acceleration: 9e-19 rad/s² with the springs from the joint coordinates, 3e-13 with Drake's bushings, whose
    torques carry ~1e-16 rad of world-pose rounding: the residuals the Newton steps reach, measured).  A slowly driven oscillator released like
    this keeps a transient of relative size (ω_drive/ω_mode)² of its quasi-static response (released from rest at
    its static deflection it would keep ω_drive/ω_mode; unstretched, 1): ≈ 8e-4 for the 3 Hz torsion driven at
    the 0.085 Hz precession.  Newton with a finite-difference Jacobian (the relative dynamics are linear at this
    scale).  Returns ``{"residual_accel", "residual_jerk", "iterations"}`` (the residuals' max-norms
    [rad/s², m/s²] and [rad/s³, m/s³]).

    Source: quasi-static equilibrium of a slowly driven oscillator (textbook); the 4th-order central difference
    (a(−2h) − 8 a(−h) + 8 a(h) − a(2h))/(12 h) (textbook); Newton's method.
    Tested in: tests/test_systems_diagram.py::test_equilibrium_release_zero_relative_acceleration_and_closed_form_rocking
    (against the closed-form yaw deflection I_A ω̇_z / κ_z from Euler's equations of the package)
    """
    plant = fd.plant
    pctx = plant.GetMyMutableContextFromRoot(context)
    dctx = context
    idx = _rel_indices(fd)
    qcols = [i for _, qi, _ in idx for i in qi]
    vcols = [i for _, _, vi in idx for i in vi]
    quat = [(b.q_start, b.q_start + 1) for b, _, _ in idx if b.kind == "quaternion"]
    x0 = np.array(plant.GetPositionsAndVelocities(pctx))
    t0 = context.get_time()

    def setx(x, t):
        x = x.copy()
        for w_i, v_i in quat:
            v = x[v_i:v_i + 3]
            x[w_i] = np.sqrt(max(0.0, 1.0 - v @ v))
        context.SetTime(t)
        plant.SetPositionsAndVelocities(pctx, x)
        return x

    def xdot(x, t):
        setx(x, t)
        return fd.diagram.EvalTimeDerivatives(dctx).CopyToVector()

    def residual(u):
        x = x0.copy()
        x[qcols] = u[:12]
        x[vcols] = u[12:]
        x = setx(x, t0)
        xd = xdot(x, t0)
        a0 = xd[vcols]
        # d/dt a = ∇a·ẋ + ∂a/∂t: the derivative of a along the line (x + s ẋ, t0 + s), 4th-order stencil
        a = {k: xdot(x + k * dt * xd, t0 + k * dt)[vcols] for k in (-2, -1, 1, 2)}
        jerk = (a[-2] - 8 * a[-1] + 8 * a[1] - a[2]) / (12 * dt)
        return np.concatenate([a0, jerk])

    u = np.concatenate([x0[qcols], x0[vcols]])
    r = residual(u)
    it = 0
    for it in range(1, iterations + 1):
        Jm = np.zeros((24, 24))
        for j in range(24):
            h = 1e-8
            up, um = u.copy(), u.copy()
            up[j] += h
            um[j] -= h
            Jm[:, j] = (residual(up) - residual(um)) / (2 * h)
        u = u - np.linalg.solve(Jm, r)
        r_new = residual(u)
        done = np.linalg.norm(r_new) >= 0.5 * np.linalg.norm(r)
        r = r_new
        if done:
            break
    x = x0.copy()
    x[qcols] = u[:12]
    x[vcols] = u[12:]
    setx(x, t0)
    return {"residual_accel": float(np.abs(r[:12]).max()), "residual_jerk": float(np.abs(r[12:]).max()),
            "iterations": it}
