"""Proof-mass requirements derived from an error allocation (paper "Similarity analysis" and "Conclusions").

Each requirement is computed, not typed in: the P1 acceleration on the sensitive axis y at the worst location
is evaluated for the configured proof mass with one imperfection at a time, and the imperfection is scaled to
meet the allocation (default 1e-16 g per term).  Linearity in the imperfection is checked by evaluating at two
amplitudes (``linearity`` in the result: the ratio of sensitivities, 1 for an exactly linear term).

- size (a): each order m ≥ 1 of the *perfect* body scales as L^m (similarity law, verified numerically in
  :mod:`eptest_drake.engines.similarity`); the largest size is where the first order reaches the allocation.  "Size"
  is the diameter of the smallest sphere about the body origin that holds the body.
- second moments (b): ΔL/L (length error at fixed density) and ΔR/R; the quadrupole is the term that grows.
- density (c): a linear density gradient ΔM/M across the body, along each axis; the body is expanded about
  its own centre of mass (the CM offset it causes is a separate requirement, the dipole term, below).
- CM offset: the dipole term of a rigid offset of the body from the reference point (gravity gradient × offset).

Source: the paper's "Similarity analysis" (the size and tolerance requirements) and "Conclusions" (a)-(c).
Frame B of the proof mass at the worst location; accelerations in g (g_n = 9.80665 m/s²), lengths in m.
"""

import dataclasses

import numpy as np
from scipy.optimize import brentq

from eptest_drake.model.constants import STANDARD_GRAVITY
from eptest_drake.engines.gravity import differential_P1, ordered_gravity, proof_mass_gravity
from eptest_drake.model.harmonics import harmonic_amplitudes
from eptest_drake.model.inertia import InertiaIntegrals
from eptest_drake.schema.sections import ConfigError, GravityConfig, ProofMassConfig
from eptest_drake.shapes import body_from_config, bounding_radius

__all__ = ["p1_accel_g", "size_requirement", "imperfection_tolerance", "moment_mismatch_tolerance",
           "pair_size_requirement", "derive_requirements", "PAPER"]

#: The paper's conclusions (a)-(c), for comparison.
PAPER = {"max_size_m": 0.10, "delta_L_over_L": 1e-4, "delta_M_over_M": 1e-4}


def p1_accel_g(g: GravityConfig, pm: ProofMassConfig, T_K, about_cm: bool = False, orders=None) -> np.ndarray:
    """P1 amplitude on y of the acceleration, per order (max_order+1,) [g].  With ``orders`` (a list) the P1
    of the sum of those orders is returned as a scalar.  ``about_cm`` expands about the body's CM.

    Tested in: tests/test_similarity_requirements.py::test_size_limit_reevaluated_at_the_limit_meets_the_allocation.
    """
    J = body_from_config(pm, g.max_order)
    if about_cm:
        J = J.translated(-J.com)
    og = ordered_gravity(T_K, J, g.spin_angles, g.max_order)
    ay = og.accel_B[:, :, 1] / STANDARD_GRAVITY
    if orders is None:
        return harmonic_amplitudes(ay, 2)[1]
    return float(harmonic_amplitudes(ay[:, list(orders)].sum(axis=1), 2)[1])


def size_requirement(g: GravityConfig, pm: ProofMassConfig, T_K) -> dict:
    """Largest body size (bounding diameter) at which no order m ≥ 1 exceeds the allocation: order m scales as
    s^m (similarity law), so s_m = (allocation / P1_m)^(1/m) and the limit is the smallest size0 · s_m.

    Source: the paper's "Similarity analysis" (Table 1) and "Conclusions" (a).
    Tested in: tests/test_similarity_requirements.py::test_size_limit_reevaluated_at_the_limit_meets_the_allocation.
    """
    a = p1_accel_g(g, pm, T_K)
    size0 = 2.0 * bounding_radius(pm)
    per = []
    for m in range(1, g.max_order + 1):
        if a[m] > 1e-300 and a[m] > 1e-12 * a[0]:  # orders that vanish by symmetry carry rounding only
            s = (g.allocation_g / a[m]) ** (1.0 / m)
            per.append({"order": m, "P1_accel_g": float(a[m]), "max_size_m": float(size0 * s),
                        "max_mass_kg": float(pm.mass_kg * s**3)})
    limiting = min(per, key=lambda r: r["max_size_m"]) if per else None
    return {"size_m": size0, "P1_by_order_g": [float(v) for v in a], "per_order": per, "limiting": limiting}


def _excess_p1(g: GravityConfig, T_K, J_imp, J_ref, orders) -> float:
    """P1 amplitude on y [g] of the acceleration difference (imperfect − perfect), summed over ``orders``."""
    og_i = ordered_gravity(T_K, J_imp, g.spin_angles, g.max_order)
    og_r = ordered_gravity(T_K, J_ref, g.spin_angles, g.max_order)
    d = (og_i.accel_B - og_r.accel_B)[:, orders, 1].sum(axis=1) / STANDARD_GRAVITY
    return float(harmonic_amplitudes(d, 2)[1])


def _power_law_tolerance(g: GravityConfig, eps: float, a1: float, a2: float, P1_0: float) -> dict:
    """From the excess at ε and 2ε, the exponent p = log2(a(2ε)/a(ε)) of a ∝ ε^p and the ε where a reaches the
    allocation, ε (allocation / a(ε))^(1/p).

    Tested in:
    tests/test_similarity_requirements.py::test_length_and_radius_tolerances_meet_the_allocation_when_applied,
    tests/test_similarity_requirements.py::test_density_gradient_about_cm_is_second_order_here.
    """
    if a1 <= 1e-14 * P1_0 or a2 <= 0:
        return {"exponent": None, "tolerance": None}  # no P1 response beyond rounding
    p = float(np.log2(a2 / a1))
    return {"exponent": p, "tolerance": float(eps * (g.allocation_g / a1) ** (1.0 / p))}


def imperfection_tolerance(g: GravityConfig, pm: ProofMassConfig, T_K, field: str, eps: float,
                           about_cm: bool = False, orders=None, **extra) -> dict:
    """Tolerance on one imperfection ``field`` of ProofMassConfig (e.g. "delta_length_rel").

    The P1 y acceleration of the imperfect body minus that of the perfect one (sum over ``orders``, default
    all orders ≥ 1) is evaluated at ε and 2ε, giving the exponent p of a ∝ ε^p (1 for a linear term);
    tolerance = ε (allocation / a(ε))^(1/p).  ``tolerance`` is None when the imperfection gives no P1 at all.

    Source: the paper's "Minimizing the higher-order effects" (ΔL/L, ΔM/M) and "Conclusions" (b), (c).
    Tested in:
    tests/test_similarity_requirements.py::test_length_and_radius_tolerances_meet_the_allocation_when_applied.
    """
    orders = list(range(1, g.max_order + 1)) if orders is None else orders
    J_ref = body_from_config(pm, g.max_order)
    if about_cm:
        J_ref = J_ref.translated(-J_ref.com)

    def excess(e):
        J_imp = body_from_config(dataclasses.replace(pm, **{field: e}, **extra), g.max_order)
        if about_cm:
            J_imp = J_imp.translated(-J_imp.com)
        return _excess_p1(g, T_K, J_imp, J_ref, orders)

    a1, a2 = excess(eps), excess(2 * eps)
    P1_0 = p1_accel_g(g, pm, T_K)[0]
    return {"field": field, "eps": eps, "P1_accel_g_at_eps": a1, "P1_accel_g_at_2eps": a2,
            **_power_law_tolerance(g, eps, a1, a2, P1_0), **extra}


def moment_mismatch_tolerance(g: GravityConfig, pm: ProofMassConfig, T_K, eps: float) -> dict:
    """Tolerance on a relative change δ of the second moment ∫x² dm (J_xx multiplied by 1 + δ, J_yy and J_zz
    kept; for the equal-moment body this is the mismatch (J_xx − J_yy)/J_yy).  The paper's ΔM/M enters its
    perturbed inertia as δI/I = ΔM/M + k ΔL/L ("Minimizing the higher-order effects"), so its ΔM/M requirement
    is this one.

    Tested in: tests/test_similarity_requirements.py::test_moment_mismatch_is_half_as_sensitive_as_length.
    """

    J_ref = body_from_config(pm, g.max_order)

    def excess(e):
        J = J_ref.J.copy()
        J[2, 0, 0] *= 1.0 + e
        return _excess_p1(g, T_K, InertiaIntegrals(J), J_ref, [2])

    a1, a2 = excess(eps), excess(2 * eps)
    return {"field": "J_xx/J_yy - 1", "eps": eps, "P1_accel_g_at_eps": a1, "P1_accel_g_at_2eps": a2,
            **_power_law_tolerance(g, eps, a1, a2, p1_accel_g(g, pm, T_K)[0])}


def pair_size_requirement(g: GravityConfig, T_K, pair: dict) -> dict:
    """The differential A − B P1 of the pair ``{"A": ProofMassConfig, "B": ...}`` (coincident CMs;
    :func:`eptest_drake.schema.sections.pair_proof_masses`) and the common length scale factor
    (equal densities) that brings it to the allocation; every order m scales as s^m, so the factor is found
    with the order-resolved differential.

    Tested in: tests/test_similarity_requirements.py::test_pair_scale_brings_the_differential_to_the_allocation.
    """

    a = proof_mass_gravity(g, pair["A"], "detector.A.shape", T_K=T_K)
    b = proof_mass_gravity(g, pair["B"], "detector.B.shape", T_K=T_K)
    tot, per = differential_P1(a, b)
    m = np.arange(per.size)
    # conservative: amplitudes add; orders 0 cancel exactly for coincident CMs of equal-mass bodies
    f = lambda s: float(np.sum(per[1:] * s ** m[1:])) - g.allocation_g  # noqa: E731
    scale = brentq(f, 1e-3, 1e3) if f(1e-3) < 0 < f(1e3) else None
    return {"differential_P1_g": tot, "per_order_g": [float(v) for v in per],
            "scale_to_allocation": scale,
            "size_A_m": 2 * bounding_radius(pair["A"]), "size_B_m": 2 * bounding_radius(pair["B"])}


def imperfection_amplitude(g: GravityConfig) -> float:
    """The imperfection ε the requirements and Figure 6 evaluate at: ``gravity.imperfection_rel``, or the
    paper's 1e-4 when that is zero."""
    return g.imperfection_rel if g.imperfection_rel > 0 else 1e-4


def derive_requirements(g: GravityConfig, T_K, pm: ProofMassConfig | None = None, *, pair: dict) -> dict:
    """All proof-mass requirements for ``pm`` (default: the configured proof mass) at the worst location.

    The CM-offset term is the dipole m Γ·d of a rigid offset d: its P1 on y is m d |(Γ_yx, Γ_zx)| for d along
    the spin axis and zero for d across it (a body-fixed offset across the axis gives P0/P2).
    Source: the paper's "Minimizing the higher-order effects" (the dipole term) and "Conclusions".
    Tested in: tests/test_similarity_requirements.py::test_cm_offset_along_the_spin_axis_off_the_mirror_plane.
    """

    if g.max_order < 4:
        raise ConfigError(f"gravity.max_order: the requirements need orders up to the hexadecapole (4), "
                          f"got {g.max_order}")
    pm = g.proof_mass if pm is None else pm
    eps = imperfection_amplitude(g)
    size = size_requirement(g, pm, T_K)
    dL = imperfection_tolerance(g, pm, T_K, "delta_length_rel", eps)
    dR = imperfection_tolerance(g, pm, T_K, "delta_radius_rel", eps)
    dens = [imperfection_tolerance(g, pm, T_K, "density_gradient_rel", eps, about_cm=True,
                                   density_gradient_axis=ax) for ax in ("x", "y", "z")]
    dens_worst = min(dens, key=lambda r: np.inf if r["tolerance"] is None else r["tolerance"])
    mismatch = moment_mismatch_tolerance(g, pm, T_K, eps)
    # CM offset: a rigid offset of 1 um along each body axis, dipole term only
    cm = []
    for i, ax in enumerate("xyz"):
        off = [0.0, 0.0, 0.0]
        off[i] = 1e-6
        pm_off = dataclasses.replace(pm, p_BoBcm_B_m=off)
        a = p1_accel_g(g, pm_off, T_K, orders=[1])
        # an offset along y or z stays fixed in the spinning body: the gradient then acts at P0/P2, not P1
        has_p1 = a > 1e-12 * size["P1_by_order_g"][0]  # the perfect body's monopole P1
        cm.append({"axis": ax, "P1_accel_g_per_um": a,
                   "tolerance_m": float(g.allocation_g / a * 1e-6) if has_p1 else None})
    return {
        "allocation_g": g.allocation_g,
        "location_m": list(g.p_KB_K_m),
        "max_size": size,
        "delta_L_over_L": dL,
        "delta_R_over_R": dR,
        "second_moment_mismatch": mismatch,
        "pair": pair_size_requirement(g, T_K, pair),
        "density_gradient": {"per_axis": dens, "tolerance": dens_worst["tolerance"],
                             "worst_axis": dens_worst["density_gradient_axis"]},
        "cm_offset": {"per_axis": cm,
                      "tolerance_m": min((r["tolerance_m"] for r in cm if r["tolerance_m"] is not None),
                                         default=None)},
        "paper": PAPER,
    }
