"""What a campaign of falls says about η: the combined estimate of N falls, the bias common to all of them, the
η a campaign of N falls reaches at 95 % confidence and the N the goal needs (``docs/noise.md``).

Per fall i: η̂_i ± σ_i (:func:`~eptest_drake.analysis.ep_estimate.estimate_eta`: σ from the noise at f_s and
the junk in quadrature with the signal).  Statistical part (averages down): the noise and the fall-to-fall
scatter of the drawn releases.  Systematic part (common to all falls, does not average down): the bias b of the
noise-free reference fall at the distributions' centres, η̂_ref − η_injected.
"""

from __future__ import annotations

import math
from typing import Optional, Sequence

import numpy as np
from scipy import stats

__all__ = ["Z95", "combine", "eta_95", "falls_needed", "falls_needed_range", "n_grid", "summarize_campaign",
           "quantile_95"]

#: The two-sided 95 % point of the standard normal (a Gaussian estimate x̂ ± σ bounds |x| by |x̂| + Z95 σ).
Z95 = float(stats.norm.ppf(0.975))


def quantile_95(dof: Optional[int]) -> float:
    """The two-sided 95 % point: Student's t with ``dof`` degrees of freedom when σ is estimated from the
    falls, the normal's (:data:`Z95`) when ``dof`` is None (σ known)."""
    return Z95 if dof is None else float(stats.t.ppf(0.975, max(int(dof), 1)))


def combine(etas: Sequence[float], sigmas: Sequence[float]) -> dict:
    """The random-effects combination of N estimates η̂_i ± σ_i (DerSimonian–Laird): the falls scatter by their
    own σ_i and by a between-fall σ τ (the drawn releases), τ² = max(0, (Q − (N − 1)) / (Σw − Σw²/Σw)) with
    w = 1/σ², Q = Σ w (η̂ − η̄_w)² (Cochran's), and weights w* = 1/(σ_i² + τ²).  Returns ``{"eta_estimate":
    Σ w* η̂ / Σ w*, "eta_uncertainty": 1/√Σw*, "tau_eta": τ, "chi2": Q, "dof": N − 1, "birge_ratio": √(Q/dof),
    "eta_estimate_fixed_effect", "eta_uncertainty_statistical": 1/√Σw (the fixed-effect mean and σ),
    "method"}``.  Holds for heterogeneous σ_i (a multiplicative Birge scaling does not: it rescales the small σ
    with the large).

    Source: DerSimonian & Laird, Controlled Clinical Trials 7, 177 (1986); textbook weighted least squares.
    Tested in: tests/test_campaign.py::test_combination_closed_forms,
    tests/test_campaign.py::test_random_effects_against_a_monte_carlo_of_heterogeneous_falls
    """
    eta = np.asarray(etas, float)
    s = np.asarray(sigmas, float)
    if eta.size == 0 or eta.shape != s.shape or not np.all(s > 0):
        raise ValueError("combine: one positive sigma per estimate, at least one estimate")
    w = 1.0 / s ** 2
    fixed = float(np.sum(w * eta) / np.sum(w))
    stat = float(1.0 / math.sqrt(np.sum(w)))
    chi2 = float(np.sum(w * (eta - fixed) ** 2))
    dof = int(eta.size - 1)
    denom = float(np.sum(w) - np.sum(w ** 2) / np.sum(w))
    tau2 = max(0.0, (chi2 - dof) / denom) if dof > 0 and denom > 0 else 0.0
    ws = 1.0 / (s ** 2 + tau2)
    mean = float(np.sum(ws * eta) / np.sum(ws))
    return {"eta_estimate": mean, "eta_uncertainty": float(1.0 / math.sqrt(np.sum(ws))), "tau_eta": math.sqrt(tau2),
            "chi2": chi2, "dof": dof, "birge_ratio": math.sqrt(chi2 / dof) if dof > 0 else 1.0,
            "eta_estimate_fixed_effect": fixed, "eta_uncertainty_statistical": stat,
            "method": "random effects (DerSimonian-Laird)"}


def eta_95(n, sigma_1: float, bias: float, q: float = Z95):
    """The η a campaign of n falls bounds at 95 %: |b| + q σ_1/√n (σ_1 the per-fall σ, b the common bias, not
    averaged down; q the two-sided 95 % point, :func:`quantile_95`; n scalar or array)."""
    return abs(float(bias)) + float(q) * float(sigma_1) / np.sqrt(np.asarray(n, float))


def falls_needed(goal: float, sigma_1: float, bias: float, max_falls: int, q: float = Z95) -> Optional[int]:
    """The smallest N with :func:`eta_95` (N) ≤ ``goal``: ⌈(q σ_1/(goal − |b|))²⌉; None when the bias alone
    reaches the goal (no N suffices) or N would exceed ``max_falls``.

    Source: closed form (inverting |b| + q σ_1/√N ≤ goal).
    Tested in: tests/test_campaign.py::test_combination_closed_forms
    """
    room = float(goal) - abs(float(bias))
    if room <= 0:
        return None
    n = max(1, math.ceil((float(q) * float(sigma_1) / room) ** 2 * (1.0 - 1e-12)))
    return n if n <= max_falls else None


def falls_needed_range(goal: float, sigma_1: float, bias: float, max_falls: int, dof: int, q: float = Z95) -> list:
    """[low, high]: :func:`falls_needed` at the ends of σ_1's 95 % interval from ``dof`` degrees of freedom,
    σ_1 √(dof/χ²_{0.975}) … σ_1 √(dof/χ²_{0.025}) (a σ estimated from dof + 1 falls); an end is None where the
    goal is not reachable within ``max_falls``.

    Source: textbook (the χ² confidence interval of a normal variance).
    Tested in: tests/test_campaign.py::test_combination_closed_forms
    """
    d = max(int(dof), 1)
    lo = sigma_1 * math.sqrt(d / stats.chi2.ppf(0.975, d))
    hi = sigma_1 * math.sqrt(d / stats.chi2.ppf(0.025, d))
    return [falls_needed(goal, lo, bias, max_falls, q), falls_needed(goal, hi, bias, max_falls, q)]


def n_grid(max_falls: int, points: int = 40) -> list:
    """Campaign sizes from 1 to ``max_falls`` for the η_95(N) curve (distinct, about geometric)."""
    return sorted({int(round(v)) for v in np.geomspace(1, max(1, int(max_falls)), points)})


def summarize_campaign(falls: Sequence[dict], reference: dict, *, goal: float, max_falls: int) -> dict:
    """The campaign's result from its falls' results (each ``{"eta_estimate", "eta_uncertainty",
    "eta_injected", "attitude_bias_eta", ...}``) and the reference fall's: ``combined`` (:func:`combine` of
    the falls), ``systematic`` (``eta_bias`` b = ``fall_bias_eta`` η̂_ref − η_injected + ``attitude_bias_eta``
    the reference estimate's move with the estimated attitude's template, and its σ), ``attitude`` (that move
    on the reference fall and its mean and RMS over the falls), ``statistical`` (``per_fall_sigma_eta``
    σ_1 = √N × the combined σ, ``combined_sigma_eta``), ``eta_95`` (at this N: |b| + q × combined σ, q Student's
    t with N − 1 dof for N ≥ 2, the normal's for one fall; ``eta_95_method`` names it),
    ``falls_needed_range`` (:func:`falls_needed_range`),
    ``eta_95_vs_n`` ([{"falls", "eta_95"}] on :func:`n_grid`), ``falls_needed_for_goal``, ``goal_eta``,
    ``error_vs_injected`` (η̄ − η_injected) and ``pull`` ((η̄ − η_injected − b_fall)/√(σ² + σ_ref²): the
    combined estimate, made with the true attitude, against the injected η and the falls' bias, in σ)."""
    etas = [f["eta_estimate"] for f in falls]
    sig = [f["eta_uncertainty"] for f in falls]
    comb = combine(etas, sig)
    n = len(falls)
    inj = float(falls[0]["eta_injected"])
    b_fall = float(reference["eta_estimate"]) - float(reference["eta_injected"])
    b_att = float(reference.get("attitude_bias_eta", 0.0))
    b = b_fall + b_att
    s_ref = float(reference["eta_uncertainty"])
    att = [float(f.get("attitude_bias_eta", 0.0)) for f in falls]
    sigma_1 = comb["eta_uncertainty"] * math.sqrt(n)
    # σ_1 comes from the falls (their between-fall σ τ is estimated from their scatter, even when it comes out
    # zero): Student's t with N − 1 dof for N ≥ 2 (no switch at τ = 0, where the estimate moves continuously)
    dof = comb["dof"] if comb["dof"] > 0 else None
    q = quantile_95(dof)
    method = (f"|b| + t(0.975, {dof}) sigma_1/sqrt(N), sigma_1 from the falls (random effects, tau from their "
              f"scatter)" if dof else "|b| + z(0.975) sigma_1/sqrt(N), one fall: its own sigma")
    grid = n_grid(max_falls)
    res_rms = float(np.sqrt(np.mean([float(f.get("template_sigma_eta", 0.0)) ** 2 for f in falls])))
    err = comb["eta_estimate"] - inj
    return {"combined": comb,
            "systematic": {"eta_bias": b, "eta_uncertainty": s_ref, "fall_bias_eta": b_fall,
                           "attitude_bias_eta": b_att,
                           # what the gradient template leaves in each fall: a systematic with its bound
                           "template_residual_rms_eta": res_rms, "template_residual_95_eta": Z95 * res_rms,
                           "source": "the noise-free fall at the distributions' centres: eta_hat - eta_injected, "
                                     "plus its estimate's move when the template is built from the estimated attitude"},
            "attitude": {"reference_bias_eta": b_att, "mean_bias_eta": float(np.mean(att)),
                         "rms_bias_eta": float(np.sqrt(np.mean(np.square(att))))},
            "statistical": {"per_fall_sigma_eta": sigma_1, "combined_sigma_eta": comb["eta_uncertainty"]},
            "eta_95": float(eta_95(n, sigma_1, b, q)), "eta_95_method": method, "eta_95_quantile": q,
            "eta_95_vs_n": [{"falls": k, "eta_95": float(v)} for k, v in zip(grid, eta_95(grid, sigma_1, b, q))],
            "falls_needed_for_goal": falls_needed(goal, sigma_1, b, max_falls, q),
            "falls_needed_range": falls_needed_range(goal, sigma_1, b, max_falls, max(n - 1, 1), q),
            "goal_eta": float(goal),
            "eta_injected": inj, "error_vs_injected": err,
            "pull": (err - b_fall) / math.hypot(comb["eta_uncertainty"], s_ref)}
