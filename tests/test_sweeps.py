"""Release-tolerance sweeps (analysis/sweeps/, eptest_drake/app/commands/sweep.py, the sweep bench).

Fast tests use 2-3 s falls and coarse grids; every number is checked against something computed
independently: the suspension's static compliance (a 6x6 stiffness matrix built here from the attachment
points), Drake's own package inertia, single in-process simulations with a bisection, an uninterrupted run.
"""

import json
import math
import os
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import numpy as np
import pytest

from eptest_drake.analysis import sweeps
from eptest_drake.app import jsonio
from eptest_drake.app.bench import bench_sweep
from eptest_drake.app.commands import sweep as SC
from eptest_drake.config import dump_config, load_config

SHORT = "sweep: {duration_s: 3.0}\n"


def base_text(extra: str = "", short: str = SHORT) -> str:
    return dump_config(load_config(text=short + extra))


def suspension_compliance(s) -> np.ndarray:
    """6x6 compliance (force/torque at the proof-mass origin -> translation/rotation) of two bushings at the
    attachment points plus the proof mass's torsion springs; built here, independently of Drake."""
    K6 = np.zeros((6, 6))
    kd = np.diag(s.spring_stiffness_N_per_m)
    for p in s.attachment_points_m:
        r = np.asarray(p, float)
        rx = np.array([[0, -r[2], r[1]], [r[2], 0, -r[0]], [-r[1], r[0], 0]])
        B = np.hstack([np.eye(3), -rx])
        K6 += B.T @ kd @ B
    K6[3:, 3:] += np.diag(s.torsion_stiffness_Nm_per_rad)
    return np.linalg.inv(K6)


def electrode_compliance_y(cfg, body="A") -> float:
    """y displacement of the sensed (electrode) point E per unit force along Cy at the proof mass's origin
    [m/N]; E at sensor.lever_arm_m from the pivot line (midpoint of the attachment points) towards Po."""
    s = getattr(cfg.detector, f"suspension_{body}")
    piv = np.mean(s.attachment_points_m, axis=0)
    p_E = piv + cfg.sensor.lever_arm_m * (-piv / np.linalg.norm(piv))
    u = suspension_compliance(s) @ np.array([0.0, 1.0, 0.0, 0.0, 0.0, 0.0])
    return float(u[1] + np.cross(u[3:], p_E)[1])


ZERO_CM = {f"cm_offset_{b}_{c}_m": 0.0 for b in "AB" for c in "xyz"}


# ---------------------------------------------------------------------------------------------- bad input
def test_negative_workers_is_a_one_line_error_naming_the_field():
    with pytest.raises(sweeps.SweepError) as e:
        sweeps.run_cases(base_text(), [], workers=-1)
    msg = str(e.value)
    assert msg.startswith("workers:") and "-1" in msg and "\n" not in msg
    with pytest.raises(sweeps.SweepError, match=r"^workers: must be >= 1, got 0$"):
        SC.run(load_config(text=SHORT), "/nonexistent-never-created", workers=0)


def test_unknown_sweep_parameter_is_a_one_line_error_naming_it():
    with pytest.raises(sweeps.SweepError) as e:
        sweeps.grid_sweep("x", {"spin_wobble_deg": [1.0]}, seed=1)
    assert "'spin_wobble_deg'" in str(e.value) and "\n" not in str(e.value)
    with pytest.raises(sweeps.SweepError, match=r"'detector\.Q\.mass_kg'.*detector\.Q does not exist"):
        sweeps.apply_overrides(load_config(), {"detector.Q.mass_kg": 2.0})
    with pytest.raises(sweeps.SweepError, match="'rate_error_deg_s'.*finite"):
        sweeps.grid_sweep("x", {"rate_error_deg_s": [float("nan")]}, seed=1)
    with pytest.raises(sweeps.SweepError, match="inertia_scale_Cx"):
        sweeps.apply_overrides(load_config(), {"inertia_scale_Cx": -1.0})


def test_cli_reports_bad_sweep_input_on_one_line(tmp_path, capsys):
    from eptest_drake.app.cli import main

    assert main(["--out", str(tmp_path), "sweep", "--workers", "-2"]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("error:") and "--workers" in err and len(err.splitlines()) == 1
    bad = tmp_path / "bad.yaml"
    bad.write_text("sweep: {cm_offset_m: [1e-6, -1e-3]}\n")
    assert main(["--config", str(bad), "--out", str(tmp_path), "sweep"]) == 2
    err = capsys.readouterr().err.strip()
    assert "sweep.cm_offset_m" in err and len(err.splitlines()) == 1
    bad.write_text("sweep: {rate_eror_deg_s: [1]}\n")
    assert main(["--config", str(bad), "--out", str(tmp_path), "sweep"]) == 2
    assert "sweep.rate_eror_deg_s: unknown key" in capsys.readouterr().err


# ---------------------------------------------------------------------------------------------- pieces
def test_overrides_set_the_physical_quantities():
    cfg = sweeps.apply_overrides(load_config(), {"rate_error_deg_s": 2.0, "rate_error_direction_deg": 90.0,
                                            "cm_offset_B_y_m": 3e-6, "inertia_scale_Cx": 1.5,
                                            "budget.end_of_scale_m": 2e-7})
    w = cfg.release.rate_error_rad_s
    assert w[0] == 0.0 and abs(w[1]) < 1e-16 * abs(w[2]) and w[2] == pytest.approx(2.0 * math.pi / 180, rel=1e-15)
    assert cfg.detector.B.p_BoBcm_B_m == [0.0, 3e-6, 0.0]
    assert cfg.detector.A.p_BoBcm_B_m == [1e-6, 0.0, 1e-6]            # untouched
    assert cfg.detector.C.inertia_kg_m2[0] == pytest.approx(0.95 * 1.5)
    assert cfg.budget.end_of_scale_m == 2e-7
    assert load_config().detector.C.inertia_kg_m2[0] == 0.95             # the base is not modified


def test_package_mass_properties_match_drake():
    from eptest_drake.systems.plant import build_detector_plant, package_inertia

    cfg = sweeps.apply_overrides(load_config(), {"cm_offset_A_y_m": 2e-3, "cm_offset_B_z_m": -1e-3,
                                            "inertia_scale_Cx": 0.7})
    mine = sweeps.package_mass_properties(cfg)
    drake = package_inertia(build_detector_plant(cfg.detector))
    np.testing.assert_allclose(mine["I_C"], drake.I_SScm_C, rtol=0, atol=1e-12)
    np.testing.assert_allclose(mine["p_CoScm_C_m"], drake.p_CoScm_C_m, rtol=0, atol=1e-15)
    assert mine["mass_kg"] == pytest.approx(drake.mass_kg, rel=1e-15)


def test_lockin_recovers_a_line_beside_drift_and_nuisance_lines():
    t = np.arange(0, 28.0, 0.01)
    fs, lam = 0.3, 0.085
    line = 3e-12 * np.cos(2 * np.pi * fs * t - 0.7)
    rest = (5e-10 * np.sin(2 * np.pi * lam * t + 0.2) + 2e-11 * np.cos(2 * np.pi * 2 * lam * t)
            + 1e-10 + 4e-12 * t - 1e-13 * t ** 2)
    fit = sweeps.lockin_fit(t, line + rest, fs, nuisance_hz=(lam, 2 * lam))
    assert fit["amplitude"] == pytest.approx(3e-12, rel=1e-6)
    assert fit["phase_rad"] == pytest.approx(-0.7, abs=1e-6)
    # without the nuisance lines the λ line leaks into the f_s estimate: the fit model matters
    bare = sweeps.lockin_fit(t, line + rest, fs)
    assert abs(bare["amplitude"] - 3e-12) > 100 * abs(fit["amplitude"] - 3e-12)
    # a nuisance line within modes.flag_within_bins of f_s cannot be separated and is dropped
    assert sweeps.lockin_fit(t, line, fs, nuisance_hz=(fs + 1.5 / 28,), exclude_bins=2.0)["nuisance_used_hz"] == []
    # the detected lines include the strong λ line
    assert min(abs(f - lam) for f in sweeps.detected_lines(t, line + rest, 1.0)) < 0.2 / 28


def test_rigid_band_keeps_the_slow_line_and_removes_the_elastic_ones():
    """Elastic lines as released from rest (zero value and slope at t = 0, no mean), at the paper case's
    relative sizes (3 Hz torsion ~0.2x, 42 Hz translation ~3x the precession-related part)."""
    for T in (3.0, 28.0):
        t = np.arange(0, T, 0.01)
        slow = 1e-12 * np.sin(2 * np.pi * 0.3 * t)
        f3 = np.cos(2 * np.pi * 3.0 * t) - np.cos(2 * np.pi * 3.5 * t)
        f42 = np.cos(2 * np.pi * 42.0 * t) - np.cos(2 * np.pi * 43.0 * t)
        assert sweeps.rigid_band_peak(t, slow + 2e-13 * f3 + 3e-12 * f42, 1.0) == pytest.approx(1e-12, rel=0.03)
        assert sweeps.rigid_band_peak(t, f42, 1.0) < 1e-3
        # what is left of the 3 Hz lines is their switch-on at release (a documented floor)
        assert sweeps.rigid_band_peak(t, f3, 1.0) < 0.1
    assert sweeps.rigid_band_peak(t, slow, 60.0) == np.max(np.abs(slow))   # corner above Nyquist: no filtering
    # released from a deflected equilibrium: the value at release is the past, so a constant stays constant
    assert sweeps.rigid_band_peak(t, np.full(t.size, 2e-10), 1.0) == pytest.approx(2e-10, rel=1e-12)


def test_tolerance_from_grid_on_a_known_power_law():
    grid = np.array([1.0, 3.0, 10.0, 30.0, 100.0, 300.0])
    peaks = 1e-9 * grid ** 1.5                     # 1e-6 at v = 100, 5.2e-6 at 300
    tol = sweeps.tolerance_from_grid(np.repeat(grid, 2), np.repeat(peaks, 2) * np.tile([1.0, 0.5], 6), 1.5e-6)
    assert tol["max_tolerable"] == 100.0 and tol["first_failing"] == 300.0 and tol["bounded"]
    tol = sweeps.tolerance_from_grid(grid, peaks, 2e-6)
    assert tol["interpolated"] == pytest.approx(100 * 2 ** (1 / 1.5), rel=1e-12)
    tol = sweeps.tolerance_from_grid(np.r_[0.0, grid[:4]], np.r_[5e-8, 5e-8 + peaks[:4]], 1e-6)
    assert not tol["bounded"] and tol["max_tolerable"] == 30.0
    assert tol["extrapolated"] == pytest.approx((0.95e-6 / 1e-9) ** (1 / 1.5), rel=1e-9)


def test_power_law_fit_is_the_least_squares_line_in_log_log():
    x = np.array([0.0, 0.5, 1.0, 2.0, 4.0, 8.0, -1.0])
    y = 3e-9 * np.abs(x) ** 1.7
    y[-1] = 1.0                                     # x <= 0 or y <= 0: left out
    fit = sweeps.power_law_fit(x, y)
    assert fit["n"] == 5
    assert fit["exponent"] == pytest.approx(1.7, rel=1e-12) and fit["coefficient"] == pytest.approx(3e-9, rel=1e-12)
    # with scatter: the closed-form OLS slope cov(ln x, ln y) / var(ln x) and intercept
    rng = np.random.default_rng(4)
    x = np.geomspace(0.01, 10.0, 9)
    y = 2.0 * x ** 0.8 * np.exp(rng.normal(0, 0.1, x.size))
    lx, ly = np.log(x), np.log(y)
    p = np.sum((lx - lx.mean()) * (ly - ly.mean())) / np.sum((lx - lx.mean()) ** 2)
    fit = sweeps.power_law_fit(x, y)
    assert fit["exponent"] == pytest.approx(p, rel=1e-12)
    assert fit["coefficient"] == pytest.approx(math.exp(ly.mean() - p * lx.mean()), rel=1e-12)
    assert math.isnan(sweeps.power_law_fit([1.0], [1.0])["exponent"])


def _rec(index, overrides, **result):
    return {"index": index, "seed": index, "hash": f"h{index}", "overrides": overrides, "result": result,
            "wall_s": 0.1}


def test_summary_of_records_that_follow_known_laws():
    """Records made here (no simulation) whose peaks follow closed forms: y = k d v in the rate error v at the
    configured CM offset d, y = s δ in the CM offset δ; the summary's tolerances are those of the closed forms."""
    cfg = load_config(text="sweep: {cm_offset_directions: [[0.0, 1.0, 0.0], [1.0, 0.0, 0.0]]}")
    eos = cfg.budget.end_of_scale_m
    d_ref = float(np.linalg.norm(np.subtract(cfg.detector.A.p_BoBcm_B_m, cfg.detector.B.p_BoBcm_B_m)))
    k, w0sq, g = 8.9e-7, 1.9e4, 9.7                 # [m per m per deg/s], [1/s^2], [m/s^2]
    common = {"duration_s": 28.0, "omega0_sq": w0sq, "g_local_m_s2": g, "release_springs": "equilibrium",
              "eta_equivalent_fs": 0.0}
    rates = [0.0, 0.03, 0.3, 3.0]
    rate_recs = [_rec(i, {"rate_error_deg_s": v, "rate_error_direction_deg": 0.0}, rate_error_deg_s=v,
                      peak_m=k * d_ref * v, peak_rigid_band_m=k * d_ref * v, **common) for i, v in enumerate(rates)]
    s_y, s_x = 1.9e-4, 7e-7
    mags = [1e-4, 1e-3, 1e-2, 1e-1]
    cm_recs = []
    for dvec, slope in (([0.0, 1.0, 0.0], s_y), ([1.0, 0.0, 0.0], s_x)):
        for m in mags:
            cm_recs.append(_rec(len(cm_recs), {}, cm_offset_A_m=[m * u for u in dvec], peak_m=slope * m, **common))
    f_s = cfg.release.spin_rate_hz
    lam = 2 * math.pi * f_s / 2                      # 2 lambda on f_s
    inertia_recs = [_rec(0, {"inertia_scale_Cx": 0.59}, package={"lambda_rad_s": -lam, "ratio": 0.5},
                         amplitude_fs_m=2e-15, peak_m=1e-12, passed=True, **common),
                    _rec(1, {"inertia_scale_Cx": 1.0}, package={"lambda_rad_s": -0.3 * lam, "ratio": 0.72},
                         amplitude_fs_m=3e-20, peak_m=1e-12, passed=True, **common)]
    mc_peaks = [1e-9, 2e-9, 3e-9, 4e-6]
    mc_recs = [_rec(i, {}, peak_m=p, amplitude_fs_m=0.0, passed=p <= eos, **common) for i, p in enumerate(mc_peaks)]
    out = sweeps.summarize(cfg, {"rate_error": rate_recs, "cm_offset": cm_recs, "inertia_ratio": inertia_recs,
                            "monte_carlo": mc_recs})
    r = out["rate_error"]
    assert not r["bounded"] and r["max_tolerable_deg_s"] == 3.0
    assert r["worst_peak_at_paper_m"] == pytest.approx(k * d_ref * 0.1, rel=1e-12)     # exact for a power law
    assert r["margin_at_paper"] == pytest.approx(eos / (k * d_ref * 0.1), rel=1e-12)
    assert r["end_of_scale_reproducing_paper"]["g"] == pytest.approx(k * d_ref * 0.1 * w0sq / g, rel=1e-12)
    assert r["precession_related"]["exponent"] == pytest.approx(1.0, rel=1e-12)
    assert r["precession_related"]["coefficient_m"] == pytest.approx(k * d_ref, rel=1e-12)
    assert r["extrapolated_deg_s"] == pytest.approx(eos / (k * d_ref), rel=1e-9)
    for row in r["cm_offset_tolerance_at_rate"]:                       # y = k d v  =>  d_tol = EoS / (k v)
        v = row["rate_error_deg_s"]
        assert (row["cm_offset_diff_tolerable_m"] is None) if v == 0 else \
            row["cm_offset_diff_tolerable_m"] == pytest.approx(eos / (k * v), rel=1e-12)
    c = out["cm_offset"]
    assert c["bounded"] and c["max_tolerable_m"] == 1e-3 and c["most_sensitive_direction"] == [0.0, 1.0, 0.0]
    assert c["interpolated_m"] == pytest.approx(eos / s_y, rel=1e-12)
    x_dir = c["directions"][1]
    assert not x_dir["bounded"] and x_dir["extrapolated_m"] == pytest.approx(eos / s_x, rel=1e-9)
    assert x_dir["scaling"]["exponent"] == pytest.approx(1.0, rel=1e-12)
    i = out["inertia_ratio"]
    assert i["largest_amplitude_fs"]["inertia_scale_Cx"] == 0.59 and i["all_passed"]
    assert i["cases"][0]["nearest_precession_harmonic"]["k"] == 2
    assert i["cases"][0]["nearest_precession_harmonic"]["bins_from_fs"] == pytest.approx(0.0, abs=1e-12)
    m = out["monte_carlo"]
    assert m["pass_fraction"] == 0.75 and m["peak_m"]["max"] == 4e-6 and m["peak_m"]["median"] == pytest.approx(2.5e-9, rel=1e-12)
    assert m["margin"] == pytest.approx(eos / 4e-6, rel=1e-12)


@pytest.mark.parametrize("eos, rate_verdict, cm_verdicts", [
    (1e-30, "fails at every value", ["fails at every value", "fails at every value"]),
    (1e-6, "not bounded (passes at every value)", ["bounded", "not bounded (passes at every value)"]),
    (1e3, "not bounded (passes at every value)", ["not bounded (passes at every value)"] * 2)])
def test_summary_of_any_grid_says_bounded_not_bounded_or_fails_everywhere(eos, rate_verdict, cm_verdicts):
    """Records with peaks y = s δ along two directions and y = k v in the rate: with an end of scale below every
    peak, between them, or above all of them, the summary says which (no TypeError), and its tolerances are
    the grid values the closed forms pass."""
    cfg = load_config(text=f"budget: {{end_of_scale_m: {eos!r}}}\n"
                           "sweep: {cm_offset_directions: [[0.0, 1.0, 0.0], [1.0, 0.0, 0.0]]}")
    common = {"duration_s": 28.0, "omega0_sq": 1.9e4, "g_local_m_s2": 9.7, "release_springs": "equilibrium",
              "eta_equivalent_fs": 0.0}
    rates, mags = [0.03, 0.3, 3.0], [1e-4, 1e-3, 1e-2, 1e-1]
    rate_recs = [_rec(i, {"rate_error_deg_s": v, "rate_error_direction_deg": 0.0}, rate_error_deg_s=v,
                      peak_m=1e-8 * v, peak_rigid_band_m=1e-8 * v, **common) for i, v in enumerate(rates)]
    cm_recs = [_rec(0, {}, cm_offset_A_m=[m * u for u in d], peak_m=s_ * m, **common)
               for d, s_ in (([0.0, 1.0, 0.0], 1.9e-4), ([1.0, 0.0, 0.0], 7e-7)) for m in mags]
    out = sweeps.summarize(cfg, {"rate_error": rate_recs, "cm_offset": cm_recs, "inertia_ratio": [], "monte_carlo": []})
    r, c = out["rate_error"], out["cm_offset"]
    assert r["verdict"] == rate_verdict and [p["verdict"] for p in c["directions"]] == cm_verdicts
    passing = [v for v in rates if 1e-8 * v <= eos]
    assert r["max_tolerable_deg_s"] == (max(passing) if passing else None)
    per_dir = [max([m for m in mags if s_ * m <= eos], default=None) for s_ in (1.9e-4, 7e-7)]
    assert [p["max_tolerable_m"] for p in c["directions"]] == per_dir
    if None in per_dir:
        assert c["max_tolerable_m"] is None and c["verdict"].startswith("fails at every value along")
    else:
        assert c["max_tolerable_m"] == min(per_dir)
    json.dumps(out, allow_nan=True)                                     # the summary is plain data


def test_case_seeds_and_monte_carlo_draws_are_deterministic_per_case():
    a = sweeps.monte_carlo_sweep("mc", 5, seed=7, rate_sigma_deg_s=0.1, cm_sigma_m=1e-5, inertia_halfwidth=0.1)
    b = sweeps.monte_carlo_sweep("mc", 3, seed=7, rate_sigma_deg_s=0.1, cm_sigma_m=1e-5, inertia_halfwidth=0.1)
    c = sweeps.monte_carlo_sweep("mc", 3, seed=8, rate_sigma_deg_s=0.1, cm_sigma_m=1e-5, inertia_halfwidth=0.1)
    assert [x.overrides for x in a.cases[:3]] == [x.overrides for x in b.cases]   # independent of n
    assert all(x.overrides != y.overrides for x, y in zip(b.cases, c.cases))
    assert len({x.seed for x in a.cases}) == 5
    assert sweeps.case_seed(7, "mc", 2) == a.cases[2].seed != sweeps.case_seed(7, "other", 2)


# ---------------------------------------------------------------------------------------------- physics
@pytest.mark.parametrize("release, factor", [("equilibrium", 1.0), ("relaxed", 2.0)])
def test_sensitive_axis_cm_offset_gives_the_centrifugal_deflection(release, factor):
    """A CM offset δ_y of A along the sensitive axis meets the centrifugal force m ω_s² δ_y: the static
    deflection of the sensed point is m ω_s² δ_y c_Ey (c_Ey from the 6x6 suspension stiffness built here).
    Released in its spinning equilibrium the proof mass stays there (peak = 1x static); released with the
    springs unstretched it is an undamped step (peak = 2x static)."""
    cfg = load_config()
    d = 1e-4
    text = base_text(f"simulation: {{release_springs: {release}}}\n")
    r = sweeps.run_case(text, {**ZERO_CM, "cm_offset_A_y_m": d, "rate_error_deg_s": 0.0}, 1)
    assert r["release_springs"] == release
    ws = 2 * math.pi * cfg.release.spin_rate_hz
    expect = factor * cfg.detector.A.mass_kg * ws ** 2 * d * electrode_compliance_y(cfg)
    assert r["peak_m"] == pytest.approx(expect, rel=0.03)


def test_precession_response_is_linear_in_rate_and_offset_as_the_rigid_body_predicts():
    """With a CM offset δ_x of A along the spin axis and a transverse rate error ω_⊥, the case's points see
    in C a transverse acceleration δ ω_⊥ (ω_s − λ) = δ ω_⊥ ω_nut (ω_nut = I_x ω_s / I_t, the inertial
    nutation rate) turning at λ; the suspension answers quasi-statically (λ ≪ ω0), so the differential
    displacement is δ ω_⊥ ω_nut / ω0² with ω0² = 1/(m c_Ey): linear in the rate error, not quadratic."""
    cfg = load_config()
    for d, rate in ((1e-4, 0.25), (1e-3, 0.25), (1e-4, 2.0)):
        r = sweeps.run_case(base_text(), {**ZERO_CM, "cm_offset_A_x_m": d, "rate_error_deg_s": rate}, 1)
        pk = sweeps.package_mass_properties(sweeps.apply_overrides(cfg, {**ZERO_CM, "cm_offset_A_x_m": d}))
        w_nut = pk["I_x"] / pk["I_t"] * 2 * math.pi * cfg.release.spin_rate_hz
        omega0_sq = 1.0 / (cfg.detector.A.mass_kg * electrode_compliance_y(cfg))
        assert r["omega0_sq"] == pytest.approx(omega0_sq, rel=1e-6)      # the sensor's ω0², same suspension
        assert r["peak_m"] == pytest.approx(d * math.radians(rate) * w_nut / omega0_sq, rel=0.01)


def test_project_runner_matches_the_bare_plant():
    """The sweep's runner (the full free-fall Diagram with its sensor, gravity off) against the sweep module's
    own Drake simulation of the bare plant with the sensed point computed from the joint states (relaxed
    release: the state of systems.plant.release_state)."""
    text = base_text("simulation: {release_springs: relaxed}\n")
    cfg = sweeps.effective_config(text, {"rate_error_deg_s": 1.0, "cm_offset_A_y_m": 1e-5}, 1)
    t, a = sweeps.differential_displacement(cfg)
    t2, b = sweeps.plant_differential_displacement(cfg)
    np.testing.assert_allclose(t, t2, rtol=0, atol=1e-9)
    assert np.abs(a).max() > 1e-10
    assert np.abs(a - b).max() < 1e-6 * np.abs(a).max()


def test_identical_proof_masses_without_offsets_give_no_differential_signal():
    for release, floor in (("relaxed", 1e-6), ("equilibrium", 1e-3)):
        text = base_text(f"simulation: {{release_springs: {release}}}\n")
        ref = sweeps.run_case(text, {"rate_error_deg_s": 1.0}, 1)["peak_m"]
        none = sweeps.run_case(text, {**ZERO_CM, "rate_error_deg_s": 1.0}, 1)["peak_m"]
        # (the equilibrium release is found numerically: its residual is a ~1e-5 floor)
        assert ref > 1e-13 and none < floor * ref


# ---------------------------------------------------------------------------------------------- boundary
# Slow; in the default suite, tests/test_sweeps.py::test_sweep_command_writes_outputs_and_finds_the_cm_tolerance
# finds a sweep's boundary.
@pytest.mark.slow
def test_rate_error_boundary_agrees_with_bisection_on_single_simulations():
    """A's CM offset along x only: the response grows with the rate error (no centrifugal step at zero
    rate); the end-of-scale is put inside the grid; the sweep's pass/fail boundary must bracket the
    boundary found by bisection on single in-process simulations, to the grid's resolution."""
    extra = ("detector: {A: {p_BoBcm_B_m: [1.0e-4, 0.0, 0.0]}}\n"
             "budget: {end_of_scale_m: 9.0e-11}\n")
    text = base_text(extra)
    grid = [0.25, 0.5, 1.0, 2.0]
    sw = sweeps.grid_sweep("rate", {"rate_error_deg_s": grid}, seed=3)
    recs = sweeps.run_cases(text, sw.cases, workers=2, progress=None)
    res = [r["result"] for r in recs]
    tol = sweeps.tolerance_from_grid(grid, [r["peak_m"] for r in res], res[0]["end_of_scale_m"])
    assert tol["bounded"] and tol["max_tolerable"] in grid[:-1]      # the end-of-scale is crossed in the grid
    bis = sweeps.bisect_tolerance(text, "rate_error_deg_s", 0.0, 4.0, tol=0.02)
    assert tol["max_tolerable"] <= bis["last_pass"] < bis["first_fail"] <= tol["first_failing"]
    # the interpolated crossing is within the bisection's bracket to the grid's resolution
    assert abs(tol["interpolated"] - bis["first_fail"]) < tol["first_failing"] - tol["max_tolerable"]
    # measured scaling with the rate error (x offset): linear, as (ω_s + λ) ω_⊥ δ_x predicts
    assert sweeps.power_law_fit(grid, [r["peak_m"] for r in res])["exponent"] == pytest.approx(1.0, abs=0.15)


# ---------------------------------------------------------------------------------------------- engine
def _small_sweeps():
    return [sweeps.grid_sweep("rate", {"rate_error_deg_s": [0.0, 0.3], "rate_error_direction_deg": [0.0, 90.0]},
                         seed=11),
            sweeps.monte_carlo_sweep("mc", 3, seed=11, rate_sigma_deg_s=0.2, cm_sigma_m=1e-5, inertia_halfwidth=0.1)]


@pytest.fixture(scope="module")
def one_worker_run(tmp_path_factory):
    store = tmp_path_factory.mktemp("store1")
    out = sweeps.run_sweeps(base_text(), _small_sweeps(), workers=1, store=store, progress=None)
    return store, out


def _strip(out):
    return json.dumps({k: [{kk: r[kk] for kk in ("index", "seed", "hash", "overrides", "result")} for r in v]
                       for k, v in out.items()}, sort_keys=True)


# Slow; in the default suite,
# tests/test_campaign.py::test_short_campaign_recovers_eta_identically_on_1_and_2_workers_and_resumes runs the same
# engine on 1 and 2 workers.
@pytest.mark.slow
def test_results_bit_identical_with_one_and_two_workers(one_worker_run):
    _, one = one_worker_run
    two = sweeps.run_sweeps(base_text(), _small_sweeps(), workers=2, progress=None)
    assert _strip(one) == _strip(two)
    peaks = [r["result"]["peak_m"] for v in one.values() for r in v]
    assert len(set(peaks)) == len(peaks) == 6                      # distinct cases, not a trivial equality
    # and identical to the same case run in this process, outside Dask
    r = one["mc"][1]
    assert sweeps.run_case(base_text(), r["overrides"], r["seed"]) == r["result"]


def test_existing_cluster_by_scheduler_address(one_worker_run):
    import logging

    from distributed import LocalCluster

    _, one = one_worker_run
    with LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=":0",
                      silence_logs=logging.ERROR) as cl:
        there = sweeps.run_sweeps(base_text(), _small_sweeps(), scheduler=cl.scheduler_address, progress=None)
        assert len(cl.scheduler_info["workers"]) == 2                    # the cluster outlives the sweep
    assert _strip(there) == _strip(one)


# Slow; the default suite's resume checks:
# tests/test_store_faults.py::test_ctrl_c_during_a_sweep_is_one_line_exit_130_and_the_rerun_resumes and
# tests/test_campaign.py::test_short_campaign_recovers_eta_identically_on_1_and_2_workers_and_resumes.
@pytest.mark.slow
def test_resume_runs_only_missing_cases_and_gives_the_same_results(one_worker_run, tmp_path):
    _, ref = one_worker_run
    todo = _small_sweeps()
    cases = [c for s in todo for c in s.cases]
    msgs = []
    # "interrupted" run: the fourth case raises on its worker; the three others finish and are stored
    doomed = cases[3].seed

    def task(payload):                     # pickled by value: a crash in one case only
        if payload["seed"] == doomed:
            raise RuntimeError("simulated crash")
        return sweeps.run_case_task(payload)

    with pytest.raises(RuntimeError, match=r"1 of 4 sweep cases failed.*simulated crash"):
        sweeps.run_cases(base_text(), cases[:4], workers=2, store=tmp_path, progress=msgs.append, task=task)
    assert len(list(tmp_path.glob("*.json"))) == 3
    msgs.clear()
    out = sweeps.run_sweeps(base_text(), todo, workers=2, store=tmp_path, progress=msgs.append)
    assert msgs[0].startswith("sweep: 3/6 cases done (3 from the store), 3 to run")
    assert _strip(out) == _strip(ref)
    # a finished store is reused as it is: nothing runs, no cluster is started
    msgs.clear()
    again = sweeps.run_sweeps(base_text(), todo, workers=2, store=tmp_path, progress=msgs.append)
    assert msgs == ["sweep: 6/6 cases done (6 from the store), 0 to run"] and _strip(again) == _strip(ref)


# Slow; in the default suite,
# tests/test_campaign.py::test_short_campaign_recovers_eta_identically_on_1_and_2_workers_and_resumes checks that a
# resume from the store gives the first run's results.
@pytest.mark.slow
def test_store_records_are_what_a_resume_returns(tmp_path):
    sw = sweeps.grid_sweep("rate", {"rate_error_deg_s": [0.2]}, seed=1)
    (rec,) = sweeps.run_cases(base_text(), sw.cases, workers=1, store=tmp_path, progress=None)
    f = tmp_path / f"{rec['hash']}.json"
    d = json.loads(f.read_text())
    d["result"]["peak_m"] = -1.0                                   # a marker only the store can return
    d["checksum"] = sweeps.result_checksum(d["hash"], d["result"], d["wall_s"])   # a sound record, re-sealed
    f.write_text(json.dumps(d))
    (again,) = sweeps.run_cases(base_text(), sw.cases, workers=1, store=tmp_path, progress=None)
    assert again["result"]["peak_m"] == -1.0
    # a different effective configuration has a different key
    other = sweeps.grid_sweep("rate", {"rate_error_deg_s": [0.2]}, seed=1, base={"budget.end_of_scale_m": 1e-7})
    h2 = sweeps.config_hash(sweeps.effective_config(base_text(), other.cases[0].overrides, other.cases[0].seed))
    assert h2 != rec["hash"]
    f.write_text("{ half written")                                 # a torn file is simply run again
    (fresh,) = sweeps.run_cases(base_text(), sw.cases, workers=1, store=tmp_path, progress=None)
    assert fresh["result"] == rec["result"]


_KILL_SCRIPT = """
import sys
from eptest_drake.analysis import sweeps
if __name__ == "__main__":
    text = open(sys.argv[1]).read()
    sw = sweeps.grid_sweep("rate", {"rate_error_deg_s": [0.1, 0.4, 0.8, 1.2, 1.6, 2.0]}, seed=5)
    sweeps.run_cases(text, sw.cases, workers=1, store=sys.argv[2], progress=None)
"""


def test_killed_sweep_subprocess_resumes_to_the_uninterrupted_result(tmp_path):
    text = base_text()
    (tmp_path / "cfg.yaml").write_text(text)
    (tmp_path / "run.py").write_text(_KILL_SCRIPT)
    store = tmp_path / "store"
    p = subprocess.Popen([sys.executable, str(tmp_path / "run.py"), str(tmp_path / "cfg.yaml"), str(store)],
                         start_new_session=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        t0 = time.time()
        while time.time() - t0 < 120 and not list(store.glob("*.json")) and p.poll() is None:
            time.sleep(0.05)
    finally:
        if p.poll() is None:
            os.killpg(p.pid, signal.SIGKILL)                        # the process group this test started
        p.wait()
    n_stored = len(list(store.glob("*.json")))
    assert 1 <= n_stored < 6
    sw = sweeps.grid_sweep("rate", {"rate_error_deg_s": [0.1, 0.4, 0.8, 1.2, 1.6, 2.0]}, seed=5)
    msgs = []
    out = sweeps.run_cases(text, sw.cases, workers=2, store=store, progress=msgs.append)
    assert msgs[0].startswith(f"sweep: {n_stored}/6 cases done ({n_stored} from the store)")
    ref = [sweeps.run_case(text, c.overrides, c.seed) for c in sw.cases]
    assert [r["result"] for r in out] == ref


# ---------------------------------------------------------------------------------------------- command
def test_sweep_command_writes_outputs_and_finds_the_cm_tolerance(tmp_path):
    cfg = load_config(text=textwrap.dedent("""
        sweep:
          duration_s: 2.0
          rate_error_deg_s: [0.0, 0.5]
          rate_error_direction_deg: [0.0]
          cm_offset_m: [1.0e-4, 1.0e-2]
          cm_offset_directions: [[0.0, 1.0, 0.0]]
          inertia_scale_Cx: [1.0]
          mc_cases: 2
        """))
    msgs = []
    res = SC.run(cfg, tmp_path, workers=2, progress=msgs.append)
    for f in ("sweep_rate_error.png", "sweep_cm_offset.png", "sweeps.json", "sweeps.csv"):
        assert (tmp_path / f).stat().st_size > 500
    written = json.loads((tmp_path / "sweeps.json").read_text())
    assert written.pop("provenance")["config_sha256"] == jsonio.provenance(dump_config(cfg))["config_sha256"]
    assert written == json.loads(jsonio.dumps(res))          # the file is the result, as strict JSON
    assert res["rate_error"]["paper_deg_s"] == 0.1 and res["rate_error"]["max_tolerable_deg_s"] == 0.5
    assert not res["rate_error"]["bounded"] and len(res["rate_error"]["cases"]) == 2
    assert res["monte_carlo"]["n"] == 2 and 0 <= res["monte_carlo"]["pass_fraction"] <= 1
    # the y-offset crossing (equilibrium release), against the static deflection m ω_s² δ c_Ey built here
    assert res["rate_error"]["release_springs"] == "equilibrium"
    ws = 2 * math.pi * cfg.release.spin_rate_hz
    expect = cfg.budget.end_of_scale_m / (ws ** 2 * electrode_compliance_y(cfg))
    cm = res["cm_offset"]
    assert cm["bounded"] and cm["max_tolerable_m"] == 1e-4
    assert cm["interpolated_m"] == pytest.approx(expect, rel=0.05)
    rows = (tmp_path / "sweeps.csv").read_text().strip().splitlines()
    assert len(rows) == 1 + 2 + 2 + 1 + 2
    msgs.clear()
    again = SC.run(cfg, tmp_path, workers=2, progress=msgs.append)
    assert msgs == ["sweep: 7/7 cases done (7 from the store), 0 to run"]
    assert json.dumps(again["rate_error"]["cases"]) == json.dumps(res["rate_error"]["cases"])


def test_bench_runs_the_same_cases_on_one_and_two_workers_and_its_clock_encloses_them():
    cfg = load_config()
    b = bench_sweep(cfg, None, workers=2, n_cases=4, duration_s=1.0)
    one, two = b["case_results"]["one_worker"], b["case_results"]["n_workers"]
    assert b["workers"] == 2 and len(one) == len(two) == len(b["case_overrides"]) == 4
    assert b["identical_results"] and all(x == y for x, y in zip(one, two))     # case by case
    assert len({r["peak_m"] for r in one}) == 4                                  # four different cases
    # each equal to the same case run in this process, outside Dask
    text = dump_config(cfg)
    assert [sweeps.run_case(text, ov, 0) for ov in b["case_overrides"]] == one
    # the efficiency is t1 / (N tN) of the returned timings
    assert b["parallel_efficiency"] == pytest.approx(b["one_worker_s"] / (2 * b["n_workers_s"]), rel=1e-12)
    assert b["speedup"] == pytest.approx(b["one_worker_s"] / b["n_workers_s"], rel=1e-12)
    # the timed interval holds the work measured on the workers: one worker runs the cases one after another,
    # two workers need at least the longest case and half the total
    w1, w2 = b["case_wall_s"]["one_worker"], b["case_wall_s"]["n_workers"]
    assert b["one_worker_s"] >= sum(w1)
    assert b["n_workers_s"] >= max(max(w2), sum(w2) / 2)


@pytest.mark.slow
def test_paper_case_full_fall_precession_line_and_commensurate_inertia_ratio():
    """28 s falls of the paper's case (equilibrium release): the peak at the paper's rate error follows the
    rigid-body prediction, and the inertia ratio that puts 2λ on f_s (I_x/I_t = 0.5) raises the f_s amplitude
    by orders of magnitude over the paper's ratio (0.717), where it is ~1 % of the EP goal."""
    text = base_text(short="")
    cfg = load_config()
    sw = sweeps.grid_sweep("inertia", {"inertia_scale_Cx": [0.59, 1.0]}, seed=2)
    recs = sweeps.run_cases(text, sw.cases, workers=2, progress=None)
    commensurate, paper = (r["result"] for r in recs)
    assert commensurate["duration_s"] == 28.0 and commensurate["package"]["ratio"] == pytest.approx(0.5, abs=1e-3)
    assert commensurate["amplitude_fs_m"] > 1e3 * paper["amplitude_fs_m"]
    assert commensurate["eta_equivalent_fs"] > cfg.budget.eta_goal > 10 * paper["eta_equivalent_fs"]
    w_nut = paper["package"]["I_x"] / paper["package"]["I_t"] * 2 * math.pi * cfg.release.spin_rate_hz
    d_x = cfg.detector.A.p_BoBcm_B_m[0]
    omega_perp = math.hypot(*cfg.release.rate_error_rad_s[1:])
    assert paper["peak_m"] == pytest.approx(d_x * omega_perp * w_nut / paper["omega0_sq"], rel=0.01)


def test_store_key_ignores_the_case_seed_without_noise_and_keeps_it_with_noise():
    from eptest_drake.config import dump_config

    base = dump_config(load_config())
    a = sweeps.effective_config(base, {"rate_error_deg_s": 0.3}, seed=1)
    b = sweeps.effective_config(base, {"rate_error_deg_s": 0.3}, seed=999)
    assert a.sensor.noise_seed != b.sensor.noise_seed and sweeps.config_hash(a) == sweeps.config_hash(b)
    noisy = dump_config(load_config(text="sensor: {white_noise_m_per_rthz: 1.0e-15}"))
    assert sweeps.config_hash(sweeps.effective_config(noisy, {}, seed=1)) != sweeps.config_hash(sweeps.effective_config(noisy, {}, seed=2))


def test_code_fingerprint_covers_every_module_a_case_runs():
    """Every module of the package imported once a case has run in this process (the app layer aside) is in
    the fingerprint's file list, the sweeps subpackage's own modules included; names are unique."""
    sweeps.run_case(base_text(short="sweep: {duration_s: 0.2}\n"), {"rate_error_deg_s": 0.1}, 0)
    files = sweeps.fingerprint_files()
    covered = {f.resolve() for _, f in files}
    ran = {Path(m.__file__).resolve() for name, m in list(sys.modules.items())
           if name.startswith("eptest_drake") and not name.startswith("eptest_drake.app")
           and getattr(m, "__file__", None)}
    assert {Path(sweeps.__file__).resolve().parent / f"{n}.py" for n in ("cases", "engine", "metrics", "store")} <= ran
    assert ran <= covered, sorted(str(p) for p in ran - covered)
    assert len({f for _, f in files}) == len(files)
    assert not any("app" in Path(n).parts for n, _ in files)


def _compiled_kernel_signatures() -> int:
    from eptest_drake.systems import forces_kernel

    return len(forces_kernel.generalized_forces.signatures)


def test_a_cluster_worker_compiles_the_kernels_before_any_case():
    """A worker of the engine's cluster has the force kernel compiled (or loaded from the cache) as soon as the
    cluster is up, before it ran any case."""
    with sweeps.Cluster(1, None) as c:
        counts = c.client.run(_compiled_kernel_signatures)
    assert counts and all(n >= 1 for n in counts.values()), counts
