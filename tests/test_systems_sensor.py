"""CapacitiveSensor: gap changes from joint coordinates, capacitances and bridge, compliance, readout noise."""

import numpy as np
import pytest

from eptest_drake.config import default_config
from eptest_drake.model.constants import EPSILON_0
from eptest_drake.systems.capacitive_sensor import (
    CapacitiveSensor,
    readout_noise,
    rotation_minus_identity,
)
from eptest_drake.model.sensor import electrode_point, pivot_point, static_compliance
from eptest_drake.model.suspension import suspension_stiffness


def _rpy_R(r, p, y):
    from pydrake.math import RollPitchYaw

    return RollPitchYaw(r, p, y).ToRotationMatrix().matrix()


def test_rotation_minus_identity_precise_and_right():
    for q in ([0.3, -0.2, 0.5], [1e-12, -3e-13, 2e-12]):
        D = rotation_minus_identity("rpy", q)
        R = _rpy_R(*q)
        assert np.abs(D - (R - np.eye(3))).max() < 1e-15
    # tiny angles: D is exact to full relative precision (no cancellation against 1)
    a = 1e-17
    D = rotation_minus_identity("rpy", [a, 0.0, 0.0])
    assert D[2, 1] == pytest.approx(a, rel=1e-15) and D[1, 2] == pytest.approx(-a, rel=1e-15)
    from pydrake.common.eigen_geometry import Quaternion
    from pydrake.math import RotationMatrix

    qv = np.array([0.9, 0.1, -0.3, 0.2])
    qv /= np.linalg.norm(qv)
    R = RotationMatrix(Quaternion(qv)).matrix()
    assert np.abs(rotation_minus_identity("quaternion", qv) - (R - np.eye(3))).max() < 1e-15


def _sensor(kind="rpy", noise=None, w0sq=1.0e4):
    E = [np.array([0.0, 0.0, 0.02]), np.array([0.0, 0.0, 0.03])]
    nrot = 4 if kind == "quaternion" else 3
    blocks = [(kind, 0), (kind, nrot + 3)]
    return CapacitiveSensor(blocks, E, 1e-4, 4e-4, w0sq, noise, 100.0, num_states=2 * (nrot + 3)), E


def test_gap_changes_from_joint_state():
    s, E = _sensor()
    ctx = s.CreateDefaultContext()
    qA = np.array([2e-9, -1e-9, 3e-9, 1e-10, 5e-12, -2e-10])   # rpy, p_CoAo_C
    qB = np.array([-1e-9, 2e-9, 1e-9, 0.0, -3e-12, 1e-10])
    s.get_plant_state_input_port().FixValue(ctx, np.concatenate([qA, qB]))
    y = np.asarray(s.get_gap_changes_output_port().Eval(ctx))
    for k, (q, e) in enumerate(((qA, E[0]), (qB, E[1]))):
        R = _rpy_R(*q[:3])
        ref = (q[3:] + (R - np.eye(3)) @ e)[1]                  # displacement of E along Cy
        # closed form at first order: p_y + (θ × E)_y = p_y + θ_z E_x − θ_x E_z
        lin = q[4] + q[2] * e[0] - q[0] * e[2]
        assert y[k] == pytest.approx(lin, rel=1e-8)
        assert abs(y[k] - ref) < 1e-24
    assert y[2] == y[0] - y[1]


def test_capacitances_bridge_and_acceleration():
    s, _ = _sensor(w0sq=1.8e4)
    ctx = s.CreateDefaultContext()
    x = np.zeros(12)
    x[4] = 2e-6                                                   # A moved 2 µm along Cy
    x[10] = -1e-6
    s.get_plant_state_input_port().FixValue(ctx, x)
    C = np.asarray(s.get_capacitances_output_port().Eval(ctx))
    b = np.asarray(s.get_bridge_output_port().Eval(ctx))
    e = EPSILON_0 * 4e-4
    assert C == pytest.approx([e / (1e-4 - 2e-6), e / (1e-4 + 2e-6), e / (1e-4 + 1e-6), e / (1e-4 - 1e-6)], rel=1e-15)
    # the bridge output is the capacitance ratio; the identity (C+ − C−)/(C+ + C−) = y/g0
    assert b[0] == pytest.approx((C[0] - C[1]) / (C[0] + C[1]), rel=1e-12)
    assert b[1] == pytest.approx((C[2] - C[3]) / (C[2] + C[3]), rel=1e-12)
    m = np.asarray(s.get_measured_displacement_output_port().Eval(ctx))
    assert m == pytest.approx([2e-6, -1e-6, 3e-6], rel=1e-15)
    a = s.get_differential_acceleration_output_port().Eval(ctx)[0]
    assert a == pytest.approx(1.8e4 * 3e-6, rel=1e-15)


def test_readout_noise_level_seed_and_flicker():
    fs, n, w = 100.0, 2 ** 16, 1e-12
    x = readout_noise(n, fs, w, 0.0, seed=5)
    assert np.array_equal(x, readout_noise(n, fs, w, 0.0, seed=5))
    assert not np.array_equal(x, readout_noise(n, fs, w, 0.0, seed=6))
    from scipy.signal import welch

    f, P = welch(x[:, 0], fs=fs, nperseg=1024)                    # one-sided PSD [m²/Hz]
    assert np.sqrt(np.median(P[5:-5])) == pytest.approx(w, rel=0.05)
    y = readout_noise(n, fs, w, 1.0, seed=5)
    f, P = welch(y[:, 0], fs=fs, nperseg=4096)
    lo, hi = (f > 0.05) & (f < 0.15), (f > 20) & (f < 40)
    assert np.median(P[lo]) / np.median(P[hi]) == pytest.approx((1 + 1 / 0.1) / (1 + 1 / 30.0), rel=0.25)
    assert np.all(readout_noise(10, fs, 0.0, 1.0, 1) == 0)


def test_noise_enters_the_readout_only():
    noise = np.zeros((10, 2))
    noise[3] = [1e-12, -2e-12]
    s, _ = _sensor(noise=noise)
    ctx = s.CreateDefaultContext()
    s.get_plant_state_input_port().FixValue(ctx, np.zeros(12))
    ctx.SetTime(0.035)                                             # sample 3 at 100 Hz
    assert np.all(np.asarray(s.get_gap_changes_output_port().Eval(ctx)) == 0)
    assert np.allclose(s.get_measured_displacement_output_port().Eval(ctx), [1e-12, -2e-12, 3e-12], rtol=1e-15)


def test_outputs_depend_on_the_state_and_only_the_noisy_ones_on_time():
    """Narrowed prerequisites: after a change of time alone the noise-free outputs are still up to date and the
    noisy ones are not; after a change of the state input every output is out of date."""
    noise = np.zeros((10, 2))
    s, _ = _sensor(noise=noise)
    ctx = s.CreateDefaultContext()
    u = s.get_plant_state_input_port()
    u.FixValue(ctx, np.zeros(12))
    ports = {"gap_changes": False, "capacitances": False, "bridge": True, "measured_displacement": True,
             "differential_acceleration": True}
    for name in ports:
        getattr(s, f"get_{name}_output_port")().Eval(ctx)
    ctx.SetTime(0.5)
    for name, on_time in ports.items():
        assert getattr(s, f"get_{name}_output_port")().cache_entry().is_out_of_date(ctx) == on_time, name
    for name in ports:
        getattr(s, f"get_{name}_output_port")().Eval(ctx)
    u.FixValue(ctx, np.full(12, 1e-9))
    for name in ports:
        assert getattr(s, f"get_{name}_output_port")().cache_entry().is_out_of_date(ctx), name


def test_static_compliance_closed_form():
    """Pivot line at height d above the CM (springs on it): a y force at the CM translates the pivot by
    F/(2 k_y) and turns the mass by F d/κ_x; the electrode at lever arm l from the pivot towards the centre reads
    y = F (1/(2 k_y) + l d / κ_x)."""
    cfg = default_config()
    s = cfg.detector.suspension_A
    d = s.attachment_points_m[0][2]
    l = cfg.sensor.lever_arm_m
    E = electrode_point(s.attachment_points_m, l)
    assert np.allclose(E, [0.0, 0.0, d - l])
    ky = s.spring_stiffness_N_per_m[1]
    kx = s.torsion_stiffness_Nm_per_rad[0]
    c = static_compliance(s, 1.0, [0.0, 0.0, 0.0], E)
    assert c == pytest.approx(1 / (2 * ky) + l * d / kx, rel=1e-12)
    K = suspension_stiffness(s)
    assert np.allclose(K, K.T) and np.all(np.linalg.eigvalsh(K) > 0)


def test_electrode_point_geometry():
    """The pivot is the midpoint of the two attachment points; E lies at the lever arm from it on the segment
    towards Po (|E − pivot| = l, E − pivot parallel to −pivot), or straight down (−z) when the pivot is Po."""
    rng = np.random.default_rng(3)
    for _ in range(5):
        pts = rng.normal(scale=0.05, size=(2, 3))
        piv = pivot_point(pts)
        assert np.allclose(piv, 0.5 * (pts[0] + pts[1]), rtol=0, atol=1e-17)
        assert np.linalg.norm(pts[0] - piv) == pytest.approx(np.linalg.norm(pts[1] - piv), rel=1e-12)
        l = 0.3 * np.linalg.norm(piv)
        E = electrode_point(pts, l)
        d = E - piv
        assert np.linalg.norm(d) == pytest.approx(l, rel=1e-12)
        assert np.linalg.norm(np.cross(d, piv)) < 1e-12 * l * np.linalg.norm(piv) and d @ piv < 0
        assert np.linalg.norm(E) == pytest.approx(np.linalg.norm(piv) - l, rel=1e-12)
    E = electrode_point([[0.05, 0.0, 0.0], [-0.05, 0.0, 0.0]], 0.02)
    assert np.array_equal(E, [0.0, 0.0, -0.02])
