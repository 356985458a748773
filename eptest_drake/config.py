"""Configuration schema (dataclasses), the embedded default, YAML loading and validation.

The embedded default is the paper's numerical case (see ``docs/assumptions.md`` for each value's source).
A YAML file given with ``--config`` only needs the keys it changes; everything else keeps its default.
Units are SI unless the field name says otherwise (``spin_rate_hz``, ``*_deg``, ``*_g``).

Loading uses :func:`pydrake.common.yaml.yaml_load_typed`, so unknown keys are rejected.  After loading,
:func:`validate` checks physical sense and raises :class:`ConfigError` with a one-line message that names
the offending field (e.g. ``"gravity.proof_mass.mass_kg: must be > 0, got -1"``).
"""

import dataclasses
import math
import typing
from dataclasses import dataclass, field
from typing import List

import numpy as np
import yaml

__all__ = [
    "ConfigError", "PointMassConfig", "CapsuleConfig", "ProofMassConfig", "GravityConfig",
    "RigidBodyConfig", "SuspensionConfig", "DetectorConfig", "ReleaseConfig", "SensorConfig",
    "SimulationConfig", "ModesConfig", "BudgetConfig", "Config",
    "default_config", "load_config", "dump_config", "validate",
]


#: The spectral windows :mod:`eptest_drake.analysis.spectra` implements (named here so the configuration can be
#: validated without importing the analysis package).
SPECTRAL_WINDOWS = ("rect", "hann", "hann2", "blackman", "blackmanharris", "nuttall", "nuttall_c1", "flattop")


class ConfigError(ValueError):
    """A configuration value that makes no physical sense; the message names the field."""


def _vec(*v):
    return field(default_factory=lambda: list(v))


# ---------------------------------------------------------------------------------------------- gravity
@dataclass
class PointMassConfig:
    """An extra lumped mass fixed to the capsule.  ``p_KM_K_m``: its position from Ko, expressed in K [m]."""
    mass_kg: float = 1.0
    p_KM_K_m: list[float] = _vec(0.0, 0.0, 0.0)


@dataclass
class CapsuleConfig:
    """The capsule as a thin closed cylindrical shell centred on Ko, symmetry axis Kz.

    The paper gives only 500 kg and a 2 m cryostat; the default shell (R = 0.75 m, H = 3.0 m, uniform areal
    density over wall and both caps) is this project's documented choice.  ``discretization`` is
    ``"gauss-legendre"`` (tensor-product Gauss-Legendre nodes, spectrally convergent) or ``"equal-cells"``
    (equal-area cells with the lump at each cell centre, converging like 1/N); ``n_nodes`` is the approximate
    total number of lumps.
    """
    radius_m: float = 0.75
    height_m: float = 3.0
    mass_kg: float = 500.0
    discretization: str = "gauss-legendre"
    n_nodes: int = 20000
    extra_point_masses: list[PointMassConfig] = field(default_factory=list)


@dataclass
class ProofMassConfig:
    """A proof mass: its shape, size, imperfections and where it sits.

    ``kind``: ``solid_cylinder`` | ``hollow_cylinder`` | ``dumbbell`` | ``box`` | ``sphere``; the body's
    symmetry axis is its x axis (the spin axis).  Sizes [m]:

    - cylinders: ``radius_m`` (outer), ``length_m`` (along x), ``inner_radius_m`` (hollow only);
    - dumbbell: two coaxial end cylinders (``radius_m``, ``length_m`` each) whose inner faces are
      ``rod_length_m`` apart, joined by a rod of ``rod_radius_m``;
    - box: ``box_size_m`` (full edge lengths along x, y, z); sphere: ``radius_m``.

    ``equalize_second_moments``: if true, the size is solved from ``mass_kg`` and ``density_kg_m3`` so the three
    second moments are equal (hollow cylinder: keeps ``inner_radius_m / radius_m``; dumbbell: keeps the
    rod-to-end ratios), see :func:`eptest_drake.shapes.size_equal_moments`.

    Imperfections (dimensionless, first-class inputs): ``delta_length_rel`` (ΔL/L), ``delta_radius_rel``
    (ΔR/R), ``density_gradient_rel`` (ΔM/M: density varies linearly across the body along
    ``density_gradient_axis``, from -ΔM/M/2 to +ΔM/M/2 of the mean), ``p_BoBcm_B_m`` (a rigid offset of the
    body from the frame origin Bo, i.e. a CM offset) [m].
    """
    kind: str = "solid_cylinder"
    mass_kg: float = 1.0
    density_kg_m3: float = 0.0          # 0: derived from mass and size
    radius_m: float = 0.0412
    length_m: float = 0.0412 * math.sqrt(3.0)
    inner_radius_m: float = 0.0
    rod_radius_m: float = 0.0
    rod_length_m: float = 0.0
    box_size_m: list[float] = _vec(0.05, 0.05, 0.05)
    equalize_second_moments: bool = False
    delta_length_rel: float = 0.0
    delta_radius_rel: float = 0.0
    density_gradient_rel: float = 0.0
    density_gradient_axis: str = "y"
    p_BoBcm_B_m: list[float] = _vec(0.0, 0.0, 0.0)


def _default_pair_A() -> ProofMassConfig:
    # Proof mass A: a 1 kg dumbbell (paper "Equations of motion": one proof mass is a dumbbell).
    return ProofMassConfig(kind="dumbbell", mass_kg=1.0, density_kg_m3=8000.0, radius_m=0.03,
                           length_m=0.02, rod_radius_m=0.01, rod_length_m=0.04,
                           equalize_second_moments=True)


def _default_pair_B() -> ProofMassConfig:
    # Proof mass B: a 1 kg hollow cylinder (paper "Equations of motion").
    return ProofMassConfig(kind="hollow_cylinder", mass_kg=1.0, density_kg_m3=2700.0, radius_m=0.05,
                           inner_radius_m=0.04, length_m=0.1, equalize_second_moments=True)


@dataclass
class GravityConfig:
    """Capsule-gravity analysis.

    ``p_KB_K_m``: the worst location (paper: 0.5 m below the capsule equator, 0.1 m off the axis) of the
    proof-mass origin Bo from Ko, in K [m]; the spin axis Bx is along Kx and ``spin_angles`` samples the spin
    angle φ over one turn.  ``max_order``: highest order of inertia integrals (0 monopole ... 4 hexadecapole).
    ``proof_mass`` is the single body of Figures 4/5; ``pair_A``/``pair_B`` the differential pair.
    ``allocation_g``: error allocated to each gravity term at the worst location [g], used for requirements.
    ``imperfection_rel``: the construction accuracy assumed by Figures 4/5 (paper: ΔL/L = ΔM/M = 1e-4).
    """
    p_KB_K_m: list[float] = _vec(0.0, 0.1, -0.5)
    max_order: int = 4
    spin_angles: int = 360
    capsule: CapsuleConfig = field(default_factory=CapsuleConfig)
    proof_mass: ProofMassConfig = field(default_factory=ProofMassConfig)
    pair_A: ProofMassConfig = field(default_factory=_default_pair_A)
    pair_B: ProofMassConfig = field(default_factory=_default_pair_B)
    allocation_g: float = 1e-16
    imperfection_rel: float = 1e-4


# ---------------------------------------------------------------------------------------------- detector
@dataclass
class RigidBodyConfig:
    """One rigid body of the detector.  ``inertia_kg_m2``: principal moments (Ix, Iy, Iz) about its CM in its
    own axes [kg m²]; ``p_BoBcm_B_m``: CM offset from the body origin (its geometric centre), in B [m]."""
    mass_kg: float = 1.0
    inertia_kg_m2: list[float] = _vec(0.17, 0.17, 0.17)
    p_BoBcm_B_m: list[float] = _vec(0.0, 0.0, 0.0)


@dataclass
class SuspensionConfig:
    """The two springs joining a proof mass P to the case C (paper "Elastic forces", Figure 8).

    ``attachment_points_m``: the two attachment points, from the proof-mass origin Po, in P (at rest P's axes
    are C's and Po is at Co, so these are also the case points in C) [m].  ``spring_stiffness_N_per_m``:
    per-spring translational stiffness along (x, y, z) of P.  ``torsion_stiffness_Nm_per_rad``: torsional
    stiffness of the proof mass's suspension about (x, y, z), shared equally by its two springs.

    Default geometry (this project's choice; the paper's Figure 8 gives none, see ``docs/detector.md``): the
    springs sit at x = ±0.05 m on a pivot line parallel to x, offset by d = 0.06 m along +z (perpendicular to
    the sensitive axis y) from the proof mass's centre, the same for A and B; it gives 2.9998 Hz (differential
    torsion) and 3.4857 Hz (common torsion) against the paper's 2.999 / 3.486 Hz.
    """
    attachment_points_m: list[list[float]] = field(
        default_factory=lambda: [[-0.05, 0.0, 0.06], [0.05, 0.0, 0.06]])
    spring_stiffness_N_per_m: list[float] = _vec(45000.0, 35000.0, 35000.0)
    torsion_stiffness_Nm_per_rad: list[float] = _vec(61.68, 1000.0, 1000.0)


@dataclass
class DetectorConfig:
    """The three-body detector (paper "Numerical cases"): proof masses A, B and case C."""
    A: RigidBodyConfig = field(default_factory=lambda: RigidBodyConfig(
        1.0, [0.17, 0.17, 0.17], [1e-6, 0.0, 1e-6]))
    B: RigidBodyConfig = field(default_factory=lambda: RigidBodyConfig(1.0, [0.17, 0.17, 0.17], [0.0, 0.0, 0.0]))
    C: RigidBodyConfig = field(default_factory=lambda: RigidBodyConfig(30.0, [0.95, 1.46, 1.46], [0.0, 0.0, 0.0]))
    suspension_A: SuspensionConfig = field(default_factory=SuspensionConfig)
    suspension_B: SuspensionConfig = field(default_factory=SuspensionConfig)


@dataclass
class ReleaseConfig:
    """Release state (paper "Numerical cases"): spin about Cx at ``spin_rate_hz`` (0.3 Hz = 1.885 rad/s) plus an
    angular-rate error ``rate_error_rad_s`` (in C at release, paper ω_y = 1e-2 rad/s); initial nutation 0."""
    spin_rate_hz: float = 0.3
    rate_error_rad_s: list[float] = _vec(0.0, 1e-2, 0.0)


@dataclass
class SensorConfig:
    """Capacitive pickups (DESIGN.md §4): gap ``gap_m`` at lever arm ``lever_arm_m`` from the pivot, electrode
    area ``electrode_area_m2``; readout noise: white [m/√Hz] and 1/f corner [Hz], seeded."""
    gap_m: float = 1e-4
    lever_arm_m: float = 0.04
    electrode_area_m2: float = 4e-4
    white_noise_m_per_rthz: float = 0.0
    flicker_corner_hz: float = 0.0
    noise_seed: int = 1
    # ``accel_omega0_rad_s``: ω0 of the accelerometer transfer function a = ω0² y used for the sensor's
    # differential-acceleration output [rad/s]; 0: derived from the suspension's static compliance
    # (eptest_drake.systems.capacitive_sensor.static_compliance).
    accel_omega0_rad_s: float = 0.0


@dataclass
class SimulationConfig:
    """Free-fall simulation: ``duration_s`` (paper: up to 28 s), ``eta`` (injected EP violation on A),
    integrator name and accuracy, output sample rate [Hz], gravity order in the Diagram."""
    duration_s: float = 28.0
    eta: float = 0.0
    integrator: str = "runge_kutta3"
    accuracy: float = 1e-10
    max_step_s: float = 0.002
    sample_rate_hz: float = 100.0
    gravity_order: int = 4
    include_capsule_gravity: bool = True
    include_earth_gradient: bool = True
    altitude_m: float = 40000.0
    # Added for the free-fall Diagram (docs/simulation.md):
    # ``fixed_step``: integrate with fixed steps of ``max_step_s`` (else error control at ``accuracy``);
    # ``release_springs``: "relaxed" (the paper: springs unstretched at release, transients undamped) or
    # "equilibrium" (proof masses released in their quasi-static spinning equilibrium, as after a damping phase);
    # ``capsule_accel_W_m_s2``: constant acceleration of the capsule relative to W (drag) [m/s²];
    # ``gravity_extra_orders``/``gravity_lattice_m``: extra Taylor orders held about each expansion centre and
    # the centre lattice step [m] of the capsule-gravity system.
    fixed_step: bool = True
    release_springs: str = "equilibrium"
    capsule_accel_W_m_s2: list[float] = _vec(0.0, 0.0, 0.0)
    gravity_extra_orders: int = 5
    gravity_lattice_m: float = 0.01


@dataclass
class ModesConfig:
    """Commensurability analysis: record length for the frequency resolution, combination order of lines,
    and how many resolution bins from f_s (or 2 f_s) count as commensurate.

    ``rational_max_denominator``/``rational_rtol``: a line's ratio to f_s is reported as an exact rational p/q
    when some q <= the maximum matches it to the relative tolerance.
    """
    record_length_s: float = 28.0
    combination_order: int = 2
    flag_within_bins: float = 2.0
    rational_max_denominator: int = 100
    rational_rtol: float = 1e-9


@dataclass
class BudgetConfig:
    """Error budget: the goal [η] (paper: 5e-15), the detector end-of-scale [m], and the window of the plain
    lock-in used for the line-leakage table (one of analysis.spectra.WINDOWS)."""
    eta_goal: float = 5e-15
    end_of_scale_m: float = 1e-6
    leakage_window: str = "hann"


@dataclass
class SweepConfig:
    """Release-tolerance sweeps (:mod:`eptest_drake.analysis.sweeps`); each case is a full free fall.

    ``seed``: the sweep seed; case i gets its own seed from (seed, i) (Monte Carlo draws, sensor noise).
    ``duration_s``: fall simulated per case (0: ``simulation.duration_s``).  Grids: ``rate_error_deg_s``
    (magnitude of the release angular-rate error perpendicular to the spin axis [deg/s]) ×
    ``rate_error_direction_deg`` (its direction in the Cy–Cz plane, from Cy towards Cz [deg]);
    ``cm_offset_m`` × ``cm_offset_directions`` (magnitude [m] and direction, in the body's own frame, of the
    CM offset of proof mass ``cm_offset_body``; the other body keeps its configured offset); ``inertia_scale_Cx`` (factor on the case's I_x, i.e. on the
    package's inertia ratio).  Monte Carlo: ``mc_cases`` draws with per-axis Gaussian rate errors
    (σ = ``mc_rate_error_sigma_deg_s``), per-component Gaussian CM offsets of A and B
    (σ = ``mc_cm_offset_sigma_m``) and a uniform factor on C's I_x in 1 ± ``mc_inertia_scale_halfwidth``.
    ``rigid_band_hz``: low-pass corner separating the rigid-body (precession) band from the elastic modes.
    ``store_dir``: where finished cases are kept for resuming ("" : ``<out>/sweep_store``).
    Each case's simulation settings: ``integrator`` with fixed steps of ``step_s`` (a converged choice for the
    42 Hz release transient, see docs/sweeps.md; "" keeps ``simulation.integrator``/``max_step_s``/
    ``fixed_step``); ``include_capsule_gravity``/``include_earth_gradient`` replace the ``simulation`` flags
    (off by default: they change y_A − y_B by ~1e-5 of its peak and cost 3-6x the run time).
    """
    seed: int = 20240501
    duration_s: float = 0.0
    rate_error_deg_s: list[float] = _vec(0.0, 0.03, 0.1, 0.3, 1.0, 3.0, 10.0)
    rate_error_direction_deg: list[float] = _vec(0.0, 45.0, 90.0)
    cm_offset_m: list[float] = _vec(1e-6, 1e-5, 1e-4, 1e-3, 3e-3, 1e-2, 3e-2, 1e-1)
    cm_offset_body: str = "A"
    cm_offset_directions: list[list[float]] = field(
        default_factory=lambda: [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]])
    inertia_scale_Cx: list[float] = _vec(0.5, 0.59, 0.7, 0.85, 1.0, 1.2, 1.5, 2.0)
    mc_cases: int = 12
    mc_rate_error_sigma_deg_s: float = 0.1
    mc_cm_offset_sigma_m: float = 1e-5
    mc_inertia_scale_halfwidth: float = 0.1
    rigid_band_hz: float = 1.0
    store_dir: str = ""
    integrator: str = "runge_kutta5"
    step_s: float = 0.001
    include_capsule_gravity: bool = False
    include_earth_gradient: bool = False


@dataclass
class Config:
    """The whole configuration; every command reads the section it needs."""
    gravity: GravityConfig = field(default_factory=GravityConfig)
    detector: DetectorConfig = field(default_factory=DetectorConfig)
    release: ReleaseConfig = field(default_factory=ReleaseConfig)
    sensor: SensorConfig = field(default_factory=SensorConfig)
    simulation: SimulationConfig = field(default_factory=SimulationConfig)
    modes: ModesConfig = field(default_factory=ModesConfig)
    budget: BudgetConfig = field(default_factory=BudgetConfig)
    sweep: SweepConfig = field(default_factory=SweepConfig)


def default_config() -> Config:
    """The embedded default configuration (the paper's values and this project's documented choices)."""
    return Config()


def load_config(path=None, text: str | None = None) -> Config:
    """Load a (partial) YAML configuration over the embedded default and validate it.

    Either ``path`` (a file) or ``text`` (YAML source) may be given; neither gives the default.
    Raises :class:`ConfigError` with a one-line message for unknown keys, wrong types and bad values.
    """
    # Deferred: the core imports no Drake at module level (numpy/scipy only); only reading YAML needs it.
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


def _check_keys(text: str) -> None:
    """Walk the YAML mapping against the schema and name the first unknown key by its dotted path."""
    try:
        data = yaml.safe_load(text)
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
    # Deferred: the core imports no Drake at module level (numpy/scipy only); only writing YAML needs it.
    from pydrake.common.yaml import yaml_dump_typed

    return yaml_dump_typed(cfg)


# ---------------------------------------------------------------------------------------------- validation
def _positive(name, value):
    if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0):
        raise ConfigError(f"{name}: must be > 0, got {value}")


def _nonnegative(name, value):
    if not (math.isfinite(value) and value >= 0):
        raise ConfigError(f"{name}: must be >= 0, got {value}")


def _vector(name, value, n=3):
    if len(value) != n or not all(math.isfinite(v) for v in value):
        raise ConfigError(f"{name}: must be {n} finite numbers, got {value}")


def validate_proof_mass(name: str, pm: ProofMassConfig) -> None:
    """Check one proof mass's fields (shape kind, positive sizes, imperfections)."""
    kinds = ("solid_cylinder", "hollow_cylinder", "dumbbell", "box", "sphere")
    if pm.kind not in kinds:
        raise ConfigError(f"{name}.kind: must be one of {', '.join(kinds)}, got {pm.kind!r}")
    _positive(f"{name}.mass_kg", pm.mass_kg)
    _nonnegative(f"{name}.density_kg_m3", pm.density_kg_m3)
    if pm.kind == "box":
        _vector(f"{name}.box_size_m", pm.box_size_m)
        for v in pm.box_size_m:
            _positive(f"{name}.box_size_m", v)
    else:
        _positive(f"{name}.radius_m", pm.radius_m)
    if pm.kind in ("solid_cylinder", "hollow_cylinder", "dumbbell"):
        _positive(f"{name}.length_m", pm.length_m)
    if pm.kind == "hollow_cylinder":
        _positive(f"{name}.inner_radius_m", pm.inner_radius_m)
        if pm.inner_radius_m >= pm.radius_m:
            raise ConfigError(f"{name}.inner_radius_m: must be < radius_m ({pm.radius_m}), got {pm.inner_radius_m}")
    if pm.kind == "dumbbell":
        _positive(f"{name}.rod_radius_m", pm.rod_radius_m)
        _nonnegative(f"{name}.rod_length_m", pm.rod_length_m)
        if pm.rod_radius_m > pm.radius_m:
            raise ConfigError(f"{name}.rod_radius_m: must be <= radius_m ({pm.radius_m}), got {pm.rod_radius_m}")
    if pm.equalize_second_moments and pm.density_kg_m3 <= 0:
        raise ConfigError(f"{name}.density_kg_m3: must be > 0 when equalize_second_moments is true")
    for attr in ("delta_length_rel", "delta_radius_rel"):
        if not (-0.5 < getattr(pm, attr) < 0.5):
            raise ConfigError(f"{name}.{attr}: must be a small relative error in (-0.5, 0.5), got {getattr(pm, attr)}")
    if not (-2.0 < pm.density_gradient_rel < 2.0):
        raise ConfigError(f"{name}.density_gradient_rel: must be in (-2, 2) so density stays positive, "
                          f"got {pm.density_gradient_rel}")
    if pm.density_gradient_axis not in ("x", "y", "z"):
        raise ConfigError(f"{name}.density_gradient_axis: must be x, y or z, got {pm.density_gradient_axis!r}")
    _vector(f"{name}.p_BoBcm_B_m", pm.p_BoBcm_B_m)


def validate_rigid_body(name: str, b: RigidBodyConfig) -> None:
    """Positive mass; principal moments positive and obeying the triangle inequality; finite CM offset."""
    _positive(f"{name}.mass_kg", b.mass_kg)
    _vector(f"{name}.inertia_kg_m2", b.inertia_kg_m2)
    I = b.inertia_kg_m2
    for v in I:
        _positive(f"{name}.inertia_kg_m2", v)
    for i in range(3):
        j, k = (i + 1) % 3, (i + 2) % 3
        if I[i] > I[j] + I[k] * (1 + 1e-12):
            raise ConfigError(f"{name}.inertia_kg_m2: violates the triangle inequality "
                              f"(I[{i}]={I[i]} > I[{j}]+I[{k}]={I[j] + I[k]})")
    _vector(f"{name}.p_BoBcm_B_m", b.p_BoBcm_B_m)


def suspension_stiffness(s: SuspensionConfig):
    """6×6 stiffness of a proof mass's suspension for a small motion (dp, dθ) of P about Po relative to C, in C
    [N/m, N/rad; N m/m, N m/rad]: each spring's (kx, ky, kz) at its attachment point r (the point moves by
    dp + dθ × r) plus the torsional stiffness (the plant's bushings at small motion)."""
    K6 = np.zeros((6, 6))
    kdiag = np.diag(np.asarray(s.spring_stiffness_N_per_m, float))
    for p in s.attachment_points_m:
        r = np.asarray(p, float)
        Bm = np.hstack([np.eye(3), -np.array([[0, -r[2], r[1]], [r[2], 0, -r[0]], [-r[1], r[0], 0]])])
        K6 += Bm.T @ kdiag @ Bm
    K6[3:, 3:] += np.diag(np.asarray(s.torsion_stiffness_Nm_per_rad, float))
    return K6


def validate_suspension(name: str, s: SuspensionConfig) -> None:
    """Two distinct finite attachment points, non-negative stiffnesses, not all zero on any one proof mass."""
    if len(s.attachment_points_m) != 2:
        raise ConfigError(f"{name}.attachment_points_m: must hold 2 points, got {len(s.attachment_points_m)}")
    for i, p in enumerate(s.attachment_points_m):
        _vector(f"{name}.attachment_points_m[{i}]", p)
    d = math.dist(s.attachment_points_m[0], s.attachment_points_m[1])
    if d < 1e-9:
        raise ConfigError(f"{name}.attachment_points_m: the two attachment points coincide")
    _vector(f"{name}.spring_stiffness_N_per_m", s.spring_stiffness_N_per_m)
    _vector(f"{name}.torsion_stiffness_Nm_per_rad", s.torsion_stiffness_Nm_per_rad)
    for k in s.spring_stiffness_N_per_m:
        if not k >= 0:
            raise ConfigError(f"{name}.spring_stiffness_N_per_m: must be >= 0, got {s.spring_stiffness_N_per_m}")
    for k in s.torsion_stiffness_Nm_per_rad:
        if not k >= 0:
            raise ConfigError(f"{name}.torsion_stiffness_Nm_per_rad: must be >= 0, "
                              f"got {s.torsion_stiffness_Nm_per_rad}")
    if not any(k > 0 for k in s.spring_stiffness_N_per_m):
        raise ConfigError(f"{name}.spring_stiffness_N_per_m: zero on every axis leaves the proof mass free")
    # a zero eigenvalue of the small-motion stiffness is a motion no spring resists (e.g. zero torsion
    # stiffness about the line through the attachment points)
    w, V = np.linalg.eigh(suspension_stiffness(s))
    if w[0] <= 1e-12 * max(w[-1], 1e-300):
        free = V[:, 0]
        if np.linalg.norm(free[3:]) >= np.linalg.norm(free[:3]):
            raise ConfigError(f"{name}.torsion_stiffness_Nm_per_rad: zero stiffness leaves the proof mass free to "
                              f"rotate about {np.round(free[3:] / np.linalg.norm(free[3:]), 3).tolist()}")
        raise ConfigError(f"{name}.spring_stiffness_N_per_m: zero stiffness leaves the proof mass free to translate "
                          f"along {np.round(free[:3] / np.linalg.norm(free[:3]), 3).tolist()}")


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
    _vector("gravity.p_KB_K_m", g.p_KB_K_m)
    if g.max_order < 0:
        raise ConfigError(f"gravity.max_order: must be >= 0, got {g.max_order}")
    need = 2 * max(9, g.max_order + 2)  # P0..P8 reported, and no aliasing of the orders' harmonics
    if g.spin_angles < need:
        raise ConfigError(f"gravity.spin_angles: must be >= {need} (2 x the highest harmonic), got {g.spin_angles}")
    c = g.capsule
    _positive("gravity.capsule.radius_m", c.radius_m)
    _positive("gravity.capsule.height_m", c.height_m)
    _positive("gravity.capsule.mass_kg", c.mass_kg)
    if c.discretization not in ("gauss-legendre", "equal-cells"):
        raise ConfigError(f"gravity.capsule.discretization: must be gauss-legendre or equal-cells, "
                          f"got {c.discretization!r}")
    if c.n_nodes < 16:
        raise ConfigError(f"gravity.capsule.n_nodes: must be >= 16, got {c.n_nodes}")
    for i, pm in enumerate(c.extra_point_masses):
        _positive(f"gravity.capsule.extra_point_masses[{i}].mass_kg", pm.mass_kg)
        _vector(f"gravity.capsule.extra_point_masses[{i}].p_KM_K_m", pm.p_KM_K_m)
    for name in ("proof_mass", "pair_A", "pair_B"):
        validate_proof_mass(f"gravity.{name}", getattr(g, name))
    _positive("gravity.allocation_g", g.allocation_g)
    _nonnegative("gravity.imperfection_rel", g.imperfection_rel)
    if g.imperfection_rel >= 0.25:
        raise ConfigError(f"gravity.imperfection_rel: must be a small relative error (< 0.25), got {g.imperfection_rel}")

    d = cfg.detector
    for name in ("A", "B", "C"):
        validate_rigid_body(f"detector.{name}", getattr(d, name))
    validate_suspension("detector.suspension_A", d.suspension_A)
    validate_suspension("detector.suspension_B", d.suspension_B)

    _positive("release.spin_rate_hz", cfg.release.spin_rate_hz)
    _vector("release.rate_error_rad_s", cfg.release.rate_error_rad_s)

    s = cfg.sensor
    _positive("sensor.gap_m", s.gap_m)
    _positive("sensor.lever_arm_m", s.lever_arm_m)
    _positive("sensor.electrode_area_m2", s.electrode_area_m2)
    _nonnegative("sensor.white_noise_m_per_rthz", s.white_noise_m_per_rthz)
    _nonnegative("sensor.flicker_corner_hz", s.flicker_corner_hz)

    sim = cfg.simulation
    _positive("simulation.duration_s", sim.duration_s)
    _positive("simulation.accuracy", sim.accuracy)
    _positive("simulation.max_step_s", sim.max_step_s)
    _positive("simulation.sample_rate_hz", sim.sample_rate_hz)
    if sim.gravity_order < 0:
        raise ConfigError(f"simulation.gravity_order: must be >= 0, got {sim.gravity_order}")
    if sim.release_springs not in ("relaxed", "equilibrium"):
        raise ConfigError(f"simulation.release_springs: must be relaxed or equilibrium, got {sim.release_springs!r}")

    m = cfg.modes
    _positive("modes.record_length_s", m.record_length_s)
    if m.combination_order < 1:
        raise ConfigError(f"modes.combination_order: must be >= 1, got {m.combination_order}")
    _positive("modes.flag_within_bins", m.flag_within_bins)
    if m.rational_max_denominator < 1:
        raise ConfigError(f"modes.rational_max_denominator: must be >= 1, got {m.rational_max_denominator}")
    _positive("modes.rational_rtol", m.rational_rtol)
    _positive("budget.eta_goal", cfg.budget.eta_goal)
    _positive("budget.end_of_scale_m", cfg.budget.end_of_scale_m)
    if cfg.budget.leakage_window not in SPECTRAL_WINDOWS:
        raise ConfigError(f"budget.leakage_window: unknown window {cfg.budget.leakage_window!r}")

    sw = cfg.sweep
    _nonnegative("sweep.duration_s", sw.duration_s)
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
        _vector(f"sweep.cm_offset_directions[{i}]", u)
        if math.hypot(*u) == 0:
            raise ConfigError(f"sweep.cm_offset_directions[{i}]: must not be the zero vector")
    for v in sw.inertia_scale_Cx:
        _positive("sweep.inertia_scale_Cx", v)
    if sw.mc_cases < 0:
        raise ConfigError(f"sweep.mc_cases: must be >= 0, got {sw.mc_cases}")
    _nonnegative("sweep.mc_rate_error_sigma_deg_s", sw.mc_rate_error_sigma_deg_s)
    _nonnegative("sweep.mc_cm_offset_sigma_m", sw.mc_cm_offset_sigma_m)
    if not (0 <= sw.mc_inertia_scale_halfwidth < 1):
        raise ConfigError(f"sweep.mc_inertia_scale_halfwidth: must be in [0, 1), got {sw.mc_inertia_scale_halfwidth}")
    _positive("sweep.rigid_band_hz", sw.rigid_band_hz)
    if sw.integrator:
        _positive("sweep.step_s", sw.step_s)


def replace(obj, **changes):
    """``dataclasses.replace`` re-exported for callers that tweak one field of a section."""
    return dataclasses.replace(obj, **changes)
