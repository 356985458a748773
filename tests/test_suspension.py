"""The suspension springs from the joint coordinates: Drake's bushing law exactly, at full relative precision at
the tiny motions of a fall (where Drake's bushing, forming the relative pose from world poses, is not), the same
modes as the bushings, and their damping."""

import dataclasses

import numpy as np
import pytest
from pydrake.math import RigidTransform, RotationMatrix
from pydrake.multibody.tree import MultibodyForces
from pydrake.systems.framework import DiagramBuilder

from eptest_drake.analysis.linearize import linearize_detector
from eptest_drake.analysis.modes import modes_at_rest, modes_at_spin
from eptest_drake.config import default_config
from eptest_drake.model.suspension import suspension_stiffness
from eptest_drake.systems.detector_forces import add_joint_springs
from eptest_drake.systems.plant import build_detector_plant, release_state, steady_spin_state
from eptest_drake.systems.suspension import spring_law_from_config, spring_potential, spring_wrench


def _damped_detector():
    cfg = default_config()
    s = dataclasses.replace(cfg.detector.suspension_A, spring_damping_N_s_per_m=[3.0, 5.0, 7.0],
                            torsion_damping_Nm_s_per_rad=[0.2, 0.3, 0.4])
    return dataclasses.replace(cfg.detector, suspension_A=s)


def _drake_bushing_wrench(det, q, v, R_WC=None):
    """A's generalized forces (τ_Ao_C, f_C) from Drake's two bushings, and C's block, with C at ``R_WC``."""
    dp = build_detector_plant(det, proof_masses=("A",))
    plant = dp.plant
    ctx = plant.CreateDefaultContext()
    jC, jA = dp.joints["C"], dp.joints["A"]
    jC.SetPose(ctx, RigidTransform(RotationMatrix() if R_WC is None else R_WC, np.zeros(3)))
    nq = plant.num_positions()
    x = np.array(plant.GetPositionsAndVelocities(ctx))
    x[jA.position_start():jA.position_start() + 6] = q
    x[nq + jA.velocity_start():nq + jA.velocity_start() + 6] = v
    plant.SetPositionsAndVelocities(ctx, x)
    F = MultibodyForces(plant)
    plant.CalcForceElementsContribution(ctx, F)
    g = plant.CalcGeneralizedForces(ctx, F)
    return g[jA.velocity_start():jA.velocity_start() + 6], g[jC.velocity_start():jC.velocity_start() + 6]


def test_spring_wrench_is_drakes_bushing_law():
    """At finite relative motion (0.1 rad, 1e-3 m, with damping on every axis) the joint-coordinate law gives
    Drake's LinearBushingRollPitchYaw generalized forces on A's joint to rounding; Drake's reaction on C's
    coordinates is zero (a joint force: the pair is internal to the package), which is why the law needs to act on
    P's joint velocities only."""
    det = _damped_detector()
    law = spring_law_from_config(det.suspension_A)
    assert law.damped
    rng = np.random.default_rng(11)
    for scale_q, scale_v in ((0.1, 0.3), (1e-3, 1e-2)):
        q = rng.normal(size=6) * scale_q
        v = rng.normal(size=6) * scale_v
        drake, on_C = _drake_bushing_wrench(det, q, v)
        tau, f = spring_wrench(law, list(q), list(v))
        ours = np.array(tau + f)
        np.testing.assert_allclose(ours, drake, rtol=0, atol=1e-13 * np.abs(drake).max())
        assert np.abs(on_C).max() < 1e-12 * np.abs(drake).max()


def test_spring_wrench_keeps_relative_precision_at_tiny_motion():
    """At the 1e-12 m, 1e-12 rad of a fall the law equals its small-motion form −K (δp, δθ) − D (v, w) (K, D the
    6×6 stiffness and damping of the two springs, built by hand from the attachment points) to 1e-9 relative;
    Drake's bushing, with C at an O(1) spin attitude, is off by far more: the floor of the EP estimate."""
    det = _damped_detector()
    s = det.suspension_A
    law = spring_law_from_config(s)
    K = suspension_stiffness(s)
    D = suspension_stiffness(dataclasses.replace(s, spring_stiffness_N_per_m=s.spring_damping_N_s_per_m,
                                                 torsion_stiffness_Nm_per_rad=s.torsion_damping_Nm_s_per_rad))
    rng = np.random.default_rng(5)
    q = rng.normal(size=6) * 1e-12
    v = rng.normal(size=6) * 1e-12
    tau, f = spring_wrench(law, list(q), list(v))
    # K acts on (δp, δθ) and gives (f, τ); the joint's (rpy, p) are (δθ, δp) to first order
    lin = -(K @ np.concatenate([q[3:], q[:3]]) + D @ np.concatenate([v[3:], v[:3]]))
    ours = np.array(f + tau)
    np.testing.assert_allclose(ours, lin, rtol=0, atol=1e-9 * np.abs(lin).max())
    drake, _ = _drake_bushing_wrench(det, q, v, R_WC=RotationMatrix.MakeXRotation(1.3))
    drake = np.concatenate([drake[3:], drake[:3]])
    assert np.abs(drake - lin).max() > 1e-7 * np.abs(lin).max()


def test_spring_potential_is_the_stiffness_law_s_potential():
    """The undamped law against minus the gradient of :func:`spring_potential` (central differences in the joint
    coordinates; power balance τ·w + f·v = −U̇ with w = E(rpy) · rpy rates, so f = −∂U/∂p and Eᵀ τ = −∂U/∂rpy):
    the force exactly, the torque to first order in the rotation — Drake's bushing takes the halfway frame's
    angular velocity as half of P's, exact only about a fixed axis, so the mismatch shrinks like the angle."""
    law = spring_law_from_config(default_config().detector.suspension_A)
    rng = np.random.default_rng(2)
    direction = rng.normal(size=6)
    mismatch = []
    for scale in (0.05, 0.005):
        q = direction * scale
        tau, f = spring_wrench(law, list(q), [0.0] * 6)
        h = 1e-4 * scale
        grad = np.zeros(6)
        for i in range(6):
            qp, qm = q.copy(), q.copy()
            qp[i] += h
            qm[i] -= h
            grad[i] = (spring_potential(law, qp) - spring_potential(law, qm)) / (2 * h)
        r, p, y = q[:3]
        E = np.array([[np.cos(y) * np.cos(p), -np.sin(y), 0.0], [np.sin(y) * np.cos(p), np.cos(y), 0.0],
                      [-np.sin(p), 0.0, 1.0]])                   # w_CP_C = E · rpy rates
        np.testing.assert_allclose(f, -grad[3:], rtol=1e-6)
        mismatch.append(np.abs(E.T @ np.array(tau) + grad[:3]).max() / np.abs(grad[:3]).max())
    assert mismatch[0] < 1e-2 and mismatch[1] < 0.2 * mismatch[0]


def test_joint_springs_give_the_bushing_modes():
    """The detector with the springs from the joint coordinates has the bushings' modes, at rest and at steady
    spin, to 1e-9 relative (the same law: only its rounding differs)."""
    cfg = default_config()
    bush = build_detector_plant(cfg.detector)
    b = DiagramBuilder()
    joint = build_detector_plant(cfg.detector, b, springs="joint")
    add_joint_springs(b, joint)
    system = b.Build()
    for spin in (0.0, 2 * np.pi * cfg.release.spin_rate_hz):
        x_b = steady_spin_state(bush, spin) if spin == 0 else release_state(bush, cfg.release, steady=True)
        x_j = steady_spin_state(joint, spin) if spin == 0 else release_state(joint, cfg.release, steady=True)
        lb, lj = linearize_detector(bush, x_b), linearize_detector(joint, x_j, system=system)
        mb = modes_at_rest(lb) if spin == 0 else modes_at_spin(lb, "body")
        mj = modes_at_rest(lj) if spin == 0 else modes_at_spin(lj, "body")
        el_b = np.array([m.frequency_hz for m in mb if m.kind == "elastic"])
        el_j = np.array([m.frequency_hz for m in mj if m.kind == "elastic"])
        assert el_b.size == 12 and el_j.size == 12
        np.testing.assert_allclose(el_j, el_b, rtol=1e-9)


def test_bushing_damping_is_the_configured_damping():
    """The plant's bushings carry the configured damping (per spring, and half the per-proof-mass torsion
    damping), as the joint law does."""
    det = _damped_detector()
    dp = build_detector_plant(det)
    for bush in dp.bushings["A"]:
        np.testing.assert_array_equal(bush.force_damping_constants(), det.suspension_A.spring_damping_N_s_per_m)
        np.testing.assert_allclose(bush.torque_damping_constants(),
                                   0.5 * np.asarray(det.suspension_A.torsion_damping_Nm_s_per_rad))
    for bush in dp.bushings["B"]:
        assert np.all(np.asarray(bush.force_damping_constants()) == 0)


def test_negative_damping_is_refused():
    from eptest_drake.config import ConfigError, load_config

    with pytest.raises(ConfigError, match="detector.suspension_B.torsion_damping_Nm_s_per_rad"):
        load_config(text="detector: {suspension_B: {torsion_damping_Nm_s_per_rad: [0, -1, 0]}}")


def test_damping_dissipates_what_the_damping_law_says():
    """A relaxed release (the springs ring) with viscous damping on every spring axis: the energy (kinetic and
    the springs' potential) falls, by the power of the damping law integrated over the fall (trapezoid on the
    sampled states: −Σ c ẋ² − Σ cθ q̇² through the same law), while without damping it is conserved."""
    from eptest_drake.analysis.fall import run_fall
    from eptest_drake.analysis.fall_checks import torque_free_invariants
    from eptest_drake.systems.diagram import build_fall_diagram

    cfg = default_config()
    s = dataclasses.replace(cfg.detector.suspension_A, spring_damping_N_s_per_m=[2.0, 2.0, 2.0],
                            torsion_damping_Nm_s_per_rad=[0.01, 0.01, 0.01])
    det = dataclasses.replace(cfg.detector, suspension_A=s, suspension_B=s)
    sim = dataclasses.replace(cfg.simulation, include_capsule_gravity=False, include_earth_gradient=False,
                              release_springs="relaxed", duration_s=0.5, sample_rate_hz=1000.0)
    cfg = dataclasses.replace(cfg, detector=det, simulation=sim)
    fd = build_fall_diagram(cfg)
    rec = run_fall(cfg, fd=fd, progress=None, step_s=2.5e-4)
    E = torque_free_invariants(fd, rec.x)["energy_J"]
    # the damping power from the law itself: the springs' wrench with zero stiffness is the damping wrench
    law0 = spring_law_from_config(dataclasses.replace(s, spring_stiffness_N_per_m=[0.0, 0.0, 0.0],
                                                      torsion_stiffness_Nm_per_rad=[0.0, 0.0, 0.0]))
    nq = fd.plant.num_positions()
    P = []
    for x in rec.x:
        p = 0.0
        for b in fd.relative_blocks():
            q, v = x[b.q_start:b.q_start + 6], x[nq + b.v_start:nq + b.v_start + 6]
            tau, f = spring_wrench(law0, list(q), list(v))
            p += np.dot(tau, v[:3]) + np.dot(f, v[3:])
        P.append(p)
    dissipated = np.trapezoid(P, rec.t)
    assert E[-1] < E[0] and dissipated < 0
    assert E[-1] - E[0] == pytest.approx(dissipated, rel=1e-3)


def _damped_rest(scale):
    """(modal f, modal ζ, Drake's damped eigenvalues λ (12,), one per pair, ascending |λ|) of the damped
    detector with its damping scaled by ``scale``."""
    from eptest_drake.model.rest_modes import rest_modal_damping

    det = _damped_detector()
    s = det.suspension_A
    s = dataclasses.replace(s, spring_damping_N_s_per_m=list(scale * np.asarray(s.spring_damping_N_s_per_m)),
                            torsion_damping_Nm_s_per_rad=list(scale * np.asarray(s.torsion_damping_Nm_s_per_rad)))
    det = dataclasses.replace(det, suspension_A=s)
    f, zeta, _ = rest_modal_damping(det)
    dp = build_detector_plant(det)
    lam = np.linalg.eigvals(linearize_detector(dp, steady_spin_state(dp, 0.0)).A)
    lam = lam[(lam.imag > 1e-3)]                         # one of each pair, the rigid modes (0) dropped
    return f, zeta, lam[np.argsort(np.abs(lam))]


def test_modal_damping_matches_the_damped_eigenvalues():
    """The load-time modal damping ratios (core, 18-coordinate small-motion model) against the eigenvalues of
    Drake's linearisation of the damped plant at rest (its bushings apply the damping), ζ = −Re λ / |λ| per
    elastic mode: at Q of a few hundred to 1e-6 in ζ and 1e-4 relative in frequency, and the modal
    approximation's error falls at least 100× when the damping is 10× lighter (it is second order in ζ); a
    suspension damped beyond critical is refused in one line naming its damping fields."""
    from eptest_drake.config import ConfigError, load_config

    errs = []
    for scale in (1.0, 0.1):
        f, zeta, lam = _damped_rest(scale)
        assert lam.size == 12
        errs.append(np.abs(-lam.real / np.abs(lam) - zeta).max())
    np.testing.assert_allclose(np.abs(lam) / (2 * np.pi), f, rtol=1e-4)
    assert 1e-4 < zeta.max() < 1e-2 and errs[1] < 1e-6       # the light damping is visible and matched
    assert errs[1] < 1e-2 * errs[0]
    with pytest.raises(ConfigError, match=r"^detector\.suspension_A\.spring_damping_N_s_per_m, "
                                          r"detector\.suspension_A\.torsion_damping_Nm_s_per_rad: .*critically"):
        load_config(text="detector: {suspension_A: {spring_damping_N_s_per_m: [1e6, 1e6, 1e6]}}")
