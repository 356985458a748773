"""The capsule's pose in W along a configured motion, as a Drake trajectory for a ``TrajectorySource``.

Frames (Drake monogram notation): W the freely falling frame, K the capsule.  The pose X_WK(t) of a
:class:`eptest_drake.capsule.motion.CapsuleMotion` (a table or ballistic drift, a release velocity, a slow
rotation) is sampled on knots every ``knot_step_s`` (and at the profile's own kinks) with its exact time
derivative (ṗ_WK = v_WK, Ṙ_WK = [ω]× R_WK) and interpolated by Drake's
``PiecewisePolynomial.CubicHermite``: exact for a piecewise-cubic position (a table's piecewise-linear
acceleration), and otherwise within h⁴/384 · max |d⁴X/dt⁴| (for the rotation, (ω h)⁴/384 of its entries).
The 12-vector layout is :func:`eptest_drake.systems.multipole_gravity.pose_to_vector12`'s
(``[R00 R01 R02 p0, R10 R11 R12 p1, R20 R21 R22 p2]``).  A ``TrajectorySource`` is a C++ system (no Python
per step) and converts to AutoDiffXd.

Source: cubic Hermite interpolation (textbook; Drake's PiecewisePolynomial).
Tested in: tests/test_capsule_path.py::test_pose_trajectory_follows_the_motion.
"""

from __future__ import annotations

import numpy as np
from pydrake.trajectories import PiecewisePolynomial

__all__ = ["capsule_pose_trajectory", "KNOT_STEP_S"]

#: Knot spacing of the capsule's pose trajectory [s].
KNOT_STEP_S = 0.05


def _skew(w):
    return np.array([[0.0, -w[2], w[1]], [w[2], 0.0, -w[0]], [-w[1], w[0], 0.0]])


def capsule_pose_trajectory(motion, knot_step_s: float = KNOT_STEP_S, t_end_s=None) -> PiecewisePolynomial:
    """X_WK(t) of ``motion`` (a CapsuleMotion) on [0, ``t_end_s`` (default its duration)] as a 12-row cubic
    Hermite PiecewisePolynomial (module docstring)."""
    T = float(motion.duration_s if t_end_s is None else t_end_s)
    n = max(2, int(np.ceil(T / knot_step_s)) + 1)
    t = np.union1d(np.linspace(0.0, T, n), motion.knots_s[(motion.knots_s > 0.0) & (motion.knots_s < T)])
    R = motion.R_WK(t)
    p = motion.p_WK(t)
    Rd = _skew(motion.w_WK_W)[None] @ R
    Y = np.concatenate([R, p[:, :, None]], axis=2).reshape(t.size, 12).T
    Yd = np.concatenate([Rd, motion.v_WK(t)[:, :, None]], axis=2).reshape(t.size, 12).T
    return PiecewisePolynomial.CubicHermite(t, Y, Yd)
