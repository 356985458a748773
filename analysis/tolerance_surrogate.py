"""The joint tolerances' quadratic surrogate of η̂ and what follows from it: Sobol' indices (SALib, and their
closed forms), the 95 % systematic over the tolerance distributions, the joint allocation and the one-at-a-time
limits (``eptest-drake tolerances``, ``docs/tolerances.md``).

The surrogate of the change of the EP estimate with the tolerances δ = p − p_0 (n,), in each tolerance's units:

    Δη̂(δ) = Σ_i g_i δ_i + ½ Σ_i H_ii δ_i² + Σ_{i<j} H_ij δ_i δ_j,

g (n,) the sensitivities ∂η̂/∂p_i [1/unit_i], H (n, n) symmetric the second derivatives [1/(unit_i unit_j)], from
full falls (:mod:`.tolerance_falls`).  Each δ_i is independent, zero-mean and symmetric: ``normal`` (σ_i = w_i) or
``uniform`` (± w_i, σ_i² = w_i²/3).

Joint allocation (the "common factor" rule): every width is scaled by one factor λ, δ = λ w ⊙ u with u the
standardised draws, and λ* is where the combined 95 % systematic, the 95 % quantile of |Δη̂| over the joint
distribution, meets the allocation A; each tolerance's joint limit is λ* w_i (σ for a normal, the half-width for a
uniform tolerance).  Its one-at-a-time limit is the width it may have alone (every other at nominal) for its own
95 % systematic to meet A: how a sweep of one tolerance at a time sets a limit.

Source: the Sobol'/Hoeffding variance decomposition (Sobol', Math. Comput. Simul. 55 (2001) 271) of a quadratic
form in independent symmetric inputs (module :func:`closed_form_sobol`); Saltelli's and Jansen's estimators as
SALib implements them (Herman and Usher, J. Open Source Softw. 2 (2017) 97).
Tested in: tests/test_tolerances.py::test_salib_indices_match_the_closed_forms_of_a_product_term,
tests/test_tolerances.py::test_allocation_of_a_linear_surrogate_matches_its_closed_form
"""

from __future__ import annotations

import math
from typing import Optional, Sequence

import numpy as np
from scipy.optimize import brentq

__all__ = ["Quadratic", "input_variance", "closed_form_sobol", "salib_sobol", "standard_draws", "q95_abs",
           "allocation_scale", "joint_limits", "one_at_a_time_limits", "closed_form_linear_limit", "Z95"]

#: the two-sided 95 % point of a standard normal
Z95 = 1.959963984540054


class Quadratic:
    """Δη̂(δ) = g·δ + ½ δᵀHδ (module docstring): ``g`` (n,), ``H`` (n, n) symmetric (its diagonal the pure
    second derivatives)."""

    def __init__(self, g, H):
        self.g = np.asarray(g, float)
        self.H = np.asarray(H, float)
        n = self.g.size
        if self.H.shape != (n, n) or not np.allclose(self.H, self.H.T, rtol=0, atol=0):
            raise ValueError("Quadratic: H must be a symmetric (n, n) matrix")

    def __call__(self, X) -> np.ndarray:
        """Δη̂ at the rows of ``X`` (m, n) [1]."""
        X = np.atleast_2d(np.asarray(X, float))
        return X @ self.g + 0.5 * np.einsum("mi,ij,mj->m", X, self.H, X)

    def parts(self, X):
        """(linear part g·δ, quadratic part ½ δᵀHδ) at the rows of ``X``, each (m,)."""
        X = np.atleast_2d(np.asarray(X, float))
        return X @ self.g, 0.5 * np.einsum("mi,ij,mj->m", X, self.H, X)


def input_variance(kind: str, width: float) -> tuple:
    """(Var δ, Var δ²) of one tolerance: ``normal`` (σ = width): (σ², 2σ⁴); ``uniform`` (± width):
    (w²/3, 4w⁴/45).

    Source: textbook moments (normal: E δ⁴ = 3σ⁴; uniform on ±w: E δ² = w²/3, E δ⁴ = w⁴/5).
    Tested in: tests/test_tolerances.py::test_salib_indices_match_the_closed_forms_of_a_product_term
    """
    w = float(width)
    if kind == "normal":
        return w ** 2, 2.0 * w ** 4
    if kind == "uniform":
        return w ** 2 / 3.0, 4.0 * w ** 4 / 45.0
    raise ValueError(f"unknown tolerance kind {kind!r}")


def closed_form_sobol(surr: Quadratic, kinds: Sequence[str], widths) -> Optional[dict]:
    """First- and total-order Sobol' indices of the quadratic ``surr`` over independent zero-mean symmetric
    tolerances (``kinds``, ``widths``): with s_i² = Var δ_i and κ_i = Var δ_i²,

        V_i = g_i² s_i² + ¼ H_ii² κ_i,   V_ij = H_ij² s_i² s_j² (i ≠ j),   V = Σ_i V_i + Σ_{i<j} V_ij,
        S_i = V_i / V,   S_Ti = (V_i + Σ_{j≠i} V_ij) / V

    (E[Δη̂ | δ_i] = g_i δ_i + ½ H_ii δ_i² + const; the product terms are orthogonal to every function of one
    variable, and the cross moment E δ_i³ vanishes by symmetry).  Returns ``{"S1", "ST" (n,), "V", "V_pair"
    (n, n)}`` or None when V = 0.

    Source: the Hoeffding decomposition of a quadratic form (module docstring).
    Tested in: tests/test_tolerances.py::test_salib_indices_match_the_closed_forms_of_a_product_term
    """
    s2, kap = np.array([input_variance(k, w) for k, w in zip(kinds, widths)]).T
    g, H = surr.g, surr.H
    Vi = g ** 2 * s2 + 0.25 * np.diag(H) ** 2 * kap
    Vp = H ** 2 * np.outer(s2, s2)
    np.fill_diagonal(Vp, 0.0)
    V = float(Vi.sum() + 0.5 * Vp.sum())
    if not V > 0:
        return None
    return {"S1": Vi / V, "ST": (Vi + Vp.sum(axis=1)) / V, "V": V, "V_pair": Vp}


def salib_sobol(surr: Quadratic, kinds: Sequence[str], widths, *, n_base: int, seed: int,
                names: Optional[Sequence[str]] = None) -> Optional[dict]:
    """First- and total-order Sobol' indices of ``surr`` by SALib: Saltelli's sample of the Sobol' sequence
    (``SALib.sample.sobol.sample``, ``n_base`` (D + 2) points, scrambled with ``seed``) over the tolerances'
    distributions (``norm`` with σ = width, ``unif`` on ± width), ``SALib.analyze.sobol.analyze`` on the
    surrogate's values.  Returns ``{"S1", "ST", "S1_conf", "ST_conf" (n,) (95 % bootstrap half-widths),
    "n_evaluations"}`` or None when the surrogate is constant.

    Tested in: tests/test_tolerances.py::test_salib_indices_match_the_closed_forms_of_a_product_term
    """
    from SALib.analyze import sobol as sobol_analyze     # Deferred: SALib imports pandas (about a second)
    from SALib.sample import sobol as sobol_sample       # Deferred: as above

    n = len(kinds)
    names = list(names) if names is not None else [f"p{i}" for i in range(n)]
    bounds = [[0.0, float(w)] if k == "normal" else [-float(w), float(w)] for k, w in zip(kinds, widths)]
    problem = {"num_vars": n, "names": names, "bounds": bounds,
               "dists": ["norm" if k == "normal" else "unif" for k in kinds]}
    X = sobol_sample.sample(problem, int(n_base), calc_second_order=False, scramble=True, seed=int(seed))
    Y = surr(X)
    if not np.ptp(Y) > 0:
        return None
    Si = sobol_analyze.analyze(problem, Y, calc_second_order=False, num_resamples=200, conf_level=0.95,
                               seed=int(seed), print_to_console=False)
    return {"S1": np.asarray(Si["S1"], float), "ST": np.asarray(Si["ST"], float),
            "S1_conf": np.asarray(Si["S1_conf"], float), "ST_conf": np.asarray(Si["ST_conf"], float),
            "n_evaluations": int(X.shape[0])}


def standard_draws(kinds: Sequence[str], n_draws: int, seed: int) -> np.ndarray:
    """(m, n) standardised draws, column i N(0, 1) for a ``normal`` tolerance and U(−1, 1) for a ``uniform`` one
    (× the width gives δ_i), from ``numpy.random.default_rng(seed)``."""
    rng = np.random.default_rng(int(seed))
    U = np.empty((int(n_draws), len(kinds)))
    for i, k in enumerate(kinds):
        U[:, i] = rng.standard_normal(int(n_draws)) if k == "normal" else rng.uniform(-1.0, 1.0, int(n_draws))
    return U


def q95_abs(values) -> float:
    """The 95 % quantile of |values| (the systematic the allocation bounds)."""
    return float(np.quantile(np.abs(np.asarray(values, float)), 0.95))


def allocation_scale(lin, quad, allocation: float) -> Optional[float]:
    """λ* > 0 where q95(|λ a + λ² b|) = ``allocation`` over the draws (a = g·δ and b = ½ δᵀHδ at the unit
    scale, each (m,)): the first crossing of a bracket grown by factors of 2 from λ = 1, then Brent's root.
    None when the surrogate is 0 on every draw (nothing limits the scale)."""
    a, b = np.asarray(lin, float), np.asarray(quad, float)
    if not (np.any(a != 0) or np.any(b != 0)):
        return None

    def excess(lam):
        return q95_abs(lam * a + lam * lam * b) - allocation

    lo, hi = 1.0, 1.0
    if excess(1.0) < 0:
        while excess(hi) < 0:
            lo, hi = hi, hi * 2.0
            if hi > 1e30:
                return None
    else:
        while excess(lo) >= 0:
            hi, lo = lo, lo / 2.0
            if lo < 1e-30:
                return 0.0
    return float(brentq(excess, lo, hi, xtol=1e-12 * hi, rtol=1e-10))


def joint_limits(surr: Quadratic, widths, U: np.ndarray, allocation: float) -> dict:
    """The common-factor allocation (module docstring) on the standardised draws ``U`` (m, n): ``{"scale" λ*,
    "limits" (n,) λ* w_i, "q95_at_unit" (the 95 % systematic at the configured widths)}`` (limits None when
    nothing limits the scale).

    Tested in: tests/test_tolerances.py::test_allocation_of_a_linear_surrogate_matches_its_closed_form
    """
    w = np.asarray(widths, float)
    lin, quad = surr.parts(U * w)
    lam = allocation_scale(lin, quad, allocation)
    return {"scale": lam, "limits": None if lam is None else lam * w, "q95_at_unit": q95_abs(lin + quad)}


def one_at_a_time_limits(surr: Quadratic, widths, U: np.ndarray, allocation: float) -> list:
    """Per tolerance i, the width it may have alone (every other δ_j = 0) for q95(|g_i δ_i + ½ H_ii δ_i²|) to
    meet ``allocation`` on the draws ``U[:, i]``; None when that tolerance alone has no effect (g_i = H_ii = 0).
    For H_ii = 0 this is A / (1.96 |g_i|) for a normal tolerance (its σ) and A / (0.95 |g_i|) for a uniform one
    (its half-width).

    Tested in: tests/test_tolerances.py::test_allocation_of_a_linear_surrogate_matches_its_closed_form
    """
    out = []
    w = np.asarray(widths, float)
    for i in range(w.size):
        x = U[:, i] * w[i]
        lam = allocation_scale(surr.g[i] * x, 0.5 * surr.H[i, i] * x * x, allocation)
        out.append(None if lam is None else float(lam * w[i]))
    return out


def closed_form_linear_limit(kind: str, g: float, allocation: float) -> float:
    """The one-at-a-time limit of a linear tolerance: A / (1.96 |g|) (normal, σ) or A / (0.95 |g|) (uniform,
    half-width) — the 95 % quantile of |g δ| is 1.96 |g| σ and 0.95 |g| w."""
    return allocation / ((Z95 if kind == "normal" else 0.95) * abs(g)) if g != 0 else math.inf
