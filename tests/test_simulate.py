"""The free fall: invariants, symmetry, the simulated lines against the linear analysis and closed forms, integrator
convergence, end-to-end EP recovery, the simulate command and its benchmark.

Fast tests use short falls; the 28 s falls of the default configuration are marked slow (``pytest -m slow``).
"""

import dataclasses
import json
import re
from decimal import Decimal
from pathlib import Path

import numpy as np
import pytest
from pydrake.common.eigen_geometry import Quaternion
from pydrake.math import RotationMatrix
from pydrake.systems.analysis import SimulatorConfig

from eptest_drake.analysis.accelerometer import template_response
from eptest_drake.analysis.simulate import (
    accelerometer_response,
    attitudes_from_states,
    ep_template,
    fall_simulator_config,
    run_fall,
    step_convergence,
    torque_free_invariants,
)
from eptest_drake.config import ConfigError, default_config
from eptest_drake.systems.diagram import build_fall_diagram


def _sim(cfg, **kw):
    return dataclasses.replace(cfg, simulation=dataclasses.replace(cfg.simulation, **kw))


def _scheme(name: str, step_s: float = 0.002) -> SimulatorConfig:
    """Fixed steps of ``step_s`` with Drake's scheme ``name``."""
    return SimulatorConfig(integration_scheme=name, max_step_size=step_s, accuracy=1e-10, use_error_control=False)


def _torque_free(duration, **kw):
    cfg = _sim(default_config(), include_capsule_gravity=False, include_earth_gradient=False, eta=0.0,
               release_springs="relaxed", **kw)
    fd = build_fall_diagram(cfg)
    rec = run_fall(cfg, fd=fd, duration_s=duration, progress=None)
    inv = torque_free_invariants(fd, rec.x[::50])
    E, L = inv["energy_J"], inv["angular_momentum"]
    return (np.abs(E - E[0]).max() / E[0], np.linalg.norm(L - L[0], axis=1).max() / np.linalg.norm(L[0]), rec)


def test_torque_free_invariants_short():
    dE, dL, rec = _torque_free(5.0)
    assert dE < 1e-10 and dL < 1e-10
    assert np.abs(rec.dy).max() > 1e-13            # the springs did stretch: the invariants are not trivial


@pytest.mark.slow
def test_torque_free_invariants_28s():
    """RK5: the paper's unstretched release rings the 14 Hz rocking modes with ~1e-9 J, 4e-10 of the package's
    2.3 J; the default RK3 at 2 ms damps them numerically (≈ 45 % in 28 s, 2.3e-10 of the energy), RK5 does
    not (1e-4 of it).  The default equilibrium release does not ring them: there RK3 conserves to 1e-10 too."""
    dE, dL, _ = _torque_free(28.0, simulator=_scheme("runge_kutta5"))
    assert dE < 1e-10 and dL < 1e-10
    cfg = _sim(default_config(), include_capsule_gravity=False, include_earth_gradient=False, eta=0.0)
    fd = build_fall_diagram(cfg)
    rec = run_fall(cfg, fd=fd, progress=None)
    inv = torque_free_invariants(fd, rec.x[::50])
    E, L = inv["energy_J"], inv["angular_momentum"]
    assert np.abs(E - E[0]).max() / E[0] < 1e-10
    assert np.linalg.norm(L - L[0], axis=1).max() / np.linalg.norm(L[0]) < 1e-10


def test_fixed_step_divides_the_sample_period():
    """With fixed steps the step becomes the largest dt/k not above the requested one (dt the sample period), so
    every sample falls on a step boundary; with error control it is left alone; a scheme without an error
    estimate refuses error control."""
    cfg = default_config()
    for h, fs, expect in ((0.002, 100.0, 0.002), (0.003, 100.0, 0.0025), (0.0007, 100.0, 0.01 / 15),
                          (0.004, 60.0, (1 / 60) / 5), (0.05, 100.0, 0.01)):
        sc = fall_simulator_config(cfg, step_s=h, sample_rate_hz=fs)
        assert sc.max_step_size == pytest.approx(expect, rel=1e-12)
        k = (1.0 / fs) / sc.max_step_size
        assert abs(k - round(k)) < 1e-9 and sc.max_step_size <= h * (1 + 1e-12)
    sc = fall_simulator_config(cfg, integrator="runge_kutta5", step_s=0.003, fixed_step=False, accuracy=1e-9)
    assert sc.max_step_size == 0.003 and sc.use_error_control and sc.accuracy == 1e-9
    with pytest.raises(ConfigError, match="use_error_control"):
        fall_simulator_config(cfg, integrator="runge_kutta2", fixed_step=False)


def test_attitudes_match_drakes_rotation_matrix():
    """R_WC from the recorded states against Drake's own pose of C (same states), and the quaternion formula
    against Drake's RotationMatrix on random, unnormalised quaternions."""
    cfg = default_config()
    fd = build_fall_diagram(cfg, include_capsule_gravity=False, include_earth_gradient=False)
    rec = run_fall(cfg, fd=fd, duration_s=1.0, progress=None, springs="relaxed")
    ctx = fd.plant.CreateDefaultContext()
    bodyC = fd.plant.GetBodyByName("C")
    for i in (0, 37, 100):
        fd.plant.SetPositionsAndVelocities(ctx, rec.x[i])
        R = fd.plant.EvalBodyPoseInWorld(ctx, bodyC).rotation().matrix()
        assert np.abs(rec.R_WC[i] - R).max() < 1e-15
    assert np.abs(rec.R_WC[100] - np.eye(3)).max() > 0.5            # it did turn (1 s at 0.3 Hz)
    rng = np.random.default_rng(3)
    X = np.zeros((20, rec.x.shape[1]))
    b = [b for b in fd.detector.joint_blocks() if b.body == "C"][0]
    X[:, b.q_start:b.q_start + 4] = rng.normal(size=(20, 4)) * 3.0
    R = attitudes_from_states(fd, X)
    for x, Ri in zip(X, R):
        q = x[b.q_start:b.q_start + 4]
        Rd = RotationMatrix(Quaternion(q / np.linalg.norm(q))).matrix()
        assert np.abs(Ri - Rd).max() < 1e-14


def test_per_order_gravity_after_the_fall_matches_the_port_at_each_sample():
    """The per-order gravity diagnostics of a fall, computed after it in one batch from the bodies' poses
    recorded at each sample, against the Diagram's ``gravity_per_order`` port evaluated at that sample's state
    and time: within 1e-13 of the largest entry (the same inputs; only the batching of the products differs)."""
    cfg = default_config()
    fd = build_fall_diagram(cfg)
    rec = run_fall(cfg, fd=fd, duration_s=1.0, progress=None, springs="relaxed", record_gravity=True)
    assert rec.gravity.shape == (rec.t.size, fd.outputs["gravity_per_order"].size())
    ctx = fd.release_context(springs="relaxed")
    pc = fd.plant.GetMyMutableContextFromRoot(ctx)
    for i in (0, 37, rec.t.size - 1):
        ctx.SetTime(rec.t[i])
        fd.plant.SetPositionsAndVelocities(pc, rec.x[i])
        port = np.asarray(fd.outputs["gravity_per_order"].Eval(ctx))
        np.testing.assert_allclose(rec.gravity[i], port, rtol=0, atol=1e-13 * np.abs(port).max())
    assert np.abs(rec.gravity[-1] - rec.gravity[0]).max() > 1e-6 * np.abs(rec.gravity[0]).max()   # it moved


def test_step_convergence_shrinks_at_the_schemes_order():
    """The default RK3 in its asymptotic range: halving the step divides the change of y_A − y_B by 2³ (the
    paper's relaxed release rings the 42-50 Hz modes, ωh ≤ 0.3 at 1 ms and below; measured 7.9)."""
    cfg = _sim(default_config(), include_capsule_gravity=False, include_earth_gradient=False,
               release_springs="relaxed")
    a = step_convergence(cfg, 0.001, duration_s=1.0)
    b = step_convergence(cfg, 0.0005, duration_s=1.0)
    assert a["fine"].integrator["step_s"] == pytest.approx(0.0005) and b["fine"].integrator["step_s"] == 0.00025
    assert a["max_abs_change_m"] == np.abs(a["coarse"].dy - a["fine"].dy).max()
    assert a["rms_change_m"] / b["rms_change_m"] == pytest.approx(8.0, rel=0.1)


def test_identical_proof_masses_give_zero_differential():
    """No CM offsets, A identical to B (inertia, suspension, gravity shape): y_A − y_B is zero to rounding with
    every force source on, although y_A and y_B themselves are not."""
    cfg = default_config()
    det = cfg.detector
    det = dataclasses.replace(det, A=dataclasses.replace(det.A, p_BoBcm_B_m=[0.0, 0.0, 0.0]),
                              B=dataclasses.replace(det.A, p_BoBcm_B_m=[0.0, 0.0, 0.0]),
                              C=dataclasses.replace(det.C, p_BoBcm_B_m=[0.0, 0.0, 0.0]))
    cfg = dataclasses.replace(cfg, detector=det)              # B is A: same inertia, suspension and shape
    cfg = _sim(cfg, eta=0.0, release_springs="relaxed")
    rec = run_fall(cfg, duration_s=2.0, progress=None)
    assert np.abs(rec.gap[:, 0]).max() > 1e-15                   # A does move (capsule gravity, precession)
    assert np.abs(rec.dy).max() <= 1e-30


def test_ep_template_amplitude_and_phase():
    cfg = default_config()
    fd = build_fall_diagram(cfg, include_capsule_gravity=False, include_earth_gradient=False)
    rec = run_fall(cfg, fd=fd, duration_s=3.0, progress=None, springs="relaxed")
    s = ep_template(rec, 2.0, 0.0)
    # at release C = W: the EP acceleration g·(−ẑ_W) in C is −g (0, sin φ, cos φ), φ the spin angle
    phi = 2 * np.pi * 0.3 * rec.t
    assert np.abs(s - 2.0 * (-rec.g_local) * np.sin(phi)).max() < 2e-2 * 2.0 * rec.g_local   # nutation ≲ 1e-2
    H = accelerometer_response(cfg, 0.3)
    assert abs(H["y"].imag) < 1e-3 * abs(H["y"].real) and abs(H["z"]) < 1e-3 * abs(H["y"])
    # below the 3 Hz torsion the response is the static compliance, lifted by the torsion's dynamic factor
    assert H["y"].real == pytest.approx(fd.static_compliance["A"], rel=2e-2)
    assert H["y"].real > fd.static_compliance["A"]


def test_simulate_command_writes_everything(tmp_path):
    from eptest_drake.app.commands.simulate import run

    cfg = _sim(default_config(), duration_s=4.0)
    msgs = []
    res = run(cfg, tmp_path, progress=msgs.append)
    for f in ("fig10_dy_time.png", "fig11_spectrum.png", "fig12_zoom.png", "fig13_fit_residual.png", "fall.npz",
              "fall.csv", "peaks.json"):
        assert (tmp_path / f).stat().st_size > 0
    js = json.loads((tmp_path / "peaks.json").read_text())
    for k in ("peaks", "eta_estimate", "eta_uncertainty", "wall_time_s"):
        assert k in js and k in res
    assert all({"frequency_hz", "amplitude_m", "label"} <= set(p) for p in js["peaks"])
    assert any("simulate: t =" in m for m in msgs)
    d = np.load(tmp_path / "fall.npz")
    assert d["gap_changes"].shape == (401, 3) and d["plant_state"].shape[0] == 401


# ---------------------------------------------------------------------------------------------- 28 s falls
@pytest.fixture(scope="module")
def falls():
    """The default 28 s fall (all release errors, capsule gravity, Earth gradient) for η = 0, 1e-13, 1e-14 and
    η = 0 at half the step, and the linear analysis."""
    from eptest_drake.analysis.linear_analysis import linear_analysis as analyse

    cfg = default_config()
    fd = build_fall_diagram(cfg)
    ctx0 = fd.release_context()
    modes = analyse(cfg)
    lam = modes["precession"]["linearized_elastic_detector"]["body_frame_hz"]
    out = {"cfg": cfg, "fd": fd, "modes": modes, "H": template_response(cfg, 0.3, lam)}
    for key, eta, h in (("0", 0.0, None), ("1e-13", 1e-13, None), ("1e-14", 1e-14, None),
                        ("0_half", 0.0, cfg.simulation.simulator.max_step_size / 2)):
        c = fd.diagram.CreateDefaultContext()
        c.SetTimeStateAndParametersFrom(ctx0)
        fd.ep.set_eta(fd.ep.GetMyMutableContextFromRoot(c), eta)
        out[key] = run_fall(cfg, fd=fd, context=c, step_s=h, progress=None)
    return out


def _analyse(falls, key):
    from eptest_drake.analysis.fall_analysis import analyse_record

    return analyse_record(falls["cfg"], falls[key], modes=falls["modes"], response=falls["H"])


@pytest.mark.slow
def test_eta_recovery_end_to_end(falls):
    e13 = _analyse(falls, "1e-13")["estimate"].eta
    e14 = _analyse(falls, "1e-14")["estimate"].eta
    e0 = _analyse(falls, "0")["estimate"].eta
    assert abs(e13 - 1e-13) < 0.01 * 1e-13
    assert abs(e14 - 1e-14) < 0.05 * 1e-14
    assert abs(e0) < 1e-15


def _capsule_prediction(falls):
    """η the capsule's gravity alone predicts for the η = 0 fall: the W-fixed part of the differential (A − B)
    acceleration along −Wz over g, from the gravity system at the release pose averaged over one spin turn (no
    simulation)."""
    from pydrake.math import RotationMatrix

    fd = falls["fd"]
    ctx = fd.release_context()
    pc = fd.plant.GetMyMutableContextFromRoot(ctx)
    gctx = fd.gravity.GetMyContextFromRoot(ctx)
    x0 = fd.state(ctx)
    acc = []
    for phi in np.linspace(0, 2 * np.pi, 16, endpoint=False):
        x = x0.copy()
        q = RotationMatrix.MakeXRotation(phi).ToQuaternion()
        x[:4] = [q.w(), q.x(), q.y(), q.z()]
        fd.plant.SetPositionsAndVelocities(pc, x)
        F = fd.gravity.GetOutputPort("spatial_forces").Eval(gctx)
        acc.append(F[0].F_Bq_W.translational() / 1.0 - F[1].F_Bq_W.translational() / 1.0)
    return -np.mean(acc, axis=0)[2] / fd.g_local


@pytest.mark.slow
def test_eta_floor_is_the_capsule_gravity_systematic(falls):
    """With η = 0 the estimate is the capsule's differential (A − B) acceleration at f_s: its W-fixed part along
    −Wz over g, from the gravity system at the release pose averaged over one spin turn (a prediction that does
    not use the fall)."""
    eta_pred = _capsule_prediction(falls)
    e0 = _analyse(falls, "0")["estimate"].eta
    assert abs(eta_pred) > 1e-16                    # a real systematic (the hexadecapoles of the two shapes)
    # agreement to 1e-16: the rest is the detector's own response to the pull with A's CM offset along z (−6 %,
    # docs/budget.md) and Earth's gradient (−7e-18); the numerical floor is below 1e-19
    assert abs(e0 - eta_pred) < 1e-16


@pytest.mark.slow
def test_halving_the_step_changes_lines_by_less_than_one_percent(falls):
    a, b = _analyse(falls, "0"), _analyse(falls, "0_half")
    la = {p["label"]: p for p in a["peaks"]}
    lb = {p["label"]: p for p in b["peaks"]}
    assert set(la) == set(lb)
    smallest = min(p["amplitude_m"] for p in a["peaks"])
    for k in la:
        assert abs(la[k]["amplitude_m"] - lb[k]["amplitude_m"]) < 0.01 * smallest, k
    # the signal band (below the first elastic mode) of y_A − y_B, sample by sample
    d = falls["0"].dy - falls["0_half"].dy
    D = np.fft.rfft(d)
    f = np.fft.rfftfreq(d.size, 0.01)
    D[f > 1.5] = 0
    assert np.abs(np.fft.irfft(D, d.size)).max() < 0.01 * smallest
    assert abs(a["estimate"].eta - b["estimate"].eta) < 1e-18      # the numerical floor (it was 1e-16)


def _halving_numbers(a, b, falls) -> list:
    """The step-halving row of docs/simulation.md: the largest change of a reported line, the changes of λ, 2λ,
    2 f_s and the torsion line, the smallest line, and the largest sample-by-sample change of y_A − y_B below
    1.5 Hz and over the full band [m]."""
    la = {p["label"]: p["amplitude_m"] for p in a["peaks"]}
    lb = {p["label"]: p["amplitude_m"] for p in b["peaks"]}
    ch = {k: abs(la[k] - lb[k]) for k in la}
    d = falls["0"].dy - falls["0_half"].dy
    D = np.fft.rfft(d)
    D[np.fft.rfftfreq(d.size, 0.01) > 1.5] = 0
    return [max(ch.values()), ch["λ"], ch["2λ"], ch["2f_s"], ch["f[differential torsion]"], min(la.values()),
            float(np.abs(np.fft.irfft(D, d.size)).max()), float(np.abs(d).max())]


def _precession_line_closed_form(falls, lam_hz):
    """x_CMA ω_s ω_⊥ (I_x/I_t) [1/(2 k_y) + l d/κ_x/(1 − (λ/f_p)²)] [m] (see the test below)."""
    from eptest_drake.systems.plant import package_inertia

    cfg, fd = falls["cfg"], falls["fd"]
    pk = package_inertia(fd.detector)
    ws, wperp = 2 * np.pi * cfg.release.spin_rate_hz, cfg.release.rate_error_rad_s[1]
    x = cfg.detector.A.p_BoBcm_B_m[0]
    s = cfg.detector.suspension_A
    ky, kx = s.spring_stiffness_N_per_m[1], s.torsion_stiffness_Nm_per_rad[0]
    d, l = s.attachment_points_m[0][2], cfg.sensor.lever_arm_m
    f_p = np.sqrt(kx / (cfg.detector.A.inertia_kg_m2[0] + d * d)) / (2 * np.pi)
    comp = 1 / (2 * ky) + l * d / kx / (1 - (lam_hz / f_p) ** 2)
    return x * ws * wperp * pk.I_spin / pk.I_t * comp


@pytest.mark.slow
def test_precession_line_amplitude_closed_form(falls):
    """x_CMA makes A's CM feel a body-frame acceleration x ω_s ω_⊥ (I_x/I_t) cos λt along Cy (torque-free
    axisymmetric package, ω_⊥ = ω_y at release); the suspension turns it into y_E through the static compliance
    1/(2 k_y) + l d/κ_x, lifted by the pendulum's dynamic factor 1/(1 − (λ/f_p)²) on its part."""
    a = _analyse(falls, "0")
    lam = [p for p in a["peaks"] if p["label"] == "λ"][0]
    closed = _precession_line_closed_form(falls, lam["frequency_hz"])
    assert lam["amplitude_m"] == pytest.approx(closed, rel=1e-3)


SIMULATION_PAGE = Path(__file__).resolve().parent.parent / "docs" / "simulation.md"
_NUMBER = re.compile(r"[-+]?\d+(?:\.\d+)?(?:e[-+]?\d+)?")


def _result_numbers(check: str) -> list:
    """The numbers written in the result cell of the one row of the page's "Numbers" table whose check starts
    with ``check``."""
    rows = [ln.strip().strip("|").split("|") for ln in SIMULATION_PAGE.read_text(encoding="utf-8").splitlines()
            if ln.startswith("| " + check)]
    assert len(rows) == 1, check
    return _NUMBER.findall(rows[0][1])


def _as_quoted(value: float, quoted: str) -> bool:
    """``value`` rounded to the significant digits of ``quoted`` is ``quoted``."""
    digits = len(Decimal(quoted).as_tuple().digits)
    return float(f"{value:.{digits - 1}e}") == float(quoted)


@pytest.mark.slow
def test_the_simulation_page_quotes_the_default_falls(falls):
    """docs/simulation.md quotes the 28 s default falls: the recovered η's and their errors, the σ of the η = 0
    estimate and its parts, λ simulated and linear, the precession line and its closed form, the capsule
    prediction, the step-halving changes of η̂ and of the lines, and the accelerometer response; each agrees with
    the code to the digits quoted."""
    a = {k: _analyse(falls, k) for k in ("0", "1e-13", "1e-14", "0_half")}
    eta = {k: v["estimate"].eta for k, v in a.items()}
    e0 = a["0"]["estimate"]
    lam = [p for p in a["0"]["peaks"] if p["label"] == "λ"][0]
    pred = _capsule_prediction(falls)
    expect = {
        "η = 1e-13": [eta["1e-13"], eta["1e-13"] - 1e-13, 100 * (eta["1e-13"] / 1e-13 - 1)],
        "η = 1e-14": [eta["1e-14"], eta["1e-14"] - 1e-14, 100 * (eta["1e-14"] / 1e-14 - 1)],
        "η = 0 ": [eta["0"]],
        "precession λ simulated": [lam["frequency_hz"], lam["linear_frequency_hz"], lam["rel_frequency_diff"]],
        "precession line driven by x_CMA": None,
        "capsule-gravity prediction": [pred, abs(eta["0"] - pred)],
        "η̂ change when halving": [abs(eta["0"] - eta["0_half"])],
        "σ of the η = 0 estimate": [e0.sigma, e0.sigma_noise, e0.eta_quadrature, e0.sigma_formal],
        "halving the step: the largest change": _halving_numbers(a["0"], a["0_half"], falls),
    }
    closed = _precession_line_closed_form(falls, lam["frequency_hz"])
    expect["precession line driven by x_CMA"] = [lam["amplitude_m"], closed, lam["amplitude_m"] / closed - 1]
    stale = []
    for check, values in expect.items():
        quoted = _result_numbers(check)
        assert len(quoted) >= len(values), (check, quoted)
        stale += [f"{check}: page {q}, code {v!r}" for q, v in zip(quoted, values) if not _as_quoted(v, q)]
    H, C = falls["H"]["y"].real, falls["fd"].static_compliance["A"]
    m = re.search(r"\(([\d.e-]+) s², ([\d.]+) × the static compliance", SIMULATION_PAGE.read_text(encoding="utf-8"))
    stale += [f"H_y: page {q}, code {v!r}" for q, v in zip(m.groups(), (H, H / C)) if not _as_quoted(v, q)]
    assert not stale, "docs/simulation.md is stale:\n" + "\n".join(stale)


@pytest.mark.slow
def test_simulated_lines_match_linear_analysis():
    """The paper's release (springs unstretched) rings every elastic mode; λ and each clearly excited mode (at
    spin, spinning frame) must match the linear analysis to 1e-3 in frequency.  RK5 at 1 ms: the 42 Hz lines
    are integrated accurately enough that their frequencies are not shifted."""
    from eptest_drake.analysis.fall_analysis import analyse_record
    from eptest_drake.analysis.linear_analysis import linear_analysis as analyse

    cfg = _sim(default_config(), release_springs="relaxed", simulator=_scheme("runge_kutta5", 0.001))
    rec = run_fall(cfg, progress=None)
    a = analyse_record(cfg, rec, modes=analyse(cfg))
    got = {p["label"]: p for p in a["peaks"]}
    assert "λ" in got and abs(got["λ"]["rel_frequency_diff"]) < 1e-3
    elastic = [p for p in a["peaks"] if p["kind"] == "elastic"]
    labels = " ".join(p["label"] for p in elastic)
    assert "f[differential torsion]" in labels and "f[differential lateral translation" in labels
    for p in elastic:
        assert abs(p["rel_frequency_diff"]) < 1e-3, p


@pytest.mark.slow
def test_bench_compares_like_with_like():
    from eptest_drake.app.bench import bench_simulate as bench

    r = bench(default_config(), progress=lambda m: None)
    # the comparison is fair: the same fixed-step integrator takes the same steps in both runs (the times
    # themselves are the bench's output, not asserted)
    assert r["num_derivative_evaluations"]["full"] == r["num_derivative_evaluations"]["bare"]
    assert r["duration_s"] == 28.0
    assert r["cold_compile_s"] >= 0 and r["cold_start_cpu_s"] >= r["warm_start_cpu_s"] - 0.5


def test_bench_simulate_short_reports_both_paths_from_its_own_clocks():
    """A 2 s bench: both paths against the same bare plant (the same derivative evaluations), each ratio the
    quotient of the times it reports."""
    from eptest_drake.app.bench import bench_simulate as bench

    cfg = default_config()
    cfg = dataclasses.replace(cfg, simulation=dataclasses.replace(cfg.simulation, duration_s=2.0))
    r = bench(cfg, progress=lambda m: None, cold=False)
    assert r["num_derivative_evaluations"]["full"] == r["num_derivative_evaluations"]["bare"]
    assert r["cpu_ratio"] == r["full_diagram_cpu_s"] / r["bare_plant_cpu_s"]
    assert r["simulate_cpu_ratio"] == r["simulate_diagram_cpu_s"] / r["bare_plant_cpu_s"]
    assert r["wall_ratio"] == r["full_diagram_s"] / r["bare_plant_s"] and "cold_compile_s" not in r


# ---------------------------------------------------------------------------------------------- short variants
@pytest.fixture(scope="module")
def short_falls():
    """10 s falls of the default Diagram (every source on) for η = 0 and 1e-13, and the linear analysis: the
    short variants of the 28 s end-to-end checks above (10 s is about the shortest record that separates λ from
    f_s, 2/(f_s − λ) ≈ 9.4 s)."""
    from eptest_drake.analysis.linear_analysis import linear_analysis

    cfg = default_config()
    fd = build_fall_diagram(cfg)
    out = {"cfg": cfg, "modes": linear_analysis(cfg), "H": accelerometer_response(cfg, 0.3)}
    for eta in (0.0, 1e-13):
        out[eta] = run_fall(cfg, fd=fd, context=fd.release_context(eta=eta), duration_s=10.0, progress=None)
    return out


def test_eta_recovery_end_to_end_short(short_falls):
    """The injected η comes back through the whole chain (EP force on A → plant → sensor → template fit): the
    estimate moves by the injected 1e-13 to 1 % (measured: 0.26 %); the estimate at η = 0 itself is the 10 s
    record's floor (the λ lines leak into f_s over a record this short), so the difference is what is tested."""
    from eptest_drake.analysis.fall_analysis import analyse_record

    f = short_falls
    e = {eta: analyse_record(f["cfg"], f[eta], modes=f["modes"], response=f["H"])["estimate"].eta
         for eta in (0.0, 1e-13)}
    assert (e[1e-13] - e[0.0]) / 1e-13 == pytest.approx(1.0, abs=0.01)


def test_simulated_lines_match_linear_analysis_short():
    """The paper's release (springs unstretched) in 10 s with RK5 at 1 ms: every clearly excited elastic mode
    lands on the linear analysis' frequency at spin to 1e-5 (measured ≤ 3e-7), and the precession line λ to 5 %
    (the record holds 0.85 cycles of it; measured 2.8 %).  The 28 s variant holds λ to 1e-3."""
    from eptest_drake.analysis.fall_analysis import analyse_record
    from eptest_drake.analysis.linear_analysis import linear_analysis

    cfg = _sim(default_config(), release_springs="relaxed", simulator=_scheme("runge_kutta5", 0.001))
    rec = run_fall(cfg, duration_s=10.0, progress=None)
    a = analyse_record(cfg, rec, modes=linear_analysis(cfg))
    got = {p["label"]: p for p in a["peaks"]}
    assert "λ" in got and abs(got["λ"]["rel_frequency_diff"]) < 0.05
    elastic = [p for p in a["peaks"] if p["kind"] == "elastic"]
    labels = " ".join(p["label"] for p in elastic)
    assert "f[differential torsion]" in labels and "f[differential lateral translation" in labels
    assert len(elastic) >= 4 and all(abs(p["rel_frequency_diff"]) < 1e-5 for p in elastic)


def test_line_fit_chi_square_is_its_dof_on_readout_noise_and_none_without(short_falls):
    """The EP line fit's χ² (simulate's ``line_fit``): on the 10 s fall with the readout noise of A and B added
    (1e-11 m/√Hz each, the sensor's own generator) the residual is the noise, χ² within 4 √(2 dof) of its dof
    (measured on a 12 s simulated noisy fall: χ²/dof = 0.96); noise-free, no χ² at all."""
    import dataclasses

    from eptest_drake.analysis.fall_analysis import analyse_record
    from eptest_drake.app.commands.simulate import line_fit_quality
    from eptest_drake.systems.capacitive_sensor import readout_noise

    f = short_falls
    rec = f[0.0]
    clean = line_fit_quality(f["cfg"], rec, analyse_record(f["cfg"], rec, modes=f["modes"],
                                                           response=f["H"])["estimate"].fit)
    assert clean["chi2"] is None and clean["residual_rms_m"] > 0
    cfg = dataclasses.replace(f["cfg"], sensor=dataclasses.replace(f["cfg"].sensor, white_noise_m_per_rthz=1e-11))
    fs = (rec.t.size - 1) / (rec.t[-1] - rec.t[0])
    n = readout_noise(rec.t.size, fs, 1e-11, 0.0, 7)
    meas = rec.measured.copy()
    meas[:, 2] += n[:, 0] - n[:, 1]
    noisy = dataclasses.replace(rec, measured=meas)
    q = line_fit_quality(cfg, noisy, analyse_record(cfg, noisy, modes=f["modes"], response=f["H"])["estimate"].fit)
    assert q["dof"] == 2 * ((rec.t.size - 1) // 2) - q["n_parameters"]
    assert abs(q["chi2"] - q["dof"]) < 4 * np.sqrt(2 * q["dof"]) and q["p_value"] > 1e-4
