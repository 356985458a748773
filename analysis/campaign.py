"""A campaign of falls (``eptest-drake campaign``, ``docs/noise.md``): N full Diagram falls, each with its own
release drawn from the ``campaign`` section's distributions and its own noise realisation, run as cases of the
sweeps' Dask engine and store (:func:`~eptest_drake.analysis.sweeps.run_cases`), and one noise-free reference
fall at the distributions' centres that measures the bias common to all falls.

- :func:`draw` and :func:`fall_cases`: the draws (fall i uses only ``SeedSequence([campaign.seed, i])``, so a
  fall does not depend on N, on the order of evaluation or on the number of workers) as case overrides;
- :func:`campaign_base`: the configuration the cases run (the ``simulation`` settings, not the sweeps');
- :func:`fall_task`: one fall and its EP estimate (the Dask task);
- :mod:`.campaign_stats`: the combined estimate, η_95 against N and the falls the goal needs.
"""

from __future__ import annotations

import copy
import dataclasses
import math
import time
from typing import List

import numpy as np
from scipy.signal import welch

from eptest_drake.config import Config
from eptest_drake.model.noise import instrument_config
from eptest_drake.model.noise import differential_noise_asd

from .attitude_knowledge import attitude_bias
from .fall import run_fall
from .gradient_template import gradient_template
from .fall_analysis import analyse_record
from .linear_analysis import linear_analysis
from .sweeps.cases import Case, effective_config

__all__ = ["draw", "fall_draws", "fall_cases", "campaign_base", "fall_task", "CAMPAIGN_VERSION", "FALL_KEYS",
           "REFERENCE"]

#: Version of what :func:`fall_task` computes (part of the store directory's name).
CAMPAIGN_VERSION = "campaign-2"
#: The keys of a fall's result (what a stored record must hold to be reused).
FALL_KEYS = ("eta_estimate", "eta_uncertainty", "eta_uncertainty_estimator", "sigma_model", "eta_injected",
             "eta_quadrature", "sigma_noise", "peak_dy_m", "duration_s", "valid", "eta_estimate_attitude",
             "attitude_bias_eta", "eta_estimate_without_template", "template_eta", "template_sigma_eta")
#: The name of the noise-free reference fall's case.
REFERENCE = "campaign_reference"


def draw(rng: np.random.Generator, d) -> float:
    """One value of a :class:`~eptest_drake.schema.noise.DistributionConfig` from ``rng``: ``fixed`` → mean;
    ``normal`` → mean + width·N(0, 1); ``uniform`` → mean + width·U(−1, 1); ``rayleigh`` → width·√(N₁² + N₂²).
    Each kind consumes the same two normal draws and one uniform (so changing one draw's kind leaves the others
    of that fall unchanged).

    Source: textbook definitions of the distributions (the Rayleigh variable as the norm of a 2-D Gaussian).
    Tested in: tests/test_campaign.py::test_draws_follow_their_distributions
    """
    n1, n2 = rng.standard_normal(2)
    u = rng.uniform(-1.0, 1.0)
    return float({"fixed": d.mean, "normal": d.mean + d.width * n1, "uniform": d.mean + d.width * u,
                  "rayleigh": d.width * math.hypot(n1, n2)}[d.kind])


def fall_draws(cfg: Config, index: int) -> dict:
    """Fall ``index``'s draws from its own generator: ``{"rate_error_deg_s" (|·|, a magnitude),
    "rate_error_direction_deg", "cm_offset_A_m" (3,), "cm_offset_B_m" (3,), "spin_phase_deg" (wrapped to
    [−180, 180)), "release_position_m" (3,)}`` (the offsets are added to the configured values) and
    ``"noise_seed"`` (a 32-bit seed for the fall's readout and Brownian noise)."""
    c = cfg.campaign
    ss = np.random.SeedSequence([int(c.seed), int(index)])
    rng = np.random.default_rng(ss)
    out = {"rate_error_deg_s": abs(draw(rng, c.rate_error_deg_s)),
           "rate_error_direction_deg": draw(rng, c.rate_error_direction_deg)}
    for P in ("A", "B"):
        out[f"cm_offset_{P}_m"] = [draw(rng, c.cm_offset_m) for _ in range(3)]
    phase = draw(rng, c.spin_phase_deg)
    out["spin_phase_deg"] = float((phase + 180.0) % 360.0 - 180.0)
    out["release_position_m"] = [draw(rng, c.release_position_m) for _ in range(3)]
    out["noise_seed"] = int(np.random.SeedSequence([int(c.seed), int(index), 1]).generate_state(1)[0])
    return out


def _overrides(cfg: Config, d: dict, eta: float) -> dict:
    """The case overrides of the draws ``d`` (offsets added to the configured CM offsets and release position)."""
    ov = {"rate_error_deg_s": d["rate_error_deg_s"], "rate_error_direction_deg": d["rate_error_direction_deg"],
          "release.spin_phase_deg": d["spin_phase_deg"], "simulation.eta": float(eta)}
    for P in ("A", "B"):
        base = getattr(cfg.detector, P).p_BoBcm_B_m
        for j, ax in enumerate("xyz"):
            ov[f"cm_offset_{P}_{ax}_m"] = float(base[j]) + float(d[f"cm_offset_{P}_m"][j])
    for j in range(3):
        ov[f"gravity.p_KB_K_m[{j}]"] = float(cfg.gravity.p_KB_K_m[j]) + float(d["release_position_m"][j])
    return ov


def _centre(cfg: Config) -> dict:
    """The draws at the distributions' centres (the means; a Rayleigh magnitude's centre is its mode, its
    width), zero offsets: the nominal release of the reference fall."""
    c = cfg.campaign
    rate = c.rate_error_deg_s.width if c.rate_error_deg_s.kind == "rayleigh" else abs(c.rate_error_deg_s.mean)
    return {"rate_error_deg_s": rate, "rate_error_direction_deg": c.rate_error_direction_deg.mean,
            "cm_offset_A_m": [c.cm_offset_m.mean] * 3 if c.cm_offset_m.kind != "rayleigh" else [0.0] * 3,
            "cm_offset_B_m": [c.cm_offset_m.mean] * 3 if c.cm_offset_m.kind != "rayleigh" else [0.0] * 3,
            "spin_phase_deg": c.spin_phase_deg.mean if c.spin_phase_deg.kind != "rayleigh" else 0.0,
            "release_position_m": [c.release_position_m.mean] * 3 if c.release_position_m.kind != "rayleigh"
            else [0.0] * 3}


def fall_cases(cfg: Config) -> List[Case]:
    """The campaign's cases: ``campaign.falls`` falls (sweep name ``"campaign"``, index i, the draws of
    :func:`fall_draws` as overrides, the fall's noise seed) and the reference fall (:data:`REFERENCE`: the
    distributions' centres, ``noise.active`` false, the same injected η)."""
    c = cfg.campaign
    cases = []
    for i in range(int(c.falls)):
        d = fall_draws(cfg, i)
        cases.append(Case("campaign", i, _overrides(cfg, d, c.eta), d["noise_seed"]))
    ref = _overrides(cfg, _centre(cfg), c.eta)
    ref["noise.active"] = False
    cases.append(Case(REFERENCE, 0, ref, 0))
    return cases


def campaign_base(cfg: Config, *, noise: bool = True) -> Config:
    """The base configuration of the campaign's cases: ``cfg`` with ``noise.active`` = ``noise`` and a sweep
    section that keeps the ``simulation`` settings (no integrator or gravity-flag override), with the fall
    duration ``campaign.duration_s`` when > 0."""
    out = copy.deepcopy(cfg)
    sw, sim = out.sweep, out.simulation
    out.noise.active = bool(noise)
    sw.duration_s = float(out.campaign.duration_s)
    sw.integrator = ""
    sw.include_capsule_gravity, sw.include_earth_gradient = sim.include_capsule_gravity, sim.include_earth_gradient
    return out


def model_sigma(cfg: Config, est, rec) -> float:
    """σ of this fall's η̂ for the configured noise: the estimator's covariance for white noise of the model's
    level at f_s (per-sample variance S_y(f_s) fs/2, S_y the reading's PSD of
    :func:`~eptest_drake.model.noise.differential_noise_asd`), i.e. its sandwich error rescaled
    from the residual's variance to the model's: σ_formal √(S_y fs/2)/σ_residual.  It counts the nuisance lines
    the fit carries next to f_s, which a lone-line formula does not; 0 without noise.

    Source: textbook weighted least squares (the covariance σ² (XᵀWX)⁻¹ XᵀW²X (XᵀWX)⁻¹ scales with the noise
    variance σ²).
    Tested in: tests/test_campaign.py::test_one_fall_sigma_against_the_analytic_value
    """
    f_s = float(cfg.release.spin_rate_hz)
    S = float(differential_noise_asd(instrument_config(cfg), [f_s])["total_m"][0]) ** 2
    if S <= 0 or est.fit.sigma <= 0:
        return 0.0
    fs = (rec.t.size - 1) / (rec.t[-1] - rec.t[0])
    return float(est.sigma_formal * math.sqrt(S * fs / 2.0) / est.fit.sigma)


#: the linear analyses of the detectors this process has seen (a few: a campaign's falls share one detector
#: when their CM offsets are fixed; the rate error and the spin phase leave it unchanged)
_LINEAR: dict = {}


def linear_analysis_of_detector(cfg: Config) -> dict:
    """:func:`~.linear_analysis.linear_analysis` of ``cfg``, computed once per distinct detector, spin rate and
    modes settings in this process (the release's rate error and spin phase do not enter it: the linearisation
    at steady spin, in the spinning frame, does not depend on the phase)."""
    key = repr((dataclasses.asdict(cfg.detector), float(cfg.release.spin_rate_hz), dataclasses.asdict(cfg.modes)))
    if key not in _LINEAR:
        if len(_LINEAR) >= 8:
            _LINEAR.pop(next(iter(_LINEAR)))
        _LINEAR[key] = linear_analysis(cfg)
    return _LINEAR[key]


def noise_welch(rec, segment_s: float = 10.0) -> dict:
    """The Welch ASD of a fall's measured ω0² (y_A − y_B) [m/s²/√Hz] with ``segment_s`` segments:
    ``{"welch_df_hz", "welch_asd_m_s2"}`` (frequencies k·df from 0), for the noise figure."""
    fs = (rec.t.size - 1) / (rec.t[-1] - rec.t[0])
    f, P = welch(rec.accel, fs=fs, nperseg=min(rec.t.size, int(segment_s * fs)))
    return {"welch_df_hz": float(f[1] - f[0]), "welch_asd_m_s2": np.sqrt(P).tolist()}


def fall_task(payload: dict) -> dict:
    """The Dask task of one campaign fall: the effective configuration of the case
    (:func:`~.sweeps.cases.effective_config`), its fall (:func:`~.fall.run_fall`) and EP estimate
    (:func:`~.fall_analysis.analyse_record`).  Returns ``{"result": {FALL_KEYS...}, "wall_s"}``: η̂ and its σ
    (``eta_uncertainty``: :func:`model_sigma` with noise, else the estimator's own σ; both are reported), the
    injected η, the quadrature junk and the noise part of σ, the peak |y_A − y_B| [m], the record length
    [s], whether the record resolves the lines (``valid``) and the estimate with the template of the estimated
    attitude (:func:`~.attitude_knowledge.attitude_bias`); ``eta_estimate`` is the estimate less the release-tilt
    gradient template (:func:`~.gradient_template.gradient_template`, ``estimator.gradient_template``), beside
    ``eta_estimate_without_template`` and the template's value and predicted residual.;
    with the instrument's noise, the Welch ASD of its measured signal (:func:`noise_welch`)."""
    t0 = time.perf_counter()
    cfg = effective_config(payload["config_yaml"], payload["overrides"], payload["seed"])
    rec = run_fall(cfg, progress=None, record_states=False)
    res = analyse_record(cfg, rec, modes=linear_analysis_of_detector(cfg))
    est = res["estimate"]
    s_model = model_sigma(cfg, est, rec)
    tmpl = gradient_template(cfg, rec, payload["seed"])
    out = {"eta_estimate": float(est.eta) - tmpl["template_eta"], "eta_estimate_without_template": float(est.eta),
           **tmpl, "eta_uncertainty": s_model if s_model > 0 else float(est.sigma),
           "eta_uncertainty_estimator": float(est.sigma), "sigma_model": s_model, "eta_injected": float(rec.eta),
           "eta_quadrature": float(est.eta_quadrature), "sigma_noise": float(est.sigma_noise),
           "peak_dy_m": float(np.abs(rec.dy).max()), "duration_s": float(rec.t[-1]),
           "valid": bool(res["refusal"] is None), **attitude_bias(rec, est, res, cfg.campaign.attitude),
           **(noise_welch(rec) if cfg.noise.active else {})}
    return {"result": out, "wall_s": time.perf_counter() - t0}

