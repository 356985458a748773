"""Configuration: load a (partial) YAML file over the embedded default, dump it, and validate it.

A YAML file given with ``--config`` only needs the keys it changes; everything else keeps its default
(:mod:`eptest_drake.schema.sections`).  Loading uses Drake's :func:`pydrake.common.yaml.yaml_load_typed` after a walk that
names unknown keys and wrong types by their dotted path.  :func:`validate` is the one validation home: it runs
at load time and checks every field and every cross-field condition a command would otherwise reject later
(the proof masses' placement in the capsule and the convergence of the multipole series there, integrator
names, the gravity lattice, the sweep grids against the detector), raising :class:`ConfigError` with a
one-line message that names the offending field (e.g. ``"gravity.proof_mass.mass_kg: must be > 0, got -1"``).
"""

import math
from importlib import resources
from pathlib import Path

import numpy as np

from eptest_drake.validation.common import *  # noqa: F401,F403  (the section checks are part of this module's API)
from eptest_drake.validation.common import (
    check_numbers,
    combination_line_count,
    validate_design,
    validate_rigid_body,
    validate_suspension,
)
from eptest_drake.shapes.arguments import nonnegative, positive, validate_proof_mass, vector
from eptest_drake.validation.capsule import check_path, validate_capsule_detail, validate_compensation, validate_map, validate_motion
from eptest_drake.validation.noise import validate_campaign, validate_noise
from eptest_drake.validation.common_mode import validate_common_mode
from eptest_drake.validation.tolerances import validate_tolerances
from eptest_drake.validation.keys import check_keys
from eptest_drake.model.package import package_mass_properties
from eptest_drake.model.rest_modes import rest_elastic_frequencies
from eptest_drake.validation.plausibility import (
    MAX_DENSITY_KG_M3,
    MAX_SPIN_FRACTION,
    MIN_INERTIA_RATIO,
    check_body_density,
    check_body_extent,
    check_case_body,
    check_cm_inside_ellipsoid,
    validate_plausibility,
    validate_sweep_against_detector,
)
from eptest_drake.validation.draws import validate_draws
from eptest_drake.validation.placement import shape_call as _shape_call
from eptest_drake.validation.placement import validate_placement as _validate_placement
from eptest_drake.validation.resources import check_resources
from eptest_drake.validation.size import (
    MAX_CONFIG_VALUES,
    MAX_GRID_VALUES,
    check_config_size,
    max_config_bytes,
    read_capped as _read_capped,
)
from eptest_drake.schema.sections import *  # noqa: F401,F403  (the schema is part of this module's API)
from eptest_drake.schema.sections import (
    FIXED_STEP_ONLY_SCHEMES,
    INTEGRATION_SCHEMES,
    RELEASE_SPRINGS,
    SPECTRAL_WINDOWS,
    Config,
    ConfigError,
    default_config,
)
from eptest_drake.shapes import bounding_radius

__all__ = ["load_config", "dump_config", "validate", "validate_draws", "validate_sweep_grid", "MAX_CAPSULE_NODES",
           "shipped_configs", "config_text", "intermediate_axis_message", "max_config_bytes", "MAX_CONFIG_VALUES",
           "MAX_GRID_VALUES", "check_config_size"]

#: The most release draws the budget evaluates its terms on (no falls per draw; about 50 µs each).
MAX_RELEASE_DRAWS = 1_000_000
#: The largest capsule (radius or height) [m].
MAX_CAPSULE_SIZE_M = 1000.0
#: Resource bound on the capsule discretisation (2e4 lumps, the default, converge to 1e-15).
MAX_CAPSULE_NODES = 2_000_000


def shipped_configs() -> dict:
    """The configurations shipped with the package, by name: ``{"default": "" (the embedded default),
    "paper": <YAML text>, …}`` (``eptest_drake/data/configs/<name>.yaml``)."""
    out = {"default": ""}
    for f in sorted(resources.files("eptest_drake").joinpath("data", "configs").iterdir(), key=lambda f: f.name):
        if f.name.endswith(".yaml"):
            out[f.name[:-5]] = f.read_text(encoding="utf-8")
    return out


def config_text(name_or_path) -> str:
    """The YAML text of ``--config``: an existing file, else a shipped configuration's name (:func:`shipped_configs`).
    Raises :class:`ConfigError` naming ``--config`` otherwise (or when the file cannot be read as text)."""
    if not str(name_or_path).strip():
        raise ConfigError("--config: must name a file or a shipped configuration, got an empty string")
    p = Path(str(name_or_path))
    shipped = shipped_configs()
    if not p.exists() and str(name_or_path) in shipped:
        return shipped[str(name_or_path)]
    if not p.exists():
        raise ConfigError(f"--config: no such file, and no shipped configuration named {str(name_or_path)!r} "
                          f"(shipped: {', '.join(shipped)})")
    if p.is_dir():
        raise ConfigError(f"--config: {p} is a directory, not a YAML file")
    data = _read_capped(p, "--config")
    try:
        return data.decode("utf-8")
    except UnicodeDecodeError:
        raise ConfigError(f"--config: {p} is not UTF-8 text (a binary file?)") from None


def load_config(path=None, text: str | None = None) -> Config:
    """Load a (partial) YAML configuration over the embedded default and validate it.

    Either ``path`` (a file) or ``text`` (YAML source) may be given; neither gives the default.
    Raises :class:`ConfigError` with a one-line message for unknown keys, wrong types and bad values.
    """
    # Deferred: only reading YAML needs Drake's loader; the core's one Drake import at module level is the
    # SimulatorConfig schema type (eptest_drake.schema.sections).
    from pydrake.common.yaml import yaml_load_typed

    if path is not None:
        try:
            text = _read_capped(path, "config file").decode("utf-8")
        except UnicodeDecodeError:
            raise ConfigError(f"config file {path}: not UTF-8 text (a binary file?)") from None
    cfg = default_config()
    if text is not None and text.strip():
        check_config_size(text)
        check_keys(text)
        try:
            cfg = yaml_load_typed(schema=Config, data=text, defaults=cfg)
        except (RuntimeError, ValueError, TypeError) as e:
            msg = " ".join(str(e).split())
            raise ConfigError(f"config: {msg}") from None
    validate(cfg)
    return cfg


def dump_config(cfg: Config) -> str:
    """The configuration as YAML text (what every command writes beside its outputs)."""
    # Deferred: only writing YAML needs Drake's dumper (see load_config).
    from pydrake.common.yaml import yaml_dump_typed

    return yaml_dump_typed(cfg)


def validate_sweep_grid(cfg: Config) -> None:
    """The sweep section's grids against the detector, the release and the sampling they run on: the inertia
    grid against C's moments, the CM offsets against C, the rate errors against the modes, the case's samples
    and step, the rigid band (:func:`~eptest_drake.validation.plausibility.validate_sweep_against_detector`).
    Checked by the commands that run the sweeps (``sweep``, ``report``) before any work, not at load: an edit of
    the detector is not refused by a command that never runs the default grid (``config`` warns)."""
    Ic = cfg.detector.C.inertia_kg_m2
    for v in cfg.sweep.inertia_scale_Cx:
        if v * Ic[0] > (Ic[1] + Ic[2]) * (1 + 1e-12):
            raise ConfigError(f"sweep.inertia_scale_Cx: {v} makes C's I_x = {v * Ic[0]} exceed I_y + I_z = "
                              f"{Ic[1] + Ic[2]} (triangle inequality)")
        if v * Ic[0] < MIN_INERTIA_RATIO * max(Ic):
            raise ConfigError(f"sweep.inertia_scale_Cx: {v} makes C's I_x = {v * Ic[0]:g} below {MIN_INERTIA_RATIO:g} "
                              f"of its largest moment (a case thinner than a wire)")
    with np.errstate(all="ignore"):
        validate_sweep_against_detector(cfg, check_case_body(cfg.detector.C, cfg.gravity.capsule.radius_m,
                                                             cfg.gravity.capsule.height_m))


def validate(cfg: Config, *, sweep_case: bool = False) -> None:
    """Check the whole configuration; raise :class:`ConfigError` naming the first bad field.

    In order: every number finite and every integer within 64 bits (:func:`~eptest_drake.validation.common.check_numbers`); the sizes
    the resource estimate reads; the pre-flight estimate of memory and CPU time against ``limits``
    (:func:`~.resources.check_resources`); every field; the cross-field conditions; physical plausibility
    (:func:`_validate_plausibility`).  ``sweep_case``: the configuration of one sweep case, whose CM offset may
    leave the body (the sweep probes beyond it on purpose) but not the case C.
    """
    with np.errstate(all="ignore"):     # absurd inputs overflow on their way to a refusal; never a warning
        _validate(cfg, sweep_case)


def _validate(cfg: Config, sweep_case: bool) -> None:
    check_numbers(cfg)
    _validate_sizes(cfg)
    check_resources(cfg)
    g = cfg.gravity
    vector("gravity.p_KB_K_m", g.p_KB_K_m)
    need = 2 * max(9, g.max_order + 2)  # P0..P8 reported, and no aliasing of the orders' harmonics
    if g.spin_angles < need:
        raise ConfigError(f"gravity.spin_angles: must be >= {need} (2 x the highest harmonic), got {g.spin_angles}")
    c = g.capsule
    positive("gravity.capsule.radius_m", c.radius_m)
    positive("gravity.capsule.height_m", c.height_m)
    positive("gravity.capsule.mass_kg", c.mass_kg)
    if max(c.radius_m, c.height_m) > MAX_CAPSULE_SIZE_M or not 1e-2 <= c.height_m / c.radius_m <= 1e2:
        raise ConfigError(f"gravity.capsule.radius_m, gravity.capsule.height_m: R = {c.radius_m:g} m, H = "
                          f"{c.height_m:g} m; a capsule is at most {MAX_CAPSULE_SIZE_M:g} m across with 0.01 <= H/R "
                          f"<= 100 (its lumps are spread by the aspect ratio)")
    m_max = MAX_DENSITY_KG_M3 * math.pi * c.radius_m ** 2 * c.height_m
    if c.mass_kg > m_max:
        raise ConfigError(f"gravity.capsule.mass_kg: {c.mass_kg:g} kg is more than a solid cylinder of the densest "
                          f"material of the capsule's size holds ({m_max:.3g} kg)")
    if c.discretization not in ("gauss-legendre", "equal-cells"):
        raise ConfigError(f"gravity.capsule.discretization: must be gauss-legendre or equal-cells, "
                          f"got {c.discretization!r}")
    for i, pm in enumerate(c.extra_point_masses):
        positive(f"gravity.capsule.extra_point_masses[{i}].mass_kg", pm.mass_kg)
        vector(f"gravity.capsule.extra_point_masses[{i}].p_KM_K_m", pm.p_KM_K_m)
    validate_capsule_detail(c)
    validate_map(g)
    validate_proof_mass("gravity.proof_mass", g.proof_mass)
    off = math.hypot(*g.proof_mass.p_BoBcm_B_m)
    if off >= c.radius_m:
        raise ConfigError(f"gravity.proof_mass.p_BoBcm_B_m: the body is moved {off:g} m from its origin, farther "
                          f"than the capsule's radius ({c.radius_m:g} m)")
    positive("gravity.allocation_g", g.allocation_g)
    if g.allocation_g >= 1:
        raise ConfigError(f"gravity.allocation_g: an error allocation is a small fraction of g (< 1), got {g.allocation_g}")
    nonnegative("gravity.imperfection_rel", g.imperfection_rel)
    if g.imperfection_rel >= 0.25:
        raise ConfigError(f"gravity.imperfection_rel: must be a small relative error (< 0.25), got {g.imperfection_rel}")

    d = cfg.detector
    for name in ("A", "B", "C"):
        validate_rigid_body(f"detector.{name}", getattr(d, name))
        check_body_density(f"detector.{name}", getattr(d, name))
        check_body_extent(f"detector.{name}", getattr(d, name), math.hypot(c.radius_m, 0.5 * c.height_m),
                          "the capsule")
    case_axes = check_case_body(d.C, c.radius_m, c.height_m)
    case = "the case C's equivalent uniform ellipsoid"
    check_cm_inside_ellipsoid("detector.C.p_BoBcm_B_m", d.C.p_BoBcm_B_m, case_axes, case)
    for name, pm in pair_proof_masses(d).items():
        validate_proof_mass(f"detector.{name}.shape", pm)
        p = getattr(d, name).p_BoBcm_B_m
        if sweep_case:
            check_cm_inside_ellipsoid(f"detector.{name}.p_BoBcm_B_m", p, case_axes, case)
            continue
        r = _shape_call(f"detector.{name}.shape", bounding_radius, pm, f"detector.{name}.shape")
        if math.hypot(*p) >= r:
            raise ConfigError(f"detector.{name}.p_BoBcm_B_m: the CM offset {list(p)} m ({math.hypot(*p):.4g} m) lies "
                              f"outside the body (detector.{name}.shape's bounding radius is {r:.4g} m)")
    for name in ("A", "B"):
        s = getattr(d, f"suspension_{name}")
        for i, p in enumerate(s.attachment_points_m):
            vector(f"detector.suspension_{name}.attachment_points_m[{i}]", p)
            check_cm_inside_ellipsoid(f"detector.suspension_{name}.attachment_points_m[{i}]", p, case_axes,
                                      "the case C's equivalent uniform ellipsoid (the springs attach to the case)")
        validate_suspension(f"detector.suspension_{name}", s)

    positive("release.spin_rate_hz", cfg.release.spin_rate_hz)
    vector("release.rate_error_rad_s", cfg.release.rate_error_rad_s)
    if not abs(cfg.release.spin_phase_deg) <= 360.0:
        raise ConfigError(f"release.spin_phase_deg: an angle within [-360, 360] deg, got {cfg.release.spin_phase_deg}")

    s = cfg.sensor
    positive("sensor.gap_m", s.gap_m)
    positive("sensor.lever_arm_m", s.lever_arm_m)
    positive("sensor.electrode_area_m2", s.electrode_area_m2)
    nonnegative("sensor.white_noise_m_per_rthz", s.white_noise_m_per_rthz)
    nonnegative("sensor.flicker_corner_hz", s.flicker_corner_hz)
    if s.noise_seed < 0:
        raise ConfigError(f"sensor.noise_seed: must be an integer >= 0 (a seed of NumPy's generator), got {s.noise_seed}")

    _validate_simulation(cfg)
    validate_motion(cfg)
    lumps = _validate_placement(cfg)
    check_path(cfg, lumps)
    validate_compensation(cfg, lumps)
    _validate_package(cfg)

    m = cfg.modes
    positive("modes.record_length_s", m.record_length_s)
    if m.combination_order < 1:
        raise ConfigError(f"modes.combination_order: must be >= 1, got {m.combination_order}")
    if m.combination_order > 64 or combination_line_count(NUM_ELASTIC_MODES + 1, m.combination_order) > \
            MAX_COMBINATION_LINES:
        raise ConfigError(f"modes.combination_order: {m.combination_order} gives more than {MAX_COMBINATION_LINES} "
                          f"combination lines of f_s, λ and the {NUM_ELASTIC_MODES} elastic modes; lower it")
    positive("modes.flag_within_bins", m.flag_within_bins)
    if m.rational_max_denominator < 1:
        raise ConfigError(f"modes.rational_max_denominator: must be >= 1, got {m.rational_max_denominator}")
    positive("modes.rational_rtol", m.rational_rtol)
    positive("budget.eta_goal", cfg.budget.eta_goal)
    positive("budget.end_of_scale_m", cfg.budget.end_of_scale_m)
    if cfg.budget.leakage_window not in SPECTRAL_WINDOWS:
        raise ConfigError(f"budget.leakage_window: unknown window {cfg.budget.leakage_window!r}")
    positive("budget.tilt_allocation_eta", cfg.budget.tilt_allocation_eta)
    nonnegative("estimator.cm_separation_knowledge_m", cfg.estimator.cm_separation_knowledge_m)
    if cfg.estimator.cm_separation_knowledge_m > 1e-3:
        raise ConfigError("estimator.cm_separation_knowledge_m: a knowledge of the CM separation worse than a "
                          f"millimetre is no knowledge, got {cfg.estimator.cm_separation_knowledge_m:g} m")
    if not 0.0 <= cfg.estimator.template_model_error_rel <= 1.0:
        raise ConfigError("estimator.template_model_error_rel: must be a relative error in [0, 1], got "
                          f"{cfg.estimator.template_model_error_rel!r}")
    n = cfg.budget.release_draws
    if isinstance(n, bool) or not isinstance(n, int) or not 20 <= n <= MAX_RELEASE_DRAWS:
        raise ConfigError(f"budget.release_draws: must be an integer in [20, {MAX_RELEASE_DRAWS}] (the 95 % quantile "
                          f"over the releases needs draws; each costs a few microseconds), got {n!r}")
    _validate_sweep(cfg)
    validate_tolerances(cfg)
    validate_plausibility(cfg, case_axes, sweep_case)
    f_modes = rest_elastic_frequencies(d)
    validate_noise(cfg, f_modes)
    validate_common_mode(cfg)
    if not sweep_case:
        r = max(bounding_radius(pm, f"detector.{n}.shape") for n, pm in pair_proof_masses(d).items())
        validate_campaign(cfg, lumps, r, case_axes, 2 * math.pi * MAX_SPIN_FRACTION * float(np.min(f_modes)))


def _validate_sizes(cfg: Config) -> None:
    """The sizes, steps and limits the resource estimate reads (checked first, so that it can run)."""
    g = cfg.gravity
    if g.max_order < 0:
        raise ConfigError(f"gravity.max_order: must be >= 0, got {g.max_order}")
    if g.capsule.n_nodes < 16:
        raise ConfigError(f"gravity.capsule.n_nodes: must be >= 16, got {g.capsule.n_nodes}")
    if g.capsule.n_nodes > MAX_CAPSULE_NODES:
        raise ConfigError(f"gravity.capsule.n_nodes: at most {MAX_CAPSULE_NODES:.0e} lumps (the field converges to "
                          f"1e-15 by 3e3), got {g.capsule.n_nodes}")
    sim = cfg.simulation
    positive("simulation.duration_s", sim.duration_s)
    positive("simulation.sample_rate_hz", sim.sample_rate_hz)
    positive("simulation.simulator.max_step_size", sim.simulator.max_step_size)
    if sim.gravity_order < 0:
        raise ConfigError(f"simulation.gravity_order: must be >= 0, got {sim.gravity_order}")
    if sim.gravity_extra_orders < 0:
        raise ConfigError(f"simulation.gravity_extra_orders: must be >= 0, got {sim.gravity_extra_orders}")
    sw = cfg.sweep
    for name in ("rate_error_deg_s", "rate_error_direction_deg", "cm_offset_m", "cm_offset_directions",
                 "inertia_scale_Cx"):
        n = len(getattr(sw, name))
        if n > MAX_GRID_VALUES:     # before the grids' checks, the resource estimate and any case is built
            raise ConfigError(f"sweep.{name}: {n} values; a sweep grid holds at most {MAX_GRID_VALUES} (each value "
                              f"is a full fall, times the other grid)")
    if len(cfg.design.record_lengths_s) > MAX_GRID_VALUES:
        raise ConfigError(f"design.record_lengths_s: {len(cfg.design.record_lengths_s)} values; at most "
                          f"{MAX_GRID_VALUES}")
    nonnegative("sweep.duration_s", sw.duration_s)
    if sw.mc_cases < 0:
        raise ConfigError(f"sweep.mc_cases: must be >= 0, got {sw.mc_cases}")
    if sw.integrator:
        positive("sweep.step_s", sw.step_s)
    nonnegative("limits.max_memory_gb", cfg.limits.max_memory_gb)
    positive("limits.max_cpu_hours", cfg.limits.max_cpu_hours)


def _validate_sweep(cfg: Config) -> None:
    sw = cfg.sweep
    if sw.seed < 0:
        raise ConfigError(f"sweep.seed: must be an integer >= 0, got {sw.seed}")
    for name in ("rate_error_deg_s", "cm_offset_m"):
        for v in getattr(sw, name):
            if not (math.isfinite(v) and v >= 0):
                raise ConfigError(f"sweep.{name}: every value must be finite and >= 0, got {getattr(sw, name)}")
    for v in sw.rate_error_direction_deg:
        if not math.isfinite(v):
            raise ConfigError(f"sweep.rate_error_direction_deg: every value must be finite, got {sw.rate_error_direction_deg}")
    if sw.cm_offset_body not in ("A", "B"):
        raise ConfigError(f"sweep.cm_offset_body: must be A or B, got {sw.cm_offset_body!r}")
    if not sw.cm_offset_directions:
        raise ConfigError("sweep.cm_offset_directions: must hold at least one direction")
    for i, u in enumerate(sw.cm_offset_directions):
        vector(f"sweep.cm_offset_directions[{i}]", u)
        if math.hypot(*u) == 0:
            raise ConfigError(f"sweep.cm_offset_directions[{i}]: must not be the zero vector")
    for v in sw.inertia_scale_Cx:
        positive("sweep.inertia_scale_Cx", v)
    nonnegative("sweep.mc_rate_error_sigma_deg_s", sw.mc_rate_error_sigma_deg_s)
    nonnegative("sweep.mc_cm_offset_sigma_m", sw.mc_cm_offset_sigma_m)
    if not (0 <= sw.mc_inertia_scale_halfwidth < 1):
        raise ConfigError(f"sweep.mc_inertia_scale_halfwidth: must be in [0, 1), got {sw.mc_inertia_scale_halfwidth}")
    positive("sweep.rigid_band_hz", sw.rigid_band_hz)
    if sw.integrator and sw.integrator not in INTEGRATION_SCHEMES:
        raise ConfigError(f"sweep.integrator: must be one of {', '.join(INTEGRATION_SCHEMES)} (or \"\" for "
                          f"simulation.simulator), got {sw.integrator!r}")
    validate_design(cfg.design)


def _validate_simulation(cfg: Config) -> None:
    sim = cfg.simulation
    sc = sim.simulator
    if sc.integration_scheme not in INTEGRATION_SCHEMES:
        raise ConfigError(f"simulation.simulator.integration_scheme: must be one of {', '.join(INTEGRATION_SCHEMES)}, "
                          f"got {sc.integration_scheme!r}")
    positive("simulation.simulator.accuracy", sc.accuracy)
    if sc.use_error_control and sc.integration_scheme in FIXED_STEP_ONLY_SCHEMES:
        raise ConfigError(f"simulation.simulator.use_error_control: {sc.integration_scheme} has no error estimate; "
                          f"set it to false (fixed steps)")
    if sc.start_time != 0.0:
        raise ConfigError(f"simulation.simulator.start_time: the fall starts at release, t = 0; got {sc.start_time}")
    nonnegative("simulation.simulator.target_realtime_rate", sc.target_realtime_rate)
    if sim.release_springs not in RELEASE_SPRINGS:
        raise ConfigError(f"simulation.release_springs: must be {' or '.join(RELEASE_SPRINGS)}, "
                          f"got {sim.release_springs!r}")
    vector("simulation.capsule_accel_W_m_s2", sim.capsule_accel_W_m_s2)
    positive("simulation.gravity_lattice_m", sim.gravity_lattice_m)
    nonnegative("simulation.altitude_m", sim.altitude_m)
    nonnegative("sensor.accel_omega0_rad_s", cfg.sensor.accel_omega0_rad_s)


def _validate_package(cfg: Config) -> None:
    """A package spinning about its intermediate principal axis is a valid configuration (the linear analysis
    gives its divergence rate and its modes, with a warning: :func:`intermediate_axis_message`); the analyses that
    need a precession line (simulate, budget) refuse it themselves."""
    package_mass_properties(cfg.detector)


def intermediate_axis_message(cfg: Config):
    """None for a minor- or major-axis spinner; else the one-line warning (naming ``detector.C.inertia_kg_m2``)
    that the spin about the intermediate principal axis is unstable and has no precession line."""
    pkg = package_mass_properties(cfg.detector)
    if pkg.spinner != "intermediate-axis":
        return None
    return (f"detector.C.inertia_kg_m2: the package spins about its intermediate principal axis "
            f"(I_x = {pkg.I_spin:.4g} kg m^2 between the transverse moments {pkg.I_transverse[0]:.4g} and "
            f"{pkg.I_transverse[1]:.4g}): unstable, no precession")
