"""Capsule gravity on spinning proof masses: ordered forces/torques, spin harmonics, the differential A − B.

Source: the paper's "Gravitational Model" and "Minimizing the higher-order effects", Figures 4 and 5.
The proof mass's origin Bo sits at ``p_KB_K`` (default worst location (0, 0.1, −0.5) m, the paper's "0.5 m
below the capsule equator and 0.1 m off the centerline"); its spin axis Bx is along Kx and the body turns by φ
about it: R_KB(φ) = Rx(φ).  Everything returned is in the body frame B; forces [N], torques [N m] about Bo,
accelerations [m/s²] or [g] (g_n = 9.80665 m/s²) where the name says so.
"""

import dataclasses
from dataclasses import dataclass

import numpy as np

from eptest_drake.capsule import Lumps, capsule_lumps, check_inside
from eptest_drake.model.constants import STANDARD_GRAVITY
from eptest_drake.model.harmonics import harmonic_amplitudes, spin_angles
from eptest_drake.model.inertia import InertiaIntegrals
from eptest_drake.model.multipole import (
    PotentialDerivatives,
    check_convergence,
    potential_derivatives,
    rotations_about_x,
    wrench_tensor_method,
)
from eptest_drake.schema.sections import GravityConfig, ProofMassConfig
from eptest_drake.shapes import body_from_config, bounding_radius

__all__ = ["OrderedGravity", "capsule_field", "ordered_gravity", "proof_mass_gravity", "differential_P1",
           "imperfect", "N_HARMONICS"]

#: Harmonics reported (P0 … P8).
N_HARMONICS = 9


@dataclass
class OrderedGravity:
    """Body-frame gravity on one proof mass over one spin turn, order by order.

    ``phi``: (n,) spin angles [rad]; ``force_B``: (n, K+1, 3) [N]; ``torque_B``: (n, K+1, 3) [N m] about Bo;
    ``mass_kg``: body mass.
    """
    phi: np.ndarray
    force_B: np.ndarray
    torque_B: np.ndarray
    mass_kg: float

    @property
    def max_order(self) -> int:
        return self.force_B.shape[1] - 1

    @property
    def accel_B(self) -> np.ndarray:
        """Acceleration of the body per order F/m (n, K+1, 3) [m/s²]."""
        return self.force_B / self.mass_kg

    def force_harmonics(self) -> np.ndarray:
        """Amplitudes of P0…P8 of each force component per order: (N_HARMONICS, K+1, 3) [N]."""
        return harmonic_amplitudes(self.force_B, N_HARMONICS)

    def torque_harmonics(self) -> np.ndarray:
        """Amplitudes of P0…P8 of each torque component per order: (N_HARMONICS, K+1, 3) [N m]."""
        return harmonic_amplitudes(self.torque_B, N_HARMONICS)

    def P1_accel_y_g(self) -> np.ndarray:
        """P1 amplitude of the acceleration along the sensitive axis y, per order: (K+1,) [g].

        Tested in: tests/test_gravity.py::test_default_pair_differential_and_identical_pair_is_zero (the
        monopole's P1 is |a_K ⊥ x|, a fixed vector in K turning in the body frame).
        """
        return self.force_harmonics()[1, :, 1] / self.mass_kg / STANDARD_GRAVITY


def capsule_field(cfg: GravityConfig, lumps: Lumps | None = None, order: int | None = None,
                  p_KB_K=None) -> PotentialDerivatives:
    """Potential coefficients of the capsule at the proof-mass location (frame K), to order max_order + 1.

    Tested in: tests/test_gravity.py::test_monopole_is_newtons_law_summed_over_lumps.
    """
    lumps = capsule_lumps(cfg.capsule) if lumps is None else lumps
    n = cfg.max_order + 1 if order is None else order
    p = cfg.p_KB_K_m if p_KB_K is None else p_KB_K
    return potential_derivatives(lumps.p_KL_K, lumps.mass_kg, p, n)


def ordered_gravity(T_K: PotentialDerivatives, J_B: InertiaIntegrals, n_angles: int, max_order: int) -> OrderedGravity:
    """Force and torque per order over one spin turn (fast tensor path): ``n_angles`` spin angles,
    ``max_order`` ≤ T_K.order − 1; body frame B.

    Tested in: tests/test_gravity.py::test_uniform_sphere_has_no_higher_order_terms (a ball's higher orders
    vanish exactly), tests/test_gravity.py::test_equal_second_moments_kill_the_quadrupole,
    tests/test_gravity.py::test_capsule_centre_gives_no_force_on_a_symmetric_body.
    """
    phi = spin_angles(n_angles)
    f, t = wrench_tensor_method(T_K, J_B, rotations_about_x(phi), max_order)
    return OrderedGravity(phi, f, t, J_B.mass)


def proof_mass_gravity(cfg: GravityConfig, pm: ProofMassConfig, field: str, lumps: Lumps | None = None,
                       T_K: PotentialDerivatives | None = None) -> OrderedGravity:
    """Validate the placement of ``pm`` (inside the capsule, series convergent; errors name ``field``), then
    compute its ordered gravity at ``cfg.p_KB_K_m``.

    Tested in: tests/test_gravity.py::test_placement_errors_name_the_field,
    tests/test_gravity.py::test_differential_pair_P1_against_brute_force_quadrature.
    """
    lumps = capsule_lumps(cfg.capsule) if lumps is None else lumps
    r = bounding_radius(pm, field)
    where = f"gravity.p_KB_K_m ({field})"
    check_inside(cfg.capsule, cfg.p_KB_K_m, r, field=where)
    check_convergence(lumps.p_KL_K, cfg.p_KB_K_m, r, field=where)
    T_K = capsule_field(cfg, lumps) if T_K is None else T_K
    J_B = body_from_config(pm, cfg.max_order)
    return ordered_gravity(T_K, J_B, cfg.spin_angles, cfg.max_order)


def differential_P1(a: OrderedGravity, b: OrderedGravity) -> tuple[float, np.ndarray]:
    """P1 amplitude on y of the differential acceleration a_A − a_B [g]: (total, per order (K+1,)).

    The total is the P1 of the summed (all-orders) difference, so phases between orders are kept.

    Source: the paper's "Minimizing the higher-order effects" (the differential acceleration at P1).
    Tested in: tests/test_gravity.py::test_differential_pair_P1_against_brute_force_quadrature,
    tests/test_gravity.py::test_default_pair_differential_and_identical_pair_is_zero.
    """
    d = a.accel_B - b.accel_B  # (n, K+1, 3)
    per = harmonic_amplitudes(d[:, :, 1], 2)[1] / STANDARD_GRAVITY
    tot = harmonic_amplitudes(d[:, :, 1].sum(axis=1), 2)[1] / STANDARD_GRAVITY
    return float(tot), per


def imperfect(pm: ProofMassConfig, rel: float, axis: str = "y") -> ProofMassConfig:
    """The paper's imperfect proof mass (Figures 4/5): ΔL/L = rel and a density gradient ΔM/M = rel along
    ``axis`` (which also offsets the CM from the geometric centre, giving the dipole terms the paper shows).

    Source: the paper's "Minimizing the higher-order effects" (ΔL/L = ΔM/M = 1e-4 for Figures 4/5).
    Tested in: tests/test_gravity.py::test_imperfect_adds_length_error_and_density_gradient.
    """

    return dataclasses.replace(pm, delta_length_rel=pm.delta_length_rel + rel,
                               density_gradient_rel=pm.density_gradient_rel + rel, density_gradient_axis=axis)
