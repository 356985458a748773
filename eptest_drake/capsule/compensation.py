"""Compensation masses: the masses of candidate rings or point masses that minimise the f_s differential of the
A/B pair over a set of detector positions (the path, or a grid over the allowed volume).

Frames and units: K the capsule, positions [m], masses [kg], accelerations [g].  The pair's complex P1
coefficient is linear in every source mass, so with the capsule's own C₀(p_i) and each candidate's response per
kilogram U_ij = C₁ of candidate j (unit mass) at p_i,

    C(p_i; m) = C₀(p_i) + Σ_j U_ij m_j,

and the masses minimise Σ_i w_i |C(p_i; m)|² (real and imaginary parts stacked) within the bounds
m_min ≤ m ≤ m_max: a bounded linear least-squares problem, solved by scipy's ``lsq_linear`` (trust-region
reflective) on columns scaled to unit norm.  A ring is lumped like the capsule's rings
(:func:`eptest_drake.capsule.parts.ring_lumps`), a point mass is one lump.

Source: linear superposition of Newtonian sources; bounded least squares (scipy.optimize.lsq_linear).
Tested in: tests/test_compensation.py::test_one_point_mass_cancels_a_point_exactly_and_bounds_hold,
tests/test_compensation.py::test_solution_is_the_bounded_least_squares_optimum.
"""

from __future__ import annotations

import numpy as np
from scipy.optimize import lsq_linear

from eptest_drake.capsule.parts import ring_lumps
from eptest_drake.capsule.shell import Lumps
from eptest_drake.model.p1_field import p1_at

__all__ = ["candidate_lumps", "unit_responses", "solve_masses", "compensate"]


def candidate_lumps(c) -> Lumps:
    """Lumps of one candidate (a CompensationCandidateConfig) with a total mass of 1 kg."""
    if c.kind == "ring":
        return ring_lumps(1.0, c.z_m, c.radius_m, c.n_lumps)
    return Lumps(p_KL_K=np.asarray(c.p_KM_K_m, dtype=float).reshape(1, 3), mass_kg=np.ones(1))


def unit_responses(candidates, points_K, weights: dict, max_order: int, R_WK=None) -> np.ndarray:
    """U (P, m) complex [g/kg]: the pair's differential C₁ at each point per kilogram of each candidate
    (``weights``: the A and B P1 weights of :func:`eptest_drake.capsule.interior_map.map_bodies`)."""
    P = np.asarray(points_K, dtype=float).reshape(-1, 3)
    cols = []
    for c in candidates:
        L = candidate_lumps(c)
        r = p1_at(L.p_KL_K, L.mass_kg, P, {"A": weights["A"], "B": weights["B"]}, max_order, R_WK=R_WK)
        cols.append((r["A"] - r["B"]).sum(axis=1))
    return np.stack(cols, axis=1) if cols else np.zeros((P.shape[0], 0), dtype=complex)


def solve_masses(C0, U, lo, hi, sample_weights=None) -> np.ndarray:
    """The bounded least-squares masses (m,) [kg] minimising Σ w |C0 + U m|² with lo ≤ m ≤ hi (module
    docstring); ``C0`` (P,) and ``U`` (P, m) complex."""
    C0 = np.asarray(C0, dtype=complex).reshape(-1)
    U = np.asarray(U, dtype=complex).reshape(C0.size, -1)
    w = np.ones(C0.size) if sample_weights is None else np.asarray(sample_weights, dtype=float)
    sw = np.sqrt(w)
    Ar = np.concatenate([(U * sw[:, None]).real, (U * sw[:, None]).imag])
    b = -np.concatenate([(C0 * sw).real, (C0 * sw).imag])
    scale = np.linalg.norm(Ar, axis=0)
    scale[scale == 0] = 1.0
    s = max(np.linalg.norm(b), 1e-300)
    res = lsq_linear(Ar / scale / s, b / s, bounds=(np.asarray(lo, float) * scale, np.asarray(hi, float) * scale),
                     method="trf", tol=1e-13, lsmr_tol="auto", max_iter=2000)
    return res.x / scale


def compensate(cfg, C0, points_K, weights: dict, R_WK=None, sample_weights=None) -> dict:
    """Choose the masses of ``gravity.compensation.candidates`` for the samples ``points_K`` (P, 3) where the
    capsule alone gives the pair's differential ``C0`` (P,) [g].  Returns ``masses_kg``, ``bounds_kg``, the
    differential before and after (``before``/``after``: ``rms_g``, ``max_g`` over the samples) and the arrays
    ``U`` (P, m) and ``C_after`` (P,)."""
    cands = cfg.gravity.compensation.candidates
    U = unit_responses(cands, points_K, weights, cfg.gravity.max_order, R_WK=R_WK)
    lo = np.array([c.mass_min_kg for c in cands], dtype=float)
    hi = np.array([c.mass_max_kg for c in cands], dtype=float)
    m = solve_masses(C0, U, lo, hi, sample_weights)
    after = np.asarray(C0) + U @ m

    def stats(c):
        a = np.abs(c)
        return {"rms_g": float(np.sqrt(np.mean(a * a))), "max_g": float(a.max())}
    return {"masses_kg": m.tolist(), "bounds_kg": [[float(a), float(b)] for a, b in zip(lo, hi)],
            "before": stats(C0), "after": stats(after), "U": U, "C_after": after}
