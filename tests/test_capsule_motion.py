"""The capsule's motion relative to the freely falling detector and the detector's path through the capsule:
profiles against closed forms and independent integrations, the rotation and release velocity, bad input."""

import dataclasses

import numpy as np
import pytest
from ambiance import Atmosphere
from scipy.integrate import cumulative_trapezoid

from eptest_drake.capsule.motion import capsule_motion
from eptest_drake.config import ConfigError, default_config, load_config
from eptest_drake.model.constants import EARTH_GM, EARTH_RADIUS


def _cfg(duration=28.0, **motion):
    c = default_config()
    sim = dataclasses.replace(c.simulation, duration_s=duration,
                              capsule_motion=dataclasses.replace(c.simulation.capsule_motion, **motion))
    return dataclasses.replace(c, simulation=sim)


def test_constant_and_table_profiles_match_closed_forms():
    c = _cfg()
    c = dataclasses.replace(c, simulation=dataclasses.replace(c.simulation, capsule_accel_W_m_s2=[1e-3, 0.0, 4e-3]))
    m = capsule_motion(c)
    t = np.array([0.0, 3.0, 28.0])
    np.testing.assert_allclose(m.p_KB(t), [0.0, 0.1, -0.5] - 0.5 * np.outer(t ** 2, [1e-3, 0.0, 4e-3]), atol=1e-15)
    # table: piecewise-linear acceleration, integrated twice by the trapezoid rule on a fine grid (independent)
    T = [0.0, 5.0, 12.0, 30.0]
    A = [[0.0, 0.0, 0.0], [0.0, 1e-3, 2e-3], [1e-3, -1e-3, 4e-3], [0.0, 0.0, 1e-3]]
    m = capsule_motion(_cfg(profile="table", table_times_s=T, table_accel_W_m_s2=A))
    tt = np.linspace(0.0, 28.0, 280_001)
    a = np.column_stack([np.interp(tt, T, np.asarray(A)[:, i]) for i in range(3)])
    v = cumulative_trapezoid(a, tt, axis=0, initial=0.0)
    d = cumulative_trapezoid(v, tt, axis=0, initial=0.0)
    sel = np.arange(0, tt.size, 20_000)
    np.testing.assert_allclose(m.p_WK(tt[sel]) - m.p_WK(0.0), d[sel], rtol=0, atol=1e-10)
    np.testing.assert_allclose(m.v_WK(tt[sel]), v[sel], rtol=0, atol=1e-12)
    np.testing.assert_allclose(m.a_WK(tt[sel]), a[sel], rtol=0, atol=1e-15)
    assert not m.at_rest and m.drifts


def test_ballistic_profile_conserves_energy_with_the_drag_work():
    # an independent fixed-step RK4 of the same fall (ambiance's density, GM/(R+h)²): the relative drift and its
    # acceleration agree; and early on the drag is ρ(h0) (g t)²/(2β)
    beta, h0 = 6000.0, 40000.0
    m = capsule_motion(_cfg(profile="ballistic", ballistic_coefficient_kg_m2=beta))

    def f(y):
        h, v, d, u = y
        drag = -Atmosphere(h).density[0] * abs(v) * v / (2 * beta)
        return np.array([v, -EARTH_GM / (EARTH_RADIUS + h) ** 2 + drag, u, drag])

    y, dt = np.array([h0, 0.0, 0.0, 0.0]), 0.05
    out = {}
    for i in range(561):
        if i % 140 == 0:
            out[round(i * dt, 6)] = y.copy()
        k1 = f(y)
        k2 = f(y + 0.5 * dt * k1)
        k3 = f(y + 0.5 * dt * k2)
        k4 = f(y + dt * k3)
        y = y + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    for t, yy in out.items():
        assert m.p_WK(t)[0, 2] - m.p_WK(0.0)[0, 2] == pytest.approx(yy[2], rel=1e-7, abs=1e-12)
        assert m.v_WK(t)[0, 2] == pytest.approx(yy[3], rel=1e-7, abs=1e-12)
    g0 = EARTH_GM / (EARTH_RADIUS + h0) ** 2
    assert m.a_WK(1.0)[0, 2] == pytest.approx(Atmosphere(h0).density[0] * g0 ** 2 / (2 * beta), rel=2e-3, abs=0)
    assert np.all(np.diff(m.p_KB(np.linspace(0, 28, 50))[:, 2]) < 0)      # the detector sinks in the capsule


def test_rotation_and_release_velocity_give_the_path_in_K():
    w = np.array([0.0, 0.0, 0.01])
    p0 = np.array([0.0, 0.1, -0.5])
    # released with the velocity −ω × p0 relative to the turning capsule, the detector stays where the capsule's
    # centre is at rest in W: in K it turns backwards, p_KB = Rz(ωt)ᵀ p0
    m = capsule_motion(_cfg(angular_velocity_W_rad_s=list(w), release_velocity_K_m_s=list(-np.cross(w, p0))))
    np.testing.assert_allclose(m.p_WK(np.array([0.0, 28.0])), [-p0, -p0], atol=1e-16)
    t = np.array([0.0, 10.0, 28.0])
    want = np.array([[np.cos(-w[2] * s) * p0[0] - np.sin(-w[2] * s) * p0[1],
                      np.sin(-w[2] * s) * p0[0] + np.cos(-w[2] * s) * p0[1], p0[2]] for s in t])
    np.testing.assert_allclose(m.p_KB(t), want, atol=1e-15)
    # otherwise the release velocity is the detector's velocity seen in the turning capsule, d/dt p_KB at t = 0
    v = [0.002, -0.001, 0.003]
    m = capsule_motion(_cfg(release_velocity_K_m_s=v, angular_velocity_W_rad_s=list(w)))
    h = 1e-4
    dp = (m.p_KB(h) - m.p_KB(-h))[0] / (2 * h)
    np.testing.assert_allclose(dp, v, rtol=0, atol=1e-9)
    np.testing.assert_allclose(m.p_KB(0.0)[0], p0, atol=1e-16)


@pytest.mark.parametrize("text,field", [
    ("simulation: {capsule_motion: {profile: table, table_times_s: [0, 10, 5, 30], "
     "table_accel_W_m_s2: [[0,0,0],[0,0,0],[0,0,0],[0,0,0]]}}", "simulation.capsule_motion.table_times_s"),
    ("simulation: {capsule_motion: {profile: table, table_times_s: [0, 10], "
     "table_accel_W_m_s2: [[0,0,0],[0,0,0]]}}", "simulation.capsule_motion.table_times_s"),
    ("simulation: {capsule_motion: {profile: table, table_times_s: [0, 30], "
     "table_accel_W_m_s2: [[0,0,0]]}}", "simulation.capsule_motion.table_accel_W_m_s2"),
    ("simulation: {capsule_motion: {profile: drag}}", "simulation.capsule_motion.profile"),
    ("simulation: {capsule_motion: {profile: ballistic, ballistic_coefficient_kg_m2: 0}}",
     "simulation.capsule_motion.ballistic_coefficient_kg_m2"),
    ("simulation: {capsule_motion: {profile: ballistic}, capsule_accel_W_m_s2: [0, 0, 1e-3]}",
     "simulation.capsule_accel_W_m_s2"),
    ("simulation: {capsule_motion: {release_velocity_K_m_s: [0, 0.05, 0]}}", "simulation.capsule_motion ("),
    ("simulation: {capsule_motion: {profile: ballistic, ballistic_coefficient_kg_m2: 5000}}",
     "simulation.capsule_motion ("),
    ("simulation: {capsule_motion: {angular_velocity_W_rad_s: [0, 0, 3]}}",
     "simulation.capsule_motion.angular_velocity_W_rad_s"),
])
def test_bad_motion_names_the_field(text, field):
    with pytest.raises(ConfigError) as e:
        load_config(text=text)
    assert str(e.value).startswith(field) and "\n" not in str(e.value)


def test_a_path_inside_the_capsule_loads():
    cfg = load_config(text="simulation: {duration_s: 4.0, capsule_motion: {profile: ballistic, "
                           "ballistic_coefficient_kg_m2: 5000}}")
    m = capsule_motion(cfg)
    assert m.p_KB(4.0)[0, 2] < -0.5
