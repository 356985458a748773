"""EpViolation and EarthGravityGradient against closed forms and brute-force sums."""

import numpy as np
import pytest

from eptest_drake.config import default_config
from eptest_drake.model.constants import EARTH_GM, EARTH_RADIUS
from eptest_drake.systems.diagram import build_fall_diagram
from eptest_drake.systems.earth_gradient import EarthGravityGradient, second_moments_about_origin, tidal_tensor
from eptest_drake.systems.ep_violation import EpViolation, EpViolation_, local_gravity


def _rot(seed):
    from scipy.spatial.transform import Rotation

    return Rotation.random(random_state=seed).as_matrix()


def test_local_gravity_closed_form():
    assert local_gravity(0.0) == pytest.approx(EARTH_GM / EARTH_RADIUS ** 2, rel=1e-15)
    g40 = local_gravity(40e3)
    assert g40 == pytest.approx(9.80 * (EARTH_RADIUS / (EARTH_RADIUS + 40e3)) ** 2, rel=3e-3)
    assert g40 < local_gravity(0.0)


def test_ep_force_value_point_and_parameter():
    from pydrake.autodiffutils import AutoDiffXd

    ep = EpViolation(3, 1.5, [1e-6, 0.0, 2e-6], 1e-13, 9.7)
    ctx = ep.CreateDefaultContext()
    (F,) = ep.get_spatial_forces_output_port().Eval(ctx)
    assert int(F.body_index) == 3
    assert np.allclose(F.p_BoBq_B, [1e-6, 0.0, 2e-6], rtol=0, atol=0)       # at the CM: no torque about it
    assert np.all(F.F_Bq_W.rotational() == 0)
    assert np.allclose(F.F_Bq_W.translational(), [0, 0, -1e-13 * 1.5 * 9.7], rtol=1e-15, atol=0)
    ep.set_eta(ctx, 2e-12)                       # η lives in the context: linear in it
    (F2,) = ep.get_spatial_forces_output_port().Eval(ctx)
    assert F2.F_Bq_W.translational()[2] == pytest.approx(20 * F.F_Bq_W.translational()[2], rel=1e-14)
    ad = ep.ToAutoDiffXd()
    assert isinstance(ad, EpViolation_[AutoDiffXd])
    (Fa,) = ad.get_spatial_forces_output_port().Eval(ad.CreateDefaultContext())
    assert Fa.F_Bq_W.translational()[2].value() == pytest.approx(F.F_Bq_W.translational()[2], rel=1e-15)


def test_ep_force_accelerates_the_package_cm_by_eta_g_m_over_M():
    """In the free-fall Diagram with only the EP source (capsule gravity and Earth's gradient off), every other
    force is internal (springs), so by the momentum theorem the package CM accelerates by F/M = −η g m_A/M ẑ
    (Drake's CalcCenterOfMassTranslationalAccelerationInWorld: the plant's forward dynamics with the Diagram's
    applied forces), g the local gravity GM_E/(R_E + h)² at the configured altitude."""
    cfg = default_config()
    fd = build_fall_diagram(cfg, include_capsule_gravity=False, include_earth_gradient=False)
    assert fd.g_local == pytest.approx(EARTH_GM / (EARTH_RADIUS + cfg.simulation.altitude_m) ** 2, rel=1e-15)
    M = sum(getattr(cfg.detector, n).mass_kg for n in "ABC")
    for eta in (0.0, 1e-10, -3e-9):
        ctx = fd.release_context(springs="relaxed", eta=eta)
        pc = fd.plant.GetMyContextFromRoot(ctx)
        a_cm = fd.plant.CalcCenterOfMassTranslationalAccelerationInWorld(pc)     # plant's forward dynamics
        ref = np.array([0.0, 0.0, -eta * fd.g_local * cfg.detector.A.mass_kg / M])
        assert np.abs(a_cm - ref).max() <= 1e-9 * abs(ref[2]) + 1e-22, eta


def test_ep_force_is_computed_once_per_parameter_change():
    """Its only prerequisite is η: time does not make the force stale, a new η does."""
    ep = EpViolation(1, 2.0, [0.0, 0.0, 0.0], 1e-13, 9.7)
    ctx = ep.CreateDefaultContext()
    port = ep.get_spatial_forces_output_port()
    port.Eval(ctx)
    ctx.SetTime(3.0)
    assert not port.cache_entry().is_out_of_date(ctx)
    ep.set_eta(ctx, 1e-12)
    assert port.cache_entry().is_out_of_date(ctx)


def test_tidal_tensor_properties():
    G = tidal_tensor(40e3)
    r = EARTH_RADIUS + 40e3
    assert np.trace(G) == pytest.approx(0.0, abs=1e-22)                      # vacuum: harmonic potential
    assert np.allclose(np.sort(np.linalg.eigvalsh(G)), np.array([-1, -1, 2]) * EARTH_GM / r ** 3, rtol=1e-14)
    assert G[2, 2] > 0                                                        # stretched along the vertical
    # the linear tidal field is the difference of exact point-mass fields at ±1 m, to (x/r)
    x = np.array([0.3, -0.4, 1.0])
    c = np.array([0.0, 0.0, -r])
    exact = -EARTH_GM * ((x - c) / np.linalg.norm(x - c) ** 3 - (-c) / np.linalg.norm(c) ** 3)
    assert np.allclose(G @ x, exact, rtol=1e-6)


def _cloud(seed, n=40):
    rng = np.random.default_rng(seed)
    return rng.normal(scale=0.05, size=(n, 3)), rng.uniform(0.1, 1.0, n)


def test_earth_gradient_wrench_against_point_cloud():
    """Force and torque on a rigid point cloud = Σ m_i Γ x_i and Σ ρ_i × m_i Γ x_i (the model is exact for the
    linear field), for random poses; float fast path and generic path agree."""
    from pydrake.common.value import AbstractValue
    from pydrake.math import RigidTransform, RotationMatrix

    G = tidal_tensor(40e3)
    bodies, clouds = [], []
    for k in range(3):
        P, m = _cloud(k)
        M = m.sum()
        c = (m[:, None] * P).sum(0) / M
        S = np.einsum("i,ij,ik->jk", m, P, P)
        I_cm = np.trace(S - M * np.outer(c, c)) * np.eye(3) - (S - M * np.outer(c, c))
        assert np.allclose(second_moments_about_origin(M, c, I_cm), S, rtol=1e-12)
        bodies.append((k + 1, M, c, S))
        clouds.append((P, m))
    sys_ = EarthGravityGradient(G, bodies)
    ctx = sys_.CreateDefaultContext()
    poses = [RigidTransform()] + [RigidTransform(RotationMatrix(_rot(10 + k)), [0.01 * k, -0.02, 0.03])
                                  for k in range(3)]
    sys_.get_body_poses_input_port().FixValue(ctx, AbstractValue.Make(poses))
    out = sys_.get_spatial_forces_output_port().Eval(ctx)
    for k, F in enumerate(out):
        P, m = clouds[k]
        X = poses[k + 1]
        R, p = X.rotation().matrix(), X.translation()
        rho = P @ R.T
        f_i = m[:, None] * ((p + rho) @ G.T)
        f, tau = f_i.sum(0), np.cross(rho, f_i).sum(0)
        assert np.allclose(F.F_Bq_W.translational(), f, rtol=1e-12, atol=1e-14 * np.abs(f).max())
        assert np.allclose(F.F_Bq_W.rotational(), tau, rtol=1e-10, atol=1e-12 * np.abs(tau).max())
        t2, f2 = sys_.wrench_W(R, p, k)                    # the generic (AutoDiff-capable) path
        assert np.allclose(f2, f, rtol=1e-12) and np.allclose(t2, tau, rtol=1e-10, atol=1e-12 * np.abs(tau).max())


def test_earth_gradient_depends_on_the_body_poses_only():
    from pydrake.common.value import AbstractValue
    from pydrake.math import RigidTransform

    sys_ = EarthGravityGradient(tidal_tensor(40e3), [(1, 1.0, np.zeros(3), np.eye(3) * 1e-3)])
    ctx = sys_.CreateDefaultContext()
    u = sys_.get_body_poses_input_port()
    u.FixValue(ctx, AbstractValue.Make([RigidTransform(), RigidTransform([0.0, 0.0, 0.1])]))
    port = sys_.get_spatial_forces_output_port()
    port.Eval(ctx)
    ctx.SetTime(2.0)
    assert not port.cache_entry().is_out_of_date(ctx)
    u.FixValue(ctx, AbstractValue.Make([RigidTransform(), RigidTransform([0.0, 0.0, 0.2])]))
    assert port.cache_entry().is_out_of_date(ctx)
