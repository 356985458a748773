"""Earth's gravity gradient on the axial CM separation of the proof masses once the release tilts the spin axis:
the release-tilt systematic, in closed form, at one release and over a distribution of releases.

The package spins about Cx, which at release lies along Wx (horizontal); a release rate error ω_⊥ (in C, across
Cx) tilts the angular momentum L = I ω about which the spin axis cones, by θ_v out of the horizontal, with

    tan θ_v = L_W,z / |L_W,xy|,   L_W = R_WC I_C (ω_s x̂ + ω_⊥),   R_WC = Rx(φ)     (φ the spin phase)

(≈ I_t ω_⊥,v / (I_x ω_s) with ω_⊥,v = |ω_⊥| sin(φ + ψ) the vertical part of the rate error, ψ its direction from
Cy towards Cz).  Earth's tidal field Γ = k (3 ẑẑᵀ − 1), k = GM/r³, acting on the separation Δp = p_Acm − p_Bcm of
the proof masses' CMs: the part Δx = Δp·L̂ along the mean spin axis gives, along the sensitive axis Cy that turns
about L̂, 3 k Δx sin θ_v (ẑ·ŷ_C(t)), the shape of the EP signal η g (−ẑ·ŷ_C(t)) exactly (the part of Δp across the
spin axis goes to 0 and 2 f_s).  So the equivalent

    η_tilt = −3 k Δx sin θ_v / g          (g the local gravity GM/r², the EP signal's)

Frames: C the case (Cx spin, Cy sensitive), W inertial (Wz up); SI units, angles in rad unless named ``_deg``.

Source: closed form (the tidal tensor of a point mass; the torque-free body's angular momentum; the EP template
of the paper's "Numerical cases").
Tested in: tests/test_release_tilt.py::test_tilt_term_closed_form_against_falls_at_45_and_90_degrees,
tests/test_release_tilt.py::test_tilt_closed_form_special_cases
"""

from __future__ import annotations

import numpy as np

from eptest_drake.model.constants import EARTH_GM, EARTH_RADIUS
from eptest_drake.model.package import package_mass_properties
from eptest_drake.schema.sections import Config

__all__ = ["spin_axis_tilt", "axial_separation", "earth_tilt_eta", "release_rate_error_C", "tidal_k"]


def tidal_k(altitude_m: float) -> float:
    """k = GM_E / r³ [1/s²] at ``altitude_m`` [m] (r = R_E + h)."""
    return EARTH_GM / (EARTH_RADIUS + float(altitude_m)) ** 3


def release_rate_error_C(magnitude_rad_s, direction_deg) -> np.ndarray:
    """The rate error (…, 3) in C [rad/s] of magnitude |ω_⊥| and direction ψ in the Cy–Cz plane from Cy towards
    Cz: |ω_⊥| (0, cos ψ, sin ψ) (the sweeps' and the campaign's convention).  Arrays broadcast."""
    m = np.asarray(magnitude_rad_s, float)
    psi = np.radians(np.asarray(direction_deg, float))
    m, psi = np.broadcast_arrays(m, psi)
    return np.stack([np.zeros_like(m), m * np.cos(psi), m * np.sin(psi)], axis=-1)


def _L_W(I_C: np.ndarray, spin_rad_s: float, rate_error_C, phase_deg) -> np.ndarray:
    w_C = np.asarray(rate_error_C, float) + np.array([spin_rad_s, 0.0, 0.0])
    L_C = np.einsum("ij,...j->...i", I_C, w_C)
    phi = np.radians(np.asarray(phase_deg, float))
    c, s = np.cos(phi), np.sin(phi)
    return np.stack([L_C[..., 0], c * L_C[..., 1] - s * L_C[..., 2], s * L_C[..., 1] + c * L_C[..., 2]], axis=-1)


def spin_axis_tilt(cfg: Config, rate_error_C=None, phase_deg=None) -> np.ndarray:
    """θ_v [rad] (…): the tilt of the angular momentum (the spin axis' mean direction) out of the horizontal at
    release, for the rate error ``rate_error_C`` (…, 3) [rad/s] in C and the spin phase ``phase_deg`` (…) [deg]
    (default: the configured release), the package's inertia about its CM (:func:`package_mass_properties`).

    Source: closed form (module docstring).
    Tested in: tests/test_release_tilt.py::test_tilt_closed_form_special_cases
    """
    rel = cfg.release
    err = rel.rate_error_rad_s if rate_error_C is None else rate_error_C
    phase = rel.spin_phase_deg if phase_deg is None else phase_deg
    I_C = package_mass_properties(cfg.detector).I_SScm_C
    L = _L_W(I_C, 2.0 * np.pi * float(rel.spin_rate_hz), err, phase)
    return np.arctan2(L[..., 2], np.hypot(L[..., 0], L[..., 1]))


def axial_separation(cfg: Config, p_A_C=None, p_B_C=None, rate_error_C=None) -> np.ndarray:
    """Δx [m] (…): the separation p_Acm − p_Bcm of the proof masses' CMs (in C, (…, 3); default: the configured
    offsets) along the package's angular momentum in C (the mean spin axis; ≈ its Cx component)."""
    d = cfg.detector
    pA = np.asarray(d.A.p_BoBcm_B_m if p_A_C is None else p_A_C, float)
    pB = np.asarray(d.B.p_BoBcm_B_m if p_B_C is None else p_B_C, float)
    err = cfg.release.rate_error_rad_s if rate_error_C is None else rate_error_C
    I_C = package_mass_properties(d).I_SScm_C
    w_C = np.asarray(err, float) + np.array([2.0 * np.pi * float(cfg.release.spin_rate_hz), 0.0, 0.0])
    L = np.einsum("ij,...j->...i", I_C, w_C)
    return np.sum((pA - pB) * L, axis=-1) / np.linalg.norm(L, axis=-1)


def earth_tilt_eta(cfg: Config, *, rate_error_C=None, phase_deg=None, p_A_C=None, p_B_C=None) -> np.ndarray:
    """η_tilt = −3 k Δx sin θ_v / g (…) [1] (module docstring) for the given release (defaults: the configured
    one): k = GM/r³ and g = GM/r² at ``simulation.altitude_m``.

    Source: closed form (module docstring).
    Tested in: tests/test_release_tilt.py::test_tilt_term_closed_form_against_falls_at_45_and_90_degrees
    """
    h = float(cfg.simulation.altitude_m)
    k = tidal_k(h)
    g = EARTH_GM / (EARTH_RADIUS + h) ** 2
    theta = spin_axis_tilt(cfg, rate_error_C, phase_deg)
    dx = axial_separation(cfg, p_A_C, p_B_C, rate_error_C)
    return -3.0 * k * dx * np.sin(theta) / g
