"""Bad input never ends in a traceback or in a run that cannot finish: the generated mutations of every field
(tests/bad_input_cases.py), the inputs the robustness review tried, the load-time plausibility checks against
independent computations (Drake's linearisation and integrators), and the resource estimate against measured
memory and CPU time."""

import math
import re
import sys
import time
import tracemalloc
from pathlib import Path

import numpy as np
import pytest
import yaml
from pydrake.systems.analysis import ApplySimulatorConfig, Simulator, SimulatorConfig
from pydrake.systems.primitives import LinearSystem

from eptest_drake.analysis import sweeps
from eptest_drake.analysis.linearize import linearize_detector
from eptest_drake.analysis.modes import modes_at_rest
from eptest_drake.app.cli import main
from eptest_drake.capsule import capsule_lumps
from eptest_drake.config import ConfigError, config_text, dump_config, load_config
from eptest_drake.engines.gravity import capsule_field, proof_mass_gravity
from eptest_drake.model.integrator import STABILITY_POLYNOMIALS
from eptest_drake.model.rest_modes import case_ellipsoid_semi_axes, rest_elastic_frequencies
from eptest_drake.validation.plausibility import MAX_DENSITY_KG_M3, check_body_density, check_body_extent
from eptest_drake.validation.resources import estimate, rotation_work
from eptest_drake.schema.sections import RigidBodyConfig
from eptest_drake.systems.plant import build_detector_plant, steady_spin_state

sys.path.insert(0, str(Path(__file__).resolve().parent))
from bad_input_cases import classify, field_count, mutations, sentence  # noqa: E402

ROOT = Path(__file__).resolve().parent.parent


def _one_per_field(ms, seed: int = 11):
    """A seeded choice of one mutation for each field (its kind drawn among the field's mutations)."""
    rng = np.random.default_rng(seed)
    by_field = {}
    for m in ms:
        by_field.setdefault(m.base_field, []).append(m)
    return [v[rng.integers(len(v))] for _, v in sorted(by_field.items())]


def test_every_field_has_a_mutation_refused_in_one_line_or_accepted(tmp_path):
    """One generated mutation of every field of the default configuration (a seeded kind per field) through
    ``eptest-drake config`` in this process: exit 2 with one line naming the field (or the body it belongs to)
    or a clean exit 0; no traceback, nothing written in the working directory.  The full sweep of every kind of
    every field, with the counts docs/robustness.md states, is the slow test below."""
    ms = mutations()
    picked = _one_per_field(ms)
    assert {m.base_field for m in picked} == {m.base_field for m in ms} and len(picked) == field_count(ms)
    res = classify(picked, str(tmp_path))
    assert not res["broken"], "\n".join(map(str, res["broken"][:20]))
    assert res["counts"]["refused_field"] + res["counts"]["refused_body"] >= len(picked) // 2, res["counts"]


@pytest.mark.slow
def test_every_generated_mutation_is_refused_in_one_line_or_accepted(tmp_path):
    """Every field of the default configuration mutated in turn (non-finite, negative, zero, huge, tiny, wrong
    type; seeded magnitudes), through ``eptest-drake config``: exit 2 with one line naming the field (or the body
    it belongs to) or a clean exit 0; no traceback, nothing written in the working directory.  The counts are
    the ones docs/robustness.md states."""
    ms = mutations()
    res = classify(ms, str(tmp_path))
    assert not res["broken"], "\n".join(map(str, res["broken"][:20]))
    doc = " ".join((ROOT / "docs" / "robustness.md").read_text(encoding="utf-8").split())
    assert sentence(ms, res["counts"]) in doc, sentence(ms, res["counts"])


def _write_nothing(tmp_path, capsys, picked) -> int:
    """Run each refused mutation of ``picked`` through ``gravity --out DIR``; each must be refused in one line
    before DIR is created.  Returns how many were refused."""
    n = 0
    for m in picked:
        f = tmp_path / "m.yaml"
        f.write_text(yaml.safe_dump(m.tree))
        try:
            load_config(text=f.read_text())
            continue                                   # accepted at load: not a refusal
        except ConfigError:
            pass
        rc = main(["gravity", "--config", str(f), "--out", str(tmp_path / "out")])
        err = [ln for ln in capsys.readouterr().err.splitlines() if not ln.startswith("[eptest-drake]")]
        assert rc == 2 and len(err) == 1 and not (tmp_path / "out").exists(), (m.field, m.kind, err)
        n += 1
    return n


def test_refused_mutations_write_nothing_even_for_a_writing_command(tmp_path, capsys):
    """A seeded sample of the mutations through ``gravity --out DIR``: every refused one is refused before DIR
    is created (the 300-mutation sample is the slow test below)."""
    ms = mutations()
    picked = [ms[i] for i in np.random.default_rng(7).choice(len(ms), 40, replace=False)]
    assert _write_nothing(tmp_path, capsys, picked) >= 25


@pytest.mark.slow
def test_refused_mutations_write_nothing_on_a_large_sample(tmp_path, capsys):
    ms = mutations()
    picked = [ms[i] for i in np.random.default_rng(7).choice(len(ms), 300, replace=False)]
    assert _write_nothing(tmp_path, capsys, picked) >= 200


#: The inputs of the robustness review, each with the field its refusal must start with.
REVIEW_INPUTS = [
    ("simulation: {eta: .nan}", "simulation.eta"),
    ("simulation: {eta: .inf}", "simulation.eta"),
    ("simulation: {altitude_m: .nan}", "simulation.altitude_m"),
    ("detector: {A: {p_BoBcm_B_m: [1.0e+6, 0, 0]}}", "detector.A.p_BoBcm_B_m"),
    ("release: {spin_rate_hz: 1.0e+9}", "release.spin_rate_hz"),
    ("simulation: {simulator: {max_step_size: 10}}", "simulation.simulator.max_step_size"),
    ("gravity: {capsule: {n_nodes: 1000000000000}}", "gravity.capsule.n_nodes"),
    ("gravity: {capsule: {n_nodes: 99999999999999999999999}}", "gravity.capsule.n_nodes"),
    ("gravity: {spin_angles: 10000000000}", "gravity.max_order, gravity.spin_angles"),
    ("gravity: {max_order: 200, spin_angles: 404}", "gravity.max_order, gravity.spin_angles"),
    ("simulation: {sample_rate_hz: 1.0e+12}", "simulation.duration_s, simulation.sample_rate_hz"),
    ("simulation: {duration_s: 1.0e+12}", "simulation.duration_s, simulation.sample_rate_hz"),
    ("modes: {combination_order: 1000000}", "modes.combination_order"),
    ("sweep: {mc_cases: 1000000000}", "sweep.mc_cases"),
    ("sweep: {step_s: 1.0e-12}", "sweep.mc_cases, sweep.step_s"),
    ("sensor: {noise_seed: -1}", "sensor.noise_seed"),
    ("detector: {suspension_A: {spring_stiffness_N_per_m: [1.0e+300, 35000, 35000]}}",
     "detector.suspension_A.spring_stiffness_N_per_m"),
    ("simulation: {simulator: {integration_scheme: runge_kutta2}}", "simulation.simulator.max_step_size"),
    ("simulation: {simulator: {integration_scheme: explicit_euler}}", "simulation.simulator.max_step_size"),
    ("simulation: {gravity_lattice_m: 1.0e-12}", "simulation.gravity_lattice_m"),
    ("simulation: {simulator: {target_realtime_rate: 1.0e-9}}", "simulation.simulator.target_realtime_rate"),
    ("simulation: {gravity_order: 100}", "simulation.duration_s, simulation.sample_rate_hz"),
    ("simulation: {gravity_extra_orders: 1000}", "simulation.duration_s, simulation.sample_rate_hz"),
    ("limits: {max_memory_gb: 0.001}", "gravity.max_order, gravity.spin_angles"),
    ("limits: {max_cpu_hours: 0.01}", "sweep.mc_cases"),
    ("design: {maxiter: 1000000000, popsize: 10000}", "design.maxiter, design.popsize"),
    ("design: {popsize: 1000000000}", "design.maxiter, design.popsize"),
    ("design: {polish_evaluations: 1000000000000}", "design.maxiter, design.popsize, design.polish_evaluations"),
    ("gravity: {capsule: {rings: [{mass_kg: 10, z_m: 5, radius_m: 0.75}]}}", "gravity.capsule.rings[0].z_m"),
    ("gravity: {capsule: {rings: [{mass_kg: 10, z_m: 0, radius_m: 7.5}]}}", "gravity.capsule.rings[0].radius_m"),
    ("sweep: {rate_error_deg_s: [" + ", ".join(["0.1"] * 1001) + "]}", "sweep.rate_error_deg_s"),
    ("sweep: {inertia_scale_Cx: [" + ", ".join(["1.0"] * 30000) + "]}", "sweep.inertia_scale_Cx"),
    ("common_mode: {drag_g: -1.0e-12}", "common_mode.drag_g"),
    ("common_mode: {drag_g: .nan}", "common_mode.drag_g"),
    ("common_mode: {allocation_eta: 0}", "common_mode.allocation_eta"),
    ("common_mode: {seed: -3}", "common_mode.seed"),
    ("common_mode: {mismatch: {gain: {kind: rayleigh, width: 1.0e-4}}}", "common_mode.mismatch.gain.kind"),
    ("common_mode: {mismatch: {mass: {kind: normal, width: -1.0e-4}}}", "common_mode.mismatch.mass.width"),
    ("common_mode: {mismatch: {torsion_stiffness: {kind: uniform, mean: 0.3, width: 0.3}}}",
     "common_mode.mismatch.torsion_stiffness"),
    ("common_mode: {mismatch: {cm_offset_m: {kind: normal, width: 0.01}}}", "common_mode.mismatch.cm_offset_m"),
]


@pytest.mark.parametrize("text, field", REVIEW_INPUTS, ids=[t if len(t) <= 120 else t[:60] + "..." for t, _ in REVIEW_INPUTS])
def test_the_reviewed_bad_inputs_are_refused_at_load_naming_the_field(text, field):
    t0 = time.perf_counter()
    with pytest.raises(ConfigError) as e:
        load_config(text=text)
    msg = str(e.value)
    assert msg.startswith(field) and "\n" not in msg, msg
    assert time.perf_counter() - t0 < 5.0                # refused before any computation


def test_the_default_the_shipped_and_the_sweep_cases_pass_every_check():
    for name in ("default", "paper"):
        load_config(text=config_text(name))
    cfg = load_config()
    for s in sweeps.build_default_sweeps(cfg):
        for c in s.cases:                               # the sweep probes CM offsets beyond the body (not C)
            sweeps.effective_config(dump_config(cfg), c.overrides, c.seed)


@pytest.mark.parametrize("text", ["", "detector: {A: {p_BoBcm_B_m: [0.002, 0.001, -0.003]}, "
                                      "suspension_B: {spring_stiffness_N_per_m: [20000, 50000, 10000], "
                                      "torsion_stiffness_Nm_per_rad: [40, 500, 2000]}}"])
def test_rest_modes_match_the_linear_analysis(text):
    """The closed 18x18 small-motion model against the elastic modes of Drake's linearised plant at rest."""
    cfg = load_config(text=text)
    dp = build_detector_plant(cfg.detector)
    rest = modes_at_rest(linearize_detector(dp, steady_spin_state(dp, 0.0)))
    drake = np.sort([m.frequency_hz for m in rest if m.kind == "elastic"])
    assert drake.size == 12
    np.testing.assert_allclose(rest_elastic_frequencies(cfg.detector), drake, rtol=1e-9)


@pytest.mark.parametrize("scheme", sorted(STABILITY_POLYNOMIALS))
def test_stability_polynomials_match_drakes_integrators(scheme):
    """One fixed step of Drake's scheme on the undamped oscillator x'' = -ω² x multiplies its amplitude by
    |R(i h ω)| (the energy norm √(ω² x² + v²) is the modal norm): measured over 40 steps."""
    w, h, n = 2 * math.pi * 5.0, 0.02, 40
    sys_ = LinearSystem(np.array([[0.0, 1.0], [-w * w, 0.0]]), np.zeros((2, 0)), np.eye(2), np.zeros((2, 0)))
    sim = Simulator(sys_)
    ApplySimulatorConfig(SimulatorConfig(integration_scheme=scheme, max_step_size=h, use_error_control=False), sim)
    ctx = sim.get_mutable_context()
    ctx.SetContinuousState([1.0, 0.0])
    sim.AdvanceTo(n * h)
    x, v = ctx.get_continuous_state_vector().CopyToVector()
    measured = math.sqrt(w * w * x * x + v * v) / w
    predicted = abs(np.polynomial.polynomial.polyval(1j * h * w, STABILITY_POLYNOMIALS[scheme])) ** n
    assert measured == pytest.approx(predicted, rel=1e-9)


def test_memory_estimate_bounds_the_measured_peak_of_the_gravity_analysis():
    """At max_order 9 the rotated inertia tensors dominate: the estimate lies between the traced peak of the
    ordered gravity of one body and four times it."""
    cfg = load_config(text="gravity: {max_order: 9}")
    g = cfg.gravity
    lumps = capsule_lumps(g.capsule)
    T_K = capsule_field(g, lumps)
    tracemalloc.start()
    proof_mass_gravity(g, g.proof_mass, "gravity.proof_mass", lumps, T_K)
    peak = tracemalloc.get_traced_memory()[1]
    tracemalloc.stop()
    est = next(e for e in estimate(cfg) if e.part == "the gravity analysis").memory_bytes
    assert peak <= est <= 4 * peak, (peak, est)


def test_cpu_estimate_of_a_sweep_case_is_within_a_few_times_the_measured():
    """The per-case CPU estimate of the sweep against the CPU time of one 3 s case in this process, after a
    first case has paid the process's one-time costs (imports, the compiled kernels' loading or compiling on a
    machine without their cache), which the estimate, a per-case figure for a sweep's many cases, leaves out."""
    cfg = load_config(text="sweep: {duration_s: 3.0}")
    sweeps.run_case(dump_config(load_config(text="sweep: {duration_s: 0.5}")), {"rate_error_deg_s": 0.3}, 1)
    t0 = time.process_time()
    sweeps.run_case(dump_config(cfg), {"rate_error_deg_s": 0.3}, 1)
    cpu = time.process_time() - t0
    e = next(e for e in estimate(cfg) if e.part == "the sweep")
    per_case = e.cpu_s / int(re.match(r"(\d+) cases", e.what).group(1))
    assert cpu / 4 <= per_case <= 10 * cpu, (cpu, per_case)


def test_case_ellipsoid_inverts_the_uniform_ellipsoid_inertia():
    """Semi-axes from the moments of a uniform ellipsoid built here (I_x = m (b² + c²)/5, cyclic)."""
    m, (a, b, c) = 12.0, (0.3, 0.2, 0.1)
    body = RigidBodyConfig(mass_kg=m, inertia_kg_m2=[m * (b * b + c * c) / 5, m * (a * a + c * c) / 5,
                                                     m * (a * a + b * b) / 5])
    np.testing.assert_allclose(case_ellipsoid_semi_axes(body), [a, b, c], rtol=1e-12)


@pytest.mark.parametrize("factor, ok", [(0.95, True), (1.05, False)])
def test_density_and_extent_bounds_at_a_ball_and_a_shell(factor, ok):
    """A uniform ball (I = 2/5 m r²) just below / above the densest material's density, and a thin spherical
    shell (I = 2/3 m R², ½ trace = m R²) just inside / outside the bounding radius."""
    m = 2.0
    rho = MAX_DENSITY_KG_M3 * factor
    r = (3 * m / (4 * math.pi * rho)) ** (1 / 3)
    ball = RigidBodyConfig(mass_kg=m, inertia_kg_m2=[0.4 * m * r * r] * 3)
    R = 0.3
    shell = RigidBodyConfig(mass_kg=m, inertia_kg_m2=[2 / 3 * m * R * R] * 3)
    if ok:
        check_body_density("b", ball)
        check_body_extent("b", shell, R * 1.001, "the ball")
    else:
        with pytest.raises(ConfigError, match="^b.mass_kg, b.inertia_kg_m2: .* denser than any material"):
            check_body_density("b", ball)
        with pytest.raises(ConfigError, match="^b.mass_kg, b.inertia_kg_m2: .* radius of gyration"):
            check_body_extent("b", shell, R * 0.999, "the ball")


def test_rotation_work_closed_form_equals_the_sum():
    for n in range(0, 25):
        assert rotation_work(n) == pytest.approx(sum(k * 3.0 ** k for k in range(1, n + 1)), rel=1e-14, abs=1e-12)
