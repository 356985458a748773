"""The EP estimator's floor, its uncertainty and its refusals: linear in η and independent of the step to far
below the signal (the springs from the joint coordinates), σ the noise at f_s (not over the whole band), records
too short to tell λ from f_s refused, labels far from their prediction flagged, and the integrator's own damping
of the elastic modes measured against the schemes' stability polynomials."""

import dataclasses
import re
from pathlib import Path

import numpy as np
import pytest

from eptest_drake.analysis.fall import run_fall
from eptest_drake.analysis.fall_analysis import analyse_record, min_record_length
from eptest_drake.analysis.fall_checks import integrator_damping
from eptest_drake.analysis.linear_analysis import linear_analysis
from eptest_drake.config import config_text, default_config, load_config

_NUMBER = re.compile(r"[-+]?\d+(?:\.\d+)?(?:e[-+]?\d+)?")


def _as_quoted(value: float, quoted: str) -> bool:
    """``value`` rounded to the significant digits of ``quoted`` is ``quoted``."""
    from decimal import Decimal

    digits = len(Decimal(quoted).as_tuple().digits)
    return float(f"{value:.{digits - 1}e}") == float(quoted)


def _no_sources(T, **sim):
    cfg = default_config()
    return dataclasses.replace(cfg, simulation=dataclasses.replace(
        cfg.simulation, duration_s=T, include_capsule_gravity=False, include_earth_gradient=False, **sim))


def estimator_floor(cfg, modes=None) -> dict:
    """η̂ of the no-source fall at η = 0, ±1e-14 and at half the step: its departures from linearity and from
    the step (the README's floors table quotes them for the 28 s default)."""
    modes = linear_analysis(cfg) if modes is None else modes
    h = cfg.simulation.simulator.max_step_size
    e = {}
    for key, eta, step in (("0", 0.0, None), ("+", 1e-14, None), ("-", -1e-14, None), ("half", 0.0, 0.5 * h)):
        rec = run_fall(cfg, eta=eta, step_s=step, progress=None)
        e[key] = analyse_record(cfg, rec, modes=modes)["estimate"].eta
    return {"eta_hat_0": e["0"], "linearity_plus": e["+"] - e["0"] - 1e-14,
            "linearity_minus": e["-"] - e["0"] + 1e-14, "step_halving": e["half"] - e["0"]}


def _assert_floor(f, tol):
    assert abs(f["eta_hat_0"]) <= tol
    assert abs(f["linearity_plus"]) <= tol and abs(f["linearity_minus"]) <= tol
    assert abs(f["step_halving"]) <= tol


def test_estimator_floor_short():
    """16 s, no gravity sources: η̂ is linear in η and independent of the step to 1e-17 (before the springs left
    the world poses: ±1e-16 on the 28 s fall).  η̂(0) itself is the dynamics' leak here, not a numerical floor:
    4λ lies within a bin of f_s (resolved from 25 s on), which the analysis says."""
    cfg = _no_sources(16.0)
    f = estimator_floor(cfg)
    assert abs(f["linearity_plus"]) <= 1e-17 and abs(f["linearity_minus"]) <= 1e-17
    assert abs(f["step_halving"]) <= 1e-17
    ana = analyse_record(cfg, run_fall(cfg, progress=None))
    assert any("4λ" in w and "left out of the fit" in w for w in ana["warnings"])


README = Path(__file__).resolve().parent.parent / "README.md"


def _readme_floor_rows() -> dict:
    """``{quantity: (numbers in the floor cell, the checked-by cell)}`` of the README's floors table."""
    text = README.read_text(encoding="utf-8").split("## Numerical floors reached", 1)[1].split("\n## ", 1)[0]
    rows = {}
    for ln in text.splitlines():
        cells = [c.strip() for c in ln.strip().strip("|").split("|")]
        if len(cells) == 3 and cells[0] not in ("quantity", "---"):
            rows[cells[0]] = (_NUMBER.findall(cells[1]), cells[2])
    return rows


def test_readme_floors_table_names_its_tests():
    """Every row of the README's floors table names at least one test that exists."""
    from test_tested_in_references import _missing

    rows = _readme_floor_rows()
    assert len(rows) >= 8
    for quantity, (_, where) in rows.items():
        assert re.search(r"tests/test_\w+\.py::test_\w+", where), quantity
        assert not _missing(where), (quantity, _missing(where))


@pytest.mark.slow
def test_estimator_floor_28s():
    """The default 28 s fall without gravity sources: the floor, held at 1e-17 (measured ≲ 1e-19), with every
    model line resolved from f_s; the README's EP rows quote it (and the all-sources η̂) to the digits given."""
    cfg = _no_sources(28.0)
    f = estimator_floor(cfg)
    _assert_floor(f, 1e-17)
    assert not any("left out of the fit" in w for w in analyse_record(cfg, run_fall(cfg, progress=None))["warnings"])
    full = default_config()
    physical = analyse_record(full, run_fall(full, progress=None))["estimate"].eta
    rows = _readme_floor_rows()
    quoted = {"EP estimate without gravity sources": [f["eta_hat_0"]],
              "EP estimate, linearity": [f["linearity_plus"], f["linearity_minus"]],
              "EP estimate, halving the step": [f["step_halving"]],
              "EP estimate, physical": [physical]}
    for prefix, values in quoted.items():
        (nums, _), = [v for k, v in rows.items() if k.startswith(prefix)]
        assert all(_as_quoted(v, q) for v, q in zip(values, nums)), (prefix, nums, values)


def _phase_scatter(T, phases):
    cfg = _no_sources(T, release_springs="relaxed")
    modes = linear_analysis(cfg)
    etas, sig = [], []
    for ph in phases:
        c = dataclasses.replace(cfg, release=dataclasses.replace(cfg.release, spin_phase_deg=ph))
        est = analyse_record(c, run_fall(c, progress=None), modes=modes)["estimate"]
        etas.append(est.eta)
        sig.append(est.sigma)
    return float(np.std(etas, ddof=1)), float(np.mean(sig))


def test_sigma_is_the_noise_at_fs_for_a_relaxed_release():
    """The relaxed release rings the 42-50 Hz modes: σ from the residual around f_s (with the quadrature
    coefficient) is within a factor 3 of the scatter of η̂ over release spin phases, where the whole-band formal
    error is 40 times larger (12 s, four phases)."""
    scatter, sigma = _phase_scatter(12.0, (0.0, 90.0, 180.0, 270.0))
    assert scatter / 3 <= sigma <= 3 * scatter


@pytest.mark.slow
def test_sigma_is_the_noise_at_fs_for_a_relaxed_release_28s():
    """The same on 28 s falls at six spin phases (measured: scatter 2.1e-17, mean σ 2.0e-17; formal 1.4e-12)."""
    scatter, sigma = _phase_scatter(28.0, (0.0, 60.0, 120.0, 180.0, 240.0, 300.0))
    assert scatter / 3 <= sigma <= 3 * scatter


def test_short_records_are_refused_and_far_labels_flagged():
    """A 5 s record cannot tell λ from f_s (2/(f_s − λ) = 9.3 s): no line is identified and the result says why;
    a line whose linear prediction is 1.3 bins off stops at the edge of its ±1 bin search and is flagged."""
    cfg = _no_sources(5.0, release_springs="relaxed")
    modes = linear_analysis(cfg)
    lam = modes["precession"]["linearized_elastic_detector"]["body_frame_hz"]
    assert min_record_length(0.3, lam) == pytest.approx(2 / (0.3 - lam))
    ana = analyse_record(cfg, run_fall(cfg, progress=None), modes=modes)
    assert not ana["lines_identified"] and ana["refusal"].startswith("simulation.duration_s: a 5 s record")
    assert all(p["label"] == "unidentified" and not p["flagged"] for p in ana["peaks"])
    assert any(w.startswith("simulation.duration_s") for w in ana["warnings"])
    cfg = _no_sources(20.0, release_springs="relaxed")
    rec = run_fall(cfg, progress=None)
    ok = analyse_record(cfg, rec, modes=modes)
    assert ok["lines_identified"] and not any(p["flagged"] for p in ok["peaks"])
    # a precession prediction 1.3 bins too high: the fit's λ stops at the edge of its search, a bin from it, and
    # the combinations tied to λ move with it
    shifted = dict(modes)
    shifted["precession"] = dict(modes["precession"])
    shifted["precession"]["linearized_elastic_detector"] = dict(
        modes["precession"]["linearized_elastic_detector"], body_frame_hz=lam + 1.3 / 20.0)
    ana = analyse_record(cfg, rec, modes=shifted)
    lam_peak = [p for p in ana["peaks"] if p["label"] == "λ"]
    assert lam_peak and lam_peak[0]["flagged"] and lam_peak[0]["off_prediction_bins"] == pytest.approx(-1.0, abs=1e-6)
    assert any("'λ'" in w and "bins from its prediction" in w for w in ana["warnings"])


def test_integrator_damping_against_the_stability_polynomial():
    """Measured with Drake's integrators on harmonic oscillators: RK3 at fixed 2 ms changes an oscillation's
    amplitude by |R(iy)|^(T/h) − 1 with |R|² = 1 − y⁴/12 + y⁶/36, RK2 (Heun) by |R|² = 1 + y⁴/4 (it grows), y = ωh;
    the shipped `paper` configuration (RK5 at 0.5 ms) keeps every elastic mode within 1 % over 28 s, the
    default (RK3 at 2 ms) does not; a record's own integrator is the one checked."""
    cfg = default_config()
    f = np.array([3.0, 14.0, 42.6])
    T, h = 28.0, 0.002
    y = 2 * np.pi * f * h
    rk3 = [d["amplitude_change"] for d in integrator_damping(cfg, f)]
    np.testing.assert_allclose(rk3, np.sqrt(1 - y**4 / 12 + y**6 / 36) ** (T / h) - 1, rtol=1e-6, atol=1e-12)
    from pydrake.systems.analysis import SimulatorConfig

    sc = SimulatorConfig(integration_scheme="runge_kutta2", max_step_size=h, use_error_control=False)
    rk2 = [d["amplitude_change"] for d in integrator_damping(cfg, f[:1], duration_s=2.0, simulator_config=sc)]
    np.testing.assert_allclose(rk2, np.sqrt(1 + y[:1]**4 / 4) ** (2.0 / h) - 1, rtol=1e-6)
    modes = linear_analysis(cfg)
    elastic = [m.frequency_hz for m in modes["spin"] if m.kind == "elastic"]
    paper = load_config(text=config_text("paper"))
    assert paper.simulation.release_springs == "relaxed"
    assert max(abs(d["amplitude_change"]) for d in integrator_damping(paper, elastic)) < 0.01
    assert max(abs(d["amplitude_change"]) for d in integrator_damping(cfg, elastic)) > 0.01
    from eptest_drake.analysis.fall_analysis import record_integrator_damping

    short = dataclasses.replace(paper, simulation=dataclasses.replace(paper.simulation, duration_s=0.2))
    rec = run_fall(short, progress=None)
    got = record_integrator_damping(short, rec, [("x", 42.6)])[0]
    sc5 = SimulatorConfig(integration_scheme="runge_kutta5", max_step_size=0.0005, use_error_control=False)
    assert got["amplitude_change"] == pytest.approx(
        integrator_damping(cfg, [42.6], duration_s=0.2, simulator_config=sc5)[0]["amplitude_change"], rel=1e-9)


def test_a_rounding_level_change_of_the_release_moves_the_estimate_by_less_than_1e_17():
    """The default fall (every source on, 28 s) from its release state and from that state with every entry
    multiplied by 1 ± 1e-15 (random signs, seeded): the EP estimate moves by less than 1e-17 (measured
    2.6e-23 to 1.3e-22 over three perturbations), so a second machine's rounding cannot move a fall's η̂ at
    the budget's precision."""
    from eptest_drake.systems.diagram import build_fall_diagram

    cfg = default_config()
    fd = build_fall_diagram(cfg)
    modes = linear_analysis(cfg)

    def eta(ctx=None):
        return analyse_record(cfg, run_fall(cfg, fd=fd, progress=None, context=ctx), modes=modes)["estimate"].eta

    ctx = fd.release_context(springs=cfg.simulation.release_springs, eta=cfg.simulation.eta)
    x = ctx.get_continuous_state_vector().CopyToVector()
    signs = np.random.default_rng(1).choice([-1.0, 1.0], size=x.size)
    ctx.SetContinuousState(x * (1.0 + 1e-15 * signs))
    assert np.any(ctx.get_continuous_state_vector().CopyToVector() != x)        # the perturbation is not lost
    e0, e1 = eta(), eta(ctx)
    assert e0 != 0.0 and abs(e1 - e0) < 1e-17, (e0, e1)
