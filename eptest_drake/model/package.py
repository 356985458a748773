"""Mass properties of the detector package (A, B, C) at rest, from the configuration alone (numpy, no Drake).

At rest every body's origin sits at Co with its axes along C's (the plant's rest configuration), so the
package's CM and its inertia about that CM follow from each body's mass m_i, CM offset c_i (from Bo, in B = C)
and central principal moments I_i by the parallel-axis theorem:

    M = Σ m_i,    p_CoScm_C = Σ m_i c_i / M,    I_S = Σ [diag(I_i) + m_i (|r_i|² 1 − r_i r_iᵀ)],  r_i = c_i − p_CoScm_C.

A spin about Cx then precesses in the body frame at λ = ω_s (I_t − I_x)/I_t with I_t the mean transverse moment
(torque-free symmetric top), prograde for I_x < I_t (a minor-axis spinner).

Source: parallel-axis (Huygens-Steiner) theorem; torque-free symmetric top (Landau & Lifshitz, Mechanics, section 33);
the paper's "Equations of motion" for the precession of the spinning package.
Tested in: tests/test_package.py::test_package_inertia_matches_drakes_composite_inertia,
tests/test_package.py::test_intermediate_axis_package_is_named.
"""

from dataclasses import dataclass

import numpy as np

from eptest_drake.schema.sections import DetectorConfig

__all__ = ["PackageMassProperties", "package_mass_properties"]


@dataclass(frozen=True)
class PackageMassProperties:
    """``mass_kg``; ``p_CoScm_C_m`` (3,) package CM from Co in C [m]; ``I_SScm_C`` (3, 3) inertia about the
    package CM in C [kg m²]; ``I_x`` its Cx-Cx moment and ``I_t`` the mean of the two transverse ones [kg m²];
    ``principal_moments`` (3,) ascending; ``I_spin`` the principal moment whose axis is nearest Cx and
    ``I_transverse`` the other two [kg m²]."""
    mass_kg: float
    p_CoScm_C_m: np.ndarray
    I_SScm_C: np.ndarray
    I_x: float
    I_t: float
    principal_moments: np.ndarray
    I_spin: float
    I_transverse: tuple

    @property
    def spinner(self) -> str:
        """``"minor-axis"`` (I_spin below both transverse moments), ``"major-axis"`` (above both) or
        ``"intermediate-axis"`` for a spin about Cx (the classification of the analysis' precession formula)."""
        if self.I_spin < min(self.I_transverse):
            return "minor-axis"
        if self.I_spin > max(self.I_transverse):
            return "major-axis"
        return "intermediate-axis"

    def precession_rad_s(self, spin_rate_rad_s: float) -> float:
        """Body-frame precession rate λ = ω_s (I_t − I_x)/I_t [rad/s] (positive: prograde)."""
        return spin_rate_rad_s * (self.I_t - self.I_x) / self.I_t


def package_mass_properties(detector: DetectorConfig) -> PackageMassProperties:
    """The rest package's mass properties (see the module docstring) for a :class:`DetectorConfig`."""
    bodies = [detector.A, detector.B, detector.C]
    m = np.array([b.mass_kg for b in bodies], float)
    c = np.array([b.p_BoBcm_B_m for b in bodies], float)
    M = float(m.sum())
    cm = (m[:, None] * c).sum(axis=0) / M
    I = np.zeros((3, 3))
    for b, mi, ci in zip(bodies, m, c):
        r = ci - cm
        I += np.diag(np.asarray(b.inertia_kg_m2, float)) + mi * (r @ r * np.eye(3) - np.outer(r, r))
    w, V = np.linalg.eigh(0.5 * (I + I.T))
    k = int(np.argmax(np.abs(V[0, :])))
    return PackageMassProperties(mass_kg=M, p_CoScm_C_m=cm, I_SScm_C=I, I_x=float(I[0, 0]),
                                 I_t=float(0.5 * (I[1, 1] + I[2, 2])), principal_moments=w, I_spin=float(w[k]),
                                 I_transverse=tuple(float(w[i]) for i in range(3) if i != k))
