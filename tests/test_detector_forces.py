"""The lean force path: DetectorForces (every force the fall Diagram adds, as generalized forces from the plant
state) against the separate systems mapped through Drake's own Jacobians, its float path against its generic
path, the fast capsule-gravity contraction against the evaluator, and a fall of the lean Diagram against the
reference Diagram (Drake's bushings and one system per source)."""

import dataclasses

import numpy as np
import pytest
from pydrake.math import RigidTransform, RotationMatrix
from pydrake.multibody.tree import JacobianWrtVariable
from scipy.spatial.transform import Rotation

from eptest_drake.analysis.fall import run_fall
from eptest_drake.capsule.wrench_fast import FastWrench, LeftCentre
from eptest_drake.config import default_config
from eptest_drake.systems import forces_kernel
from eptest_drake.systems.diagram import build_fall_diagram
from eptest_drake.systems.earth_gradient import tidal_tensor
from eptest_drake.systems.multipole_gravity import pose_to_vector12
from eptest_drake.systems.suspension import SpringLaw


@pytest.fixture(scope="module")
def diagrams():
    cfg = default_config()
    return cfg, build_fall_diagram(cfg), build_fall_diagram(cfg, force_path="reference")


def _perturbed_state(fd, rng, rel_q=1e-4, rel_v=1e-3):
    ctx = fd.release_context(springs="relaxed")
    x = fd.state(ctx)
    nq = fd.plant.num_positions()
    for b in fd.relative_blocks():
        x[b.q_start:b.q_start + 6] += rng.normal(size=6) * rel_q
        x[nq + b.v_start:nq + b.v_start + 6] += rng.normal(size=6) * rel_v
    return x


def _generalized_from_spatial(plant, ctx, forces):
    """Σ Jᵀ F over a list of ExternallyAppliedSpatialForce: Drake's Jacobian of each body's point, in W."""
    out = np.zeros(plant.num_velocities())
    for F in forces:
        body = plant.get_body(F.body_index)
        J = plant.CalcJacobianSpatialVelocity(ctx, JacobianWrtVariable.kV, body.body_frame(), F.p_BoBq_B,
                                              plant.world_frame(), plant.world_frame())
        out += J.T @ np.concatenate([F.F_Bq_W.rotational(), F.F_Bq_W.translational()])
    return out


def test_generalized_forces_match_the_separate_systems_through_drake(diagrams):
    """At a perturbed state (package spinning, relative motion 1e-4), DetectorForces gives what MultipoleGravity,
    EarthGravityGradient and EpViolation give, mapped to generalized forces with Drake's Jacobians (to 1e-12 of
    the largest entry), and its springs are the reference plant's bushings (Drake's force elements)."""
    cfg, lean, ref = diagrams
    rng = np.random.default_rng(4)
    x = _perturbed_state(ref, rng)
    eta = 3e-9
    rctx = ref.diagram.CreateDefaultContext()
    ref.ep.set_eta(ref.ep.GetMyMutableContextFromRoot(rctx), eta)
    pc = ref.plant.GetMyMutableContextFromRoot(rctx)
    ref.plant.SetPositionsAndVelocities(pc, x)
    sources = [s.GetOutputPort("spatial_forces").Eval(s.GetMyContextFromRoot(rctx))
               for s in (ref.gravity, ref.earth, ref.ep)]
    expect = _generalized_from_spatial(ref.plant, pc, [F for fs in sources for F in fs])
    from pydrake.multibody.tree import MultibodyForces

    MF = MultibodyForces(ref.plant)
    ref.plant.CalcForceElementsContribution(pc, MF)
    springs = ref.plant.CalcGeneralizedForces(pc, MF)

    def lean_forces(fd):
        lctx = fd.diagram.CreateDefaultContext()
        fd.ep.set_eta(fd.ep.GetMyMutableContextFromRoot(lctx), eta)
        fd.plant.SetPositionsAndVelocities(fd.plant.GetMyMutableContextFromRoot(lctx), x)
        return np.asarray(fd.forces.get_generalized_forces_output_port().Eval(fd.forces.GetMyContextFromRoot(lctx)))

    # the sources alone (the springs left to the plant's bushings), then the springs from the joint coordinates
    # (Drake's bushings carry ~1e-16 rad × kθ of rounding here: compared to 1e-11 of their largest entry)
    sources_only = lean_forces(build_fall_diagram(cfg, springs="bushing"))
    np.testing.assert_allclose(sources_only, expect, rtol=0, atol=1e-12 * np.abs(expect).max())
    np.testing.assert_allclose(lean_forces(lean) - sources_only, springs, rtol=0, atol=1e-11 * np.abs(springs).max())


def test_float_path_matches_the_generic_path(diagrams):
    """The scalar float path (FloatForces) and the generic object-array path (the one AutoDiffXd uses) of
    DetectorForces agree at random states, with the tidal field merged into the capsule field or applied
    separately."""
    cfg, lean, _ = diagrams
    sys = lean.forces
    rng = np.random.default_rng(8)
    fast = sys._fast
    for merged in (True, False):
        x = _perturbed_state(lean, rng)
        pose = fast.capsule_pose(sys._fixed_pose)
        if not merged:
            fast.fast.set_quadratic()
            fast.tidal_merged = False
        a = np.asarray(fast.generalized_forces(x.tolist(), pose, 2e-9))
        b = np.asarray(sys.generalized_forces(x, pose[:2], 2e-9))
        np.testing.assert_allclose(a, b, rtol=0, atol=1e-13 * np.abs(b).max())
    # put the merged state back for the other tests
    fast._pose_key = fast._pose_v = None
    fast.capsule_pose(sys._fixed_pose)
    assert fast.tidal_merged


def test_fast_wrench_matches_the_evaluator(diagrams):
    """FastWrench (tensor rotation of the integrals, shift polynomial to the degree that matters) against the
    evaluator's moment-point contraction: same wrench to rounding from 1e-7 m to half a lattice step off the
    centre; a quadratic potential added to the field gives exactly EarthGravityGradient's tidal wrench; a body
    off the centre goes to the general path (or raises with a quadratic potential)."""
    cfg, lean, _ = diagrams
    ev = lean.gravity.evaluator
    fw = FastWrench(ev)
    p0 = np.asarray(cfg.gravity.p_KB_K_m, float)
    rng = np.random.default_rng(3)
    for d in (1e-7, 1e-5, 1e-3, 4e-3):
        R = Rotation.random(3, random_state=rng).as_matrix()
        p = p0 + rng.uniform(-d, d, (3, 3))
        F1, t1 = fw.wrenches(R, p)
        F2, t2 = ev.wrenches(R, p)
        np.testing.assert_allclose(F1, F2, rtol=0, atol=1e-14 * np.abs(F2).max())
        np.testing.assert_allclose(t1, t2, rtol=0, atol=1e-13 * 0.05 * np.abs(F2).max())
    assert fw.num_general_calls == 0
    F, _ = fw.wrenches(R, p0 + np.array([[0.0, 0.0, 0.0], [0.0, 0.0, 0.0], [0.02, 0.0, 0.0]]))
    assert fw.num_general_calls == 1
    # the tidal field as a quadratic potential about Wo (at p0 in K): its wrench is the closed form's
    G = tidal_tensor(cfg.simulation.altitude_m)
    fq = FastWrench(ev)
    fq.set_quadratic(G, p0)
    R = Rotation.random(3, random_state=rng).as_matrix()
    p = p0 + rng.uniform(-1e-5, 1e-5, (3, 3))
    (Fq, tq), (F0, t0) = fq.wrenches(R, p), fw.wrenches(R, p)
    sys = build_fall_diagram(cfg, force_path="reference").earth
    for i, name in enumerate(("A", "B", "C")):
        k = {"A": 0, "B": 1, "C": 2}[name]
        tau_e, f_e = sys.wrench_W(R[i], p[i] - p0, k)
        np.testing.assert_allclose(Fq[i] - F0[i], f_e, rtol=0, atol=1e-13 * np.abs(f_e).max())
        # the torque: the gravity bodies' second moments are the plant's to 1e-12 of the largest (C's)
        np.testing.assert_allclose(tq[i] - t0[i], tau_e, rtol=0, atol=1e-12 * np.abs(G).max() * 0.5)
    assert lean.forces._fast.can_merge and lean.forces._fast.tidal_merged
    with pytest.raises(LeftCentre):
        fq.wrenches(R, p0 + np.array([[0.0, 0.0, 0.0], [0.0, 0.0, 0.0], [0.02, 0.0, 0.0]]))


def test_lean_and_reference_diagrams_fall_alike():
    """A 3 s fall, every source on: the lean Diagram's y_A − y_B follows the reference Diagram's (Drake's bushings
    and one system per source) to the reference's rounding floor, with the same derivative evaluations."""
    cfg = default_config()
    cfg = dataclasses.replace(cfg, simulation=dataclasses.replace(cfg.simulation, duration_s=3.0,
                                                                   release_springs="relaxed"))
    a = run_fall(cfg, fd=build_fall_diagram(cfg), progress=None)
    b = run_fall(cfg, fd=build_fall_diagram(cfg, force_path="reference"), progress=None)
    # to the reference's own floor (its bushings' rounding, ~1e-17 m), 1e-5 of the peak
    assert np.abs(a.dy - b.dy).max() < 1e-16 and np.abs(b.dy).max() > 1e-11
    assert a.integrator["num_derivative_evaluations"] == b.integrator["num_derivative_evaluations"]


def test_compiled_forces_match_the_float_path(diagrams):
    """The compiled kernel (systems.forces_kernel: springs, poses, tidal field, EP force in loops; the capsule's
    moment tensors rotated by mode products) against the generic object-array path of DetectorForces, an
    independent formulation, at random states: the tidal field merged or separate, the capsule at rest (R_WK = I)
    or turned, with suspension damping on A; to 1e-13 of the largest force.  A body beyond the current centre's
    half cell sends the call back to the Python path (None)."""
    if not forces_kernel.AVAILABLE:
        pytest.skip("numba is not installed: the Python path runs")
    _, lean, _ = diagrams
    sys = lean.forces
    fast = sys._fast
    rng = np.random.default_rng(11)
    v_fixed = np.asarray(sys._fixed_pose, float)
    R0, p0 = v_fixed.reshape(3, 4)[:, :3], v_fixed.reshape(3, 4)[:, 3]
    turned = pose_to_vector12(RigidTransform(RotationMatrix(Rotation.from_rotvec([0.3, -0.2, 0.5]).as_matrix() @ R0),
                                             p0 + 1e-4))
    saved_law, saved_row = fast.P[0], fast._springs[0].copy()
    law = saved_law[2]
    damped = SpringLaw(points=law.points, k=law.k, c=(3.0, 5.0, 7.0), kt=law.kt, ct=(0.1, 0.15, 0.2))
    fast.P[0] = (saved_law[0], saved_law[1], damped)
    sys._springs["A"] = damped                             # the generic path's law too
    fast._springs[0, 9:12], fast._springs[0, 15:18], fast._springs[0, 18] = (3.0, 5.0, 7.0), (0.1, 0.15, 0.2), 2.0
    try:
        for vec, merged in ((v_fixed, True), (v_fixed, False), (turned, False)):
            fast._pose_key = fast._pose_v = None
            fast.fast.set_quadratic()
            fast.tidal_merged = False
            if not merged:
                fast._pose_key = [0.0] * 12                 # a pose seen before: the tidal field stays separate
            pose = fast.capsule_pose(vec)
            assert fast.tidal_merged == merged
            x = _perturbed_state(lean, rng)
            fast.generalized_forces(x.tolist(), pose, 2e-9)        # sets the expansion centre
            a = fast.compiled_forces(x, pose, 2e-9)
            b = np.asarray(sys.generalized_forces(x, pose[:2], 2e-9))
            np.testing.assert_allclose(a, b, rtol=0, atol=1e-13 * np.abs(b).max())
        x[fast.qC + 4] += 0.01                             # every body 1 cm away: beyond half a lattice step
        assert fast.compiled_forces(x, pose, 0.0) is None
    finally:
        fast.P[0], fast._springs[0] = saved_law, saved_row
        sys._springs["A"] = law
        fast._pose_key = fast._pose_v = None
        fast.fast.set_quadratic()
        fast.tidal_merged = False
        fast.capsule_pose(sys._fixed_pose)
    assert fast.tidal_merged
