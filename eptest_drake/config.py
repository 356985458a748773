"""Configuration: load a (partial) YAML file over the embedded default, dump it, and validate it.

A YAML file given with ``--config`` only needs the keys it changes; everything else keeps its default
(:mod:`eptest_drake.schema`).  Loading uses Drake's :func:`pydrake.common.yaml.yaml_load_typed` after a walk that
names unknown keys and wrong types by their dotted path.  :func:`validate` is the one validation home: it runs
at load time and checks every field and every cross-field condition a command would otherwise reject later
(the proof masses' placement in the capsule and the convergence of the multipole series there, integrator
names, the gravity lattice, the sweep grids against the detector), raising :class:`ConfigError` with a
one-line message that names the offending field (e.g. ``"gravity.proof_mass.mass_kg: must be > 0, got -1"``).
"""

import dataclasses
import math
import typing
from importlib import resources
from pathlib import Path
from typing import List

import yaml

from .capsule import capsule_lumps, check_inside
from .checks import *  # noqa: F401,F403  (the section checks are part of this module's API)
from .checks import (
    combination_line_count,
    nonnegative,
    positive,
    validate_design,
    validate_proof_mass,
    validate_rigid_body,
    validate_suspension,
    vector,
)
from .checks_capsule import check_path, validate_capsule_detail, validate_compensation, validate_map, validate_motion
from .multipole import check_convergence
from .package import package_mass_properties
from .schema import *  # noqa: F401,F403  (the schema is part of this module's API)
from .schema import (
    FIXED_STEP_ONLY_SCHEMES,
    INTEGRATION_SCHEMES,
    RELEASE_SPRINGS,
    SPECTRAL_WINDOWS,
    Config,
    ConfigError,
    default_config,
)
from .shapes import body_from_config, bounding_radius

__all__ = ["load_config", "dump_config", "validate", "validate_sweep_grid", "replace", "MAX_CAPSULE_NODES",
           "shipped_configs", "config_text"]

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
    p = Path(str(name_or_path))
    shipped = shipped_configs()
    if not p.exists() and str(name_or_path) in shipped:
        return shipped[str(name_or_path)]
    if not p.exists():
        raise ConfigError(f"--config: no such file, and no shipped configuration named {str(name_or_path)!r} "
                          f"(shipped: {', '.join(shipped)})")
    if p.is_dir():
        raise ConfigError(f"--config: {p} is a directory, not a YAML file")
    try:
        data = p.read_bytes()
    except OSError as e:
        raise ConfigError(f"--config: {p}: {e.strerror}") from None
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
    # SimulatorConfig schema type (eptest_drake.schema).
    from pydrake.common.yaml import yaml_load_typed

    if path is not None:
        try:
            with open(path, encoding="utf-8") as f:
                text = f.read()
        except OSError as e:
            raise ConfigError(f"config file {path}: {e.strerror}") from None
    cfg = default_config()
    if text is not None and text.strip():
        _check_keys(text)
        try:
            cfg = yaml_load_typed(schema=Config, data=text, defaults=cfg)
        except (RuntimeError, ValueError, TypeError) as e:
            msg = " ".join(str(e).split())
            raise ConfigError(f"config: {msg}") from None
    validate(cfg)
    return cfg


class _UniqueKeyLoader(yaml.SafeLoader):
    """PyYAML's safe loader, refusing a key given twice in one mapping (YAML leaves it undefined; PyYAML and
    Drake would silently keep the last)."""

    def construct_mapping(self, node, deep=False):
        seen = set()
        for key_node, _ in node.value:
            key = self.construct_object(key_node, deep=deep)
            if key in seen:
                raise yaml.constructor.ConstructorError(None, None, f"duplicate key {key!r}", key_node.start_mark)
            seen.add(key)
        return super().construct_mapping(node, deep=deep)


def _check_keys(text: str) -> None:
    """Walk the YAML mapping against the schema and name the first unknown key by its dotted path."""
    try:
        data = yaml.load(text, Loader=_UniqueKeyLoader)
    except yaml.YAMLError as e:
        raise ConfigError(f"config: not valid YAML ({' '.join(str(e).split())})") from None
    if data is None:
        return
    if not isinstance(data, dict):
        raise ConfigError("config: the top level must be a mapping of section names")

    def walk(schema, node, path):
        if not isinstance(node, dict):
            raise ConfigError(f"{path}: must be a mapping of fields")
        hints = typing.get_type_hints(schema)
        for key, value in node.items():
            where = f"{path}.{key}" if path else str(key)
            if key not in hints:
                known = ", ".join(hints)
                raise ConfigError(f"{where}: unknown key (known here: {known})")
            sub = hints[key]
            _check_scalar(where, sub, value)
            if dataclasses.is_dataclass(sub):
                walk(sub, value, where)
            elif typing.get_origin(sub) in (list, List) and isinstance(value, list):
                (item,) = typing.get_args(sub)
                if dataclasses.is_dataclass(item):
                    for i, v in enumerate(value):
                        walk(item, v, f"{where}[{i}]")

    walk(Config, data, "")


def _is_number_text(v) -> bool:
    """YAML 1.1 reads ``1e-6`` (no dot) as a string; Drake's loader converts it, so it counts as a number."""
    if not isinstance(v, str):
        return False
    try:
        float(v)
    except ValueError:
        return False
    return True


def _check_scalar(where: str, hint, value) -> None:
    """A one-line error naming the field when a scalar (or a list of scalars) has the wrong type."""
    names = {float: "a number", int: "an integer", bool: "true or false", str: "a string"}
    if hint in names:
        ok = {float: lambda v: (isinstance(v, (int, float)) and not isinstance(v, bool)) or _is_number_text(v),
              int: lambda v: isinstance(v, int) and not isinstance(v, bool),
              bool: lambda v: isinstance(v, bool), str: lambda v: isinstance(v, str)}[hint]
        if not ok(value):
            raise ConfigError(f"{where}: must be {names[hint]}, got {value!r}")
    elif typing.get_origin(hint) is list:
        if not isinstance(value, list):
            raise ConfigError(f"{where}: must be a list, got {value!r}")
        (item,) = typing.get_args(hint)
        for i, v in enumerate(value):
            _check_scalar(f"{where}[{i}]", item, v)


def dump_config(cfg: Config) -> str:
    """The configuration as YAML text (what every command writes beside its outputs)."""
    # Deferred: only writing YAML needs Drake's dumper (see load_config).
    from pydrake.common.yaml import yaml_dump_typed

    return yaml_dump_typed(cfg)


def validate_sweep_grid(cfg: Config) -> None:
    """The sweep's inertia grid against the detector it scales (checked by the commands that sweep, so that a
    detector edit is not refused for a sweep default it never runs)."""
    Ic = cfg.detector.C.inertia_kg_m2
    for v in cfg.sweep.inertia_scale_Cx:
        if v * Ic[0] > (Ic[1] + Ic[2]) * (1 + 1e-12):
            raise ConfigError(f"sweep.inertia_scale_Cx: {v} makes C's I_x = {v * Ic[0]} exceed I_y + I_z = "
                              f"{Ic[1] + Ic[2]} (triangle inequality)")


def validate(cfg: Config) -> None:
    """Check the whole configuration; raise :class:`ConfigError` naming the first bad field."""
    g = cfg.gravity
    vector("gravity.p_KB_K_m", g.p_KB_K_m)
    if g.max_order < 0:
        raise ConfigError(f"gravity.max_order: must be >= 0, got {g.max_order}")
    need = 2 * max(9, g.max_order + 2)  # P0..P8 reported, and no aliasing of the orders' harmonics
    if g.spin_angles < need:
        raise ConfigError(f"gravity.spin_angles: must be >= {need} (2 x the highest harmonic), got {g.spin_angles}")
    c = g.capsule
    positive("gravity.capsule.radius_m", c.radius_m)
    positive("gravity.capsule.height_m", c.height_m)
    positive("gravity.capsule.mass_kg", c.mass_kg)
    if c.discretization not in ("gauss-legendre", "equal-cells"):
        raise ConfigError(f"gravity.capsule.discretization: must be gauss-legendre or equal-cells, "
                          f"got {c.discretization!r}")
    if c.n_nodes < 16:
        raise ConfigError(f"gravity.capsule.n_nodes: must be >= 16, got {c.n_nodes}")
    for i, pm in enumerate(c.extra_point_masses):
        positive(f"gravity.capsule.extra_point_masses[{i}].mass_kg", pm.mass_kg)
        vector(f"gravity.capsule.extra_point_masses[{i}].p_KM_K_m", pm.p_KM_K_m)
    validate_capsule_detail(c)
    validate_map(g)
    validate_proof_mass("gravity.proof_mass", g.proof_mass)
    positive("gravity.allocation_g", g.allocation_g)
    nonnegative("gravity.imperfection_rel", g.imperfection_rel)
    if g.imperfection_rel >= 0.25:
        raise ConfigError(f"gravity.imperfection_rel: must be a small relative error (< 0.25), got {g.imperfection_rel}")

    d = cfg.detector
    for name in ("A", "B", "C"):
        validate_rigid_body(f"detector.{name}", getattr(d, name))
    for name, pm in pair_proof_masses(d).items():
        validate_proof_mass(f"detector.{name}.shape", pm)
    validate_suspension("detector.suspension_A", d.suspension_A)
    validate_suspension("detector.suspension_B", d.suspension_B)

    positive("release.spin_rate_hz", cfg.release.spin_rate_hz)
    vector("release.rate_error_rad_s", cfg.release.rate_error_rad_s)

    s = cfg.sensor
    positive("sensor.gap_m", s.gap_m)
    positive("sensor.lever_arm_m", s.lever_arm_m)
    positive("sensor.electrode_area_m2", s.electrode_area_m2)
    nonnegative("sensor.white_noise_m_per_rthz", s.white_noise_m_per_rthz)
    nonnegative("sensor.flicker_corner_hz", s.flicker_corner_hz)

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

    sw = cfg.sweep
    nonnegative("sweep.duration_s", sw.duration_s)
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
    if sw.mc_cases < 0:
        raise ConfigError(f"sweep.mc_cases: must be >= 0, got {sw.mc_cases}")
    nonnegative("sweep.mc_rate_error_sigma_deg_s", sw.mc_rate_error_sigma_deg_s)
    nonnegative("sweep.mc_cm_offset_sigma_m", sw.mc_cm_offset_sigma_m)
    if not (0 <= sw.mc_inertia_scale_halfwidth < 1):
        raise ConfigError(f"sweep.mc_inertia_scale_halfwidth: must be in [0, 1), got {sw.mc_inertia_scale_halfwidth}")
    positive("sweep.rigid_band_hz", sw.rigid_band_hz)
    if sw.integrator:
        if sw.integrator not in INTEGRATION_SCHEMES:
            raise ConfigError(f"sweep.integrator: must be one of {', '.join(INTEGRATION_SCHEMES)} (or \"\" for "
                              f"simulation.simulator), got {sw.integrator!r}")
        positive("sweep.step_s", sw.step_s)
    validate_sweep_grid(cfg)
    validate_design(cfg.design)


def _validate_simulation(cfg: Config) -> None:
    sim = cfg.simulation
    positive("simulation.duration_s", sim.duration_s)
    positive("simulation.sample_rate_hz", sim.sample_rate_hz)
    sc = sim.simulator
    if sc.integration_scheme not in INTEGRATION_SCHEMES:
        raise ConfigError(f"simulation.simulator.integration_scheme: must be one of {', '.join(INTEGRATION_SCHEMES)}, "
                          f"got {sc.integration_scheme!r}")
    positive("simulation.simulator.max_step_size", sc.max_step_size)
    positive("simulation.simulator.accuracy", sc.accuracy)
    if sc.use_error_control and sc.integration_scheme in FIXED_STEP_ONLY_SCHEMES:
        raise ConfigError(f"simulation.simulator.use_error_control: {sc.integration_scheme} has no error estimate; "
                          f"set it to false (fixed steps)")
    if sc.start_time != 0.0:
        raise ConfigError(f"simulation.simulator.start_time: the fall starts at release, t = 0; got {sc.start_time}")
    nonnegative("simulation.simulator.target_realtime_rate", sc.target_realtime_rate)
    if sim.gravity_order < 0:
        raise ConfigError(f"simulation.gravity_order: must be >= 0, got {sim.gravity_order}")
    if sim.release_springs not in RELEASE_SPRINGS:
        raise ConfigError(f"simulation.release_springs: must be {' or '.join(RELEASE_SPRINGS)}, "
                          f"got {sim.release_springs!r}")
    vector("simulation.capsule_accel_W_m_s2", sim.capsule_accel_W_m_s2)
    if sim.gravity_extra_orders < 0:
        raise ConfigError(f"simulation.gravity_extra_orders: must be >= 0, got {sim.gravity_extra_orders}")
    positive("simulation.gravity_lattice_m", sim.gravity_lattice_m)
    nonnegative("simulation.altitude_m", sim.altitude_m)
    nonnegative("sensor.accel_omega0_rad_s", cfg.sensor.accel_omega0_rad_s)


def _validate_placement(cfg: Config) -> None:
    """Each proof mass the commands place at ``gravity.p_KB_K_m`` (the single body of the gravity figures and the
    A/B pair of the differential and of the Diagram) lies inside the capsule, clear of its point masses, with
    the multipole series convergent there (bounding radius below the distance to the nearest lump).  Returns
    the capsule's lumps (for the checks of the path and of the compensation candidates)."""
    g = cfg.gravity
    if g.capsule.n_nodes > MAX_CAPSULE_NODES:
        raise ConfigError(f"gravity.capsule.n_nodes: at most {MAX_CAPSULE_NODES:.0e} lumps (the field converges to "
                          f"1e-15 by 3e3), got {g.capsule.n_nodes}")
    bodies = {"gravity.proof_mass": g.proof_mass}
    bodies.update({f"detector.{n}.shape": pm for n, pm in pair_proof_masses(cfg.detector).items()})
    try:
        lumps = capsule_lumps(g.capsule)
        for name, pm in bodies.items():
            body_from_config(pm, 0, name=name)          # the shape can be built (its sizing solved)
            r = bounding_radius(pm, name)
            where = f"gravity.p_KB_K_m ({name})"
            check_inside(g.capsule, g.p_KB_K_m, r, field=where)
            check_convergence(lumps.p_KL_K, g.p_KB_K_m, r, field=where)
    except ConfigError:
        raise
    except ValueError as e:          # the shape and engine functions name the field in their messages
        raise ConfigError(" ".join(str(e).split())) from None
    _check_inertia_matches_shape(cfg)
    return lumps


def _check_inertia_matches_shape(cfg: Config) -> None:
    for n in ("A", "B"):
        body = getattr(cfg.detector, n)
        if not body.inertia_differs_from_shape:
            J = body_from_config(body.proof_mass(centred=True), 2, name=f"detector.{n}.shape")
            S = J.second_moments - J.mass * np.outer(J.com, J.com)
            I_shape = np.diag(np.trace(S) * np.eye(3) - S)
            if not np.allclose(body.inertia_kg_m2, I_shape, rtol=1e-9, atol=0.0):
                raise ConfigError(f"detector.{n}.inertia_kg_m2: {list(body.inertia_kg_m2)} is not the shape's central "
                                  f"inertia {np.round(I_shape, 12).tolist()}; set detector.{n}.inertia_differs_from_shape "
                                  f"to true to say they differ")


def _validate_package(cfg: Config) -> None:
    """The package must spin about its minor or major principal axis: about the intermediate one the spin is
    unstable and there is no precession to label (the linear analysis needs one)."""
    pkg = package_mass_properties(cfg.detector)
    if pkg.spinner == "intermediate-axis":
        raise ConfigError(f"detector.C.inertia_kg_m2: the package spins about its intermediate principal axis "
                          f"(I_x = {pkg.I_spin:.4g} kg m^2 between the transverse moments "
                          f"{pkg.I_transverse[0]:.4g} and {pkg.I_transverse[1]:.4g}): unstable, no precession")


def replace(obj, **changes):
    """``dataclasses.replace`` re-exported for callers that tweak one field of a section."""
    return dataclasses.replace(obj, **changes)
