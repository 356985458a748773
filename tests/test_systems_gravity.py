"""MultipoleGravity and its building blocks against the standalone gravity engine (eptest_drake.multipole)."""

import numpy as np
import pytest

from eptest_drake.capsule import capsule_lumps
from eptest_drake.config import default_config
from eptest_drake.multipole import potential_derivatives, wrench_by_order, wrench_tensor_method
from eptest_drake.systems.multipole_gravity import (CapsuleField, MultipoleGravity_, body_wrench_K,
                                                    moment_point_set, pose_to_vector12, shift_coefficients,
                                                    vector12_to_pose)


def _random_rotation(seed):
    from scipy.spatial.transform import Rotation

    return Rotation.random(random_state=seed).as_matrix()


@pytest.fixture(scope="module")
def setup():
    from eptest_drake.systems.diagram import gravity_bodies

    cfg = default_config()
    lumps = capsule_lumps(cfg.gravity.capsule)
    J = gravity_bodies(cfg, 4)
    p0 = np.asarray(cfg.gravity.p_KB_K_m, float)
    field = CapsuleField(lumps.p_KL_K, lumps.mass_kg, 5, anchor_K=p0)
    return cfg, lumps, J, p0, field


def test_moment_point_set_reproduces_integrals(setup):
    _, _, J, _, _ = setup
    for name, Jb in J.items():
        ps = moment_point_set(Jb, 4)
        assert ps.points_B.shape == (35, 3)
        assert ps.max_rel_error < 1e-13, name
        # independent check: rotate the points and compare with the exact tensor rotation of the integrals
        R = _random_rotation(7)
        from eptest_drake.inertia import from_point_cloud

        Jp = from_point_cloud(ps.points_B @ R.T, ps.weights_kg, 4).J
        Jr = Jb.truncated(4).rotated(R).J
        scale = np.abs(from_point_cloud(np.abs(ps.points_B), np.abs(ps.weights_kg), 4).J)
        assert np.max(np.abs(Jp - Jr) / np.maximum(scale, 1e-300)) < 1e-12, name


def test_taylor_shift_matches_engine_at_the_new_point(setup):
    _, lumps, _, p0, _ = setup
    C = potential_derivatives(lumps.p_KL_K, lumps.mass_kg, p0, 8).A
    for d in ([1e-5, -2e-5, 3e-5], [2e-3, -1e-3, 3e-3]):
        d = np.asarray(d)
        A = shift_coefficients(C, d, 5)
        ref = potential_derivatives(lumps.p_KL_K, lumps.mass_kg, p0 + d, 5).A
        for k in range(6):
            mask = np.add.outer(np.add.outer(np.arange(6), np.arange(6)), np.arange(6)) == k
            err = np.abs(A[mask] - ref[mask]).max() / np.abs(ref[mask]).max()
            # truncation of the degree-8 polynomial: (|d|/r)^(9-k), r ≈ 0.6 m to the nearest lump
            bound = max(1e-13, 10 * (np.linalg.norm(d) / 0.6) ** (9 - k))
            assert err < bound, (d, k, err)
    # shifting there and back is the identity (exact for the polynomial)
    d = np.array([0.01, -0.02, 0.015])
    back = shift_coefficients(shift_coefficients(C, d, 8), -d, 8)
    mask = np.add.outer(np.add.outer(np.arange(9), np.arange(9)), np.arange(9)) <= 8
    assert np.abs(back[mask] - C[mask]).max() < 1e-12 * np.abs(C).max()


def test_body_wrench_matches_wrench_by_order(setup):
    _, lumps, J, p0, field = setup
    for seed, d in ((1, [0.0, 0.0, 0.0]), (2, [1e-5, 2e-5, -1e-5]), (3, [3e-3, -2e-3, 4e-3])):
        R = _random_rotation(seed)
        p = p0 + np.asarray(d)
        T = potential_derivatives(lumps.p_KL_K, lumps.mass_kg, p, 5)
        for name, Jb in J.items():
            ps = moment_point_set(Jb, 4)
            F, tau = body_wrench_K(field.coefficients_at(p), ps, R, 4, per_order=True)
            Fr, taur = wrench_by_order(T, Jb.truncated(4).rotated(R).J, 4)
            Fmag = np.linalg.norm(Fr.sum(0))
            assert np.abs(F.sum(0) - Fr.sum(0)).max() < 1e-12 * Fmag, (name, seed)
            assert np.abs(F - Fr).max() < 1e-12 * Fmag, (name, seed)          # every order
            # torque: relative to the largest torque the same force could exert at the body's size
            tscale = Fmag * 0.05
            assert np.abs(tau - taur).max() < 1e-12 * tscale, (name, seed)


def test_lattice_switch_is_continuous(setup):
    _, _, J, p0, field = setup
    ps = moment_point_set(J["A"], 4)
    R = _random_rotation(5)
    h = field.lattice_m
    a = p0 + np.array([0.5 * h - 1e-9, 0.0, 0.0])
    b = p0 + np.array([0.5 * h + 1e-9, 0.0, 0.0])
    assert field.centre_index(a) != field.centre_index(b)
    Fa, _ = body_wrench_K(field.coefficients_at(a), ps, R, 4)
    Fb, _ = body_wrench_K(field.coefficients_at(b), ps, R, 4)
    # both are the exact expansion to 2e-9 m apart: the difference is the gradient times 2e-9 m
    assert np.abs(Fa - Fb).max() < 1e-12 * np.linalg.norm(Fa) + 1e-7 * 2e-9 * 10


def _diagram_and_context():
    from eptest_drake.systems.diagram import build_fall_diagram

    cfg = default_config()
    fd = build_fall_diagram(cfg)
    ctx = fd.release_context()
    pc = fd.plant.GetMyMutableContextFromRoot(ctx)
    x = fd.state(ctx)
    R = _random_rotation(11)
    from pydrake.math import RotationMatrix

    q = RotationMatrix(R).ToQuaternion()
    x[:4] = [q.w(), q.x(), q.y(), q.z()]
    x[4:7] = [2e-5, -1e-5, 3e-5]            # C moved (the fall drifts it by ~1e-5 m)
    x[7:13] = [1e-3, -2e-3, 1.5e-3, 1e-4, -2e-4, 5e-5]   # A tilted and moved relative to C
    x[13:19] = [-1e-3, 1e-3, 2e-3, -1e-4, 1e-4, 2e-4]
    fd.plant.SetPositionsAndVelocities(pc, x)
    return cfg, fd, ctx


def test_diagram_gravity_matches_standalone_engine_at_the_same_pose(setup):
    _, lumps, J, p0, _ = setup
    cfg, fd, ctx = _diagram_and_context()
    gctx = fd.gravity.GetMyContextFromRoot(ctx)
    forces = fd.gravity.GetOutputPort("spatial_forces").Eval(gctx)
    poses = fd.plant.get_body_poses_output_port().Eval(fd.plant.GetMyContextFromRoot(ctx))
    R_WK, p_WK = vector12_to_pose(fd.gravity.GetInputPort("capsule_pose").Eval(gctx))
    per = np.asarray(fd.gravity.GetOutputPort("per_order").Eval(gctx)).reshape(3, 5, 6)
    for k, (name, F) in enumerate(zip(("A", "B", "C"), forces)):
        X = poses[int(F.body_index)]
        R_KB = R_WK.T @ X.rotation().matrix()
        p_KB = R_WK.T @ (X.translation() - p_WK)
        T = potential_derivatives(lumps.p_KL_K, lumps.mass_kg, p_KB, 5)       # full O(N) sum at the pose
        Fr, taur = wrench_by_order(T, J[name].truncated(4).rotated(R_KB).J, 4)
        f_W, t_W = R_WK @ Fr.sum(0), R_WK @ taur.sum(0)
        Fmag = np.linalg.norm(f_W)
        assert np.abs(F.F_Bq_W.translational() - f_W).max() < 1e-12 * Fmag, name
        assert np.abs(F.F_Bq_W.rotational() - t_W).max() < 1e-12 * Fmag * 0.05, name
        assert np.allclose(F.p_BoBq_B, 0.0)
        # per-order diagnostics, body frame, against the engine's body-frame fast path
        fB, tB = wrench_tensor_method(T, J[name], R_KB[None], 4)
        assert np.abs(per[k, :, 3:] - fB[0]).max() < 1e-12 * Fmag, name
        assert np.abs(per[k, :, :3] - tB[0]).max() < 1e-12 * Fmag * 0.05, name


def test_autodiff_gravity_values_and_gradient():
    """The AutoDiffXd instantiation gives the same wrench and the right derivative (finite differences)."""
    from pydrake.autodiffutils import AutoDiffXd, InitializeAutoDiff, ExtractGradient, ExtractValue

    cfg, fd, ctx = _diagram_and_context()
    dad = fd.diagram.ToAutoDiffXd()
    ctx_ad = dad.CreateDefaultContext()
    ctx_ad.SetTimeStateAndParametersFrom(ctx)
    x = fd.state(ctx)
    xad = InitializeAutoDiff(x).reshape(-1)
    ctx_ad.SetContinuousState(xad)
    g_ad = dad.GetSubsystemByName("multipole_gravity")
    F_ad = g_ad.GetOutputPort("spatial_forces").Eval(g_ad.GetMyContextFromRoot(ctx_ad))
    gctx = fd.gravity.GetMyContextFromRoot(ctx)
    F = fd.gravity.GetOutputPort("spatial_forces").Eval(gctx)
    pc = fd.plant.GetMyMutableContextFromRoot(ctx)
    for i in range(3):
        fa = F_ad[i].F_Bq_W.translational()
        val = np.array([v.value() for v in fa])
        assert np.abs(val - F[i].F_Bq_W.translational()).max() < 1e-13 * np.linalg.norm(val)
        grad = np.array([v.derivatives() for v in fa])            # (3, nx)
        # finite difference along C's position (index 4..6): ∂F/∂p = m Γ, the gradient of the monopole field
        fd_cols = []
        for j in (4, 5, 6):
            h = 1e-4
            xp, xm = x.copy(), x.copy()
            xp[j] += h
            xm[j] -= h
            fd.plant.SetPositionsAndVelocities(pc, xp)
            fp = fd.gravity.GetOutputPort("spatial_forces").Eval(gctx)[i].F_Bq_W.translational()
            fd.plant.SetPositionsAndVelocities(pc, xm)
            fm = fd.gravity.GetOutputPort("spatial_forces").Eval(gctx)[i].F_Bq_W.translational()
            fd_cols.append((fp - fm) / (2 * h))
        fd.plant.SetPositionsAndVelocities(pc, x)
        Gfd = np.stack(fd_cols, axis=1)
        assert np.abs(grad[:, 4:7] - Gfd).max() < 1e-6 * np.abs(Gfd).max()


def test_pose_vector_round_trip():
    from pydrake.math import RigidTransform, RotationMatrix

    X = RigidTransform(RotationMatrix(_random_rotation(3)), [0.1, -0.2, 0.3])
    R, p = vector12_to_pose(pose_to_vector12(X))
    assert np.allclose(R, X.rotation().matrix(), atol=0, rtol=0) and np.allclose(p, X.translation(), atol=0)
