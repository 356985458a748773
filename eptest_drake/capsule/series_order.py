"""The pair's differential P1 near the capsule's walls: the multipole series with its order raised until it
converges, and the brute-force sum where it does not.

Frames and units: K the capsule; the spin axis Bx along Kx (R_KB(φ) = Rx(φ), as in
:mod:`eptest_drake.engines.gravity`); positions [m], accelerations [g] (complex P1 coefficients C₁ on the
sensitive axis y, :mod:`eptest_drake.model.p1_field`).

The map evaluates the series at ``gravity.max_order`` where the bodies' bounding radius is at most
``gravity.map.max_series_ratio`` of the distance to the nearest lump.  Nearer the walls the terms fall more slowly
(by about that ratio per order), so a fixed order is not enough there.  :class:`WallSeries` evaluates the same
series at the orders K₀ + 2, K₀ + 4, … ≤ ``gravity.map.max_series_order``: the capsule's Taylor coefficients are
computed once at the highest order (those of lower degree are the same numbers), and the bodies' integrals are
rotated about x by the binomial expansion of (c y − s z)^q (s y + c z)^r, O(n⁵) per angle instead of the general
tensor rotation's 3^n.  The value is accepted at the first order whose change from two orders less is at most
``gravity.map.series_tolerance`` of it; else the brute-force sum (every body quadrature node × every lump, no
expansion: :func:`eptest_drake.model.multipole.wrench_brute_force`) gives it, with ``brute_force_nodes`` nodes per
axis and 2 (K_max + 2) spin angles.

Source: the multipole series of :mod:`eptest_drake.model.multipole` (the paper's "Gravitational Model"); the
binomial theorem for the rotated monomials; Newton's law summed pairwise for the brute force.
Tested in: tests/test_interior_map.py::test_x_rotated_integrals_match_the_tensor_rotation,
tests/test_interior_map.py::test_rim_diagonal_beyond_the_trusted_ratio_agrees_with_brute_force.
"""

from __future__ import annotations

from math import comb

import numpy as np

from eptest_drake.model.constants import STANDARD_GRAVITY
from eptest_drake.model.field_kernel import coefficients_at, nearest_lump_distance
from eptest_drake.model.harmonics import harmonic_coefficients, spin_angles
from eptest_drake.model.p1_field import rotate_coefficients
from eptest_drake.model.multipole import PotentialDerivatives, rotations_about_x, wrench_brute_force, wrench_by_order
from eptest_drake.schema.sections import pair_proof_masses
from eptest_drake.shapes import body_from_config, bounding_radius, quadrature_from_config

__all__ = ["x_rotated_integrals", "WallSeries"]


def x_rotated_integrals(J: np.ndarray, phi) -> np.ndarray:
    """The integrals J[p, q, r] = ∫ x^p y^q z^r dm ((n+1,)³, body frame) expressed in K for the rotations
    Rx(φ) about x: (B, n+1, n+1, n+1) for ``phi`` (B,) [rad]; entries with p + q + r > n are 0.

    (Rρ)_y = c y − s z and (Rρ)_z = s y + c z, so J_K[p, q, r] = Σ_{i ≤ q, j ≤ r} C(q, i) C(r, j) c^i (−s)^(q−i)
    s^j c^(r−j) J[p, i + j, q + r − i − j].
    """
    J = np.asarray(J, dtype=float)
    n = J.shape[0] - 1
    phi = np.atleast_1d(np.asarray(phi, dtype=float))
    c, s = np.cos(phi), np.sin(phi)
    cp = c[:, None] ** np.arange(n + 1)[None]                  # (B, n+1) powers
    sp = s[:, None] ** np.arange(n + 1)[None]
    msp = (-s)[:, None] ** np.arange(n + 1)[None]
    out = np.zeros((phi.size, n + 1, n + 1, n + 1))
    for q in range(n + 1):
        for r in range(n + 1 - q):
            pmax = n - q - r
            acc = np.zeros((phi.size, pmax + 1))
            for i in range(q + 1):
                for j in range(r + 1):
                    w = comb(q, i) * comb(r, j) * cp[:, i] * msp[:, q - i] * sp[:, j] * cp[:, r - j]
                    acc += w[:, None] * J[None, :pmax + 1, i + j, q + r - i - j]
            out[:, :pmax + 1, q, r] = acc
    return out


class WallSeries:
    """The pair's differential C₁ [g] at points where the fixed-order series is not trusted (module docstring).

    ``cfg``: the configuration (``gravity.max_order`` K₀, ``gravity.spin_angles``, ``gravity.map``);
    ``lumps``: the capsule's lumps.  The bodies' integrals at each order are built on first use.
    """

    def __init__(self, cfg, lumps):
        g = cfg.gravity
        self.cfg, self.lumps = cfg, lumps
        self.K0, self.K_max = int(g.max_order), int(max(g.map.max_series_order, g.max_order))
        self.tol = float(g.map.series_tolerance)
        pair = pair_proof_masses(cfg.detector)
        self.bodies = {k: (f"detector.{k}.shape", pair[k]) for k in ("A", "B")}
        self.radius_m = max(bounding_radius(pm, name) for name, pm in self.bodies.values())
        self._J = {}
        self._n_ang = max(int(g.spin_angles), 2 * (self.K_max + 2))
        self._phi = spin_angles(self._n_ang)
        self._R = rotations_about_x(self._phi)

    def _integrals(self, key, K):
        if (key, K) not in self._J:
            name, pm = self.bodies[key]
            J_B = body_from_config(pm, K, name=name)
            self._J[(key, K)] = (x_rotated_integrals(J_B.truncated(K).J, self._phi), J_B.mass)
        return self._J[(key, K)]

    def _c1(self, A, key, K):
        J_K, mass = self._integrals(key, K)
        f_K, _ = wrench_by_order(PotentialDerivatives(A, np.zeros(3)), J_K, K)      # (B, K+1, 3) in K
        f_B = np.einsum("bji,bkj->bki", self._R, f_K)
        return harmonic_coefficients(f_B[:, :, 1], 2)[1] / mass / STANDARD_GRAVITY    # (K+1,) complex

    def series(self, p_K, R_WK=None) -> dict:
        """The series at K₀, K₀ + 2, … at one point ``p_K`` (3,) [m]: ``{"orders": [K…], "C1_g": [complex…],
        "converged_order": K or None, "C1": the accepted value or None}``.  ``R_WK`` (3, 3): the capsule's
        attitude in the frame W the spin axis keeps (None: W = K)."""
        A = coefficients_at(self.lumps.p_KL_K, self.lumps.mass_kg, np.asarray(p_K, float)[None], self.K_max + 1)
        A = (A if R_WK is None else rotate_coefficients(A, np.asarray(R_WK, float)[None]))[0]
        orders = list(range(self.K0, self.K_max + 1, 2))
        vals = [complex((self._c1(A, "A", K) - self._c1(A, "B", K)).sum()) for K in orders]
        for i in range(1, len(vals)):
            if abs(vals[i] - vals[i - 1]) <= self.tol * abs(vals[i]):
                return {"orders": orders, "C1_g": vals, "converged_order": orders[i], "C1": vals[i]}
        return {"orders": orders, "C1_g": vals, "converged_order": None, "C1": None}

    def brute_force(self, p_K, nodes_per_axis: int | None = None, R_WK=None) -> complex:
        """The differential C₁ [g] at ``p_K`` by the pairwise sum over quadrature nodes × lumps (no series)."""
        n = int(self.cfg.gravity.map.brute_force_nodes if nodes_per_axis is None else nodes_per_axis)
        R = self._R if R_WK is None else np.einsum("ji,bjk->bik", np.asarray(R_WK, float), self._R)   # R_KB
        c1 = {}
        for key, (name, pm) in self.bodies.items():
            P, w = quadrature_from_config(pm, n, name=name)
            F_B, _ = wrench_brute_force(self.lumps.p_KL_K, self.lumps.mass_kg, p_K, P, w, R)
            c1[key] = harmonic_coefficients(F_B[:, 1], 2)[1] / w.sum() / STANDARD_GRAVITY
        return complex(c1["A"] - c1["B"])

    def evaluate(self, p_K, R_WK=None) -> dict:
        """``{"C1": complex [g], "method": "series" | "brute force", "series_order": K or None,
        "series_ratio": bounding radius / nearest-lump distance}``; brute force only when the series does not
        converge and ``gravity.map.brute_force`` allows it (else ``C1`` is None)."""
        p = np.asarray(p_K, float)
        d = float(nearest_lump_distance(self.lumps.p_KL_K, p[None])[0])
        ratio = self.radius_m / d
        s = self.series(p, R_WK) if ratio < 1.0 else {"converged_order": None, "C1": None}
        if s["C1"] is not None:
            return {"C1": s["C1"], "method": "series", "series_order": s["converged_order"], "series_ratio": ratio}
        if not self.cfg.gravity.map.brute_force:
            return {"C1": None, "method": None, "series_order": None, "series_ratio": ratio}
        return {"C1": self.brute_force(p, R_WK=R_WK), "method": "brute force", "series_order": None, "series_ratio": ratio}
