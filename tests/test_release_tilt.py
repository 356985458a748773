"""The release-tilt systematic: Earth's gradient on the axial CM separation once the release rate error tilts the
spin axis (closed form, falls, the budget's surrogate over the release distribution); docs/budget.md quotes
these checks."""

import dataclasses
import math

import numpy as np
import pytest

from eptest_drake.analysis.accelerometer import template_response
from eptest_drake.analysis.budget_releases import (
    harmonic_fit,
    release_draws,
    term_over_releases,
    tilt_closed_form_over_releases,
)
from eptest_drake.analysis.ep_estimate import estimate_eta
from eptest_drake.analysis.fall import run_fall
from eptest_drake.analysis.fall_analysis import analyse_record, precession_line_hz
from eptest_drake.analysis.linear_analysis import linear_analysis
from eptest_drake.config import default_config
from eptest_drake.model.constants import EARTH_GM, EARTH_RADIUS
from eptest_drake.model.earth_tilt import axial_separation, earth_tilt_eta, spin_axis_tilt
from eptest_drake.model.package import package_mass_properties

#: Measured agreement of the Diagram's tilt term (the budget's difference fit) with the closed form: 1.8 % at
#: 90°, 1.2 % at 45° (the quasi-static point-separation closed form leaves out how the three bodies respond; the
#: tidal signal along the recorded attitude, through the same line-by-line responses, sits 0.6 % from the closed
#: form and 2.4 % from the fall).
FALL_TOL = 0.025


def _tilt_fall(cfg):
    """The budget's way: the Earth-gradient fall minus the fall without, fitted with the dynamics fall's lines."""
    modes = linear_analysis(cfg)
    lam = precession_line_hz(cfg, modes)
    f_s = cfg.release.spin_rate_hz
    resp = template_response(cfg, f_s, lam)
    recs = {}
    for earth in (False, True):
        c = dataclasses.replace(cfg, simulation=dataclasses.replace(
            cfg.simulation, eta=0.0, include_capsule_gravity=False, include_earth_gradient=earth))
        recs[earth] = run_fall(c, progress=None, record_states=False)
    r0 = recs[False]
    e0 = analyse_record(cfg, dataclasses.replace(r0, measured=r0.gap), modes=modes, response=resp)["estimate"]
    return estimate_eta(recs[True], resp, f_s, e0.precession_hz, signal=recs[True].gap[:, 2] - r0.gap[:, 2],
                        pinned=e0).eta


def test_tilt_closed_form_special_cases():
    """Phase 0 with the default (horizontal) rate error: no tilt; phase 90°: the rate error is vertical and
    tan θ_v = I_yy ω_y / (I_xx ω_s) (the package's diagonal inertia, by hand), η = −3kΔx sin θ_v/g = −3.46e-15 for
    Δx = 1 µm and 1e-2 rad/s; odd in the phase; zero without an axial separation."""
    cfg = default_config()
    assert abs(float(spin_axis_tilt(cfg))) < 1e-12 and abs(float(earth_tilt_eta(cfg))) < 1e-24
    I = package_mass_properties(cfg.detector).I_SScm_C
    ws = 2 * math.pi * cfg.release.spin_rate_hz
    theta = math.atan(I[1, 1] * 1e-2 / (I[0, 0] * ws))
    assert float(spin_axis_tilt(cfg, phase_deg=90.0)) == pytest.approx(theta, rel=1e-9)
    r = EARTH_RADIUS + cfg.simulation.altitude_m
    k, g = EARTH_GM / r ** 3, EARTH_GM / r ** 2
    assert float(axial_separation(cfg)) == pytest.approx(1e-6, rel=1e-4)
    want = -3 * k * float(axial_separation(cfg)) * math.sin(theta) / g
    assert float(earth_tilt_eta(cfg, phase_deg=90.0)) == pytest.approx(want, rel=1e-12)
    assert float(earth_tilt_eta(cfg, phase_deg=90.0)) == pytest.approx(-3.46e-15, rel=2e-3)
    assert float(earth_tilt_eta(cfg, phase_deg=-90.0)) == pytest.approx(-want, rel=1e-9)
    same = dataclasses.replace(cfg, detector=dataclasses.replace(
        cfg.detector, B=dataclasses.replace(cfg.detector.B, p_BoBcm_B_m=list(cfg.detector.A.p_BoBcm_B_m))))
    assert abs(float(earth_tilt_eta(same, phase_deg=90.0))) < 1e-25


def test_harmonic_fit_is_exact_for_a_first_harmonic():
    """Three equally spaced phases give a0, a1, b1 of a0 + a1 cos φ + b1 sin φ exactly."""
    a0, a1, b1 = 2e-16, -3e-15, 1.5e-15
    ph = np.radians([0.0, 120.0, 240.0])
    got = harmonic_fit(a0 + a1 * np.cos(ph) + b1 * np.sin(ph))
    assert got == pytest.approx((a0, a1, b1), rel=1e-12, abs=1e-30)


def test_tilt_surrogate_distribution_matches_the_closed_form_on_the_same_draws():
    """The budget's tilt surrogate, with its harmonic taken from the closed form at three phases, reproduces the
    closed form's 95 % over the default release distribution within 10 % (it linearises sin θ_v and Δx's
    dependence on the rate error)."""
    cfg = default_config()
    vals = [float(earth_tilt_eta(cfg, phase_deg=p)) for p in (0.0, 120.0, 240.0)]
    _, a1, b1 = harmonic_fit(vals)
    d = release_draws(cfg, 400)
    sur = term_over_releases(cfg, (0.0, a1, b1), d, tilt=True)
    cf = tilt_closed_form_over_releases(cfg, d)
    q = [float(np.quantile(np.abs(x), 0.95)) for x in (sur, cf)]
    assert q[0] == pytest.approx(q[1], rel=0.10)
    assert np.corrcoef(sur, cf)[0, 1] > 0.99


def test_tilt_term_of_a_fall_at_90_degrees_against_the_closed_form():
    """Phase 90° (the default rate error then vertical): the Diagram's tilt term is the closed form's −3.46e-15
    within 2.5 % (measured 1.8 %)."""
    cfg = default_config()
    cfg.release.spin_phase_deg = 90.0
    assert _tilt_fall(cfg) == pytest.approx(float(earth_tilt_eta(cfg)), rel=FALL_TOL)


@pytest.mark.slow
def test_tilt_term_closed_form_against_falls_at_45_and_90_degrees():
    """Both phases of the issue's check: within 2.5 % of −3kΔx sin θ_v/g (measured 1.2 % at 45°, 1.8 % at 90°)."""
    for phase in (45.0, 90.0):
        cfg = default_config()
        cfg.release.spin_phase_deg = phase
        assert _tilt_fall(cfg) == pytest.approx(float(earth_tilt_eta(cfg)), rel=FALL_TOL), phase


def _phase_set(cfg, offsets=(0.0, 120.0, 240.0)):
    out = []
    for off in offsets:
        c = dataclasses.replace(cfg, release=dataclasses.replace(
            cfg.release, spin_phase_deg=cfg.release.spin_phase_deg + off))
        out.append(_tilt_fall(c))
    return out


@pytest.mark.slow
def test_release_surrogate_against_a_full_fall_at_another_release():
    """The budget's surrogate of the tilt term (its first harmonic from three falls at the nominal release)
    against full falls at three other releases (other phase, rate-error direction and magnitude, CM offsets):
    within 5 % of the full fall's term plus 2e-17 (the phase-independent part the surrogate also carries)."""
    cfg = default_config()
    a0, a1, b1 = harmonic_fit(_phase_set(cfg))
    releases = [(30.0, 60.0, 0.8, (2e-6, 0.0, 1e-6), (0.5e-6, 1e-6, 0.0)),
                (135.0, -40.0, 1.2, (0.3e-6, -1e-6, 0.0), (-0.7e-6, 0.0, 0.5e-6)),
                (-100.0, 170.0, 1.0, (1.5e-6, 0.0, -1e-6), (0.0, 0.0, 0.0))]
    for phase, psi, scale, pA, pB in releases:
        w = 1e-2 * scale
        c = default_config()
        c.release.spin_phase_deg = phase
        c.release.rate_error_rad_s = [0.0, w * math.cos(math.radians(psi)), w * math.sin(math.radians(psi))]
        c.detector.A.p_BoBcm_B_m, c.detector.B.p_BoBcm_B_m = list(pA), list(pB)
        d = {"rate_error_rad_s": np.array([w]), "direction_deg": np.array([psi]), "phase_deg": np.array([phase]),
             "p_A_C": np.array([pA]), "p_B_C": np.array([pB]),
             "rate_error_C": np.array([c.release.rate_error_rad_s])}
        sur = float(a0 + term_over_releases(cfg, (0.0, a1, b1), d, tilt=True)[0])
        full = _tilt_fall(c)
        assert abs(sur - full) <= 0.05 * abs(full) + 2e-17, (phase, psi, sur, full)


def test_tilt_requirement_inverts_the_closed_form():
    """At the joint limit the closed form gives the allocation: Δx = max_axial_separation_m with the nominal
    rate error vertical, and the nominal Δx with the vertical rate error at its one-at-a-time limit."""
    from eptest_drake.analysis.budget_releases import tilt_requirement

    cfg = default_config()
    r = tilt_requirement(cfg)
    A = cfg.budget.tilt_allocation_eta
    w0 = r["nominal_rate_error_rad_s"]
    at_dx = float(earth_tilt_eta(cfg, rate_error_C=[0.0, 0.0, w0], phase_deg=0.0,
                                 p_A_C=[r["max_axial_separation_m"], 0.0, 0.0], p_B_C=[0.0, 0.0, 0.0]))
    assert abs(at_dx) == pytest.approx(A, rel=2e-3)         # Δx is measured along L, tilted by θ_v from Cx
    at_w = float(earth_tilt_eta(cfg, rate_error_C=[0.0, 0.0, r["max_vertical_rate_error_rad_s"]], phase_deg=0.0))
    assert abs(at_w) == pytest.approx(A, rel=2e-3)
    assert r["max_dx_sin_theta_m"] == pytest.approx(r["max_axial_separation_m"] * math.sin(math.atan(
        package_mass_properties(cfg.detector).I_t * w0 / (package_mass_properties(cfg.detector).I_x * 2 * math.pi
                                                           * cfg.release.spin_rate_hz))), rel=1e-12)


def _campaign_falls(indices):
    """Noise-free campaign falls ``indices`` of the default (release draws as configured) and the reference."""
    from eptest_drake.analysis.campaign import REFERENCE, campaign_base, fall_cases, fall_task
    from eptest_drake.config import dump_config

    base = campaign_base(default_config(), noise=False)
    cases = fall_cases(base)
    text = dump_config(base)
    falls = [c for c in cases if c.sweep != REFERENCE]
    pick = [falls[i] for i in indices] + [c for c in cases if c.sweep == REFERENCE]
    return [fall_task({"config_yaml": text, "overrides": c.overrides, "seed": c.seed})["result"] for c in pick]


def test_gradient_template_removes_the_tilt_from_two_releases():
    """Two noise-free campaign falls (drawn releases, tilted spin axes): without the template η̂ carries the
    release-tilt term (the falls differ by it); with it, each η̂ minus the reference's is within 2× the
    template's predicted residual plus 5e-17 (the other terms' release dependence)."""
    *falls, ref = _campaign_falls([2, 4])       # the closed form's two largest of the first eight draws
    for f in falls:
        assert abs(f["template_eta"]) > 3e-16                       # the draws tilt the spin axis
        with_t = f["eta_estimate"] - ref["eta_estimate"]
        without = f["eta_estimate_without_template"] - ref["eta_estimate_without_template"]
        assert abs(with_t) <= 2.0 * f["template_sigma_eta"] + 5e-17, (with_t, f["template_sigma_eta"])
        assert abs(without) > 3.0 * abs(with_t)


@pytest.mark.slow
def test_gradient_template_brings_the_campaign_scatter_to_its_predicted_residual():
    """The 8 default noise-free releases: η̂'s scatter without the template (≈ 3e-15) falls with it to within 2×
    the RMS residual the knowledge uncertainties predict (plus 5e-17 for the other terms)."""
    *falls, ref = _campaign_falls(range(8))
    without = np.std([f["eta_estimate_without_template"] for f in falls])
    with_t = np.std([f["eta_estimate"] for f in falls])
    pred = np.sqrt(np.mean([f["template_sigma_eta"] ** 2 for f in falls]))
    assert without > 1e-15
    assert with_t <= 2.0 * pred + 5e-17, (with_t, pred, without)
