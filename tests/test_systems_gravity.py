"""MultipoleGravity and its core building blocks (eptest_drake.capsule.field, eptest_drake.model.moment_points) against
the standalone gravity engine (eptest_drake.model.multipole); the gravity bodies' check against the plant; the one-call
helper add_capsule_gravity."""

import numpy as np
import pytest
from pydrake.common.value import AbstractValue
from pydrake.math import RigidTransform, RotationMatrix

from eptest_drake.capsule import capsule_lumps
from eptest_drake.capsule.field import CapsuleField, WrenchEvaluator, shift_coefficients
from eptest_drake.config import default_config
from eptest_drake.model.moment_points import moment_point_set
from eptest_drake.model.multipole import potential_derivatives, wrench_by_order, wrench_tensor_method
from eptest_drake.systems import CapsulePoseSource, GravityBody, MultipoleGravity
from eptest_drake.systems.multipole_gravity import pose_to_vector12, vector12_to_pose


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
        from eptest_drake.model.inertia import from_point_cloud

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


def _evaluator(field, J):
    return WrenchEvaluator(field, [moment_point_set(J[k], 4) for k in ("A", "B", "C")], 4)


def test_wrench_evaluator_matches_wrench_by_order(setup):
    """The one evaluator, summed and per order, for three bodies at once (two of them on other lattice centres
    than the first), against the engine's contraction with the exactly rotated integrals at each pose (a full
    O(N) lump sum there, no shift)."""
    _, lumps, J, p0, field = setup
    ev = _evaluator(field, J)
    for seed, d in ((1, [0.0, 0.0, 0.0]), (2, [1e-5, 2e-5, -1e-5]), (3, [3e-3, -2e-3, 4e-3])):
        R = np.stack([_random_rotation(10 * seed + i) for i in range(3)])
        p = p0 + np.asarray(d) + np.array([[0.0, 0.0, 0.0], [0.012, 0.0, 0.0], [0.0, -0.004, 0.011]])
        assert len({field.centre_index(x) for x in p}) == 3
        F, tau = ev.wrenches(R, p)
        Fo, tauo = ev.wrenches(R, p, per_order=True)
        assert F.shape == (3, 3) and Fo.shape == (3, 5, 3)
        for i, name in enumerate(("A", "B", "C")):
            T = potential_derivatives(lumps.p_KL_K, lumps.mass_kg, p[i], 5)
            Fr, taur = wrench_by_order(T, J[name].truncated(4).rotated(R[i]).J, 4)
            Fmag = np.linalg.norm(Fr.sum(0))
            tscale = Fmag * 0.05      # the largest torque the same force could exert at the body's size
            assert np.abs(F[i] - Fr.sum(0)).max() < 1e-12 * Fmag, (name, seed)
            assert np.abs(tau[i] - taur.sum(0)).max() < 1e-12 * tscale, (name, seed)
            assert np.abs(Fo[i] - Fr).max() < 1e-12 * Fmag, (name, seed)          # every order
            assert np.abs(tauo[i] - taur).max() < 1e-12 * tscale, (name, seed)
            assert np.all(tauo[i, 0] == 0)                                        # a monopole exerts no torque


def test_wrench_evaluator_autodiff_matches_float(setup):
    """Object arrays of AutoDiffXd through the same evaluator: the values are the float ones, and the derivatives
    with respect to the body position and orientation agree with central differences of the float evaluator."""
    from pydrake.autodiffutils import ExtractGradient, ExtractValue, InitializeAutoDiff

    _, _, J, p0, field = setup
    ev = _evaluator(field, J)
    R = np.stack([_random_rotation(40 + i) for i in range(3)])
    p = p0 + np.array([[2e-5, -1e-5, 3e-5], [1e-3, 0.0, -2e-3], [0.0, 3e-3, 1e-3]])
    # independent variables: the three positions and a small rotation vector θ of body 0, R_0(θ) = exp(θ×) R_0
    z = InitializeAutoDiff(np.concatenate([p.reshape(-1), np.zeros(3)])).reshape(-1)
    th = z[9:]
    Wx = np.array([[0.0, -th[2], th[1]], [th[2], 0.0, -th[0]], [-th[1], th[0], 0.0]])
    Ra = R.astype(object)
    Ra[0] = (np.eye(3) + Wx) @ R[0]               # first order in θ: what AutoDiffXd carries
    pa = z[:9].reshape(3, 3)
    for per_order in (False, True):
        Fa, ta = ev.wrenches(Ra, pa, per_order=per_order)
        Ff, tf = ev.wrenches(R, p, per_order=per_order)
        Fv = ExtractValue(Fa.reshape(-1)).reshape(Ff.shape)
        tv = ExtractValue(ta.reshape(-1)).reshape(tf.shape)
        assert np.abs(Fv - Ff).max() < 1e-13 * np.abs(Ff).max()
        assert np.abs(tv - tf).max() < 1e-13 * np.abs(Ff).max() * 0.05
    Fa, ta = ev.wrenches(Ra, pa)
    G = ExtractGradient(np.concatenate([Fa.reshape(-1), ta.reshape(-1)]))                # (18, 12)

    def f(zz):
        Rz = R.copy()
        Rz[0] = _expm_skew(zz[9:]) @ R[0]
        Fz, tz = ev.wrenches(Rz, zz[:9].reshape(3, 3))
        return np.concatenate([Fz.reshape(-1), tz.reshape(-1)])

    z0 = np.concatenate([p.reshape(-1), np.zeros(3)])
    h = 1e-4
    for j in range(12):
        e = np.zeros(12)
        e[j] = h
        col = (f(z0 + e) - f(z0 - e)) / (2 * h)
        assert np.abs(G[:, j] - col).max() < 1e-6 * np.abs(col).max() + 1e-30, j


def _expm_skew(theta):
    from scipy.linalg import expm

    t = np.asarray(theta, float)
    return expm(np.array([[0.0, -t[2], t[1]], [t[2], 0.0, -t[0]], [-t[1], t[0], 0.0]]))


def test_lattice_switch_is_continuous(setup):
    _, _, J, p0, field = setup
    ev = WrenchEvaluator(field, [moment_point_set(J["A"], 4)], 4)
    R = _random_rotation(5)[None]
    h = field.lattice_m
    a = p0 + np.array([0.5 * h - 1e-9, 0.0, 0.0])
    b = p0 + np.array([0.5 * h + 1e-9, 0.0, 0.0])
    assert field.centre_index(a) != field.centre_index(b)
    Fa, _ = ev.wrenches(R, a[None])
    Fb, _ = ev.wrenches(R, b[None])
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
    forces = fd.gravity.get_spatial_forces_output_port().Eval(gctx)
    poses = fd.plant.get_body_poses_output_port().Eval(fd.plant.GetMyContextFromRoot(ctx))
    R_WK, p_WK = vector12_to_pose(fd.gravity.get_capsule_pose_input_port().Eval(gctx))
    per = np.asarray(fd.gravity.get_per_order_output_port().Eval(gctx)).reshape(3, 5, 6)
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


def test_multipole_gravity_frame_changes_with_a_rotated_capsule(setup):
    """A capsule turned and moved in W (R_WK ≠ I): the system's W-frame wrench and its body-frame per-order
    diagnostics against the engine at the pose in K computed with Drake's RigidTransform algebra
    (X_KB = X_WK⁻¹ X_WB), the result re-expressed with R_WK (forces in W) and R_KB (per order, in B)."""
    _, lumps, J, p0, _ = setup
    X_WK = RigidTransform(RotationMatrix(_random_rotation(21)), [0.3, -0.2, 0.1])
    field = CapsuleField(lumps.p_KL_K, lumps.mass_kg, 5, anchor_K=p0)
    g = MultipoleGravity(field, [GravityBody(1, "A", J["A"]), GravityBody(2, "C", J["C"])], 4)
    ctx = g.CreateDefaultContext()
    X_KB = {1: RigidTransform(RotationMatrix(_random_rotation(22)), p0 + [1e-3, -2e-3, 5e-4]),
            2: RigidTransform(RotationMatrix(_random_rotation(23)), p0 + [-4e-3, 1e-3, 2e-3])}
    poses = [RigidTransform()] + [X_WK.multiply(X_KB[i]) for i in (1, 2)]
    g.get_body_poses_input_port().FixValue(ctx, AbstractValue.Make(poses))
    g.get_capsule_pose_input_port().FixValue(ctx, pose_to_vector12(X_WK))
    forces = g.get_spatial_forces_output_port().Eval(ctx)
    per = np.asarray(g.get_per_order_output_port().Eval(ctx)).reshape(2, 5, 6)
    R_WK = X_WK.rotation().matrix()
    for k, (i, name) in enumerate(((1, "A"), (2, "C"))):
        X = X_WK.inverse().multiply(poses[i])                       # X_KB as Drake composes it
        R_KB, p_KB = X.rotation().matrix(), X.translation()
        T = potential_derivatives(lumps.p_KL_K, lumps.mass_kg, p_KB, 5)
        Fr, taur = wrench_by_order(T, J[name].truncated(4).rotated(R_KB).J, 4)      # (5, 3) in K
        Fmag = np.linalg.norm(Fr.sum(0))
        assert int(forces[k].body_index) == i
        assert np.abs(forces[k].F_Bq_W.translational() - R_WK @ Fr.sum(0)).max() < 1e-12 * Fmag, name
        assert np.abs(forces[k].F_Bq_W.rotational() - R_WK @ taur.sum(0)).max() < 1e-12 * Fmag * 0.05, name
        assert np.abs(per[k, :, 3:] - Fr @ R_KB).max() < 1e-12 * Fmag, name              # rows R_KBᵀ F_K
        assert np.abs(per[k, :, :3] - taur @ R_KB).max() < 1e-12 * Fmag * 0.05, name


def test_capsule_pose_source_is_uniformly_accelerated():
    """X_WK(t) keeps R_WK0 and its origin moves with constant acceleration: central differences of p_WK(t)
    give v0 + a t and a (exact for a quadratic), p_WK(0) = p0; the AutoDiffXd copy gives the same values."""
    R0 = _random_rotation(30)
    p0, v0, a = np.array([0.1, -0.2, 0.3]), np.array([1e-3, 2e-3, -1e-3]), np.array([0.0, 1e-4, 2e-2])
    src = CapsulePoseSource(R0, p0, v0, a)
    ctx = src.CreateDefaultContext()

    def pose(t):
        ctx.SetTime(t)
        return vector12_to_pose(src.get_capsule_pose_output_port().Eval(ctx))

    R, p = pose(0.0)
    assert np.array_equal(R, R0) and np.array_equal(p, p0)
    t, h = 1.7, 0.25
    (Rm, pm), (R1, p1), (Rp, pp) = pose(t - h), pose(t), pose(t + h)
    assert all(np.array_equal(Rx, R0) for Rx in (Rm, R1, Rp))
    np.testing.assert_allclose((pp - pm) / (2 * h), v0 + a * t, rtol=1e-12, atol=1e-15)
    np.testing.assert_allclose((pp - 2 * p1 + pm) / h ** 2, a, rtol=1e-9, atol=1e-12)
    ad = src.ToAutoDiffXd()
    actx = ad.CreateDefaultContext()
    actx.SetTime(t)
    v = np.array([e.value() for e in ad.get_capsule_pose_output_port().Eval(actx)])
    np.testing.assert_allclose(v, np.concatenate([R1, p1[:, None]], axis=1).reshape(-1), rtol=1e-15, atol=0)


def test_autodiff_gravity_values_and_gradient():
    """The AutoDiffXd instantiation gives the same wrench and the right derivative (finite differences)."""
    from pydrake.autodiffutils import InitializeAutoDiff

    cfg, fd, ctx = _diagram_and_context()
    dad = fd.diagram.ToAutoDiffXd()
    ctx_ad = dad.CreateDefaultContext()
    ctx_ad.SetTimeStateAndParametersFrom(ctx)
    x = fd.state(ctx)
    xad = InitializeAutoDiff(x).reshape(-1)
    ctx_ad.SetContinuousState(xad)
    g_ad = dad.GetSubsystemByName("multipole_gravity")
    F_ad = g_ad.get_spatial_forces_output_port().Eval(g_ad.GetMyContextFromRoot(ctx_ad))
    gctx = fd.gravity.GetMyContextFromRoot(ctx)
    F = fd.gravity.get_spatial_forces_output_port().Eval(gctx)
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
            fp = fd.gravity.get_spatial_forces_output_port().Eval(gctx)[i].F_Bq_W.translational()
            fd.plant.SetPositionsAndVelocities(pc, xm)
            fm = fd.gravity.get_spatial_forces_output_port().Eval(gctx)[i].F_Bq_W.translational()
            fd_cols.append((fp - fm) / (2 * h))
        fd.plant.SetPositionsAndVelocities(pc, x)
        Gfd = np.stack(fd_cols, axis=1)
        assert np.abs(grad[:, 4:7] - Gfd).max() < 1e-6 * np.abs(Gfd).max()


def test_pose_vector_round_trip():
    from pydrake.math import RigidTransform, RotationMatrix

    X = RigidTransform(RotationMatrix(_random_rotation(3)), [0.1, -0.2, 0.3])
    R, p = vector12_to_pose(pose_to_vector12(X))
    assert np.allclose(R, X.rotation().matrix(), atol=0, rtol=0) and np.allclose(p, X.translation(), atol=0)


def _ball_plant(mass_kg=2.0, radius_m=0.05, p_BoBcm_B=(0.0, 0.0, 0.0)):
    """A DiagramBuilder with a MultibodyPlant holding one free uniform ball ``ball`` (CM at p_BoBcm_B)."""
    from pydrake.multibody.plant import MultibodyPlant
    from pydrake.multibody.tree import SpatialInertia, UnitInertia
    from pydrake.systems.framework import DiagramBuilder

    builder = DiagramBuilder()
    plant = builder.AddSystem(MultibodyPlant(time_step=0.0))
    G = UnitInertia.SolidSphere(radius_m)
    ball = plant.AddRigidBody("ball", SpatialInertia.MakeFromCentralInertia(
        mass_kg, np.asarray(p_BoBcm_B, float), G * mass_kg))
    plant.Finalize()
    return builder, plant, ball


def test_gravity_body_mass_or_cm_mismatch_names_the_body():
    from eptest_drake.shapes import sphere
    from eptest_drake.systems import GravityBody, check_gravity_bodies

    c = np.array([1e-6, 0.0, -2e-6])
    _, plant, ball = _ball_plant(2.0, 0.05, c)
    J = sphere(2.0, 0.05, 4).translated(c)
    check_gravity_bodies(plant, [GravityBody(ball.index(), "ball", J)])                  # consistent: no error
    with pytest.raises(ValueError, match="gravity body 'ball': mass"):
        check_gravity_bodies(plant, [GravityBody(ball.index(), "ball", J.scaled_density(1 + 1e-9))])
    with pytest.raises(ValueError, match="gravity body 'ball': CM"):
        check_gravity_bodies(plant, [GravityBody(ball.index(), "ball", sphere(2.0, 0.05, 4))])   # CM at Bo
    # the Diagram builder runs the same check on its bodies (here: they agree)
    from eptest_drake.systems.diagram import build_fall_diagram

    fd = build_fall_diagram(default_config())
    assert [b.name for b in fd.gravity.bodies] == ["A", "B", "C"]
    check_gravity_bodies(fd.plant, fd.gravity.bodies)


def test_add_capsule_gravity_wires_or_refuses_a_connected_force_input():
    from pydrake.math import RigidTransform

    from eptest_drake.shapes import sphere
    from eptest_drake.systems import add_capsule_gravity

    lumps = (np.array([[0.0, 0.0, 0.0]]), np.array([100.0]))
    builder, plant, ball = _ball_plant()
    cg = add_capsule_gravity(builder, plant, {"ball": sphere(2.0, 0.05, 4)}, lumps, 2, X_WK=RigidTransform([0, 0, 1.0]))
    assert builder.IsConnectedOrExported(plant.get_applied_spatial_force_input_port())
    assert builder.IsConnectedOrExported(cg.gravity.get_capsule_pose_input_port())
    with pytest.raises(ValueError, match="already connected.*connect=False"):
        add_capsule_gravity(builder, plant, {"ball": sphere(2.0, 0.05, 4)}, lumps, 2, name="second")
    third = add_capsule_gravity(builder, plant, {"ball": sphere(2.0, 0.05, 4)}, lumps, 2, connect=False,
                                name="third")
    assert third.spatial_forces_output_port.get_system().get_name() == "third"
    assert builder.IsConnectedOrExported(third.gravity.get_body_poses_input_port())
    with pytest.raises(ValueError, match="gravity body 'ball': mass"):
        add_capsule_gravity(builder, plant, {"ball": sphere(3.0, 0.05, 4)}, lumps, 2, connect=False, name="fourth")


def test_gravity_outputs_depend_on_their_inputs_only():
    """Narrowed prerequisites: time alone leaves both gravity outputs up to date (the capsule-pose source's
    output goes stale with time); a new body pose invalidates them."""
    from pydrake.common.value import AbstractValue
    from pydrake.math import RigidTransform

    from eptest_drake.shapes import sphere
    from eptest_drake.systems import CapsulePoseSource, GravityBody, MultipoleGravity

    field = CapsuleField(np.array([[0.0, 0.0, 1.0]]), np.array([100.0]), 3)
    g = MultipoleGravity(field, [GravityBody(1, "ball", sphere(2.0, 0.05, 2))], 2)
    ctx = g.CreateDefaultContext()
    g.get_body_poses_input_port().FixValue(ctx, AbstractValue.Make([RigidTransform(), RigidTransform()]))
    g.get_capsule_pose_input_port().FixValue(ctx, pose_to_vector12(RigidTransform()))
    outs = (g.get_spatial_forces_output_port(), g.get_per_order_output_port())
    for o in outs:
        o.Eval(ctx)
    ctx.SetTime(1.0)
    assert not any(o.cache_entry().is_out_of_date(ctx) for o in outs)
    g.get_body_poses_input_port().FixValue(ctx, AbstractValue.Make([RigidTransform(), RigidTransform([0, 0, 0.1])]))
    assert all(o.cache_entry().is_out_of_date(ctx) for o in outs)
    src = CapsulePoseSource(np.eye(3), [0.0, 0.0, 0.0], [0.0, 0.0, 0.0], [0.0, 0.0, 1.0])
    sctx = src.CreateDefaultContext()
    src.get_capsule_pose_output_port().Eval(sctx)
    sctx.SetTime(2.0)
    assert src.get_capsule_pose_output_port().cache_entry().is_out_of_date(sctx)
    assert np.asarray(src.get_capsule_pose_output_port().Eval(sctx))[11] == pytest.approx(0.5 * 1.0 * 2.0 ** 2)
