"""The capsule's motion relative to the freely falling detector, and the detector's path through the capsule.

Frames (SI): W falls freely with the detector (its package CM stays at Wo); K is the capsule (origin Ko at its
centre).  At release (t = 0) R_WK = I and the detector is at ``gravity.p_KB_K_m`` = p₀ in K, so p_WK(0) = −p₀.
The capsule moves in W with

    p_WK(t) = −p₀ + v_WK(0) t + d(t),   d(t) = ∫₀ᵗ∫₀ˢ a_WK(u) du ds,   R_WK(t) = exp([ω]× t),

where a_WK (the capsule's acceleration relative to free fall, i.e. its drag deceleration) is the configured
profile and ω the capsule's slow rotation.  The detector's release velocity relative to the capsule, v_rel
(``release_velocity_K_m_s``, d/dt p_KB_K at t = 0), sets v_WK(0) = −(v_rel + ω × p₀).  The detector's path in K
is p_KB_K(t) = R_WK(t)ᵀ (0 − p_WK(t)).

Profiles (``simulation.capsule_motion.profile``):

- ``constant``: a_WK = ``simulation.capsule_accel_W_m_s2``, d = a t²/2;
- ``table``: a_WK linear between the table's times, d piecewise cubic in closed form;
- ``ballistic``: the capsule (ballistic coefficient β = m/(C_D A)) falls vertically through the ICAO standard
  atmosphere from ``simulation.altitude_m``: ḣ = v, v̇ = −g(h) − ρ(h)|v|v/(2β), g(h) = GM/(R_E + h)²;
  relative to the detector (which falls with the same g) only the drag remains, a_WK = (0, 0, −ρ|v|v/(2β)).
  The difference of Earth's gravity between the capsule's and the detector's positions (≈ 3e-6 s⁻² per metre of
  separation) is left out: Earth's gradient acts on the detector through its own system.

Source: Newtonian point-mass kinematics (textbook); the drag law and ballistic coefficient are textbook
(e.g. Regan & Anandakrishnan, "Dynamics of Atmospheric Re-entry"); the density is the ICAO standard atmosphere
1993 as implemented by the ``ambiance`` package (``Atmosphere(h).density``).
Tested in: tests/test_capsule_motion.py::test_constant_and_table_profiles_match_closed_forms,
tests/test_capsule_motion.py::test_ballistic_profile_conserves_energy_with_the_drag_work,
tests/test_capsule_motion.py::test_rotation_and_release_velocity_give_the_path_in_K.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass, field

import numpy as np
from scipy.integrate import solve_ivp
from scipy.spatial.transform import Rotation

from eptest_drake.model.constants import EARTH_GM, EARTH_RADIUS
from eptest_drake.schema.sections import ConfigError

__all__ = ["CapsuleMotion", "capsule_motion", "standard_density", "ATMOSPHERE_RANGE_M", "path_times", "detector_path"]

#: Altitudes [m] the ICAO standard atmosphere of the ``ambiance`` package covers.
ATMOSPHERE_RANGE_M = (-5004.0, 81020.0)


@functools.cache
def _atmosphere():
    # Deferred: the standard atmosphere (the ``ambiance`` package) is needed by the ballistic profile only, not
    # by the paper's case; the core's import needs numpy and scipy alone.
    from ambiance import Atmosphere

    return Atmosphere


def standard_density(h_m) -> np.ndarray:
    """Air density [kg/m³] of the ICAO standard atmosphere at geometric altitude ``h_m`` [m] (scalar or array),
    from ``ambiance.Atmosphere(h).density``."""
    return np.asarray(_atmosphere()(np.asarray(h_m, dtype=float)).density, dtype=float)


def path_times(duration_s: float, rate_hz: float = 10.0) -> np.ndarray:
    """Sample times [s] of a path over the fall: 0 … ``duration_s`` at ``rate_hz`` (both ends included)."""
    n = max(2, int(math.ceil(duration_s * rate_hz)) + 1)
    return np.linspace(0.0, float(duration_s), n)


@dataclass
class CapsuleMotion:
    """The capsule's pose in W and the detector's path in K over a fall (module docstring for the formulas).

    ``profile``: the profile kind; ``duration_s``; ``p0_K`` (3,) the detector at release in K [m];
    ``v_rel0_K`` (3,) its release velocity relative to the capsule [m/s]; ``w_WK_W`` (3,) the capsule's angular
    velocity [rad/s]; ``knots_s``: times where the acceleration is not smooth (a table's times) [s].
    """
    profile: str
    duration_s: float
    p0_K: np.ndarray
    v_rel0_K: np.ndarray
    w_WK_W: np.ndarray
    knots_s: np.ndarray
    drifts: bool = False                                    # the profile's acceleration is not identically zero
    _drift: object = field(repr=False, default=None)        # t (n,) -> (d (n, 3), d' (n, 3), d'' (n, 3))

    @property
    def at_rest(self) -> bool:
        """No relative motion at all (the paper's case)."""
        return not (self.drifts or np.any(self.v_rel0_K) or np.any(self.w_WK_W))

    @property
    def rotates(self) -> bool:
        return bool(np.any(self.w_WK_W))

    @property
    def v_WK0_W(self) -> np.ndarray:
        """The capsule's velocity in W at release [m/s]: −(v_rel + ω × p₀)."""
        return -(self.v_rel0_K + np.cross(self.w_WK_W, self.p0_K))

    def R_WK(self, t) -> np.ndarray:
        """(n, 3, 3) capsule attitudes at times ``t`` (n,) [s] (scipy's rotation vector → matrix)."""
        t = np.atleast_1d(np.asarray(t, dtype=float))
        return Rotation.from_rotvec(t[:, None] * self.w_WK_W[None, :]).as_matrix().reshape(-1, 3, 3)

    def p_WK(self, t) -> np.ndarray:
        """(n, 3) capsule origin in W [m]."""
        t = np.atleast_1d(np.asarray(t, dtype=float))
        return -self.p0_K + self.v_WK0_W * t[:, None] + self._drift(t)[0]

    def v_WK(self, t) -> np.ndarray:
        """(n, 3) capsule velocity in W [m/s]."""
        t = np.atleast_1d(np.asarray(t, dtype=float))
        return self.v_WK0_W + self._drift(t)[1]

    def a_WK(self, t) -> np.ndarray:
        """(n, 3) capsule acceleration relative to free fall, in W [m/s²]."""
        return self._drift(np.atleast_1d(np.asarray(t, dtype=float)))[2]

    def p_KB(self, t) -> np.ndarray:
        """(n, 3) the detector (package CM, at Wo) in K [m]: R_WKᵀ (−p_WK)."""
        t = np.atleast_1d(np.asarray(t, dtype=float))
        return np.einsum("nji,nj->ni", self.R_WK(t), -self.p_WK(t))


def _constant(a):
    a = np.asarray(a, dtype=float).reshape(3)

    def drift(t):
        return 0.5 * a * t[:, None] ** 2, a * t[:, None], np.broadcast_to(a, (t.size, 3)).copy()
    return drift


def _table(times, accel):
    """Piecewise-linear acceleration through (times, accel), held at its last value after the table."""
    T = np.asarray(times, dtype=float)
    A = np.asarray(accel, dtype=float).reshape(-1, 3)
    S = np.diff(A, axis=0) / np.diff(T)[:, None]                       # slope per segment
    tau = np.diff(T)[:, None]
    U = np.zeros_like(A)                                                # velocity and displacement at the knots
    D = np.zeros_like(A)
    for k in range(T.size - 1):
        U[k + 1] = U[k] + A[k] * tau[k] + 0.5 * S[k] * tau[k] ** 2
        D[k + 1] = D[k] + U[k] * tau[k] + 0.5 * A[k] * tau[k] ** 2 + S[k] * tau[k] ** 3 / 6.0
    S = np.vstack([S, np.zeros((1, 3))])

    def drift(t):
        k = np.clip(np.searchsorted(T, t, side="right") - 1, 0, T.size - 1)
        s = (t - T[k])[:, None]
        return (D[k] + U[k] * s + 0.5 * A[k] * s ** 2 + S[k] * s ** 3 / 6.0,
                U[k] + A[k] * s + 0.5 * S[k] * s ** 2, A[k] + S[k] * s)
    return drift


def _ballistic(h0, v0, beta, duration):
    """The drag drift of a capsule falling vertically (module docstring), integrated with scipy's DOP853."""

    def rhs(t, y):
        h, v, _, u = y
        if not ATMOSPHERE_RANGE_M[0] <= h <= ATMOSPHERE_RANGE_M[1]:
            raise ConfigError(f"simulation.capsule_motion.profile: ballistic: the capsule reaches {h:.6g} m, outside "
                              f"the standard atmosphere's {ATMOSPHERE_RANGE_M[0]:g} … {ATMOSPHERE_RANGE_M[1]:g} m")
        drag = -float(standard_density(h).reshape(-1)[0]) * abs(v) * v / (2.0 * beta)
        g = EARTH_GM / (EARTH_RADIUS + h) ** 2
        return [v, -g + drag, u, drag]

    sol = solve_ivp(rhs, (0.0, float(duration)), [float(h0), float(v0), 0.0, 0.0], method="DOP853",
                    rtol=1e-11, atol=[1e-8, 1e-10, 1e-13, 1e-13], dense_output=True)
    if not sol.success:
        raise ConfigError(f"simulation.capsule_motion.profile: ballistic: the fall could not be integrated "
                          f"({sol.message})")

    def drift(t):
        y = sol.sol(np.clip(t, 0.0, float(duration)))
        h, v, d, u = y
        a = -standard_density(h).reshape(-1) * np.abs(v) * v / (2.0 * beta)
        z = np.zeros_like(d)
        return (np.column_stack([z, z, d]), np.column_stack([z, z, u]), np.column_stack([z, z, np.atleast_1d(a)]))
    return drift


def capsule_motion(cfg) -> CapsuleMotion:
    """The capsule's motion of the configuration ``cfg`` (a Config: ``simulation.capsule_motion``,
    ``simulation.capsule_accel_W_m_s2``, ``simulation.altitude_m``, ``simulation.duration_s`` and
    ``gravity.p_KB_K_m``).  Raises ConfigError for a ballistic fall that leaves the standard atmosphere.

    Tested in: tests/test_capsule_motion.py::test_constant_and_table_profiles_match_closed_forms.
    """
    sim = cfg.simulation
    mc = sim.capsule_motion
    knots = np.array([], dtype=float)
    if mc.profile == "table":
        drift = _table(mc.table_times_s, mc.table_accel_W_m_s2)
        knots = np.asarray(mc.table_times_s, dtype=float)
        drifts = bool(np.any(np.asarray(mc.table_accel_W_m_s2, dtype=float)))
    elif mc.profile == "ballistic":
        drift = _ballistic(sim.altitude_m, mc.capsule_velocity_at_release_m_s, mc.ballistic_coefficient_kg_m2,
                           sim.duration_s)
        drifts = True
    else:
        drift = _constant(sim.capsule_accel_W_m_s2)
        drifts = bool(np.any(np.asarray(sim.capsule_accel_W_m_s2, dtype=float)))
    return CapsuleMotion(profile=mc.profile, duration_s=float(sim.duration_s),
                         p0_K=np.asarray(cfg.gravity.p_KB_K_m, dtype=float).reshape(3),
                         v_rel0_K=np.asarray(mc.release_velocity_K_m_s, dtype=float).reshape(3),
                         w_WK_W=np.asarray(mc.angular_velocity_W_rad_s, dtype=float).reshape(3),
                         knots_s=knots, drifts=drifts, _drift=drift)


def detector_path(cfg, motion=None, max_step_m: float = 0.005):
    """(t (n,) [s], p_KB (n, 3) [m]) samples of the detector's path over ``simulation.duration_s``, at 10 Hz or
    finer so that consecutive samples are at most ``max_step_m`` apart."""
    motion = capsule_motion(cfg) if motion is None else motion
    t = path_times(cfg.simulation.duration_s)
    p = motion.p_KB(t)
    step = float(np.linalg.norm(np.diff(p, axis=0), axis=1).max()) if t.size > 1 else 0.0
    if not (np.all(np.isfinite(p)) and math.isfinite(step)):
        raise ConfigError("simulation.capsule_motion: the detector's path through the capsule is not finite "
                          "(an absurd acceleration, release velocity or duration)")
    if step > max_step_m:
        t = np.linspace(0.0, cfg.simulation.duration_s, min(200_001, int(t.size * step / max_step_m) + 2))
        p = motion.p_KB(t)
    return t, p
