"""Configuration: embedded default, partial overrides, one-line errors naming the field."""

import dataclasses
import math

import numpy as np
import pytest

from eptest_drake.capsule import capsule_lumps
from eptest_drake.config import ConfigError, default_config, dump_config, load_config
from eptest_drake.model.package import package_mass_properties
from eptest_drake.shapes import body_from_config


def test_default_reproduces_the_papers_numerical_case():
    """The embedded default against the paper's stated quantities, each recomputed by the code from the
    default's own fields (not the fields read back): the spin of 1.885 rad/s, the 500 kg capsule (the sum of its
    lumps), the package of a prograde minor-axis spinner (paper: "a prograde (minor-axis) spinner"), the 1 kg
    test cylinder sized so its three second moments are equal (the hexadecapole-only design of the
    "Similarity analysis"), and the rate error of 1e-2 rad/s perpendicular to the spin axis."""
    c = default_config()
    assert 2 * math.pi * c.release.spin_rate_hz == pytest.approx(1.885, abs=5e-4)
    lumps = capsule_lumps(c.gravity.capsule)
    assert lumps.mass_kg.sum() == pytest.approx(500.0, rel=1e-12)
    assert package_mass_properties(c.detector).spinner == "minor-axis"
    S = body_from_config(c.gravity.proof_mass, 2).second_moments
    assert S[0, 0] == pytest.approx(S[1, 1], rel=1e-12) and S[1, 1] == pytest.approx(S[2, 2], rel=1e-12)
    assert body_from_config(c.gravity.proof_mass, 0).mass == pytest.approx(1.0, rel=1e-15)
    w = np.asarray(c.release.rate_error_rad_s)
    assert np.hypot(w[1], w[2]) == pytest.approx(1e-2, rel=1e-15) and w[0] == 0.0


def test_partial_file_overrides_only_what_it_names(tmp_path):
    f = tmp_path / "c.yaml"
    f.write_text("gravity:\n  max_order: 6\n  capsule: {mass_kg: 400}\n")
    c = load_config(f)
    assert c.gravity.max_order == 6 and c.gravity.capsule.mass_kg == 400.0
    assert c.gravity.capsule.radius_m == 0.75 and c.detector.C.mass_kg == 30.0


def _plain(cfg):
    """The configuration as plain data (Drake's SimulatorConfig has no ``==``: its fields are compared)."""
    d = dataclasses.asdict(cfg)
    sc = cfg.simulation.simulator
    d["simulation"]["simulator"] = {f.name: getattr(sc, f.name) for f in sc.__fields__}
    return d


def test_dump_round_trips():
    c = default_config()
    back = load_config(text=dump_config(c))
    assert _plain(back) == _plain(c)
    assert dump_config(back) == dump_config(c)
    changed = load_config(text="simulation: {simulator: {max_step_size: 0.001}}")
    assert changed.simulation.simulator.max_step_size == 0.001
    assert changed.simulation.simulator.integration_scheme == c.simulation.simulator.integration_scheme


@pytest.mark.parametrize("text, field", [
    ("gravity: {foo: 1}", "gravity.foo"),
    ("gravity: {proof_mass: {mass_kg: -1}}", "gravity.proof_mass.mass_kg"),
    ("gravity: {proof_mass: {radius_m: 0}}", "gravity.proof_mass.radius_m"),
    ("gravity: {max_order: -1}", "gravity.max_order"),
    ("gravity: {capsule: {mass_kg: 0}}", "gravity.capsule.mass_kg"),
    ("detector: {A: {mass_kg: 0}}", "detector.A.mass_kg"),
    ("detector: {C: {inertia_kg_m2: [0.1, 0.1, 0.5]}}", "detector.C.inertia_kg_m2"),
    ("detector: {suspension_A: {spring_stiffness_N_per_m: [-1, 0, 0]}}", "detector.suspension_A.spring_stiffness_N_per_m"),
    ("detector: {suspension_B: {spring_stiffness_N_per_m: [0, 0, 0]}}", "detector.suspension_B.spring_stiffness_N_per_m"),
    ("detector: {suspension_A: {attachment_points_m: [[0, 0, 0], [0, 0, 0]]}}", "detector.suspension_A.attachment_points_m"),
    ("release: {spin_rate_hz: 0}", "release.spin_rate_hz"),
    ("simulation: {release_springs: loose}", "simulation.release_springs"),
    ("simulation: {duration_s: 0}", "simulation.duration_s"),
    ("simulation: {simulator: {integration_scheme: rk9}}", "simulation.simulator.integration_scheme"),
    ("simulation: {simulator: {max_step_size: -1}}", "simulation.simulator.max_step_size"),
    ("simulation: {capsule_accel_W_m_s2: [0, 0]}", "simulation.capsule_accel_W_m_s2"),
    ("sensor: {accel_omega0_rad_s: -1}", "sensor.accel_omega0_rad_s"),
    ("sweep: {integrator: rk9}", "sweep.integrator"),
    ("gravity: {p_KB_K_m: [0, 0.9, 0]}", "gravity.p_KB_K_m (gravity.proof_mass)"),
    ("gravity: {capsule: {n_nodes: 1000000000000}}", "gravity.capsule.n_nodes"),
    ("budget: {leakage_window: square}", "budget.leakage_window"),
    ("nonsense: 3", "nonsense"),
])
def test_bad_input_is_one_line_naming_the_field(text, field):
    with pytest.raises(ConfigError) as e:
        load_config(text=text)
    msg = str(e.value)
    assert msg.startswith(field + ":") and "\n" not in msg


def test_a_sweep_grid_against_the_detector_is_refused_by_the_sweep_check_not_at_load():
    """The sweep section's grids against the detector belong to the commands that run them (sweep, report)."""
    from eptest_drake.config import validate_sweep_grid

    cfg = load_config(text="sweep: {inertia_scale_Cx: [3.5]}")
    with pytest.raises(ConfigError, match=r"^sweep.inertia_scale_Cx: 3.5 makes C's I_x"):
        validate_sweep_grid(cfg)


def test_wrong_type_and_missing_file(tmp_path):
    with pytest.raises(ConfigError, match="^gravity.max_order: must be an integer"):
        load_config(text="gravity: {max_order: many}")
    with pytest.raises(ConfigError, match=r"^gravity.proof_mass.mass_kg: must be a number, got 'abc'"):
        load_config(text="gravity: {proof_mass: {mass_kg: abc}}")
    assert load_config(text="gravity: {allocation_g: 1e-16}").gravity.allocation_g == 1e-16  # YAML 1.1 text
    with pytest.raises(ConfigError, match=r"^gravity.p_KB_K_m\[1\]: must be a number"):
        load_config(text="gravity: {p_KB_K_m: [0, x, 0]}")
    with pytest.raises(ConfigError, match=r"^detector.suspension_A.attachment_points_m\[0\]: must be a list"):
        load_config(text="detector: {suspension_A: {attachment_points_m: [1, 2]}}")
    with pytest.raises(ConfigError, match="config file"):
        load_config(tmp_path / "missing.yaml")
