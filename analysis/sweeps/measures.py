"""What a scan case measures: the analyses of the commands the user names (``--measure modes,budget,simulate``),
each reduced to plain numbers (:func:`measure_case`), and the Dask task that runs them (:func:`measure_task`).

- ``modes``: :func:`~eptest_drake.analysis.linear_analysis.linear_analysis` (``eptest-drake modes``): the
  closest line to f_s or 2 f_s in bins (``closest_bins``, the commensurability margin) and the paper's
  (``paper_closest_bins``), λ and λ/f_s, the torsion modes at spin, the verdicts;
- ``simulate``: a free fall (:func:`~eptest_drake.analysis.simulate.run_fall`) and its EP fit
  (:func:`~eptest_drake.analysis.fall_analysis.analyse_record`, ``eptest-drake simulate``): η̂, its formal
  uncertainty, the peak |y_A − y_B|;
- ``budget``: :func:`~eptest_drake.analysis.budget.error_budget` (``eptest-drake budget``): the total with its σ
  and 95 % upper bound, and each term as an equivalent η; ``{"refused": why}`` for a case whose record is too
  short to tell λ from f_s (the budget's one-line refusal).

A case runs the configuration :func:`~.cases.effective_config` gives; the scan command hands it a base whose
sweep section keeps the ``simulation`` settings, so a case runs what the named command runs on that
configuration.  Results depend only on the configuration (bit-identical on any worker).
"""

from __future__ import annotations

import time
from typing import Dict, Sequence, Tuple

import numpy as np

from eptest_drake.analysis.budget import error_budget, pair_differential
from eptest_drake.analysis.fall_analysis import analyse_record
from eptest_drake.analysis.linear_analysis import linear_analysis
from eptest_drake.analysis.simulate import run_fall
from eptest_drake.config import Config, ConfigError

from .cases import SweepError, effective_config

__all__ = ["MEASURES", "MEASURE_VERSION", "HEADLINE", "check_measures", "measure_case", "measure_task"]

#: The analyses a scan can measure, in the order they run.
MEASURES = ("modes", "simulate", "budget")
#: Version of what :func:`measure_case` computes (part of the scan store's directory name).
MEASURE_VERSION = "scan-measures-1"
#: measure → (key, label) of the numbers the scan's figure draws.
HEADLINE: Dict[str, Tuple[Tuple[str, str], ...]] = {
    "modes": (("closest_bins", "closest line to f_s, 2 f_s [bins]"),
              ("paper_closest_bins", "closest paper line [bins]"), ("lambda_over_fs", "λ / f_s"),
              ("common_torsion_hz", "common torsion at spin [Hz]")),
    "simulate": (("eta_estimate", "EP estimate η̂"), ("eta_uncertainty", "σ(η̂)"),
                 ("peak_dy_m", "peak |y_A − y_B| [m]")),
    "budget": (("total_upper_95_eta", "budget total η, 95 % upper bound"), ("dynamics_eta", "dynamics term η"),
               ("earth_gradient_eta", "Earth-gradient term η")),
}


def check_measures(text: str) -> Tuple[str, ...]:
    """``"modes,budget"`` → ``("modes", "budget")`` in :data:`MEASURES` order; a one-line error naming
    ``--measure`` for an unknown or empty name."""
    names = [s.strip() for s in str(text).split(",")]
    bad = [n for n in names if n not in MEASURES]
    if not names or bad:
        raise SweepError(f"--measure: unknown analysis {', '.join(map(repr, bad)) or repr(text)} "
                         f"(known: {', '.join(MEASURES)})")
    return tuple(m for m in MEASURES if m in names)


def _modes(la: dict) -> dict:
    comm, prec = la["commensurability"], la["precession"]
    tors = {m.label: float(m.frequency_hz) for m in la["spin"] if "torsion" in m.label}
    return {"closest_bins": comm["closest_bins"], "closest_line": comm["closest_line"]["name"],
            "paper_closest_bins": comm["paper_closest_bins"], "ok": comm["ok"],
            "paper_condition": comm["paper_condition"], "num_flagged": len(comm["flagged"]),
            "lambda_hz": prec["linearized_elastic_detector"]["body_frame_hz"],
            "lambda_over_fs": prec["linearized_elastic_detector"]["body_frame_hz"] / prec["spin_hz"],
            "spinner": prec["spinner"], "torsion_min_hz": min(tors.values()) if tors else None,
            "differential_torsion_hz": tors.get("differential torsion"),
            "common_torsion_hz": tors.get("common torsion")}


def _simulate(cfg: Config, la: dict) -> dict:
    rec = run_fall(cfg, progress=None, record_states=False)
    est = analyse_record(cfg, rec, modes=la)["estimate"]
    return {"eta_estimate": float(est.eta), "eta_uncertainty": float(est.sigma), "eta_injected": float(rec.eta),
            "eta_error": float(est.eta - rec.eta), "peak_dy_m": float(np.abs(rec.dy).max()),
            "duration_s": float(rec.t[-1])}


def _budget(cfg: Config, la: dict) -> dict:
    try:
        b = error_budget(cfg, pair_differential(cfg), modes=la)
    except ConfigError as e:                 # a record too short to tell λ from f_s: this case has no budget
        return {"refused": str(e)}
    t = {x["key"]: x for x in b["terms"]}
    return {"total_eta": b["total_eta"], "total_sigma_eta": b["total_sigma_eta"],
            "total_upper_95_eta": b["total_upper_95_eta"],
            "total_95_over_releases_eta": b["total_95_over_releases_eta"],
            "total_linear_eta": b["total_linear_eta"], "total_rss_eta": b["total_rss_eta"], "ok": b["ok"],
            "goal_eta": b["goal_eta"], "capsule_eta": t["capsule_engine"]["eta_equiv"],
            "capsule_diagram_eta": t["capsule_diagram"]["eta_equiv"], "dynamics_eta": t["dynamics"]["eta_equiv"],
            "earth_gradient_eta": t["earth_gradient"]["eta_equiv"],
            "earth_gradient_tilt_95_eta": t["earth_gradient_tilt"]["eta_95_over_releases"],
            "noise_eta": t["noise"]["eta_equiv"], "max_sensor_noise_m_per_rthz": b["max_sensor_noise_m_per_rthz"]}


def measure_case(cfg: Config, measures: Sequence[str]) -> dict:
    """``{measure: {numbers}}`` for the named analyses (see the module docstring) on ``cfg``."""
    la = linear_analysis(cfg)
    out = {}
    for m in MEASURES:
        if m in measures:
            out[m] = {"modes": lambda: _modes(la), "simulate": lambda: _simulate(cfg, la),
                      "budget": lambda: _budget(cfg, la)}[m]()
    return out


def measure_task(payload: dict, measures: Sequence[str] = ("modes",)) -> dict:
    """The Dask task of a scan (the engine's ``task``; bind ``measures`` with :func:`functools.partial`):
    ``{"result": measure_case(effective config), "wall_s"}``."""
    t0 = time.perf_counter()
    cfg = effective_config(payload["config_yaml"], payload["overrides"], payload["seed"])
    return {"result": measure_case(cfg, measures), "wall_s": time.perf_counter() - t0}
