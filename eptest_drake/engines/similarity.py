"""Similarity (scaling) laws of the gravity terms (paper "Similarity analysis", Table 1, Figure 6).

For geometrically similar bodies of equal density scaled by a length factor s (mass factor s³), the order-m
inertia integrals scale as s^(m+3) = M^(1+m/3) and the order-m acceleration as s^m = M^(m/3); the potential
order of that term is n = m + 1.  :func:`table1` gives the laws; :func:`measured_exponents` measures them
from bodies actually rescaled and re-integrated, which is the independent check.

Source: the paper's "Similarity analysis" (Table 1).  Tested in:
tests/test_similarity_requirements.py::test_table1_is_the_papers_table,
tests/test_similarity_requirements.py::test_scaled_bodies_follow_the_laws_to_1e12.
"""

import dataclasses

import numpy as np

from eptest_drake.engines.gravity import ordered_gravity
from eptest_drake.schema.sections import GravityConfig, ProofMassConfig
from eptest_drake.shapes import body_from_config

__all__ = ["table1", "scaled", "measured_exponents", "acceleration_ratios"]


def table1(max_order: int = 4) -> list[dict]:
    """Table 1: per inertia order m, the potential order n = m+1 and the inertia / acceleration similarity
    exponents, in mass (M^e) and in length (L^e) at equal density: inertia M^(1+m/3) = L^(m+3), acceleration
    M^(m/3) = L^m.

    Source: the paper's "Similarity analysis", Table 1.
    Tested in: tests/test_similarity_requirements.py::test_table1_is_the_papers_table.
    """
    return [{"potential_order_n": m + 1, "inertia_order_m": m,
             "inertia_exponent_M": 1 + m / 3, "inertia_exponent_L": m + 3,
             "accel_exponent_M": m / 3, "accel_exponent_L": m} for m in range(max_order + 1)]


def scaled(pm: ProofMassConfig, s: float) -> ProofMassConfig:
    """The same body with every length multiplied by ``s`` at equal density (mass × s³).

    Tested in: tests/test_similarity_requirements.py::test_scaled_bodies_follow_the_laws_to_1e12.
    """
    if not s > 0:
        raise ValueError(f"scale: must be > 0, got {s}")
    return dataclasses.replace(
        pm, mass_kg=pm.mass_kg * s**3, radius_m=pm.radius_m * s, length_m=pm.length_m * s,
        inner_radius_m=pm.inner_radius_m * s, rod_radius_m=pm.rod_radius_m * s, rod_length_m=pm.rod_length_m * s,
        box_size_m=[v * s for v in pm.box_size_m], p_BoBcm_B_m=[v * s for v in pm.p_BoBcm_B_m])


def acceleration_ratios(g: GravityConfig, pm: ProofMassConfig, T_K, scales) -> np.ndarray:
    """Order-by-order acceleration amplitude of each scaled body over that of the unscaled one.

    ``scales``: (S,) length factors.  Returns (S, max_order+1); entries where the reference is zero are NaN.
    Tested in: tests/test_similarity_requirements.py::test_scaled_bodies_follow_the_laws_to_1e12.
    """
    def amp(p):
        og = ordered_gravity(T_K, body_from_config(p, g.max_order), 16, g.max_order)
        return np.linalg.norm(og.accel_B, axis=2).max(axis=0)

    ref = amp(pm)
    out = np.array([amp(scaled(pm, s)) for s in scales])
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(ref > 0, out / np.where(ref > 0, ref, 1.0), np.nan)


def measured_exponents(g: GravityConfig, pm: ProofMassConfig, T_K, scales=(0.5, 0.8, 1.25, 2.0)) -> dict:
    """Fit the length exponents of the order-m inertia integrals and accelerations from rescaled bodies.

    Returns {"inertia_exponent_L": [...], "accel_exponent_L": [...], "max_rel_deviation": float} where the
    deviation is max |ratio / s^m − 1| over scales and orders whose terms are non-zero.

    Source: the paper's "Similarity analysis" (Figure 6).
    Tested in: tests/test_similarity_requirements.py::test_scaled_bodies_follow_the_laws_to_1e12.
    """
    scales = np.asarray(scales, dtype=float)
    n = g.max_order
    J0 = body_from_config(pm, n)
    inertia_exp = []
    for m in range(n + 1):
        norms = [np.abs(body_from_config(scaled(pm, s), n).tensor(m)).max() for s in scales]
        ref = np.abs(J0.tensor(m)).max()
        inertia_exp.append(float(np.polyfit(np.log(scales), np.log(np.array(norms) / ref), 1)[0])
                           if ref > 0 else float("nan"))
    ratios = acceleration_ratios(g, pm, T_K, scales)
    accel_exp, dev = [], 0.0
    for m in range(n + 1):
        col = ratios[:, m]
        if np.all(np.isfinite(col)):
            accel_exp.append(float(np.polyfit(np.log(scales), np.log(col), 1)[0]))
            dev = max(dev, float(np.abs(col / scales**m - 1).max()))
        else:
            accel_exp.append(float("nan"))
    return {"scales": scales.tolist(), "inertia_exponent_L": inertia_exp, "accel_exponent_L": accel_exp,
            "max_rel_deviation": dev}
