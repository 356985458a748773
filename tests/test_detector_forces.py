"""The lean force path: DetectorForces (every force the fall Diagram adds, as generalized forces from the plant
state) against the separate systems mapped through Drake's own Jacobians, its compiled float path against its
generic path, the compiled capsule-gravity contraction on the evaluator's tables against the evaluator, and a
fall of the lean Diagram against the reference Diagram (Drake's bushings and one system per source)."""

import dataclasses

import numpy as np
import pytest
from pydrake.math import RigidTransform, RotationMatrix
from pydrake.multibody.tree import JacobianWrtVariable
from scipy.spatial.transform import Rotation

from eptest_drake.analysis.fall import run_fall
from eptest_drake.config import default_config
from eptest_drake.systems import forces_kernel
from eptest_drake.systems.wrench_kernel import tensor_contraction
from eptest_drake.systems.diagram import build_fall_diagram
from eptest_drake.systems.earth_gradient import tidal_tensor
from eptest_drake.systems.multipole_gravity import pose_to_vector12, vector12_to_pose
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


def _contract(ev, tables, R, p):
    """The compiled contraction (systems.wrench_kernel) of the evaluator's tables at one centre: (B, 6)."""
    T0, starts, order, rep, exps, upto = ev.moment_tensors()
    centre, _, Hr, r = tables
    out = np.zeros((R.shape[0], 6))
    tensor_contraction(np.ascontiguousarray(R), np.ascontiguousarray(p), centre, T0, starts, order, rep, Hr, exps,
                       upto, r, np.log(1e-20), out)
    return out


def test_a_quadratic_potential_gives_the_tidal_wrench(diagrams):
    """The compiled contraction on the evaluator's own tables (moment tensors rotated by mode products, the shift
    polynomial to the degree that matters) against the evaluator's moment-point contraction: the same wrench to
    rounding from 1e-7 m to half a lattice step off the centre; a quadratic potential added to the centre's
    tables gives exactly EarthGravityGradient's tidal wrench."""
    cfg, lean, _ = diagrams
    ev = lean.gravity.evaluator
    p0 = np.asarray(cfg.gravity.p_KB_K_m, float)
    idx = ev.field.centre_index(p0)
    plain = ev.centre_tables(idx)
    rng = np.random.default_rng(3)
    for d in (1e-7, 1e-5, 1e-3, 4e-3):
        R = Rotation.random(3, random_state=rng).as_matrix()
        p = p0 + rng.uniform(-d, d, (3, 3))
        assert np.all(np.abs(p - plain[0]) < plain[1])
        W = _contract(ev, plain, R, p)
        F2, t2 = ev.wrenches(R, p)
        np.testing.assert_allclose(W[:, :3], F2, rtol=0, atol=1e-14 * np.abs(F2).max())
        np.testing.assert_allclose(W[:, 3:], t2, rtol=0, atol=1e-13 * 0.05 * np.abs(F2).max())
    # the tidal field as a quadratic potential about Wo (at p0 in K): its wrench is the closed form's
    G = tidal_tensor(cfg.simulation.altitude_m)
    quad = ev.centre_tables(idx, (G, p0))
    R = Rotation.random(3, random_state=rng).as_matrix()
    p = p0 + rng.uniform(-1e-5, 1e-5, (3, 3))
    Wq, W0 = _contract(ev, quad, R, p), _contract(ev, plain, R, p)
    sys = build_fall_diagram(cfg, force_path="reference").earth
    for i, name in enumerate(("A", "B", "C")):
        k = {"A": 0, "B": 1, "C": 2}[name]
        tau_e, f_e = sys.wrench_W(R[i], p[i] - p0, k)
        np.testing.assert_allclose(Wq[i, :3] - W0[i, :3], f_e, rtol=0, atol=1e-13 * np.abs(f_e).max())
        # the torque: the gravity bodies' second moments are the plant's to 1e-12 of the largest (C's)
        np.testing.assert_allclose(Wq[i, 3:] - W0[i, 3:], tau_e, rtol=0, atol=1e-12 * np.abs(G).max() * 0.5)
    assert lean.forces._compiled.can_merge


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


def test_compiled_forces_match_the_generic_path(diagrams):
    """The compiled kernel (systems.forces_kernel: springs, poses, tidal field, EP force in loops; the capsule's
    moment tensors rotated by mode products) against the generic object-array path of DetectorForces (the one
    AutoDiffXd uses), an independent formulation, at random states: the tidal field merged or separate, the
    capsule at rest (R_WK = I) or turned, with suspension damping on A; to 1e-13 of the largest force.  Bodies
    moved to another lattice cell move the expansion centre (the evaluator's tables there) and still match;
    bodies that straddle two cells send the call to the generic path (False)."""
    if not forces_kernel.AVAILABLE:
        pytest.skip("numba is not installed: the generic path runs")
    cfg, _, _ = diagrams
    lean = build_fall_diagram(cfg)                        # its own system: this test changes its springs
    sys = lean.forces
    rng = np.random.default_rng(11)
    v_fixed = np.asarray(sys._fixed_pose, float)
    R0, p0 = v_fixed.reshape(3, 4)[:, :3], v_fixed.reshape(3, 4)[:, 3]
    turned = pose_to_vector12(RigidTransform(RotationMatrix(Rotation.from_rotvec([0.3, -0.2, 0.5]).as_matrix() @ R0),
                                             p0 + 1e-4))
    law = sys._springs["A"]
    damped = SpringLaw(points=law.points, k=law.k, c=(3.0, 5.0, 7.0), kt=law.kt, ct=(0.1, 0.15, 0.2))
    sys._springs["A"] = damped                             # the generic path's law
    out = np.zeros(sys._nv)

    def compare(comp, x, vec):
        assert comp.forces(x, vec, 2e-9, out)
        b = np.asarray(sys.generalized_forces(x, vector12_to_pose(vec), 2e-9))
        np.testing.assert_allclose(out, b, rtol=0, atol=1e-13 * np.abs(b).max())

    for vec, merged in ((v_fixed, True), (v_fixed, False), (turned, False)):
        comp = forces_kernel.CompiledForces(sys)
        comp.set_spring(0, damped)
        if not merged:
            comp.set_pose(np.zeros(12))                   # a pose seen before: the tidal field stays separate
        comp.set_pose(vec)
        assert comp.tidal_merged == merged
        compare(comp, _perturbed_state(lean, rng), vec)
    x = _perturbed_state(lean, rng)
    compare(comp, x, turned)
    moves = comp.num_centre_moves
    lattice = sys._evaluator.field.lattice_m
    x[sys._qC + 4] += lattice                              # every body one lattice step away: another centre
    compare(comp, x, turned)
    assert comp.num_centre_moves == moves + 1
    x = _perturbed_state(lean, rng)
    x[lean.relative_blocks()[0].q_start + 3] += lattice         # A a step from C: two cells
    assert not comp.forces(x, turned, 0.0, out)
