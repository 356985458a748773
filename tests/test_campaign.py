"""The campaign: its draws against their distributions, the combination's closed forms, one fall's σ against a
Monte Carlo of noise realisations through the estimator and against the lone-line closed form, the combined σ
against 1/√N, an injected η recovered by a noisy campaign, and the engine's promises (1 and 2 workers identical,
resumable, refusals before any fall)."""

import dataclasses
import json
import math
import re

import numpy as np
import pytest

from eptest_drake.analysis import sweeps
from eptest_drake.analysis.attitude_knowledge import attitude_bias, estimated_attitude
from eptest_drake.analysis.budget_terms import noise_sigma_amplitude
from eptest_drake.analysis.campaign import (
    FALL_KEYS,
    campaign_base,
    draw,
    fall_cases,
    fall_draws,
    fall_task,
    model_sigma,
)
from eptest_drake.analysis.campaign_stats import Z95, combine, eta_95, falls_needed, summarize_campaign
from eptest_drake.analysis.ep_estimate import ep_template, estimate_eta
from eptest_drake.analysis.fall import run_fall
from eptest_drake.analysis.fall_analysis import analyse_record
from eptest_drake.analysis.linear_analysis import linear_analysis
from eptest_drake.analysis.spectra import _design, fit_lines, window
from eptest_drake.app.bench import bench_campaign
from eptest_drake.app.cli import main
from eptest_drake.config import dump_config, load_config
from eptest_drake.model.noise import instrument_config
from eptest_drake.schema.noise import AttitudeKnowledgeConfig, DistributionConfig
from eptest_drake.systems.capacitive_sensor import readout_noise
from eptest_drake.model.noise import differential_noise_asd

#: short falls whose draws leave the noise dominant (fixed CM offsets and phase; a rate error near the paper's)
SHORT = ("simulation: {include_capsule_gravity: false}\n"
         "campaign: {duration_s: 14.0, falls: 4, eta: 1.0e-13, cm_offset_m: {kind: fixed},"
         " spin_phase_deg: {kind: fixed}, release_position_m: {kind: fixed},"
         " rate_error_deg_s: {kind: fixed, mean: 0.573}}\n")


def test_draws_follow_their_distributions():
    """40 000 draws of each kind: mean and standard deviation against the closed forms (normal: μ, σ; uniform:
    μ, w/√3; Rayleigh: w √(π/2), w √(2 − π/2)) within 5 of the Monte Carlo's own standard errors."""
    rng = np.random.default_rng(3)
    n = 40_000
    cases = {("normal", 2.0, 0.5): (2.0, 0.5), ("uniform", -1.0, 3.0): (-1.0, 3.0 / math.sqrt(3.0)),
             ("rayleigh", 0.0, 2.0): (2.0 * math.sqrt(math.pi / 2), 2.0 * math.sqrt(2 - math.pi / 2))}
    for (kind, mean, width), (mu, sd) in cases.items():
        v = np.array([draw(rng, DistributionConfig(kind, mean, width)) for _ in range(n)])
        assert abs(v.mean() - mu) < 5 * sd / math.sqrt(n), kind
        assert abs(v.std() - sd) < 5 * sd / math.sqrt(2 * n), kind
    assert draw(rng, DistributionConfig("fixed", 1.25, 9.0)) == 1.25


def test_a_falls_draws_depend_only_on_the_seed_and_its_index():
    cfg = load_config(text="campaign: {falls: 3}\n")
    more = load_config(text="campaign: {falls: 7}\n")
    assert [fall_draws(cfg, i) for i in range(3)] == [fall_draws(more, i) for i in range(3)]
    assert fall_draws(cfg, 0) != fall_draws(cfg, 1)
    assert [c.overrides for c in fall_cases(cfg)][:3] == [c.overrides for c in fall_cases(more)][:3]


def test_combination_closed_forms():
    """Two equal σ scattered by 2: τ² = Q − 1 = 1 and the mean's σ 1 (DerSimonian–Laird by hand); consistent
    estimates (Q < N − 1) keep the fixed-effect mean and σ; falls needed against a direct search of
    η_95(N) ≤ goal, with the normal's and Student's quantile; no N when the bias alone fails; the falls-needed
    range brackets the value and inverts the χ² interval's ends."""
    from scipy import stats

    from eptest_drake.analysis.campaign_stats import falls_needed_range, quantile_95

    c = combine([1.0, 3.0], [1.0, 1.0])
    assert c["eta_estimate"] == 2.0 and c["eta_uncertainty_statistical"] == pytest.approx(1 / math.sqrt(2))
    assert c["chi2"] == pytest.approx(2.0) and c["tau_eta"] == pytest.approx(1.0)
    assert c["eta_uncertainty"] == pytest.approx(1.0)
    c = combine([1.0, 1.1, 0.9], [1.0, 2.0, 2.0])
    assert c["eta_estimate"] == pytest.approx((1.0 + 1.1 / 4 + 0.9 / 4) / 1.5) and c["tau_eta"] == 0.0
    assert c["eta_uncertainty"] == c["eta_uncertainty_statistical"] == pytest.approx(1 / math.sqrt(1.5))
    assert quantile_95(None) == pytest.approx(1.959963984540054, rel=1e-12)
    assert quantile_95(7) == pytest.approx(2.364624, rel=1e-6)
    for q in (Z95, quantile_95(7)):
        for goal, s1, b in ((5e-15, 7e-15, 1e-15), (5e-15, 1e-15, 0.0), (1.0, 3.0, 0.2)):
            n = falls_needed(goal, s1, b, 10 ** 6, q)
            assert n == next(k for k in range(1, 10 ** 6) if eta_95(k, s1, b, q) <= goal)
    assert falls_needed(5e-15, 1e-15, 6e-15, 10 ** 6) is None
    assert eta_95(4, 2.0, -0.5) == pytest.approx(0.5 + Z95)
    lo, hi = falls_needed_range(5e-15, 4.2e-15, 2.3e-16, 10 ** 6, 7)
    assert lo <= falls_needed(5e-15, 4.2e-15, 2.3e-16, 10 ** 6) <= hi
    s_hi = 4.2e-15 * math.sqrt(7 / stats.chi2.ppf(0.025, 7))
    assert hi == next(k for k in range(1, 10 ** 6) if eta_95(k, s_hi, 2.3e-16) <= 5e-15)


def test_random_effects_against_a_monte_carlo_of_heterogeneous_falls():
    """8 falls with σ_i from 0.5 to 4 and a between-fall scatter τ = 2 (the drawn releases): the random-effects
    mean ± t(7) σ covers the true value in about 95 % of 3000 simulated campaigns (DerSimonian–Laird is known to
    under-cover a little with few falls: within 0.90 … 0.99), and its σ tracks the scatter of the means within
    15 %; a multiplicative Birge scaling of the fixed-effect σ does not cover as well."""
    from eptest_drake.analysis.campaign_stats import quantile_95

    rng = np.random.default_rng(7)
    s = np.array([0.5, 0.5, 1.0, 1.0, 2.0, 2.0, 4.0, 4.0])
    tau, q = 2.0, quantile_95(7)
    cover, cover_birge, means, sig = 0, 0, [], []
    for _ in range(3000):
        eta = rng.normal(0.0, np.sqrt(s ** 2 + tau ** 2))
        c = combine(eta, s)
        cover += abs(c["eta_estimate"]) <= q * c["eta_uncertainty"]
        birge = c["eta_uncertainty_statistical"] * max(1.0, c["birge_ratio"])
        cover_birge += abs(c["eta_estimate_fixed_effect"]) <= q * birge
        means.append(c["eta_estimate"])
        sig.append(c["eta_uncertainty"])
    assert 0.90 <= cover / 3000 <= 0.99
    assert cover_birge < cover
    assert np.sqrt(np.mean(np.square(sig))) == pytest.approx(np.std(means), rel=0.15)


@pytest.fixture(scope="module")
def short_fall():
    """One noisy 28 s fall's record, its noise-free twin and their estimates (the paper's rate error)."""
    text = "simulation: {include_capsule_gravity: false, eta: 1.0e-13}\n"
    cfg = load_config(text=text + "noise: {active: true}\n")
    quiet = load_config(text=text)
    la = linear_analysis(quiet)
    rec0 = run_fall(quiet, progress=None)
    return cfg, quiet, rec0, analyse_record(quiet, rec0, modes=la), la


def _white_per_channel(cfg) -> float:
    """The per-channel white readout level whose difference has the configured differential PSD at f_s."""
    S_y = float(differential_noise_asd(instrument_config(cfg), [0.3])["total_m"][0]) ** 2
    return math.sqrt(S_y / 2.0)


def test_one_fall_sigma_against_the_analytic_value(short_fall):
    """The fall's model σ (the estimator's covariance at the configured ASD) against (1) the scatter of η̂ over
    400 readout-noise realisations of that ASD through the estimator's final model (its lines frozen at the
    frequencies it fitted, where the estimate is linear in the signal: the frozen model gives the estimate's own
    η on the noise-free record, and the noise's η adds to it; the Monte Carlo's own error 1/√798 = 3.5 %; within
    12 %), and (2) the lone-line closed form for the ASD, the record and the window (the estimator's nuisance
    lines next to f_s move it; measured 0.81; within 25 %).  The full estimator on 60 noisy records (its λ
    refit and peak search included) is the slow test below."""
    cfg, quiet, rec0, res, la = short_fall
    est0 = res["estimate"]
    Hy, Hz, lines_H = res["response"]["y"].real, res["response"]["z"].real, res["response"].get("lines")
    tmpl = [ep_template(rec0, Hy, Hz, lines=lines_H), ep_template(rec0, Hy, Hz, down_W=(0.0, 1.0, 0.0), lines=lines_H)]
    freqs = [ln[1] for ln in est0.named_lines]

    def frozen_eta(y):
        return float(fit_lines(rec0.t, y, freqs, templates=tmpl, poly=2, win="hann2").templates[0])

    assert frozen_eta(rec0.measured[:, 2]) == pytest.approx(est0.eta, rel=1e-9, abs=1e-9 * abs(est0.sigma))
    # the frozen model's η is a fixed linear functional a·y: its weights from the same design and window, checked
    # against the fit on the record and on one noise realisation, then applied to all 400 at once
    sw = np.sqrt(window("hann2", rec0.t.size))
    Xw = _design(rec0.t, freqs, 2, tmpl) * sw[:, None]
    sc = np.linalg.norm(Xw, axis=0)                        # column scaling, as the fit does
    ti = 2 * len(freqs) + 3
    e = np.zeros(Xw.shape[1])
    e[ti] = 1.0
    a = sw * ((Xw / sc) @ np.linalg.solve((Xw / sc).T @ (Xw / sc), e)) / sc[ti]
    w = _white_per_channel(cfg)
    N = np.array([(lambda M: M[:, 0] - M[:, 1])(readout_noise(rec0.t.size, 100.0, w, 0.0, 500 + k)) for k in range(400)])
    assert float(a @ rec0.measured[:, 2]) == pytest.approx(frozen_eta(rec0.measured[:, 2]), rel=1e-7)
    assert float(a @ N[0]) == pytest.approx(frozen_eta(N[0]), rel=1e-7, abs=1e-7 * abs(est0.sigma))
    etas = N @ a
    sm = model_sigma(cfg, est0, rec0)
    assert np.std(etas, ddof=1) == pytest.approx(sm, rel=0.12)
    S_y = 2.0 * w * w
    lone = noise_sigma_amplitude(math.sqrt(S_y), 100.0, rec0.t[-1], "hann2") / (abs(res["response"]["y"]) * rec0.g_local)
    assert sm == pytest.approx(lone, rel=0.25)


@pytest.mark.slow
def test_one_fall_sigma_against_the_full_estimator_on_noisy_records(short_fall):
    """The fall's model σ against the scatter of the full estimator's η̂ over 60 readout-noise realisations
    added to the noise-free record (the Monte Carlo's own error 1/√118 = 9 %; within 25 %)."""
    cfg, quiet, rec0, res, la = short_fall
    w = _white_per_channel(cfg)
    est0 = res["estimate"]
    etas = []
    for k in range(60):
        N = readout_noise(rec0.t.size, 100.0, w, 0.0, 500 + k)
        etas.append(estimate_eta(rec0, res["response"], 0.3, res["lam_linear_hz"], elastic=res["elastic"],
                                 signal=rec0.gap[:, 2] + N[:, 0] - N[:, 1]).eta)
    assert np.std(etas, ddof=1) == pytest.approx(model_sigma(cfg, est0, rec0), rel=0.25)


def test_attitude_errors_bias_eta_as_closed_forms_say():
    """A noise-free fall with η = 1e-12 (its own junk 1e-4 of it in 28 s): refitted with a template 10 deg off in spin
    phase, η̂ becomes η cos δφ (the quadrature template takes η sin δφ); with the vertical tilted by 10 deg, η/cos τ
    (the template's vertical is shorter by cos τ); with a rate-knowledge error δω, the
    η̂ of the weighted projection of η s on the two rotated templates (EP and quadrature, window weights): the
    first two to 1e-3 of η, the third to 20 % of the bias (the fit's nuisance lines next to f_s take part of
    the drifting phase's residual: measured −3.6e-14 against the projection's −4.2e-14 for δω = 0.02 rad/s)."""
    cfg = load_config(text="simulation: {duration_s: 28.0, include_capsule_gravity: false, eta: 1.0e-12}\n")
    rec = run_fall(cfg, progress=None)
    res = analyse_record(cfg, rec, modes=linear_analysis(cfg))
    est = res["estimate"]
    eta = 1e-12
    phase = attitude_bias(rec, est, res, AttitudeKnowledgeConfig(10.0, 0.0, 0.0))["attitude_bias_eta"]
    assert phase == pytest.approx(eta * (math.cos(math.radians(10)) - 1), abs=1e-3 * eta)
    tilt = attitude_bias(rec, est, res, AttitudeKnowledgeConfig(0.0, 10.0, 0.0))["attitude_bias_eta"]
    assert tilt == pytest.approx(eta * (1 / math.cos(math.radians(10)) - 1), abs=1e-3 * eta)
    dw = 0.02
    w = window("hann2", rec.t.size)
    Hy, Hz = res["response"]["y"].real, res["response"]["z"].real
    shifted = dataclasses.replace(rec, R_WC=estimated_attitude(rec.R_WC, rec.t, 0.0, 0.0, dw))
    E = np.stack([ep_template(shifted, Hy, Hz), ep_template(shifted, Hy, Hz, down_W=(0.0, 1.0, 0.0))])
    G = (E * w) @ E.T                              # the two templates' weighted normal equations
    expect = np.linalg.solve(G, (E * w) @ (eta * ep_template(rec, Hy, Hz)))[0] - eta
    rate = attitude_bias(rec, est, res, AttitudeKnowledgeConfig(0.0, 0.0, dw))["attitude_bias_eta"]
    assert rate == pytest.approx(expect, rel=0.2)


def _run(cfg, workers=1, store=None, task=fall_task):
    base = campaign_base(cfg)
    return sweeps.run_cases(dump_config(base), fall_cases(base), workers=workers, progress=None, store=store,
                       task=task, result_keys=FALL_KEYS)


def test_short_campaign_recovers_eta_identically_on_1_and_2_workers_and_resumes(tmp_path):
    """Three noisy 14 s falls: the combined η̂ within 2σ of the injected η plus the reference fall's bias; the
    statistical σ of 3 falls 1/√3 that of one (to the spread of the falls' σ); identical results on 1 and 2
    workers; a run stopped after two of its four cases resumes from the store (only the missing ones run)."""
    cfg = load_config(text=SHORT.replace("falls: 4", "falls: 3"))
    one = _run(cfg, workers=1, store=tmp_path)
    two = _run(cfg, workers=2)
    assert [r["result"] for r in one] == [r["result"] for r in two]
    falls, ref = [r["result"] for r in one[:-1]], one[-1]["result"]
    assert len(falls) == 3
    s = summarize_campaign(falls, ref, goal=5e-15, max_falls=1000)
    b = s["systematic"]["eta_bias"]
    assert abs(s["combined"]["eta_estimate"] - 1e-13 - b) < 2 * s["combined"]["eta_uncertainty"]
    sig = np.array([f["eta_uncertainty"] for f in falls])
    assert s["combined"]["eta_uncertainty_statistical"] == pytest.approx(sig[0] / math.sqrt(3),
                                                                         rel=2 * np.std(sig) / sig.mean())
    # resume: the store of the first run, with the last two cases' records removed (a run stopped after two),
    # runs only those two again and gives the same results
    base = campaign_base(cfg)
    cases = fall_cases(base)
    for r in one[2:]:
        (tmp_path / f"{r['hash']}.json").unlink()
    assert len(list(tmp_path.glob("*.json"))) == 2
    said = []
    again = sweeps.run_cases(dump_config(base), cases, workers=1, progress=said.append, store=tmp_path, task=fall_task,
                        result_keys=FALL_KEYS)
    assert [r["result"] for r in again] == [r["result"] for r in one]
    assert "campaign: 2/4 cases done (2 from the store), 2 to run".replace("campaign", "sweep") in said
    assert len(list(tmp_path.glob("*.json"))) == 4


def test_campaign_command_json_and_refusals(tmp_path, capsys):
    """``campaign --json`` prints the per-fall estimates, the combined estimate, η_95 and the falls needed; a
    second run takes every fall from the store; bad input is refused in one line before any fall."""
    f = tmp_path / "c.yaml"
    f.write_text(SHORT.replace("falls: 4", "falls: 2"))
    argv = ["--config", str(f), "--out", str(tmp_path / "o"), "--json", "-q", "campaign", "--workers", "1"]
    assert main(argv) == 0
    out = json.loads(capsys.readouterr().out)
    assert len(out["falls"]) == 2 and {"eta_estimate", "eta_uncertainty"} <= set(out["falls"][0])
    assert {"eta_estimate", "eta_uncertainty"} <= set(out["combined"])
    assert out["eta_95"] > 0 and "falls_needed_for_goal" in out
    # the Q that sets the Brownian level at f_s gives back the JSON's own Brownian level (textbook S_a)
    from eptest_drake.model.constants import BOLTZMANN

    nz, q = out["noise"], out["noise"]["quality_factors"]["brownian_at_fs"]
    for P, T in zip("AB", load_config(text=f.read_text()).noise.temperature_K):
        level = math.sqrt(4 * BOLTZMANN * T * q["omega0_rad_s"] / (q["mass_kg"][P] * q[P]))
        assert level == pytest.approx(nz[f"thermal_{P}_m_s2_per_rthz_at_fs"], rel=1e-9)
    for name in ("campaign.json", "campaign.csv", "fig_campaign_eta.png", "fig_campaign_sensitivity.png",
                 "fig_noise_asd.png"):
        assert (tmp_path / "o" / name).stat().st_size > 0
    assert main(argv) == 0
    cap = capsys.readouterr()
    assert json.loads(cap.out)["falls"] == out["falls"]
    for bad, field in ((["--falls", "0"], "--falls"), (["--eta", "2"], "campaign.eta")):
        rc = main(["--config", str(f), "--out", str(tmp_path / "bad"), "campaign"] + bad)
        err = capsys.readouterr().err.strip().splitlines()
        assert rc == 2 and len(err) == 1 and err[0].startswith(f"error: {field}") and not (tmp_path / "bad").exists()


# Slow; in the default suite,
# tests/test_sweeps.py::test_bench_runs_the_same_cases_on_one_and_two_workers_and_its_clock_encloses_them checks the
# same clock on the sweep engine.
@pytest.mark.slow
def test_bench_campaign_counts_falls_per_minute_from_its_own_clock():
    """``bench campaign`` on 2 falls of 10 s, 1 and 2 workers: identical results, falls per minute = 60 n / t,
    and the timed interval holds the work measured on the workers."""
    b = bench_campaign(load_config(), None, workers=2, n_falls=2, duration_s=10.0)
    assert b["identical_results"] and b["falls"] == 2
    assert b["falls_per_minute"] == pytest.approx(120.0 / b["n_workers_s"], rel=1e-12)
    assert b["parallel_efficiency"] == pytest.approx(b["one_worker_s"] / (2 * b["n_workers_s"]), rel=1e-12)
    w1, w2 = b["fall_wall_s"]["one_worker"], b["fall_wall_s"]["n_workers"]
    assert b["one_worker_s"] >= sum(w1) and b["n_workers_s"] >= max(max(w2), sum(w2) / 2)
    # the fixed cost is its parts' sum; one fall's CPU time is measured apart from the workers' clocks
    assert b["fixed_s"] == pytest.approx(sum(b["fixed_parts_s"].values()), rel=1e-12) and b["per_fall_cpu_s"] > 0
    assert b["fixed_parts_s"]["reference_fall_s"] == pytest.approx(float(np.median(w1)), rel=1e-12)


@pytest.mark.slow
def test_combined_sigma_falls_as_one_over_root_n_and_matches_the_scatter():
    """Sixteen noisy 28 s falls (draws fixed but the noise): the combined statistical σ of 16 falls against that
    of the first 4 is 1/2 (to the spread of the falls' σ); the scatter of η̂ over the 16 falls against the falls'
    σ within 2.5 × the Monte Carlo's own error (1/√30 of the σ); the injected η recovered within 2σ."""
    cfg = load_config(text=SHORT.replace("duration_s: 14.0, falls: 4", "duration_s: 28.0, falls: 16"))
    recs = _run(cfg, workers=2)
    falls, ref = [r["result"] for r in recs[:-1]], recs[-1]["result"]
    sig = np.array([f["eta_uncertainty"] for f in falls])
    eta = np.array([f["eta_estimate"] for f in falls])
    c4, c16 = combine(eta[:4], sig[:4]), combine(eta, sig)
    ratio = c16["eta_uncertainty_statistical"] / c4["eta_uncertainty_statistical"]
    assert ratio == pytest.approx(0.5, rel=3 * np.std(sig) / sig.mean() + 1e-9)
    mc_err = 1.0 / math.sqrt(2 * (len(eta) - 1))
    assert np.std(eta, ddof=1) == pytest.approx(sig.mean(), rel=2.5 * mc_err)
    s = summarize_campaign(falls, ref, goal=5e-15, max_falls=1000)
    b = s["systematic"]["fall_bias_eta"]
    assert abs(s["combined"]["eta_estimate"] - 1e-13 - b) < 2 * s["combined"]["eta_uncertainty"]


def test_a_fall_from_a_validated_base_checks_only_its_draws(monkeypatch):
    """A campaign's falls are their base, validated whole once per process, plus their draws, of which only the
    draws are checked: four falls walk the whole tree once; each gives the configuration the whole validation
    gives (the same YAML); a bad draw is still refused, naming its field."""
    from eptest_drake.analysis.sweeps import cases as C

    base = campaign_base(load_config(text="campaign: {falls: 4}\n"))
    text = dump_config(base)
    cs = fall_cases(base)
    wholes = []                                        # the whole validation's path, before counting
    for c in cs:
        whole = C._with_sweep_settings(C.apply_overrides(load_config(text=text), c.overrides))
        whole.sensor.noise_seed = int(c.seed)
        C._validate_case(whole)
        wholes.append(dump_config(whole))
    C._validated_case_base.cache_clear()
    calls = []
    real = C.validate
    monkeypatch.setattr(C, "validate", lambda cfg, **kw: (calls.append(1), real(cfg, **kw))[1])
    cfgs = [C.effective_config(text, c.overrides, c.seed) for c in cs]
    assert len(calls) == 1 and len(cfgs) == 5
    assert wholes == [dump_config(cfg) for cfg in cfgs]
    bad = {"cm_offset_A_x_m": 1.0, "gravity.p_KB_K_m[0]": 50.0, "simulation.eta": 2.0,
           "release.spin_phase_deg": 400.0}
    field = {"cm_offset_A_x_m": "detector.A.p_BoBcm_B_m", "gravity.p_KB_K_m[0]": "gravity.p_KB_K_m",
             "simulation.eta": "simulation.eta", "release.spin_phase_deg": "release.spin_phase_deg"}
    for k, v in bad.items():
        with pytest.raises(sweeps.SweepError, match=re.escape(field[k])):
            C.effective_config(text, {**cs[0].overrides, k: v}, 1)
    assert len(calls) == 1
