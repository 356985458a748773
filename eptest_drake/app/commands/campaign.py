"""``eptest-drake campaign [--falls N] [--eta X] [--no-noise] [--workers N] [--scheduler ADDRESS]``: N full
Diagram falls, each with its own release drawn from the ``campaign`` section's distributions and its own noise
realisation (the instrument's noise, ``noise``, on unless ``--no-noise``), and a noise-free reference fall at the
distributions' centres; each fall's η̂ ± σ, the combined estimate, the systematic part common to all falls
against the statistical part, the η a campaign reaches at 95 % against N and the N the goal needs
(:mod:`eptest_drake.analysis.campaign`, :mod:`eptest_drake.analysis.campaign_stats`).

The falls are cases of the sweeps' Dask engine and store (a local cluster, or ``--scheduler``; results
identical for any number of workers; resumable after a kill: the store is ``campaign.store_dir`` or
``<out>/campaign_store``, keyed on everything that determines a fall).  Outputs in ``out_dir``:

- ``campaign.json`` (everything returned; strict JSON with provenance), ``campaign.csv`` (one row per fall);
- ``fig_campaign_eta.png``: η̂ per fall with its 1 σ bar, the injected η, the combined estimate ± σ and the
  reference fall's bias; ``fig_campaign_sensitivity.png``: η_95 against N with the goal and the campaign's N;
- ``fig_noise_asd.png``: the model ASD of the differential channel with its parts (readout, Brownian force of
  A and of B) against the measured spectrum of one noisy fall with its lines (figures in ``--format``).
"""

from __future__ import annotations

import copy
import csv
from pathlib import Path
from typing import Callable, Optional

from eptest_drake.analysis import sweeps
from eptest_drake.analysis.campaign import (
    CAMPAIGN_VERSION,
    FALL_KEYS,
    REFERENCE,
    campaign_base,
    fall_cases,
    fall_draws,
    fall_task,
)
from eptest_drake.analysis.campaign_stats import summarize_campaign
from eptest_drake.analysis.fall import run_fall
from eptest_drake.analysis.fall_analysis import check_estimable
from eptest_drake.analysis.sweeps.cases import effective_config
from eptest_drake.config import Config, dump_config, validate
from eptest_drake.model.noise import instrument_config
from eptest_drake.model.noise import differential_noise_asd, effective_quality_factors

from .. import jsonio
from ..outputs import atomic_open
from ..outputs import store_root as store_dir_of
from .campaign_figures import campaign_figures

__all__ = ["run", "compute", "with_options", "check_record", "noise_twin_records", "FILES"]

FILES = ["campaign.json", "campaign.csv", "fig_campaign_eta.png", "fig_campaign_sensitivity.png",
         "fig_noise_asd.png"]
_CSV = ["index", "seed", "hash", "eta_estimate", "eta_uncertainty", "eta_injected", "eta_quadrature",
        "sigma_noise", "sigma_model", "attitude_bias_eta", "rate_error_deg_s", "rate_error_direction_deg",
        "spin_phase_deg", "peak_dy_m", "valid",
        "wall_s"]


def with_options(cfg: Config, falls: Optional[int] = None, eta: Optional[float] = None) -> Config:
    """``cfg`` with ``--falls`` and ``--eta`` in the campaign section, validated (one line naming the option's
    field, before any fall)."""
    out = copy.deepcopy(cfg)
    if falls is not None:
        out.campaign.falls = falls
    if eta is not None:
        out.campaign.eta = eta
    validate(out)
    return out


def check_record(cfg: Config, la: Optional[dict] = None) -> dict:
    """The linear analysis the estimates use (``la`` if given), after refusing (one line, before any fall) a
    package with no precession line or a fall too short to tell λ from f_s."""
    return check_estimable(cfg, "campaign", "a campaign's EP estimates", la)


def run(cfg: Config, out_dir, *, noise: bool = True, workers: Optional[int] = None, scheduler: Optional[str] = None,
        progress: Optional[Callable[[str], None]] = sweeps.stderr_progress, write: bool = True) -> dict:
    """Run the campaign of ``cfg`` (:func:`compute`, its store ``campaign.store_dir`` or
    ``<out_dir>/campaign_store``), write the tables and figures to ``out_dir`` (unless ``write`` is false) and
    return :func:`compute`'s dictionary."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    store_root = store_dir_of(out, cfg.campaign.store_dir, "campaign", "campaign_store")
    result = compute(cfg, noise=noise, workers=workers, scheduler=scheduler, progress=progress, store=store_root)
    result["files"] = FILES if write else []
    if write:
        base = campaign_base(cfg, noise=noise)
        noisy, clean = noise_twin_records(base) if noise else (None, None)
        campaign_figures(result, instrument_config(base), out, noisy, clean)
        with atomic_open(out / "campaign.csv", "w", newline="", encoding="utf-8") as fh:
            w = csv.DictWriter(fh, fieldnames=_CSV)
            w.writeheader()
            for f in result["falls"]:
                w.writerow({k: repr(f[k]) if isinstance(f[k], float) else f[k] for k in _CSV})
        jsonio.write(out / "campaign.json", result, dump_config(cfg))
    return result


def noise_twin_records(base: Config):
    """Fall 0 of the campaign ``base`` (:func:`~eptest_drake.analysis.campaign.campaign_base`) with its noise and
    its noise-free twin (the same draws, ``noise.active`` false): two records whose difference is the noise
    alone."""
    case = fall_cases(base)[0]
    text = dump_config(base)
    noisy = run_fall(effective_config(text, case.overrides, case.seed), progress=None, record_states=False)
    clean = run_fall(effective_config(text, {**case.overrides, "noise.active": False}, case.seed), progress=None,
                     record_states=False)
    return noisy, clean


def compute(cfg: Config, *, noise: bool = True, workers: Optional[int] = None, scheduler: Optional[str] = None,
            progress: Optional[Callable[[str], None]] = sweeps.stderr_progress, store=None) -> dict:
    """Run the campaign of ``cfg`` (``campaign.falls``, ``campaign.eta``; the instrument's noise when
    ``noise``), writing nothing but the falls' store (``store``: a directory, None: no store) and return
    ``{"falls": [{"index", "seed", "hash", "eta_estimate", "eta_uncertainty", ..., "draws"}], "reference",
    "combined", "systematic", "statistical", "eta_95", "eta_95_vs_n", "falls_needed_for_goal", "goal_eta",
    "noise": {..., "quality_factors"}, "n_falls", "store", "files"}``."""
    sweeps.check_workers(workers)
    check_record(cfg)
    store = Path(store) / CAMPAIGN_VERSION if store is not None else None
    base = campaign_base(cfg, noise=noise)
    cases = fall_cases(base)
    recs = sweeps.run_cases(dump_config(base), cases, workers=workers, scheduler=scheduler, store=store,
                       progress=progress, label="campaign", task=fall_task, result_keys=FALL_KEYS)
    falls, spectra = [], {}
    for r in recs:
        if r["sweep"] == REFERENCE:
            continue
        d = fall_draws(base, r["index"])
        res = dict(r["result"])
        spectra[r["index"]] = {k: res.pop(k) for k in ("welch_df_hz", "welch_asd_m_s2") if k in res}
        falls.append({"index": r["index"], "seed": r["seed"], "hash": r["hash"], **res,
                      "rate_error_deg_s": d["rate_error_deg_s"], "rate_error_direction_deg": d["rate_error_direction_deg"],
                      "spin_phase_deg": d["spin_phase_deg"], "wall_s": r["wall_s"],
                      "draws": {k: v for k, v in d.items() if k != "noise_seed"}})
    ref = next(r for r in recs if r["sweep"] == REFERENCE)
    goal = cfg.campaign.goal_eta if cfg.campaign.goal_eta > 0 else cfg.budget.eta_goal
    summary = summarize_campaign(falls, ref["result"], goal=goal, max_falls=cfg.campaign.max_falls)
    icfg = instrument_config(base)
    f_s = float(cfg.release.spin_rate_hz)
    asd = differential_noise_asd(icfg, [f_s])
    result = {"falls": falls, "reference": {"hash": ref["hash"], **ref["result"]}, **summary,
              "n_falls": len(falls), "noise_on": bool(noise),
              "noise": {"f_s_hz": f_s, "total_m_s2_per_rthz_at_fs": float(asd["total_m_s2"][0]),
                        "total_g_per_rthz_at_fs": float(asd["total_g"][0]),
                        "readout_m_s2_per_rthz_at_fs": float(asd["readout_m_s2"][0]),
                        "thermal_A_m_s2_per_rthz_at_fs": float(asd["thermal_A_m_s2"][0]),
                        "thermal_B_m_s2_per_rthz_at_fs": float(asd["thermal_B_m_s2"][0]),
                        # the configured Q (of f_1), each elastic mode's and the one that sets the Brownian level
                        "quality_factors": effective_quality_factors(base, f_s)},
              "store": None if store is None else str(store), "files": []}
    return result
