"""Common-mode rejection (docs/budget.md): the closed-form transfer T against one oscillator per proof mass and
the static compliance, its sensitivities against wide differences, the force on the case against the momentum
theorem, T against the free-fall Diagram with a force on the case (at f_s and at f_s ± 0.5 Hz), the case's
pull against the Diagram's common channel, the capsule term's move with B's torsion against T, and the
budget's common-mode section against its parts (the 95 % against a linearised Gaussian, the allowed mismatch
against the full closed form)."""

import dataclasses
import math
import re
from pathlib import Path

import numpy as np
import pytest
from scipy import stats

from eptest_drake.analysis.common_mode import (GIZERO_CMRR, case_pull, common_mode_budget, diagram_transfer,
                                               line_amplitudes, mismatch_draws)
from eptest_drake.analysis.fall import run_fall
from eptest_drake.config import load_config
from eptest_drake.model.common_mode import (MISMATCH_NAMES, common_mode_transfer, mismatch_sensitivities,
                                            reading_compliance)
from eptest_drake.model.constants import STANDARD_GRAVITY
from eptest_drake.model.sensor import electrode_point, static_compliance

#: B's torsion stiffness raised by 1e-3 (relative): the mismatch measured on full falls
TORSION_1E3 = "detector: {suspension_B: {torsion_stiffness_Nm_per_rad: [61.74168, 1000.0, 1000.0]}}\n"
SHORT = "simulation: {duration_s: 10.0}\n"


def test_transfer_against_one_oscillator_and_static_compliance():
    """At 0 Hz each reading's compliance is the sensor model's static compliance (1e-12); for springs attached in
    the plane of Po (no tilt coupling) the reading is one oscillator per proof mass, c = 1/(ω_P² − ω²) with
    ω_P² = 2 k_y/m, and T the compliance difference over the mean compliance (1e-9), for a stiffness and for a
    mass mismatch; a pickup gain g_B = 1 + δ or a gap (g_B = 1/(1 + δ)) gives T = (1 − g_B)/((1 + g_B)/2)
    (1e-9)."""
    cfg = load_config()
    d = cfg.detector
    for P in "AB":
        rb, s = getattr(d, P), getattr(d, f"suspension_{P}")
        e = electrode_point(s.attachment_points_m, cfg.sensor.lever_arm_m)
        assert reading_compliance(rb, s, cfg.sensor.lever_arm_m, [0.0])[0] == pytest.approx(
            static_compliance(s, rb.mass_kg, rb.p_BoBcm_B_m, e), rel=1e-12)
    flat = ("detector: {A: {p_BoBcm_B_m: [0.0, 0.0, 0.0]}, suspension_A: {attachment_points_m: "
            "[[-0.05, 0.0, 0.0], [0.05, 0.0, 0.0]]}, suspension_B: {attachment_points_m: [[-0.05, 0.0, 0.0], "
            "[0.05, 0.0, 0.0]]}}\n")
    cfg = load_config(text=flat)
    ky, m = cfg.detector.suspension_A.spring_stiffness_N_per_m[1], cfg.detector.A.mass_kg
    f = np.array([0.0, 0.3, 1.0, 2.0])
    w = 2 * np.pi * f
    for mismatch, kB, mB in (({"spring_stiffness": 1e-3}, 2 * ky * 1.001, m), ({"mass": -2e-3}, 2 * ky, m * 0.998)):
        cA, cB = 1.0 / (2 * ky / m - w ** 2), 1.0 / (kB / mB - w ** 2)
        np.testing.assert_allclose(common_mode_transfer(cfg, f, mismatch).real, (cA - cB) / (0.5 * (cA + cB)),
                                   rtol=1e-9)
    assert np.abs(common_mode_transfer(cfg, f)).max() < 1e-14           # identical twins reject everything
    for name, dl in (("gain", 1e-3), ("electrode_gap", 1e-3)):
        g = 1 + dl if name == "gain" else 1 / (1 + dl)
        assert common_mode_transfer(cfg, [0.3], {name: dl})[0].real == pytest.approx((1 - g) / (0.5 * (1 + g)),
                                                                                    rel=1e-9)


def test_sensitivities_against_a_wide_difference():
    """∂T/∂δ (central differences, steps 1e-6) against (T(δ) − T(0))/δ at δ = 1e-4 (1e-9 m for the CM) to 1e-3:
    T is smooth and, at matching levels, linear in each mismatch."""
    cfg = load_config()
    s = mismatch_sensitivities(cfg, 0.3)
    T0 = common_mode_transfer(cfg, [0.3])[0]
    for name in MISMATCH_NAMES:
        if name == "cm_offset_m":
            for j in range(3):
                v = np.zeros(3)
                v[j] = 1e-7
                wide = (common_mode_transfer(cfg, [0.3], {name: v})[0] - T0) / 1e-7
                assert abs(wide - s[name][j]) <= 1e-3 * max(abs(wide), 1e-3)
            continue
        wide = (common_mode_transfer(cfg, [0.3], {name: 1e-4})[0] - T0) / 1e-4
        assert abs(wide - s[name]) <= 1e-3 * max(abs(wide), 1e-6), name
    assert abs(s["torsion_stiffness"]) > 0.1 and abs(s["gain"]) == pytest.approx(1.0, rel=1e-6)


def test_case_force_accelerates_the_package_by_f_over_m():
    """A constant force F on the case for 1 s moves the package's CM by ½ (F/M) t² beyond its release state (the
    momentum theorem: the springs are internal forces), to 1e-9.  The release state itself differs from the
    fall's without the force (the proof masses start at their quasi-static equilibrium under it), so the CM's
    initial position and velocity are taken from each fall."""
    from eptest_drake.systems.diagram import build_fall_diagram

    cfg = load_config(text="simulation: {duration_s: 1.0, include_capsule_gravity: false, include_earth_gradient: false}\n")
    M = sum(getattr(cfg.detector, k).mass_kg for k in "ABC")
    F = np.array([0.0, 2e-6, -3e-6])
    fd = build_fall_diagram(cfg, case_force=(np.array([0.0, 2.0]), np.stack([F, F])))
    rec, rec0 = run_fall(cfg, fd=fd, progress=None), run_fall(cfg, progress=None)
    plant = fd.detector.plant
    ctx = plant.CreateDefaultContext()

    def cm(x):
        plant.SetPositionsAndVelocities(ctx, x)
        return plant.CalcCenterOfMassPositionInWorld(ctx), plant.CalcCenterOfMassTranslationalVelocityInWorld(ctx)

    T = rec.t[-1]
    (p1, _), (p0, _) = cm(rec.x[-1]), cm(rec0.x[-1])
    (q1, u1), (q0, u0) = cm(rec.x[0]), cm(rec0.x[0])
    moved = (p1 - q1 - u1 * T) - (p0 - q0 - u0 * T)
    np.testing.assert_allclose(moved, 0.5 * F / M * T ** 2, rtol=1e-9, atol=1e-20)
    assert plant.CalcTotalMass(ctx) == pytest.approx(M, rel=1e-15)


@pytest.fixture(scope="module")
def falls():
    """Short falls shared by the Diagram checks: the nominal detector's and B's torsion +1e-3, each without
    gravity sources and with the capsule's gravity."""
    out = {}
    for name, extra in (("nominal", ""), ("torsion", TORSION_1E3)):
        cfg = load_config(text=SHORT + extra)
        recs = {}
        for key, cap in (("dynamics", False), ("capsule", True)):
            c = dataclasses.replace(cfg, simulation=dataclasses.replace(
                cfg.simulation, eta=0.0, include_capsule_gravity=cap, include_earth_gradient=False))
            recs[key] = run_fall(c, progress=None)
        out[name] = (cfg, recs)
    return out


def test_transfer_against_the_diagram(falls):
    """T measured in the Diagram (a W-fixed force on the case, the fall minus its twin without it) against the
    closed form: at f_s to 1 % (measured 0.2 %), at f_s ± 0.5 Hz (0.8 and 0.2 Hz) to 2 % (measured 1.4 % at
    0.8 Hz: the closed form is at rest, the Diagram spins); both grow with frequency.  The common-mode response
    itself is the mean compliance times F/M to 1 %."""
    cfg, recs = falls["nominal"]
    at_fs = diagram_transfer(cfg, reference=recs["dynamics"])
    assert at_fs["transfer"][0].real == pytest.approx(at_fs["closed_form"][0].real, rel=0.01)
    assert abs(at_fs["transfer"][0].imag) < 1e-3 * abs(at_fs["transfer"][0])
    d = cfg.detector
    c_mean = 0.5 * sum(reading_compliance(getattr(d, P), getattr(d, f"suspension_{P}"), cfg.sensor.lever_arm_m,
                                          [0.3])[0].real for P in "AB")
    assert at_fs["response_m"] == pytest.approx(1e-8 * STANDARD_GRAVITY * d.C.mass_kg
                                                / sum(getattr(d, k).mass_kg for k in "ABC") * c_mean, rel=0.01)
    side = diagram_transfer(cfg, f_W_hz=0.5, reference=recs["dynamics"])
    assert side["f_hz"] == pytest.approx([0.8, 0.2])
    np.testing.assert_allclose(np.real(side["transfer"]), np.real(side["closed_form"]), rtol=0.02)
    assert abs(side["transfer"][0]) > abs(at_fs["transfer"][0]) > abs(side["transfer"][1])
    assert abs(side["closed_form"][0]) > abs(at_fs["closed_form"][0]) > abs(side["closed_form"][1])


def _capsule_channels(cfg, recs):
    """The EP fit of the capsule's pull (capsule fall minus the fall without sources) on y_A − y_B, y_A and y_B."""
    from eptest_drake.analysis.accelerometer import template_response
    from eptest_drake.analysis.ep_estimate import estimate_eta
    from eptest_drake.analysis.fall_analysis import analyse_record, precession_line_hz
    from eptest_drake.analysis.linear_analysis import linear_analysis

    modes = linear_analysis(cfg)
    f_s = cfg.release.spin_rate_hz
    resp = template_response(cfg, f_s, precession_line_hz(cfg, modes))
    dyn, cap = recs["dynamics"], recs["capsule"]
    e0 = analyse_record(cfg, dataclasses.replace(dyn, measured=dyn.gap), modes=modes, response=resp)["estimate"]
    return {ch: estimate_eta(cap, resp, f_s, e0.precession_hz, signal=cap.gap[:, j] - dyn.gap[:, j], pinned=e0).eta
            for j, ch in ((2, "diff"), (0, "A"), (1, "B"))}


def test_case_pull_against_the_diagram_s_common_channel(falls):
    """The case's pull (engine, × m_C/M) against the Diagram's common channel (the EP fit of the mean reading of
    the capsule fall minus the fall without sources) to 2 % (measured 0.8 %); raising B's torsion by 1e-3 moves
    the capsule term by δT × the common channel to 1 % (measured 0.1 %) and by δT × the engine's common-mode pull
    to 2 %; the nominal Diagram term is the engine's pair differential plus T × the common channel to 2 %."""
    from eptest_drake.analysis.budget import pair_differential

    from eptest_drake.systems.ep_violation import local_gravity

    cfg, recs = falls["nominal"]
    nom = _capsule_channels(cfg, recs)
    tor = _capsule_channels(*falls["torsion"])
    common = 0.5 * (nom["A"] + nom["B"])
    gl = local_gravity(cfg.simulation.altitude_m)
    pull = case_pull(cfg)
    assert pull["common_mode_g"] * STANDARD_GRAVITY / gl == pytest.approx(common, rel=0.02)
    dT = (common_mode_transfer(falls["torsion"][0], [0.3]) - common_mode_transfer(cfg, [0.3]))[0].real
    moved = tor["diff"] - nom["diff"]
    assert moved == pytest.approx(dT * common, rel=0.01)
    assert moved == pytest.approx(dT * pull["common_mode_g"] * STANDARD_GRAVITY / gl, rel=0.02)
    engine = pair_differential(cfg)["differential_P1_accel_g"] * STANDARD_GRAVITY / gl
    T0 = common_mode_transfer(cfg, [0.3])[0].real
    assert nom["diff"] == pytest.approx(engine + T0 * common, rel=0.02)


def test_common_mode_budget_against_its_parts():
    """The budget's section: the nominal term |T(f_s)| (m_C/M pull + drag) g0/g_local; the 95 % over the
    mismatch draws against the folded-normal 95 % of the linearised T (Gaussian mismatches, their sensitivities)
    within 6 % (800 draws); each allowed mismatch, applied alone to the full closed form, moves the term by
    the allocation (2 %); the 95 % spreads against the normal's 1.96σ and the 3-D CM norm's χ₃ quantile (2 %)."""
    cfg = load_config()
    gl = 9.6765
    b = common_mode_budget(cfg, gl, 800)
    pull = case_pull(cfg)
    a_cm = pull["common_mode_g"] + cfg.common_mode.drag_g
    assert b["common_mode_g"] == pytest.approx(a_cm, rel=1e-12) and b["drag_g"] == cfg.common_mode.drag_g
    assert b["eta_equiv"] == pytest.approx(abs(common_mode_transfer(cfg, [0.3])[0]) * a_cm * STANDARD_GRAVITY / gl,
                                           rel=1e-12)
    assert b["cmrr_at_fs"] == pytest.approx(abs(b["transfer_at_fs"][0]), rel=1e-12)
    assert b["rejection"] == pytest.approx(1 / b["cmrr_at_fs"], rel=1e-12)
    s = mismatch_sensitivities(cfg, 0.3)
    mm = cfg.common_mode.mismatch
    T0 = common_mode_transfer(cfg, [0.3])[0].real
    var = sum(np.sum(np.abs(np.atleast_1d(s[n])) ** 2) * getattr(mm, n).width ** 2 for n in MISMATCH_NAMES)
    folded = stats.foldnorm(abs(T0) / math.sqrt(var), scale=math.sqrt(var)).ppf(0.95)
    assert b["eta_95"] == pytest.approx(folded * a_cm * STANDARD_GRAVITY / gl, rel=0.06)
    assert len(mismatch_draws(cfg, 800)) == 800 == b["n_draws"]
    for r in b["requirements"]:
        d = getattr(mm, r["name"])
        if r["name"] == "cm_offset_m":
            g = np.real(s["cm_offset_m"])
            delta = {r["name"]: r["allowed"] * g / np.linalg.norm(g)}
            assert r["spread_95"] == pytest.approx(stats.chi(3).ppf(0.95) * d.width, rel=0.02)
        else:
            assert r["spread_95"] == pytest.approx(1.959964 * d.width, rel=0.02)
            if r["allowed"] is None:
                assert r["name"] == "damping" and cfg.noise.active is False
                continue
            delta = {r["name"]: r["allowed"]}
        move = abs(common_mode_transfer(cfg, [0.3], delta)[0] - T0) * a_cm * STANDARD_GRAVITY / gl
        assert move == pytest.approx(cfg.common_mode.allocation_eta, rel=0.02), r["name"]


def test_line_amplitudes_recover_a_line_beside_others():
    """The weighted line fit recovers a line's complex amplitude next to a strong line 30 bins away and a drift
    (1e-6 relative)."""
    t = np.arange(1001) / 100.0
    y = 3.0 * np.cos(2 * np.pi * 0.3 * t + 0.4) + 1e3 * np.sin(2 * np.pi * 3.3 * t) + 5.0 + 0.1 * t
    A = line_amplitudes(t, y, [0.3, 3.3])
    assert A[0] == pytest.approx(3.0 * np.exp(0.4j), rel=1e-6)


def _sci(x: float, n: int) -> str:
    """``x`` to ``n`` significant digits as the docs write it (7.40e-4, 8.49e-16)."""
    return re.sub(r"e([+-])0*(\d)", r"e\1\2", f"{x:.{n - 1}e}").replace("e+", "e")


def _doc() -> str:
    return " ".join((Path(__file__).resolve().parent.parent / "docs" / "budget.md").read_text(encoding="utf-8").split())


def test_docs_quote_the_common_mode_defaults():
    """docs/budget.md's defaults of the common-mode section are the schema's."""
    cfg = load_config()
    c, mm = cfg.common_mode, cfg.common_mode.mismatch
    doc = _doc()
    assert f"(`common_mode.drag_g`, default {_sci(c.drag_g, 1)} g at f_s, an assumption)" in doc
    assert f"(1e-4 is a rejection of 1e4, GiZero's quoted figure, `reference_cmrr`)" in doc
    assert GIZERO_CMRR == 1e-4
    assert (f"assumptions: {_sci(mm.torsion_stiffness.width, 1)} for the stiffnesses, mass, gap, gain and lever arm, "
            f"{_sci(mm.damping.width, 1)} for the damping, {_sci(mm.cm_offset_m.width, 1)} m for the CM)") in doc
    assert {getattr(mm, n).width for n in ("spring_stiffness", "torsion_stiffness", "mass", "electrode_gap", "gain",
                                           "lever_arm")} == {mm.torsion_stiffness.width}
    assert f"`common_mode.allocation_eta` (default {_sci(c.allocation_eta, 1)}, an assumption)" in doc


@pytest.mark.slow
def test_torsion_mismatch_moves_the_28s_capsule_term_as_the_transfer_says():
    """The 28 s default: B's torsion +1e-3 moves the capsule term (Diagram) by δT × the common-mode pull, within 1 %
    of the engine's and 0.2 % of the Diagram's common channel; the numbers docs/budget.md quotes, recomputed."""
    from eptest_drake.systems.ep_violation import local_gravity

    out = {}
    for name, extra in (("nominal", ""), ("torsion", TORSION_1E3)):
        cfg = load_config(text=extra)
        recs = {}
        for key, cap in (("dynamics", False), ("capsule", True)):
            c = dataclasses.replace(cfg, simulation=dataclasses.replace(
                cfg.simulation, eta=0.0, include_capsule_gravity=cap, include_earth_gradient=False))
            recs[key] = run_fall(c, progress=None)
        out[name] = (cfg, _capsule_channels(cfg, recs))
    cfg, nom = out["nominal"]
    tor = out["torsion"][1]
    gl = local_gravity(cfg.simulation.altitude_m)
    to_eta = STANDARD_GRAVITY / gl
    pull = case_pull(cfg)
    dT = (common_mode_transfer(out["torsion"][0], [0.3]) - common_mode_transfer(cfg, [0.3]))[0].real
    dT0 = (common_mode_transfer(out["torsion"][0], [0.0]) - common_mode_transfer(cfg, [0.0]))[0].real
    moved = tor["diff"] - nom["diff"]
    engine = dT * pull["common_mode_g"] * to_eta
    channel = dT * 0.5 * (nom["A"] + nom["B"])
    assert moved == pytest.approx(engine, rel=0.01) and moved == pytest.approx(channel, rel=0.002)
    static = dT0 * pull["case_pull_g"] * to_eta
    doc = _doc()
    assert (f"(Diagram, η) by {_sci(moved, 3)}; the closed form's δT = {_sci(dT, 3)} times the engine's common-mode "
            f"pull gives {_sci(engine, 3)} (within 1 %), times the Diagram's own common channel (the EP fit of the mean "
            f"reading) {_sci(channel, 3)} (0.1 %)") in doc
    assert (f"δT(0) = {_sci(dT0, 3)} times the pull itself, reads {_sci(static, 2)}: the share "
            f"({pull['mass_ratio']:g}) is most of the difference") in doc


@pytest.mark.slow
@pytest.mark.parametrize("extra, mismatch", [
    ("detector: {B: {mass_kg: 1.001}}\n", {"mass": 1e-3}),
    ("detector: {suspension_B: {spring_stiffness_N_per_m: [45045.0, 35035.0, 35035.0]}}\n",
     {"spring_stiffness": 1e-3})])
def test_mismatch_transfer_against_28s_diagram_falls(extra, mismatch):
    """Two more points of the Monte Carlo's closed form against full 28 s falls with a force on the case: B's mass
    and B's springs 1e-3 above A's; T measured in the Diagram against T of the same mismatch in the closed form
    applied to the nominal configuration, to 1 %."""
    cfg = load_config(text=extra)
    got = diagram_transfer(cfg)["transfer"][0].real
    assert got == pytest.approx(common_mode_transfer(load_config(), [0.3], mismatch)[0].real, rel=0.01)
    assert got == pytest.approx(common_mode_transfer(cfg, [0.3])[0].real, rel=0.01)
