"""The suspension's small-motion law: the 6×6 stiffness and viscous damping of a proof mass's springs and
torsion about its origin Po, relative to the case C, in C.  Used by the rest-mode model, the noise model, the
Diagram builder and the checks.
"""

import numpy as np

from eptest_drake.schema.sections import SuspensionConfig

__all__ = ["suspension_stiffness", "suspension_damping"]


def _six(s: SuspensionConfig, per_spring, torsion):
    """Σ over the springs of Bᵀ diag(per_spring) B (B maps (dp, dθ) to the attachment point's motion) + diag(torsion)."""
    K6 = np.zeros((6, 6))
    kdiag = np.diag(np.asarray(per_spring, float))
    for p in s.attachment_points_m:
        r = np.asarray(p, float)
        Bm = np.hstack([np.eye(3), -np.array([[0, -r[2], r[1]], [r[2], 0, -r[0]], [-r[1], r[0], 0]])])
        K6 += Bm.T @ kdiag @ Bm
    K6[3:, 3:] += np.diag(np.asarray(torsion, float))
    return K6


def suspension_stiffness(s: SuspensionConfig):
    """6×6 stiffness of a proof mass's suspension for a small motion (dp, dθ) of P about Po relative to C, in C
    [N/m, N/rad; N m/m, N m/rad]: each spring's (kx, ky, kz) at its attachment point r (the point moves by
    dp + dθ × r) plus the torsional stiffness (the plant's bushings at small motion)."""
    return _six(s, s.spring_stiffness_N_per_m, s.torsion_stiffness_Nm_per_rad)


def suspension_damping(s: SuspensionConfig):
    """6×6 viscous damping of a proof mass's suspension for a small motion, the same law as
    :func:`suspension_stiffness` with each spring's (cx, cy, cz) and the torsional damping [N s/m, ...]."""
    return _six(s, s.spring_damping_N_s_per_m, s.torsion_damping_Nm_s_per_rad)
