"""Error budget: leakage and noise formulas against closed forms / Monte Carlo; the budget's terms end to end."""

import dataclasses
import re
from decimal import Decimal
from pathlib import Path

import numpy as np
import pytest

from eptest_drake.analysis.budget import (
    earth_gradient_estimate,
    error_budget,
    g_local,
    leakage_factor,
    noise_sigma_amplitude,
    pair_differential,
)
from eptest_drake.config import default_config
from eptest_drake.model.constants import EARTH_GM, EARTH_RADIUS

BUDGET_PAGE = Path(__file__).resolve().parent.parent / "docs" / "budget.md"
#: a table row ``| quantity | `field` | value … |``: the field of the budget's JSON and the number quoted for it
_FIELD_ROW = re.compile(r"^\|[^|]*\|\s*`([\w\[\].]+)`\s*\|\s*\**\s*([-+]?\d+(?:\.\d+)?(?:e[-+]?\d+)?)")


def _field_rows(page: Path) -> list:
    """``(field, quoted number as written)`` for every row of the page's tables that names a JSON field."""
    return [(m.group(1), m.group(2)) for ln in page.read_text(encoding="utf-8").splitlines()
            if (m := _FIELD_ROW.match(ln))]


def _field(result, path: str):
    """The value at ``path`` (``terms[1].sigma_eta``) in a JSON-like result."""
    for part in re.findall(r"\w+|\[\d+\]", path):
        result = result[int(part[1:-1])] if part.startswith("[") else result[part]
    return result


def _as_quoted(value: float, quoted: str) -> bool:
    """``value`` rounded to the significant digits of ``quoted`` is ``quoted`` (0 only for an exact 0)."""
    if float(quoted) == 0.0:
        return value == 0.0
    digits = len(Decimal(quoted).as_tuple().digits)
    return float(f"{value:.{digits - 1}e}") == float(quoted)


def test_leakage_factor_closed_forms():
    T = 28.0
    assert leakage_factor(0.0, T) == pytest.approx(1.0, rel=1e-12)
    # rectangular window: |sinc(Δf T)| (continuous limit); zeros at integer bins
    for d in (0.37, 1.5, 2.5, 6.25):
        assert leakage_factor(d / T, T, "rect", n=20001) == pytest.approx(abs(np.sinc(d)), abs=2e-4)
    assert leakage_factor(3.0 / T, T, "rect", n=20001) < 1e-4
    # Hann: |sinc(d)| / |1 − d²| in the continuous limit; first zero at 2 bins
    for d in (0.5, 2.5, 6.0):
        assert leakage_factor(d / T, T, "hann", n=20001) == pytest.approx(abs(np.sinc(d) / (1 - d**2)), rel=2e-3,
                                                                           abs=1e-7)
    v = leakage_factor(np.array([0.0, 10 / T]), T)
    assert v.shape == (2,) and v[0] == pytest.approx(1.0)


def test_noise_sigma_matches_monte_carlo():
    rng = np.random.default_rng(7)
    fs, T, asd, f = 20.0, 28.0, 3e-12, 0.3
    from eptest_drake.analysis.spectra import window

    n = int(T * fs) + 1
    t = np.arange(n) / fs
    w = window("hann2", n)
    X = np.stack([np.cos(2 * np.pi * f * t), np.sin(2 * np.pi * f * t), np.ones(n)], axis=1)
    sigma_sample = asd * np.sqrt(fs / 2)  # white noise of one-sided ASD asd sampled at fs
    est = []
    for _ in range(600):
        y = rng.normal(0.0, sigma_sample, n)
        coef = np.linalg.lstsq(X * np.sqrt(w)[:, None], y * np.sqrt(w), rcond=None)[0]
        est.append(coef[0])
    assert np.std(est) == pytest.approx(noise_sigma_amplitude(asd, fs, T, "hann2"), rel=0.08)


def test_earth_gradient_numbers():
    cfg = default_config()
    r = EARTH_RADIUS + 40000.0
    e = earth_gradient_estimate(cfg, 1.29, 1.80)
    assert e["gradient_1_per_s2"] == pytest.approx(EARTH_GM / r**3, rel=1e-14)
    assert e["cm_separation_m"] == pytest.approx(np.sqrt(2) * 1e-6)
    assert np.tan(e["nutation_angle_rad"]) == pytest.approx(1.80 * 1e-2 / (1.29 * 2 * np.pi * 0.3), rel=1e-12)
    assert g_local(0.0) == pytest.approx(EARTH_GM / EARTH_RADIUS**2)


def test_earth_gradient_response_at_2fs_matches_closed_form():
    # Superposition: the difference of two otherwise identical falls (gradient on / off) is the gradient's
    # response alone.  The tidal tensor k (3ẑẑ − 1), k = GM/r³, on A's CM offset z_CMA seen in the spinning
    # frame gives a_y = (3k/2) z_CMA sin 2φ: a 2 f_s line of amplitude 1.5 k z_CMA |H(2 f_s)| in y_A − y_B.
    from eptest_drake.analysis.simulate import accelerometer_response, run_fall

    cfg = default_config()
    cfg = dataclasses.replace(cfg, simulation=dataclasses.replace(cfg.simulation, duration_s=8.0,
                                                                   include_capsule_gravity=False))
    on = run_fall(dataclasses.replace(cfg, simulation=dataclasses.replace(cfg.simulation,
                                                                          include_earth_gradient=True)), progress=None)
    off = run_fall(dataclasses.replace(cfg, simulation=dataclasses.replace(cfg.simulation,
                                                                           include_earth_gradient=False)), progress=None)
    d = on.dy - off.dy
    t = on.t
    f2 = 2 * cfg.release.spin_rate_hz
    X = np.stack([np.cos(2 * np.pi * f2 * t), np.sin(2 * np.pi * f2 * t), np.ones_like(t), t], axis=1)
    c = np.linalg.lstsq(X, d, rcond=None)[0]
    amp = np.hypot(c[0], c[1])
    k = earth_gradient_estimate(cfg, 1.29, 1.80)["gradient_1_per_s2"]
    H = abs(accelerometer_response(cfg, f2)["y"])
    expect = 1.5 * k * cfg.detector.A.p_BoBcm_B_m[2] * H
    assert amp == pytest.approx(expect, rel=0.05)


def test_budget_short_fall_is_consistent():
    """A 10 s budget with readout noise: the terms in their keyed order, each σ the quadrature sum of its fit σ
    and its numerical error (step halving), the 95 % bounds, the totals recomputed here from the terms, the noise
    term against a Monte Carlo of a plain sinusoid fit of the sensor's own noise; a record shorter than 2/λ is
    warned about; an 8 s record is refused in one line."""
    from eptest_drake.analysis.budget import TERM_KEYS, error_budget
    from eptest_drake.config import ConfigError

    cfg = default_config()
    cfg = dataclasses.replace(cfg, simulation=dataclasses.replace(cfg.simulation, duration_s=10.0),
                              sensor=dataclasses.replace(cfg.sensor, white_noise_m_per_rthz=1e-15))
    b = error_budget(cfg, {"differential_P1_accel_g": 1e-16})
    t = b["terms"]
    assert [x["key"] for x in t] == list(TERM_KEYS)
    k = {x["key"]: x for x in t}
    assert t[0]["eta_equiv"] == pytest.approx(1e-16 * 9.80665 / b["g_local_m_s2"], rel=1e-12)
    for x in (k["capsule_diagram"], k["dynamics"], k["earth_gradient"], k["earth_gradient_tilt"]):
        assert x["sigma_eta_fit_and_numerical"] == pytest.approx(np.hypot(x["fit_sigma_eta"],
                                                                          x["numerical_error_eta"]), rel=1e-12)
        assert x["numerical_error_eta"] >= 0 and x["fit_sigma_eta"] > 0
    for x in t:
        assert x["upper_95_eta"] == pytest.approx(abs(x["eta_equiv"]) + 1.959964 * x["sigma_eta"], rel=1e-6)
        assert x["resolved"] == (abs(x["eta_equiv"]) >= 3 * x["sigma_eta"])
        # a term's σ is never below its spread over the releases
        assert x["sigma_eta"] >= x["spread_over_releases"] and x["n_releases"] == cfg.budget.release_draws
    # the Earth term's two parts add up to the nominal release's Earth fall (the phase-0 harmonic value)
    h = k["earth_gradient_tilt"]["harmonic_eta"]
    assert k["earth_gradient"]["eta_equiv"] + k["earth_gradient_tilt"]["eta_equiv"] == pytest.approx(
        k["earth_gradient"]["harmonic_eta"]["a0"] + h["a1_cos"], rel=1e-12)
    # totals, recomputed: the capsule term of larger magnitude, signed sum, σ in quadrature with the noise; the
    # 95 % over the releases from the terms' harmonics on the same draws
    from eptest_drake.analysis.budget_releases import release_draws, template_residual, term_over_releases

    caps = max(t[0], t[1], key=lambda x: abs(x["eta_equiv"]))
    syst = [caps, k["dynamics"], k["earth_gradient"], k["earth_gradient_tilt"], k["common_mode"]]
    total = sum(x["eta_equiv"] for x in syst)
    sigma = np.sqrt(sum(x["sigma_eta_fit_and_numerical"] ** 2 for x in syst) + k["noise"]["sigma_eta"] ** 2)
    assert b["total_eta"] == pytest.approx(total, rel=1e-12)
    assert b["total_sigma_eta"] == pytest.approx(sigma, rel=1e-12)
    d = release_draws(cfg, cfg.budget.release_draws)
    per = sum(term_over_releases(cfg, (x["harmonic_eta"]["a0"], x["harmonic_eta"].get("a1_cos", 0.0),
                                       x["harmonic_eta"].get("b1_sin", 0.0)), d) for x in syst[1:3])
    per = per + (caps["eta_equiv"] if caps["key"] == "capsule_engine" else term_over_releases(
        cfg, tuple(caps["harmonic_eta"][q] for q in ("a0", "a1_cos", "b1_sin")), d))
    raw = term_over_releases(cfg, (0.0, h["a1_cos"], h["b1_sin"]), d, tilt=True)
    per = per + (1.959964 * template_residual(cfg, raw, d) if cfg.estimator.gradient_template else raw)
    # the common-mode term: |T| (m_C/M case pull + drag) at its own mismatch draws, added to the others' magnitude
    from eptest_drake.analysis.common_mode import case_pull, mismatch_draws
    from eptest_drake.model.common_mode import common_mode_transfer

    a_cm = case_pull(cfg)["common_mode_g"] + cfg.common_mode.drag_g
    cm = np.array([abs(common_mode_transfer(cfg, [0.3], m)[0]) for m in mismatch_draws(cfg, cfg.budget.release_draws)])
    cm = cm * a_cm * 9.80665 / b["g_local_m_s2"]
    assert k["common_mode"]["eta_95_over_releases"] == pytest.approx(float(np.quantile(cm, 0.95)), rel=1e-9)
    assert k["common_mode"]["eta_equiv"] == pytest.approx(b["common_mode"]["cmrr_at_fs"] * a_cm * 9.80665
                                                          / b["g_local_m_s2"], rel=1e-12)
    per = np.abs(per) + cm
    assert k["earth_gradient_tilt"]["without_template"]["eta_95_over_releases"] == pytest.approx(
        float(np.quantile(np.abs(raw), 0.95)), rel=1e-9)
    assert b["total_95_over_releases_eta"] == pytest.approx(float(np.quantile(np.abs(per), 0.95)), rel=1e-6)
    assert b["total_upper_95_eta"] == pytest.approx(b["total_95_over_releases_eta"] + 1.959964 * sigma, rel=1e-6)
    assert b["ok"] == (b["total_upper_95_eta"] < b["goal_eta"]) and b["verdict"] == ("met" if b["ok"] else "NOT met")
    assert b["total_linear_eta"] == pytest.approx(sum(abs(x["eta_equiv"]) for x in syst) + k["noise"]["sigma_eta"])
    # the default release's rate error is horizontal: no tilt there, and the budget says so
    assert b["earth_gradient_tilt_closed_form"]["theta_v_rad"] == pytest.approx(0.0, abs=1e-12)
    assert "horizontal" in b["earth_gradient_tilt_closed_form"]["note"]
    # the noise term: at least the single-line least-squares bound (a Monte Carlo of the sensor's own two-channel
    # noise through a plain sinusoid fit)
    from eptest_drake.analysis.spectra import window
    from eptest_drake.systems.capacitive_sensor import readout_noise

    fs = cfg.simulation.sample_rate_hz
    n = int(round(10.0 * fs)) + 1
    tt = np.arange(n) / fs
    w = window("hann2", n)
    X = np.stack([np.cos(2 * np.pi * 0.3 * tt), np.sin(2 * np.pi * 0.3 * tt), np.ones(n)], axis=1)
    amps = []
    for seed in range(300):
        nz = readout_noise(n, fs, 1e-15, 0.0, seed)
        d = nz[:, 0] - nz[:, 1]
        amps.append(np.linalg.lstsq(X * np.sqrt(w)[:, None], d * np.sqrt(w), rcond=None)[0][0])
    single = np.std(amps) / b["response_y_m_per_m_s2"] / b["g_local_m_s2"]
    assert b["noise_eta_per_asd_single_line"] * 1e-15 == pytest.approx(single, rel=0.12)
    assert k["noise"]["sigma_eta"] >= 0.9 * single
    if b["max_sensor_noise_m_per_rthz"] == 0.0:     # a 10 s record: the systematic terms alone exceed the goal
        assert abs(b["total_eta"]) + 1.959964 * np.sqrt(b["total_sigma_eta"] ** 2 - k["noise"]["sigma_eta"] ** 2) \
            > b["goal_eta"]
    # 10 s < 2/λ: the f_s ± λ sidebands sit 0.85 bins from f_s, and the budget says so (the Earth term then
    # exceeds its closed-form bound: checked on the 28 s fall)
    assert any("sidebands f_s ± λ" in w for w in b["warnings"])
    for row in b["leakage"]:
        assert 0 <= row["leakage_factor"] <= 1
    with pytest.raises(ConfigError, match=r"^simulation\.duration_s: a 8 s record cannot tell"):
        error_budget(dataclasses.replace(cfg, simulation=dataclasses.replace(cfg.simulation, duration_s=8.0)),
                     {"differential_P1_accel_g": 1e-16})


def _centred(cfg, T):
    """The default detector with proof mass A's CM offset removed (the pair the gravity engine computes)."""
    det = dataclasses.replace(cfg.detector, A=dataclasses.replace(cfg.detector.A, p_BoBcm_B_m=[0.0, 0.0, 0.0]))
    return dataclasses.replace(cfg, detector=det, simulation=dataclasses.replace(cfg.simulation, duration_s=T))


def test_diagram_capsule_term_is_the_engine_s_for_the_centred_pair_short():
    """10 s: with the CM offsets the gravity engine leaves out (its pair is centred), the Diagram's capsule term —
    a difference of falls fitted with the dynamics fall's frequencies — is the engine's differential P1 to 2 %
    (measured 0.2 %), resolved; the Earth term's σ is below 1e-17."""
    cfg = _centred(default_config(), 10.0)
    b = error_budget(cfg, pair_differential(cfg))
    t = {x["key"]: x for x in b["terms"]}
    assert t["capsule_diagram"]["eta_equiv"] == pytest.approx(t["capsule_engine"]["eta_equiv"], rel=0.02)
    assert t["capsule_diagram"]["resolved"] and t["capsule_engine"]["resolved"]
    assert t["earth_gradient"]["sigma_eta"] < 1e-17


@pytest.mark.slow
def test_diagram_capsule_term_is_the_engine_s_for_the_centred_pair_28s():
    """The same on the 28 s fall; and on the default (A's CM 1 µm off along x and z) the Earth term's σ is below
    1e-17, its 95 % bound below the closed-form bound, and the Diagram's capsule term within 10 % of the engine's
    (measured −6 %: z_CMA)."""
    cfg = _centred(default_config(), 28.0)
    t = {x["key"]: x for x in error_budget(cfg, pair_differential(cfg))["terms"]}
    assert t["capsule_diagram"]["eta_equiv"] == pytest.approx(t["capsule_engine"]["eta_equiv"], rel=0.02)
    d = default_config()
    b = error_budget(d, pair_differential(d))
    t = {x["key"]: x for x in b["terms"]}
    assert t["earth_gradient"]["sigma_eta"] < 1e-17
    assert t["earth_gradient"]["upper_95_eta"] <= b["earth_gradient_closed_form"]["eta_equiv"]
    assert not any("sidebands" in w for w in b["warnings"])
    assert t["capsule_diagram"]["eta_equiv"] == pytest.approx(t["capsule_engine"]["eta_equiv"], rel=0.10)


def test_noise_monte_carlo_matches_falls_with_the_sensors_noise():
    # independent: the scatter of the EP estimate over falls whose CapacitiveSensor adds its own seeded noise
    from eptest_drake.analysis.linear_analysis import linear_analysis as analyse
    from eptest_drake.analysis.simulate import accelerometer_response, estimate_eta, noise_sigma_mc, run_fall

    cfg = default_config()
    sim = dataclasses.replace(cfg.simulation, duration_s=10.0, include_capsule_gravity=False,
                              include_earth_gradient=False)
    cfg = dataclasses.replace(cfg, simulation=sim)
    modes = analyse(cfg)
    lam = modes["precession"]["linearized_elastic_detector"]["body_frame_hz"]
    elastic = [(m.label, m.frequency_hz) for m in modes["spin"] if m.kind == "elastic"]
    H = accelerometer_response(cfg, 0.3)
    asd = 1e-14
    etas = []
    for seed in range(1, 9):
        c = dataclasses.replace(cfg, sensor=dataclasses.replace(cfg.sensor, white_noise_m_per_rthz=asd,
                                                                 noise_seed=seed))
        rec = run_fall(c, progress=None)
        etas.append(estimate_eta(rec, H, 0.3, lam, elastic=elastic).eta)
    mc = noise_sigma_mc(rec, H, 0.3, lam, asd, elastic=elastic, n=16)
    assert np.std(etas, ddof=1) == pytest.approx(mc, rel=0.6)


def test_the_page_check_reads_its_rows_and_compares_to_the_digits_quoted():
    """The checker behind the slow page test: every table row of docs/budget.md that names a field is read, and a
    value agrees with a quote only when it rounds to it."""
    rows = dict(_field_rows(BUDGET_PAGE))
    assert len(rows) >= 20 and rows["total_upper_95_eta"] == "1.49e-15" and rows["terms[5].eta_equiv"] == "0"
    assert _as_quoted(2.3720380808e-16, "2.37e-16") and not _as_quoted(2.3649e-16, "2.37e-16")
    assert _as_quoted(-6.01995, "-6.0") and not _as_quoted(-6.06, "-6.0")
    assert _as_quoted(718.4257, "718") and _as_quoted(0.0, "0") and not _as_quoted(1e-30, "0")
    assert _field({"a": [{"b": 1.5}, {"b": 2.5}]}, "a[1].b") == 2.5


@pytest.mark.slow
def test_the_budget_page_quotes_the_default_budget():
    """docs/budget.md quotes the 28 s default budget (`eptest-drake --json budget`): each number it gives for a
    field agrees with the code to the digits quoted."""
    cfg = default_config()
    b = error_budget(cfg, pair_differential(cfg))
    rows = _field_rows(BUDGET_PAGE)
    assert len(rows) >= 20
    stale = [f"{f}: page {q}, code {_field(b, f)!r}" for f, q in rows if not _as_quoted(_field(b, f), q)]
    assert not stale, "docs/budget.md is stale:\n" + "\n".join(stale)
    assert b["ok"]
