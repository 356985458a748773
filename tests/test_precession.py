"""Rigid-body precession: formula vs Drake linearisation vs Drake simulation; spinner type and direction."""

import copy

import numpy as np
import pytest

from eptest_drake.analysis.linearize import linearize_detector
from eptest_drake.analysis.precession import (
    package_precession,
    precession_formula,
    precession_from_linearization,
    rigid_package_precession,
    simulate_rigid_body_precession,
)
from eptest_drake.config import default_config
from eptest_drake.systems import build_detector_plant, steady_spin_state

WS = 2 * np.pi * 0.3


@pytest.fixture(scope="module")
def cfg():
    return default_config()


def test_default_package_by_hand(cfg):
    """Paper's numbers: I_x = 0.95 + 2·0.17 = 1.29, I_t = 1.46 + 2·0.17 = 1.80 kg m² → minor-axis, prograde;
    λ = 0.3 Hz · 0.51/1.80 = 0.085 Hz; inertial nutation 0.3 Hz · 1.29/1.80 = 0.215 Hz."""
    p = package_precession(build_detector_plant(cfg.detector), WS)
    assert p.spinner == "minor-axis" and p.direction == "prograde"
    assert p.body_frame_hz == pytest.approx(0.3 * 0.51 / 1.80, rel=1e-9)
    assert p.inertial_nutation_hz == pytest.approx(0.3 * 1.29 / 1.80, rel=1e-9)


@pytest.mark.parametrize("Cx,spinner,direction", [(0.95, "minor-axis", "prograde"),
                                                   (2.50, "major-axis", "retrograde")])
def test_linearisation_matches_formula(cfg, Cx, spinner, direction):
    """Rigid package (A, B welded): λ and the inertial nutation rate from the spinning-frame and W-frame
    linearisations equal the formula to 1e-6; the direction read from the mode's turning sense agrees."""
    det = copy.deepcopy(cfg.detector)
    det.C.inertia_kg_m2 = [Cx, 1.46, 1.46]
    r = rigid_package_precession(det, WS)
    f = r["formula"]
    assert f.spinner == spinner and f.direction == direction
    assert r["body_frame_rad_s"] == pytest.approx(f.body_frame_rad_s, rel=1e-6)
    assert r["inertial_nutation_rad_s"] == pytest.approx(f.inertial_nutation_rad_s, rel=1e-6)
    assert r["direction"] == direction
    assert abs(r["body_frame_growth_1_per_s"]) < 1e-9


def test_elastic_detector_precession_converges_to_rigid(cfg):
    """The elastic detector's precession mode is shifted by the suspension's compliance; the shift falls like
    1/stiffness (×10 stiffer → ÷10 shift) and is 2e-5 relative for the default."""
    def shift(scale):
        det = copy.deepcopy(cfg.detector)
        for p in "AB":
            s = getattr(det, f"suspension_{p}")
            s.spring_stiffness_N_per_m = [scale * v for v in s.spring_stiffness_N_per_m]
            s.torsion_stiffness_Nm_per_rad = [scale * v for v in s.torsion_stiffness_Nm_per_rad]
        dp = build_detector_plant(det)
        lin = linearize_detector(dp, steady_spin_state(dp, WS))
        lam = precession_from_linearization(lin)["body_frame_rad_s"]
        return lam / package_precession(dp, WS).body_frame_rad_s - 1.0
    s1, s10 = shift(1.0), shift(10.0)
    assert 0 < s1 < 1e-4
    assert s1 / s10 == pytest.approx(10.0, rel=0.02)


def test_simulated_rigid_body_confirms_lambda():
    """A short free Drake simulation of one axisymmetric rigid body: its transverse body-frame angular velocity
    turns at λ (exact for Euler's equations at any amplitude), opposite to the spin for a minor-axis spinner."""
    Ix, It = 1.29, 1.80
    f = precession_formula(Ix, (It, It), WS)
    sim = simulate_rigid_body_precession(Ix, It, WS, duration_s=4.0)
    assert sim["body_frame_rad_s"] == pytest.approx(f.body_frame_rad_s, rel=1e-6)
    assert sim["sense"] == "opposite to spin"
    sim2 = simulate_rigid_body_precession(2.5, It, WS, duration_s=2.0)
    assert sim2["body_frame_rad_s"] == pytest.approx(precession_formula(2.5, (It, It), WS).body_frame_rad_s,
                                                     rel=1e-6)
    assert sim2["sense"] == "with spin"


def test_asymmetric_formula_reduces_and_intermediate_is_unstable(cfg):
    """√((I_y−I_x)(I_z−I_x)/(I_y I_z)) reduces to (I_t−I_x)/I_t for I_y = I_z; an intermediate-axis spin grows."""
    a = precession_formula(1.0, (2.0, 2.0), 1.0)
    assert a.body_frame_rad_s == pytest.approx(0.5, rel=1e-15)
    assert precession_formula(1.5, (1.0, 2.0), 1.0).direction == "unstable"
    det = copy.deepcopy(cfg.detector)
    det.C.inertia_kg_m2 = [1.2, 0.9, 1.46]          # package: I_y 1.24 < I_x 1.54 < I_z 1.80
    dp = build_detector_plant(det, rigid=True)
    lin = linearize_detector(dp, steady_spin_state(dp, WS))
    growth = np.linalg.eigvals(lin.A_body).real.max()
    f = package_precession(dp, WS)
    assert f.spinner == "intermediate-axis"
    assert growth == pytest.approx(f.body_frame_rad_s, rel=1e-6)   # real growth rate ω_s √(|…|/(I_y I_z))
