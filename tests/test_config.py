"""Configuration: embedded default, partial overrides, one-line errors naming the field."""

import math

import pytest

from eptest_drake.config import ConfigError, default_config, dump_config, load_config


def test_default_holds_the_papers_values():
    c = default_config()
    assert c.detector.A.mass_kg == 1.0 and c.detector.C.mass_kg == 30.0
    assert c.detector.C.inertia_kg_m2 == [0.95, 1.46, 1.46]
    assert c.detector.A.p_BoBcm_B_m == [1e-6, 0.0, 1e-6]
    assert 2 * math.pi * c.release.spin_rate_hz == pytest.approx(1.885, abs=5e-4)
    assert c.release.rate_error_rad_s == [0.0, 1e-2, 0.0]
    assert c.gravity.capsule.mass_kg == 500.0 and c.gravity.p_KB_K_m == [0.0, 0.1, -0.5]
    assert c.gravity.proof_mass.length_m == pytest.approx(math.sqrt(3) * 0.0412, rel=1e-15)


def test_partial_file_overrides_only_what_it_names(tmp_path):
    f = tmp_path / "c.yaml"
    f.write_text("gravity:\n  max_order: 6\n  capsule: {mass_kg: 400}\n")
    c = load_config(f)
    assert c.gravity.max_order == 6 and c.gravity.capsule.mass_kg == 400.0
    assert c.gravity.capsule.radius_m == 0.75 and c.detector.C.mass_kg == 30.0


def test_dump_round_trips():
    c = default_config()
    assert load_config(text=dump_config(c)) == c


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
    ("budget: {leakage_window: square}", "budget.leakage_window"),
    ("nonsense: 3", "nonsense"),
])
def test_bad_input_is_one_line_naming_the_field(text, field):
    with pytest.raises(ConfigError) as e:
        load_config(text=text)
    msg = str(e.value)
    assert msg.startswith(field + ":") and "\n" not in msg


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
