"""The detector MultibodyPlant: structure, relative coordinates, inertia, springs, release state, bad input."""

import copy

import numpy as np
import pytest
from pydrake.math import RigidTransform, RollPitchYaw, RotationMatrix

from eptest_drake.config import ConfigError, default_config, load_config
from eptest_drake.model.suspension import suspension_stiffness
from eptest_drake.systems import build_detector_plant, release_state, steady_spin_state
from eptest_drake.systems.plant import package_inertia


@pytest.fixture(scope="module")
def cfg():
    return default_config()


@pytest.fixture(scope="module")
def dp(cfg):
    return build_detector_plant(cfg.detector)


def test_structure(dp, cfg):
    plant = dp.plant
    assert plant.time_step() == 0.0 and not plant.IsDifferenceEquationSystem()[0]
    assert plant.num_continuous_states() == plant.num_positions() + plant.num_velocities()
    assert np.all(np.asarray(plant.gravity_field().gravity_vector()) == 0.0)
    assert plant.num_positions() == 7 + 6 + 6 and plant.num_velocities() == 18
    C, A, B = (dp.bodies[n] for n in "CAB")
    assert dp.joints["C"].parent_body().index() == plant.world_body().index()
    for p, body in (("A", A), ("B", B)):
        j = dp.joints[p]
        assert j.parent_body().index() == C.index() and j.child_body().index() == body.index()
        assert j.num_velocities() == 6
        assert len(dp.bushings[p]) == 2
    # The masses, and the C inertia, are the configuration's.
    ctx = plant.CreateDefaultContext()
    for n in "ABC":
        b = getattr(cfg.detector, n)
        M = dp.bodies[n].CalcSpatialInertiaInBodyFrame(ctx)
        assert M.get_mass() == pytest.approx(b.mass_kg, rel=1e-15)
        np.testing.assert_allclose(M.get_com(), b.p_BoBcm_B_m, atol=1e-18)
        I_cm = M.Shift(M.get_com()).CalcRotationalInertia().CopyToFullMatrix3()
        np.testing.assert_allclose(np.diag(I_cm), b.inertia_kg_m2, rtol=1e-12)


def test_bushings_have_per_spring_and_half_torsion_stiffness(dp, cfg):
    s = cfg.detector.suspension_A
    for bush in dp.bushings["A"]:
        np.testing.assert_array_equal(bush.force_stiffness_constants(), s.spring_stiffness_N_per_m)
        np.testing.assert_allclose(bush.torque_stiffness_constants(), 0.5 * np.asarray(s.torsion_stiffness_Nm_per_rad))


def test_spring_forces_at_attachment_points(dp, cfg):
    """Displace A by δ along Cy relative to C: each spring pulls it back with k_y δ; rotate A by α about its
    x axis: the net torque about Ao is −(kθx + 2 k_y d²) α plus the springs' moment (pivot offset d along z)."""
    plant = dp.plant
    ctx = plant.CreateDefaultContext()
    k = np.asarray(cfg.detector.suspension_A.spring_stiffness_N_per_m)
    delta = 1e-7
    dp.joints["A"].SetTranslation(ctx, [0.0, delta, 0.0])
    total = np.zeros(3)
    for bush in dp.bushings["A"]:
        F = bush.CalcBushingSpatialForceOnFrameC(ctx)          # frame C of the bushing is on A, expressed in W
        total += F.translational()
    np.testing.assert_allclose(total, [0.0, -2 * k[1] * delta, 0.0], rtol=1e-9, atol=1e-18)

    from pydrake.math import RollPitchYaw

    ctx = plant.CreateDefaultContext()
    alpha = 1e-7
    dp.joints["A"].SetOrientation(ctx, RollPitchYaw(alpha, 0.0, 0.0).ToRotationMatrix())
    pts = np.asarray(cfg.detector.suspension_A.attachment_points_m)
    kt = cfg.detector.suspension_A.torsion_stiffness_Nm_per_rad[0]
    moment = 0.0
    for bush, r in zip(dp.bushings["A"], pts):
        F = bush.CalcBushingSpatialForceOnFrameC(ctx)          # applied at the attachment point on A
        moment += F.rotational()[0] + np.cross(r, F.translational())[0]
    d2 = pts[0, 1] ** 2 + pts[0, 2] ** 2                       # squared distance of the pivot line from Ao
    assert moment == pytest.approx(-(kt + 2 * k[1] * d2) * alpha, rel=1e-6)


def test_bushings_match_the_small_motion_stiffness_of_the_springs(dp, cfg):
    """A generic small motion (δp, δθ) of each proof mass relative to C (C at the identity in W): the wrench of
    its two bushings, summed about Po, is −K (δp, δθ) with K the suspension's 6×6 stiffness built by hand from
    the spring law (each spring's k at its attachment point, which moves by δp + δθ × r, plus kθ per proof mass),
    :func:`eptest_drake.model.suspension.suspension_stiffness`, to first order in the motion (RPY ≈ rotation vector)."""
    plant = dp.plant
    d_p = np.array([2e-8, -1e-8, 3e-8])
    d_th = np.array([1e-8, -2e-8, 1.5e-8])
    for name in ("A", "B"):
        K = suspension_stiffness(getattr(cfg.detector, f"suspension_{name}"))
        ctx = plant.CreateDefaultContext()
        dp.joints[name].SetPose(ctx, RigidTransform(RollPitchYaw(*d_th), d_p))
        R_WP = plant.EvalBodyPoseInWorld(ctx, dp.bodies[name]).rotation()
        f, tau = np.zeros(3), np.zeros(3)
        for bush in dp.bushings[name]:
            F = bush.CalcBushingSpatialForceOnFrameC(ctx)          # on the frame on P, at the attachment point
            p_PoQ_W = R_WP.multiply(bush.frameC().GetFixedPoseInBodyFrame().translation())
            f += F.translational()
            tau += F.rotational() + np.cross(p_PoQ_W, F.translational())
        ref = -K @ np.concatenate([d_p, d_th])
        np.testing.assert_allclose(np.concatenate([f, tau]), ref, rtol=0, atol=1e-6 * np.abs(ref).max())


def test_relative_coordinates_are_the_state(dp):
    """A's pose relative to C is read straight from the state, whatever C's pose in W."""
    from pydrake.math import RigidTransform, RollPitchYaw

    plant = dp.plant
    ctx = plant.CreateDefaultContext()
    dp.joints["C"].SetPose(ctx, RigidTransform(RollPitchYaw(0.3, -0.2, 1.1), [5.0, -2.0, 7.0]))
    p_CA = np.array([1e-9, -3e-9, 2e-9])
    dp.joints["A"].SetPose(ctx, RigidTransform(RollPitchYaw(1e-6, 0, -2e-6), p_CA))
    X_CA = plant.CalcRelativeTransform(ctx, dp.bodies["C"].body_frame(), dp.bodies["A"].body_frame())
    np.testing.assert_allclose(X_CA.translation(), p_CA, atol=1e-14)   # round-off of |p_WCo| ~ 10 m
    q = plant.GetPositions(ctx)
    qs = dp.joints["A"].position_start()
    np.testing.assert_allclose(q[qs + 3:qs + 6], p_CA, atol=0)


def test_release_state(dp, cfg):
    """Spin 2π·0.3 rad/s about Cx plus ω_y = 1e-2 rad/s; package CM at Wo and at rest; A, B at rest in C."""
    plant = dp.plant
    x = release_state(dp, cfg.release)
    ctx = plant.CreateDefaultContext()
    plant.SetPositionsAndVelocities(ctx, x)
    V = plant.EvalBodySpatialVelocityInWorld(ctx, dp.bodies["C"])
    np.testing.assert_allclose(V.rotational(), [2 * np.pi * 0.3, 1e-2, 0.0], rtol=1e-15)
    for p in "AB":
        np.testing.assert_allclose(plant.EvalBodySpatialVelocityInWorld(ctx, dp.bodies[p]).rotational(),
                                   V.rotational(), rtol=1e-15)
    np.testing.assert_allclose(plant.CalcCenterOfMassPositionInWorld(ctx), 0.0, atol=1e-20)
    np.testing.assert_allclose(plant.CalcCenterOfMassTranslationalVelocityInWorld(ctx), 0.0, atol=1e-20)


def test_package_inertia_parallel_axis(dp, cfg):
    """Package inertia about the common CM, by hand with the parallel-axis theorem."""
    d = cfg.detector
    ms = {n: getattr(d, n).mass_kg for n in "ABC"}
    cms = {n: np.asarray(getattr(d, n).p_BoBcm_B_m, float) for n in "ABC"}
    M = sum(ms.values())
    c = sum(ms[n] * cms[n] for n in "ABC") / M
    I = np.zeros((3, 3))
    for n in "ABC":
        r = cms[n] - c
        I += np.diag(getattr(d, n).inertia_kg_m2) + ms[n] * (r @ r * np.eye(3) - np.outer(r, r))
    pi = package_inertia(dp)
    assert pi.mass_kg == pytest.approx(M, rel=1e-15)
    np.testing.assert_allclose(pi.p_CoScm_C_m, c, atol=1e-20)
    np.testing.assert_allclose(pi.I_SScm_C, I, atol=1e-14)
    assert pi.I_spin == pytest.approx(0.95 + 0.17 + 0.17, rel=1e-9)
    assert pi.I_t == pytest.approx(1.46 + 0.17 + 0.17, rel=1e-9)


def test_autodiff_conversion(dp, cfg):
    from pydrake.autodiffutils import ExtractGradient, InitializeAutoDiff

    ad = dp.plant.ToAutoDiffXd()
    ctx = ad.CreateDefaultContext()
    x = release_state(dp, cfg.release)
    ctx.SetContinuousState(InitializeAutoDiff(x))
    g = ExtractGradient(ad.EvalTimeDerivatives(ctx).CopyToVector())
    assert g.shape == (x.size, x.size) and np.all(np.isfinite(g))


def test_steady_spin_phase_places_C(dp):
    from pydrake.math import RotationMatrix

    x = steady_spin_state(dp, 1.0, spin_phase_rad=0.4)
    ctx = dp.plant.CreateDefaultContext()
    dp.plant.SetPositionsAndVelocities(ctx, x)
    R = dp.plant.EvalBodyPoseInWorld(ctx, dp.bodies["C"]).rotation()
    np.testing.assert_allclose(R.matrix(), RotationMatrix.MakeXRotation(0.4).matrix(), atol=1e-15)


def test_steady_spin_state_kinematics_with_phase_and_rate_error(dp):
    """Against Drake's own kinematics: every body turns with w_WC_W = Rx(φ) (ω x̂ + e_C), the package CM is at
    Wo and at rest (CalcCenterOfMass*InWorld), and without a rate error C's angular acceleration vanishes (a
    steady spin; only the springs' centrifugal deflection, O(ω² δ) per proof mass, is not balanced)."""
    plant = dp.plant
    ws, phi = 2 * np.pi * 0.3, 0.7
    R_WC = RotationMatrix.MakeXRotation(phi).matrix()
    for err in ((0.0, 0.0, 0.0), (1e-3, -2e-3, 5e-4)):
        x = steady_spin_state(dp, ws, rate_error_rad_s=err, spin_phase_rad=phi)
        ctx = plant.CreateDefaultContext()
        plant.SetPositionsAndVelocities(ctx, x)
        w_W = R_WC @ (np.array([ws, 0.0, 0.0]) + np.asarray(err))
        for n in "CAB":
            np.testing.assert_allclose(plant.EvalBodySpatialVelocityInWorld(ctx, dp.bodies[n]).rotational(), w_W,
                                       rtol=0, atol=1e-15 * ws)
        assert np.abs(plant.CalcCenterOfMassPositionInWorld(ctx)).max() < 1e-20
        assert np.abs(plant.CalcCenterOfMassTranslationalVelocityInWorld(ctx)).max() < 1e-20
    x = steady_spin_state(dp, ws, spin_phase_rad=phi)
    ctx = plant.CreateDefaultContext()
    plant.SetPositionsAndVelocities(ctx, x)
    wdot_C = plant.EvalTimeDerivatives(ctx).CopyToVector()[plant.num_positions():][:3]
    assert np.abs(wdot_C).max() < 1e-20 * ws ** 2


def test_copies_and_rigid_and_lone_pair(cfg):
    dp3 = build_detector_plant(cfg.detector, copies=3)
    assert dp3.plant.num_bodies() == 1 + 9 and dp3.plant.num_velocities() == 54
    rig = build_detector_plant(cfg.detector, rigid=True)
    assert rig.plant.num_velocities() == 6
    lone = build_detector_plant(cfg.detector, proof_masses=("A",))
    assert lone.plant.num_velocities() == 12 and "B" not in lone.bodies


# ---------------------------------------------------------------------------------------------- bad input
BAD = [
    ("detector:\n  A:\n    mass_kg: 0", "detector.A.mass_kg"),
    ("detector:\n  C:\n    mass_kg: -30", "detector.C.mass_kg"),
    ("detector:\n  B:\n    inertia_kg_m2: [0.1, 0.1, 0.5]", "detector.B.inertia_kg_m2"),
    ("detector:\n  suspension_A:\n    spring_stiffness_N_per_m: [45000, -1, 35000]",
     "detector.suspension_A.spring_stiffness_N_per_m"),
    ("detector:\n  suspension_B:\n    torsion_stiffness_Nm_per_rad: [-61.68, 1000, 1000]",
     "detector.suspension_B.torsion_stiffness_Nm_per_rad"),
    ("detector:\n  suspension_A:\n    spring_stiffness_N_per_m: [0, 0, 0]",
     "detector.suspension_A.spring_stiffness_N_per_m"),
    ("detector:\n  suspension_B:\n    spring_stiffness_N_per_m: [0, 0, 0]\n"
     "    torsion_stiffness_Nm_per_rad: [0, 0, 0]", "detector.suspension_B.spring_stiffness_N_per_m"),
    ("detector:\n  suspension_A:\n    torsion_stiffness_Nm_per_rad: [0, 1000, 1000]",
     "detector.suspension_A.torsion_stiffness_Nm_per_rad"),
    ("detector:\n  suspension_A:\n    attachment_points_m: [[0.01, 0, 0.06], [0.01, 0, 0.06]]",
     "detector.suspension_A.attachment_points_m"),
]


@pytest.mark.parametrize("text,field", BAD)
def test_bad_input_one_line_error_naming_field(text, field):
    with pytest.raises(ConfigError) as e:
        load_config(text=text)
    msg = str(e.value)
    assert msg.startswith(field) and "\n" not in msg


def test_builder_validates_too(cfg):
    d = copy.deepcopy(cfg.detector)
    d.A.mass_kg = -1.0
    with pytest.raises(ConfigError, match=r"^detector\.A\.mass_kg"):
        build_detector_plant(d)


def test_cli_bad_input_is_one_line(tmp_path, capsys):
    from eptest_drake.app.cli import main

    bad = tmp_path / "bad.yaml"
    bad.write_text("detector:\n  suspension_B:\n    spring_stiffness_N_per_m: [0, 0, 0]\n")
    assert main(["--config", str(bad), "--out", str(tmp_path / "o"), "modes"]) == 2
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0 and "detector.suspension_B.spring_stiffness_N_per_m" in err
