"""Confirm a design with the full analyses: the linear analysis of ``eptest-drake modes``, a free fall of the
full Diagram with its EP estimate (``eptest-drake simulate``) and the error budget (``eptest-drake budget``).

The optimiser's margin comes from the same Drake linearisation as the linear analysis; the fall checks what the
linear model cannot: the lines the spectrum actually shows near f_s and what the EP fit makes of them.
"""

from __future__ import annotations

import re
from typing import Callable, Optional

import numpy as np

from eptest_drake.config import Config, ConfigError

from .budget import error_budget, pair_differential
from .fall_analysis import analyse_record
from .linear_analysis import linear_analysis
from .simulate import noise_sigma_mc, run_fall

__all__ = ["confirm_design"]


def confirm_design(cfg: Config, *, budget: bool = True, gravity_result: Optional[dict] = None,
                   near_bins: float = 3.0, progress: Callable[[str], None] = lambda m: None,
                   budget_fn: Optional[Callable[..., dict]] = None) -> dict:
    """Run the linear analysis, one fall and (with ``budget``) the error budget on a design's configuration.

    ``budget_fn(cfg, gravity_result, progress=, modes=)``: the budget to confirm with (default
    :func:`~eptest_drake.analysis.budget.error_budget`, one fall's budget).  This is the hook for a budget over
    the distribution of release errors: any function returning the same keys (``total_eta``, ``total_sigma_eta``,
    ``total_upper_95_eta``, ``verdict``, ``total_linear_eta``, ``total_rss_eta``, ``goal_eta``, ``ok``,
    ``terms``) can replace it.

    ``gravity_result``: the gravity analysis' ``{"differential_P1_accel_g"}`` (computed if None; it does not
    depend on the spin rate or on C).  Returns a dict:

    - ``eta_estimate``, ``eta_uncertainty``: the EP fit of the fall (the readout-noise Monte Carlo added in
      quadrature when the sensor has noise, as ``simulate`` reports it); ``eta_injected``, ``duration_s`` [s];
    - ``modes``: ``closest_bins``, ``closest_line``, ``paper_closest_bins``, ``paper_condition``,
      ``precession_hz`` [Hz], ``spinner`` and ``direction`` (the linearised precession's sense: ``"prograde"``
      for the minor-axis package the search requires);
    - ``lines_near_signal``: the fitted lines of the fall within ``near_bins`` bins of f_s or 2 f_s (the
      harmonics of f_s themselves aside);
    - ``budget``: ``total_eta``, ``total_sigma_eta``, ``total_upper_95_eta``, ``verdict``, ``total_linear_eta``,
      ``total_rss_eta``, ``goal_eta``, ``ok``, ``terms`` [{``key``, ``term``, ``eta_equiv``, ``sigma_eta``}] (None
      without ``budget``; ``{"refused": why}`` when the record is too short for the design's λ and f_s).
    """
    progress("design: confirming the chosen design (linear analysis)")
    la = linear_analysis(cfg)
    comm = la["commensurability"]
    progress(f"design: confirming the chosen design (a {cfg.simulation.duration_s:g} s fall)")
    rec = run_fall(cfg, progress=None)
    ana = analyse_record(cfg, rec, modes=la)
    est = ana["estimate"]
    sigma = float(est.sigma)
    if cfg.sensor.white_noise_m_per_rthz > 0:
        mc = noise_sigma_mc(rec, ana["response"], cfg.release.spin_rate_hz, ana["lam_linear_hz"],
                            cfg.sensor.white_noise_m_per_rthz, elastic=ana["elastic"],
                            corner_hz=cfg.sensor.flicker_corner_hz, seed=cfg.sensor.noise_seed + 1)
        sigma = float(np.hypot(sigma, mc))
    T = float(rec.t[-1] - rec.t[0])
    f_s = float(cfg.release.spin_rate_hz)
    near = []
    for p in ana["peaks"]:
        if re.fullmatch(r"\d*f_s", p["label"]):
            continue                          # the spin's own harmonics are not lines that could mask it
        b = min(abs(p["frequency_hz"] - f_s), abs(p["frequency_hz"] - 2 * f_s)) * T
        if b <= near_bins:
            near.append({"label": p["label"], "frequency_hz": p["frequency_hz"], "amplitude_m": p["amplitude_m"],
                         "bins_from_signal": b})
    out = {"eta_estimate": float(est.eta), "eta_uncertainty": sigma, "eta_injected": float(rec.eta),
           "duration_s": T,
           "modes": {"closest_bins": comm["closest_bins"], "closest_line": comm["closest_line"]["name"],
                     "paper_closest_bins": comm["paper_closest_bins"], "paper_condition": comm["paper_condition"],
                     "precession_hz": la["precession"]["linearized_elastic_detector"]["body_frame_hz"],
                     "spinner": la["precession"]["spinner"],
                     "direction": la["precession"]["linearized_elastic_detector"]["direction"]},
           "lines_near_signal": near, "budget": None}
    if budget:
        g = pair_differential(cfg) if gravity_result is None else gravity_result
        try:
            b = (error_budget if budget_fn is None else budget_fn)(cfg, g, progress=progress, modes=la)
        except ConfigError as e:           # the record cannot tell the chosen design's λ from f_s
            progress(f"design: warning: no confirming budget: {e}")
            out["budget"] = {"refused": str(e)}
            return out
        out["budget"] = {"budget": getattr(budget_fn, "__name__", "error_budget") if budget_fn else "error_budget",
                         "total_eta": b["total_eta"], "total_sigma_eta": b["total_sigma_eta"],
                         "total_upper_95_eta": b["total_upper_95_eta"], "verdict": b["verdict"],
                         "total_linear_eta": b["total_linear_eta"], "total_rss_eta": b["total_rss_eta"],
                         "goal_eta": b["goal_eta"], "ok": b["ok"],
                         "terms": [{"key": t["key"], "term": t["term"], "eta_equiv": t["eta_equiv"],
                                    "sigma_eta": t["sigma_eta"]} for t in b["terms"]]}
    return out
