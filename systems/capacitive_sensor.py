"""The capacitive pickups of the differential accelerometer as a Drake LeafSystem (paper "Introduction": "The
displacement of each sensing mass along the sensitive axis is detected by capacitive pickups which are parts of
a measurement bridge"; "Equations of motion": "A rotation of the proof mass causes a variation of the distance
between the sensing mass and the external case that changes the output capacitance").

Geometry (documented choice; the paper gives none).  Each proof mass P carries a sensed surface point E at
``lever_arm`` from its pivot line (the line through its two spring attachment points, parallel to x), on the
side of P's centre (:func:`~eptest_drake.model.sensor.electrode_point`).  Two electrodes fixed to C face E across gaps ``g0 ∓ y_P`` along
the sensitive axis Cy, where the *gap change* is the displacement of E relative to C along Cy:

    y_P = ĉ_y · (p_CoPo_C + (R_CP − I) p_PoE_P)          [m]   (rest pose: R_CP = I, Po = Co)

computed straight from P's joint coordinates (the state of the A–C and B–C floating joints), with R_CP − I
formed without cancellation, so y_P keeps full relative precision even at 1e-18 m.  The capacitances
(parallel plates, area A) and the bridge:

    C_P± = ε0 A / (g0 ∓ y_P),        b_P = (C_P+ − C_P−)/(C_P+ + C_P−) = y_P / g0   (an exact identity).

The bridge output is evaluated in the cancellation-free form y_P/g0 (+ readout noise); the identity is tested
against the capacitances.  The equivalent differential acceleration uses the accelerometer's transfer function
below resonance, a_diff = ω0² (y_A − y_B)_measured, with ω0² the inverse static compliance of the electrode
reading to an acceleration of the proof mass along Cy (:func:`~eptest_drake.model.sensor.static_compliance`; frequency-dependent
corrections are applied by the estimator, :mod:`eptest_drake.analysis.simulate`).

Readout noise (optional, fixed seed): a displacement noise n_P(t) added to each reading with one-sided PSD
``S(f) = w² (1 + f_c / f)`` (white level w [m/√Hz], 1/f corner f_c [Hz]), generated once on the output sample
grid and held piecewise constant (:func:`readout_noise`), so the outputs stay a pure function of (t, x).

Source: textbook parallel-plate capacitor and rigid-body small-motion kinematics; the paper's "Introduction"
and "Equations of motion" for the pickups' role, "Numerical cases" for the conversion of the differential
displacement into acceleration through the accelerometer's transfer function.  Each function and output below
names its test.
"""

from __future__ import annotations

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.math import cos, sin
from pydrake.systems.framework import LeafSystem_, ValueProducer

from eptest_drake.model.constants import EPSILON_0

from .leaf_helpers import template_system

__all__ = ["CapacitiveSensor_", "CapacitiveSensor",
           "readout_noise", "rotation_minus_identity", "SENSOR_OUTPUTS"]

#: Output port names and sizes.
SENSOR_OUTPUTS = {"gap_changes": 3, "capacitances": 4, "bridge": 2, "measured_displacement": 3,
                  "differential_acceleration": 1}


# ============================================================================================ geometry
def readout_noise(n_samples: int, sample_rate_hz: float, white_m_per_rthz: float, corner_hz: float,
                  seed: int, channels: int = 2) -> np.ndarray:
    """Readout noise samples (n_samples, channels) [m] with one-sided PSD w² (1 + f_c/f), reproducible from
    ``seed`` (each channel its own stream).  White: per-sample σ = w √(fs/2); the 1/f part is shaped in the
    frequency domain (the DC bin gets the lowest nonzero bin's gain).  All zeros when w = 0.

    ``sample_rate_hz`` fs [Hz]; ``white_m_per_rthz`` w [m/√Hz]; ``corner_hz`` f_c [Hz] (0: white only).

    Source: textbook sampled white noise (variance = one-sided PSD × fs/2, the Nyquist band) and spectral shaping
    by the amplitude gain √(1 + f_c/f).
    Tested in: tests/test_systems_sensor.py::test_readout_noise_level_seed_and_flicker (Welch PSD: the white
    level and the 1/f ratio between two bands)
    """
    n = int(n_samples)
    out = np.zeros((n, channels))
    if white_m_per_rthz <= 0 or n == 0:
        return out
    fs = float(sample_rate_hz)
    sigma = float(white_m_per_rthz) * np.sqrt(fs / 2.0)
    for ch in range(channels):
        rng = np.random.default_rng([int(seed), ch])
        x = rng.standard_normal(n) * sigma
        if corner_hz > 0:
            X = np.fft.rfft(x)
            f = np.fft.rfftfreq(n, 1.0 / fs)
            f[0] = f[1] if n > 1 else 1.0
            X *= np.sqrt(1.0 + corner_hz / f)
            x = np.fft.irfft(X, n)
        out[:, ch] = x
    return out


# ============================================================================================ rotations
def _sin(a):
    if isinstance(a, float):
        return np.sin(a)
    return sin(a)


def _cos(a):
    if isinstance(a, float):
        return np.cos(a)
    return cos(a)


def rotation_minus_identity(kind: str, q) -> np.ndarray:
    """R − I (3, 3) of a floating joint's orientation coordinates without cancellation for small rotations.

    ``kind``: ``"rpy"`` (q = roll, pitch, yaw [rad]; R = Rz(y) Ry(p) Rx(r), Drake's RollPitchYaw) or
    ``"quaternion"`` (q = w, x, y, z, unit).  Diagonal terms use cos a − 1 = −2 sin²(a/2); for the quaternion
    R − I = 2 ([v]×² + w [v]×), v = (x, y, z).  Entries may be float or AutoDiffXd.

    Source: textbook closed forms of the roll-pitch-yaw and unit-quaternion rotation matrices.
    Tested in: tests/test_systems_sensor.py::test_rotation_minus_identity_precise_and_right (against Drake's
    RollPitchYaw and Quaternion, and full relative precision at 1e-17 rad)
    """
    if kind == "quaternion":
        w, x, y, z = q
        return 2.0 * np.array([[-(y * y + z * z), x * y - w * z, x * z + w * y],
                               [x * y + w * z, -(x * x + z * z), y * z - w * x],
                               [x * z - w * y, y * z + w * x, -(x * x + y * y)]])
    r, p, yw = q
    sr, cr, sp, cp, sy, cy = _sin(r), _cos(r), _sin(p), _cos(p), _sin(yw), _cos(yw)
    hr, hp, hy = _sin(0.5 * r), _sin(0.5 * p), _sin(0.5 * yw)
    mr, mp, my = -2.0 * hr * hr, -2.0 * hp * hp, -2.0 * hy * hy              # cos − 1
    return np.array([
        [my + mp + my * mp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
        [sy * cp, sy * sp * sr + my + mr + my * mr, sy * sp * cr - cy * sr],
        [-sp, cp * sr, mp + mr + mp * mr]])


# ============================================================================================ system
@template_system("CapacitiveSensor_")
def CapacitiveSensor_(T):
    """Capacitive pickups on A and B (TemplateSystem: float, AutoDiffXd).

    .. pydrake_system::

        name: CapacitiveSensor
        input_ports:
        - plant_state
        output_ports:
        - gap_changes
        - capacitances
        - bridge
        - measured_displacement
        - differential_acceleration

    Construction: ``CapacitiveSensor(blocks, electrodes_P, gap_m, area_m2, omega0_sq, noise=None,
    noise_rate_hz=1.0, axis_C=(0, 1, 0))``: ``blocks`` two ``(kind, q_index)`` pairs (A, B) — the joint's
    orientation kind (``"rpy"``/``"quaternion"``) and the offset of its coordinates in the plant state (the
    orientation coordinates, then p_CoPo_C); ``electrodes_P`` two p_PoE_P (3,) [m]; ``omega0_sq`` [1/s²];
    ``noise``: (n, 2) readout-noise samples [m] on a grid of ``noise_rate_hz`` (held constant per sample).

    Input port ``plant_state``: the plant's state x = [q; v].  Output ports (all in C, SI); the first two depend
    on ``plant_state`` only, the three with readout noise on ``plant_state`` and time:

    - ``gap_changes`` (3): y_A, y_B, y_A − y_B [m] (physical, noise-free);
    - ``capacitances`` (4): C_A+, C_A−, C_B+, C_B− [F];
    - ``bridge`` (2): b_A, b_B = (C+ − C−)/(C+ + C−) with readout noise [1];
    - ``measured_displacement`` (3): g0 b_A, g0 b_B and their difference [m];
    - ``differential_acceleration`` (1): ω0² (measured y_A − y_B) [m/s²].

    Formulas (P = A, B; C_P+ the electrode on the +Cy side, whose gap shrinks as y_P grows):

        y_P = ĉ_y · (p_CoPo_C + (R_CP − I) p_PoE_P),    C_P± = ε0 A / (g0 ∓ y_P),
        b_P = (C_P+ − C_P−)/(C_P+ + C_P−) = y_P/g0 (+ n_P/g0),    a_diff = ω0² g0 (b_A − b_B).

    Source: textbook parallel-plate capacitor and rigid-body kinematics (the electrode point moves by
    δp + (R − I) p_PoE); the bridge identity is exact algebra; ω0² from "Numerical cases" (the accelerometer's
    transfer function), see :func:`~eptest_drake.model.sensor.static_compliance`.
    Tested in: tests/test_systems_sensor.py::test_gap_changes_from_joint_state,
    tests/test_systems_sensor.py::test_capacitances_bridge_and_acceleration,
    tests/test_systems_sensor.py::test_noise_enters_the_readout_only
    """

    class Impl(LeafSystem_[T]):
        def _construct(self, blocks, electrodes_P, gap_m, area_m2, omega0_sq, noise=None, noise_rate_hz=1.0,
                       axis_C=(0.0, 1.0, 0.0), num_states=None, converter=None):
            LeafSystem_[T].__init__(self, converter)
            self._blocks = [(str(k), int(i)) for k, i in blocks]
            self._E = [np.asarray(e, float).reshape(3) for e in electrodes_P]
            self._g0 = float(gap_m)
            self._area = float(area_m2)
            self._w0sq = float(omega0_sq)
            self._noise = None if noise is None else np.asarray(noise, float).reshape(-1, 2)
            self._rate = float(noise_rate_hz)
            a = np.asarray(axis_C, float).reshape(3)
            self._axis = a / np.linalg.norm(a)
            self._nx = int(num_states)
            self._plant_state_port = self.DeclareVectorInputPort("plant_state", self._nx)
            x = {self.input_port_ticket(self._plant_state_port.get_index())}
            x_t = x | {self.time_ticket()}
            # (y_A, y_B) computed once per plant state and shared by every output (Drake's cache)
            self._gaps_cache = self.DeclareCacheEntry(
                "gaps", ValueProducer(allocate=lambda: AbstractValue.Make((0.0, 0.0)), calc=self._calc_gaps),
                prerequisites_of_calc=x)
            size = SENSOR_OUTPUTS
            self._gap_changes_port = self.DeclareVectorOutputPort(
                "gap_changes", size["gap_changes"], self.CalcGapChanges, prerequisites_of_calc=x)
            self._capacitances_port = self.DeclareVectorOutputPort(
                "capacitances", size["capacitances"], self.CalcCapacitances, prerequisites_of_calc=x)
            self._bridge_port = self.DeclareVectorOutputPort(
                "bridge", size["bridge"], self.CalcBridge, prerequisites_of_calc=x_t)
            self._measured_displacement_port = self.DeclareVectorOutputPort(
                "measured_displacement", size["measured_displacement"], self.CalcMeasuredDisplacement,
                prerequisites_of_calc=x_t)
            self._differential_acceleration_port = self.DeclareVectorOutputPort(
                "differential_acceleration", size["differential_acceleration"], self.CalcDifferentialAcceleration,
                prerequisites_of_calc=x_t)

        def _construct_copy(self, other, converter=None):
            Impl._construct(self, other._blocks, other._E, other._g0, other._area, other._w0sq, other._noise,
                            other._rate, other._axis, other._nx, converter=converter)

        # ---- ports
        def get_plant_state_input_port(self):
            return self._plant_state_port

        def get_gap_changes_output_port(self):
            return self._gap_changes_port

        def get_capacitances_output_port(self):
            return self._capacitances_port

        def get_bridge_output_port(self):
            return self._bridge_port

        def get_measured_displacement_output_port(self):
            return self._measured_displacement_port

        def get_differential_acceleration_output_port(self):
            return self._differential_acceleration_port

        # ---- properties and calculations
        @property
        def gap_m(self):
            return self._g0

        @property
        def omega0_sq(self):
            return self._w0sq

        def gaps(self, x):
            """(y_A, y_B) [m] from the plant state x (nx,): y_P = ĉ_y · (p_CoPo_C + (R_CP − I) p_PoE_P), read
            from P's joint block (orientation coordinates, then p_CoPo_C) with :func:`rotation_minus_identity`."""
            out = []
            for (kind, i0), E in zip(self._blocks, self._E):
                nrot = 4 if kind == "quaternion" else 3
                q = x[i0:i0 + nrot]
                p = x[i0 + nrot:i0 + nrot + 3]
                D = rotation_minus_identity(kind, q)
                out.append(self._axis @ (p + D @ E))
            return out

        def noise_at(self, t):
            """(n_A, n_B) [m]: the readout-noise sample nearest to t (round(t · rate), clamped), or zeros."""
            if self._noise is None or not len(self._noise):
                return 0.0, 0.0
            tv = t if isinstance(t, float) else t.value()
            k = min(max(int(np.rint(tv * self._rate)), 0), len(self._noise) - 1)  # nearest sample
            return self._noise[k, 0], self._noise[k, 1]

        def _calc_gaps(self, context, value):
            value.set_value(tuple(self.gaps(self._plant_state_port.Eval(context))))

        def _y(self, context):
            return self._gaps_cache.Eval(context)

        def _meas(self, context):
            yA, yB = self._y(context)
            nA, nB = self.noise_at(context.get_time())
            return yA + nA, yB + nB

        def CalcGapChanges(self, context, out):
            yA, yB = self._y(context)
            out.SetFromVector(np.array([yA, yB, yA - yB]))

        def CalcCapacitances(self, context, out):
            yA, yB = self._y(context)
            e = EPSILON_0 * self._area
            g = self._g0
            out.SetFromVector(np.array([e / (g - yA), e / (g + yA), e / (g - yB), e / (g + yB)]))

        def CalcBridge(self, context, out):
            mA, mB = self._meas(context)
            out.SetFromVector(np.array([mA / self._g0, mB / self._g0]))

        def CalcMeasuredDisplacement(self, context, out):
            mA, mB = self._meas(context)
            bA, bB = mA / self._g0, mB / self._g0
            out.SetFromVector(np.array([self._g0 * bA, self._g0 * bB, self._g0 * (bA - bB)]))

        def CalcDifferentialAcceleration(self, context, out):
            mA, mB = self._meas(context)
            out.SetFromVector(np.array([self._w0sq * (mA - mB)]))

    return Impl


CapacitiveSensor = CapacitiveSensor_[None]
