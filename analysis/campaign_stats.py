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

__all__ = ["Z95", "combine", "eta_95", "falls_needed", "n_grid", "summarize_campaign"]

#: The two-sided 95 % point of the standard normal (a Gaussian estimate x̂ ± σ bounds |x| by |x̂| + Z95 σ),
#: from scipy.stats.
Z95 = float(stats.norm.ppf(0.975))


def combine(etas: Sequence[float], sigmas: Sequence[float]) -> dict:
    """The inverse-variance weighted mean of N estimates: ``{"eta_estimate": Σ w η̂ / Σ w,
    "eta_uncertainty_statistical": 1/√Σw, "chi2": Σ w (η̂ − η̄)², "dof": N − 1, "birge_ratio": √(χ²/dof),
    "eta_uncertainty": 1/√Σw × max(1, Birge ratio)}`` with w = 1/σ²: the uncertainty grows with the scatter
    when the falls disagree by more than their σ (the releases' fall-to-fall spread), and is never below the
    σ's own (N = 1: the one fall's).

    Source: textbook weighted least squares of a constant (the Birge ratio scaling for an external scatter).
    Tested in: tests/test_campaign.py::test_combination_closed_forms
    """
    eta = np.asarray(etas, float)
    s = np.asarray(sigmas, float)
    if eta.size == 0 or eta.shape != s.shape or not np.all(s > 0):
        raise ValueError("combine: one positive sigma per estimate, at least one estimate")
    w = 1.0 / s ** 2
    mean = float(np.sum(w * eta) / np.sum(w))
    stat = float(1.0 / math.sqrt(np.sum(w)))
    chi2 = float(np.sum(w * (eta - mean) ** 2))
    dof = int(eta.size - 1)
    birge = math.sqrt(chi2 / dof) if dof > 0 else 1.0
    return {"eta_estimate": mean, "eta_uncertainty_statistical": stat, "chi2": chi2, "dof": dof,
            "birge_ratio": birge, "eta_uncertainty": stat * max(1.0, birge)}


def eta_95(n, sigma_1: float, bias: float):
    """The η a campaign of n falls bounds at 95 %: |b| + Z95 σ_1/√n (σ_1 the per-fall σ, b the common bias,
    not averaged down; n scalar or array)."""
    return abs(float(bias)) + Z95 * float(sigma_1) / np.sqrt(np.asarray(n, float))


def falls_needed(goal: float, sigma_1: float, bias: float, max_falls: int) -> Optional[int]:
    """The smallest N with :func:`eta_95` (N) ≤ ``goal``: ⌈(Z95 σ_1/(goal − |b|))²⌉; None when the bias alone
    reaches the goal (no N suffices) or N would exceed ``max_falls``.

    Source: closed form (inverting |b| + Z95 σ_1/√N ≤ goal).
    Tested in: tests/test_campaign.py::test_combination_closed_forms
    """
    room = float(goal) - abs(float(bias))
    if room <= 0:
        return None
    n = max(1, math.ceil((Z95 * float(sigma_1) / room) ** 2 * (1.0 - 1e-12)))
    return n if n <= max_falls else None


def n_grid(max_falls: int, points: int = 40) -> list:
    """Campaign sizes from 1 to ``max_falls`` for the η_95(N) curve (distinct, about geometric)."""
    return sorted({int(round(v)) for v in np.geomspace(1, max(1, int(max_falls)), points)})


def summarize_campaign(falls: Sequence[dict], reference: dict, *, goal: float, max_falls: int) -> dict:
    """The campaign's result from its falls' results (each ``{"eta_estimate", "eta_uncertainty",
    "eta_injected", "attitude_bias_eta", ...}``) and the reference fall's: ``combined`` (:func:`combine` of
    the falls), ``systematic`` (``eta_bias`` b = ``fall_bias_eta`` η̂_ref − η_injected + ``attitude_bias_eta``
    the reference estimate's move with the estimated attitude's template, and its σ), ``attitude`` (that move
    on the reference fall and its mean and RMS over the falls), ``statistical`` (``per_fall_sigma_eta``
    σ_1 = √N × the combined σ, ``combined_sigma_eta``), ``eta_95`` (at this N: |b| + Z95 × combined σ),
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
    grid = n_grid(max_falls)
    err = comb["eta_estimate"] - inj
    return {"combined": comb,
            "systematic": {"eta_bias": b, "eta_uncertainty": s_ref, "fall_bias_eta": b_fall,
                           "attitude_bias_eta": b_att,
                           "source": "the noise-free fall at the distributions' centres: eta_hat - eta_injected, "
                                     "plus its estimate's move when the template is built from the estimated attitude"},
            "attitude": {"reference_bias_eta": b_att, "mean_bias_eta": float(np.mean(att)),
                         "rms_bias_eta": float(np.sqrt(np.mean(np.square(att))))},
            "statistical": {"per_fall_sigma_eta": sigma_1, "combined_sigma_eta": comb["eta_uncertainty"]},
            "eta_95": float(eta_95(n, sigma_1, b)),
            "eta_95_vs_n": [{"falls": k, "eta_95": float(v)} for k, v in zip(grid, eta_95(grid, sigma_1, b))],
            "falls_needed_for_goal": falls_needed(goal, sigma_1, b, max_falls), "goal_eta": float(goal),
            "eta_injected": inj, "error_vs_injected": err,
            "pull": (err - b_fall) / math.hypot(comb["eta_uncertainty"], s_ref)}
