"""Error budget: leakage and noise formulas against closed forms / Monte Carlo; the budget's terms end to end."""

import dataclasses

import numpy as np
import pytest

from eptest_drake.analysis.budget import (
    earth_gradient_estimate,
    g_local,
    leakage_factor,
    noise_sigma_amplitude,
)
from eptest_drake.config import default_config
from eptest_drake.constants import EARTH_GM, EARTH_RADIUS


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
    from eptest_drake.analysis.budget import error_budget

    cfg = default_config()
    cfg = dataclasses.replace(cfg, simulation=dataclasses.replace(cfg.simulation, duration_s=8.0),
                              sensor=dataclasses.replace(cfg.sensor, white_noise_m_per_rthz=1e-15))
    b = error_budget(cfg, {"differential_P1_accel_g": 1e-16})
    t = b["terms"]
    assert t[0]["eta_equiv"] == pytest.approx(1e-16 * 9.80665 / b["g_local_m_s2"], rel=1e-12)
    # the noise term: at least the single-line least-squares bound (a Monte Carlo of the sensor's own two-channel
    # noise through a plain sinusoid fit), and linear in the ASD
    from eptest_drake.analysis.spectra import window
    from eptest_drake.systems.capacitive_sensor import readout_noise

    fs = cfg.simulation.sample_rate_hz
    n = int(round(8.0 * fs)) + 1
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
    assert t[4]["sigma_eta"] >= 0.9 * single
    # at the largest tolerable noise, the noise term uses up what the goal leaves
    remaining = b["goal_eta"] - (b["total_linear_eta"] - t[4]["sigma_eta"])
    if remaining > 0:
        assert b["noise_sigma_eta_at_max"] == pytest.approx(remaining, rel=0.3)
    else:  # an 8 s record cannot separate λ from f_s: the systematic terms alone exceed the goal
        assert b["max_sensor_noise_m_per_rthz"] == 0.0
    syst = max(abs(t[0]["eta_equiv"]), abs(t[1]["eta_equiv"])) + abs(t[2]["eta_equiv"]) + abs(t[3]["eta_equiv"])
    assert b["total_linear_eta"] == pytest.approx(syst + t[4]["sigma_eta"], rel=1e-12)
    assert b["ok"] == (b["total_linear_eta"] < b["goal_eta"])
    assert abs(t[3]["eta_equiv"]) <= b["earth_gradient_closed_form"]["eta_equiv"]  # the closed-form bound
    for row in b["leakage"]:
        assert 0 <= row["leakage_factor"] <= 1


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
