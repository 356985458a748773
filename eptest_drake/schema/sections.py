"""The configuration's schema: one dataclass per section, the embedded default (the paper's numerical case and
this project's documented choices) and :class:`ConfigError`.

Units are SI unless the field name says otherwise (``spin_rate_hz``, ``*_deg``, ``*_g``).  The simulation's
integrator settings are Drake's own :class:`pydrake.systems.analysis.SimulatorConfig` (loaded from YAML by
Drake's typed loader like every other section), so this module imports that one schema type from pydrake:
it is the only Drake name the core uses at import time.  Loading, dumping and validation:
:mod:`eptest_drake.config`.
"""

import dataclasses
import math
from dataclasses import dataclass, field

# The simulator settings' schema is Drake's (see the module docstring).
from pydrake.systems.analysis import GetIntegrationSchemes, SimulatorConfig

from eptest_drake.schema.capsule import (
    MOTION_PROFILES,
    AllowedVolumeConfig,
    CapConfig,
    CapsuleMotionConfig,
    CompensationCandidateConfig,
    CompensationConfig,
    MapConfig,
    RingConfig,
)
from eptest_drake.schema.budget import BudgetConfig, EstimatorConfig, ToleranceConfig, TolerancesConfig
from eptest_drake.schema.noise import AttitudeKnowledgeConfig, CampaignConfig, DistributionConfig, NoiseConfig
from eptest_drake.schema.common_mode import CommonModeConfig, MismatchConfig

__all__ = [
    "ConfigError", "PointMassConfig", "CapConfig", "RingConfig", "CapsuleConfig", "AllowedVolumeConfig", "MapConfig",
    "CompensationCandidateConfig", "CompensationConfig", "CapsuleMotionConfig", "MOTION_PROFILES", "ShapeConfig", "ProofMassConfig", "ProofMassBodyConfig",
    "GravityConfig",
    "RigidBodyConfig", "SuspensionConfig", "DetectorConfig", "ReleaseConfig", "SensorConfig",
    "SimulationConfig", "ModesConfig", "BudgetConfig", "EstimatorConfig", "ToleranceConfig", "TolerancesConfig", "SweepConfig", "LimitsConfig", "DesignConfig", "Config",
    "SimulatorConfig", "NoiseConfig", "CampaignConfig", "DistributionConfig", "AttitudeKnowledgeConfig",
    "default_config", "default_simulator_config", "pair_proof_masses", "SPECTRAL_WINDOWS", "RELEASE_SPRINGS", "INTEGRATION_SCHEMES",
    "FIXED_STEP_ONLY_SCHEMES", "MAX_COMBINATION_LINES", "NUM_ELASTIC_MODES", "CommonModeConfig", "MismatchConfig",
]


#: The spectral windows :mod:`eptest_drake.analysis.spectra` implements (named here so the configuration can be
#: validated without importing the analysis package).
SPECTRAL_WINDOWS = ("rect", "hann", "hann2", "blackman", "blackmanharris", "nuttall", "nuttall_c1", "flattop")


class ConfigError(ValueError):
    """A configuration value that makes no physical sense; the message names the field."""


#: Drake's integration schemes (``simulation.simulator.integration_scheme``, ``sweep.integrator``), and those with
#: no error estimate (fixed steps only).
INTEGRATION_SCHEMES = tuple(GetIntegrationSchemes())
FIXED_STEP_ONLY_SCHEMES = ("explicit_euler", "runge_kutta2", "semi_explicit_euler")

#: Resource bound on the commensurability set (``modes.combination_order``): lines built and compared at most.
MAX_COMBINATION_LINES = 500_000
#: Elastic modes of the three-body detector (A and B, 6 degrees of freedom each relative to C): the bases of the
#: combination set beside λ.
NUM_ELASTIC_MODES = 12

#: The proof masses' state at release (``simulation.release_springs``).
RELEASE_SPRINGS = ("relaxed", "equilibrium")


def default_simulator_config() -> SimulatorConfig:
    """The default integrator: Drake's ``runge_kutta3`` with fixed steps of 2 ms (no error control: Drake's error
    norm weighs the O(1) attitude states with the 1e-10 m relative ones, see docs/simulation.md; the step is
    verified by halving it)."""
    return SimulatorConfig(integration_scheme="runge_kutta3", max_step_size=0.002, accuracy=1e-10,
                           use_error_control=False)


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
    total number of lumps.  ``mass_kg`` is the shell's (wall and both caps); a cap with its own
    ``areal_density_kg_m2`` takes its share from it and the wall (with any cap of density 0) the rest.
    ``top_cap``/``bottom_cap`` (z = +H/2 / −H/2): each cap's density and thickness; ``rings``: rings of mass at
    chosen heights; ``extra_point_masses``: point masses; rings and point masses add to ``mass_kg``.
    """
    radius_m: float = 0.75
    height_m: float = 3.0
    mass_kg: float = 500.0
    discretization: str = "gauss-legendre"
    n_nodes: int = 20000
    extra_point_masses: list[PointMassConfig] = field(default_factory=list)
    top_cap: CapConfig = field(default_factory=CapConfig)
    bottom_cap: CapConfig = field(default_factory=CapConfig)
    rings: list[RingConfig] = field(default_factory=list)


@dataclass
class ShapeConfig:
    """A proof mass's shape, size and imperfections (its mass and CM belong to the body that has the shape).

    ``kind``: ``solid_cylinder`` | ``hollow_cylinder`` | ``dumbbell`` | ``box`` | ``sphere``; the body's
    symmetry axis is its x axis (the spin axis).  Sizes [m]:

    - cylinders: ``radius_m`` (outer), ``length_m`` (along x), ``inner_radius_m`` (hollow only);
    - dumbbell: two coaxial end cylinders (``radius_m``, ``length_m`` each) whose inner faces are
      ``rod_length_m`` apart, joined by a rod of ``rod_radius_m``;
    - box: ``box_size_m`` (full edge lengths along x, y, z); sphere: ``radius_m``.

    ``equalize_second_moments``: if true, the size is solved from the body's mass and ``density_kg_m3`` so the
    three second moments are equal (hollow cylinder: keeps ``inner_radius_m / radius_m``; dumbbell: keeps the
    rod-to-end ratios), see :func:`eptest_drake.shapes.size_equal_moments`.

    Imperfections (dimensionless, first-class inputs): ``delta_length_rel`` (ΔL/L), ``delta_radius_rel``
    (ΔR/R), ``density_gradient_rel`` (ΔM/M: density varies linearly across the body along
    ``density_gradient_axis``, from -ΔM/M/2 to +ΔM/M/2 of the mean).
    """
    kind: str = "solid_cylinder"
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


@dataclass
class ProofMassConfig(ShapeConfig):
    """A free-standing proof mass for the gravity analysis: a :class:`ShapeConfig` with its own ``mass_kg`` [kg]
    and ``p_BoBcm_B_m``, a rigid offset of the body from its frame origin Bo, i.e. a CM offset, in B [m].
    (The detector's proof masses A and B state their mass and CM once, in :class:`ProofMassBodyConfig`;
    :meth:`ProofMassBodyConfig.proof_mass` gives this view of them.)"""
    mass_kg: float = 1.0
    p_BoBcm_B_m: list[float] = _vec(0.0, 0.0, 0.0)


@dataclass
class GravityConfig:
    """Capsule-gravity analysis.

    ``p_KB_K_m``: the worst location (paper: 0.5 m below the capsule equator, 0.1 m off the axis) of the
    proof-mass origin Bo from Ko, in K [m]; the spin axis Bx is along Kx and ``spin_angles`` samples the spin
    angle φ over one turn.  ``max_order``: highest order of inertia integrals (0 monopole ... 4 hexadecapole).
    ``proof_mass`` is the single body of Figures 4/5; the differential pair is the detector's proof masses
    A and B (``detector.A.shape``, ``detector.B.shape``, with their masses), evaluated centred on their origins.
    ``allocation_g``: error allocated to each gravity term at the worst location [g], used for requirements.
    ``imperfection_rel``: the construction accuracy assumed by Figures 4/5 (paper: ΔL/L = ΔM/M = 1e-4).
    ``map``, ``allowed_volume``, ``compensation``: the interior map, the volume the detector may occupy and the
    compensation masses (:class:`MapConfig`, :class:`AllowedVolumeConfig`, :class:`CompensationConfig`).
    """
    p_KB_K_m: list[float] = _vec(0.0, 0.1, -0.5)
    max_order: int = 4
    spin_angles: int = 360
    capsule: CapsuleConfig = field(default_factory=CapsuleConfig)
    proof_mass: ProofMassConfig = field(default_factory=ProofMassConfig)
    allocation_g: float = 1e-16
    imperfection_rel: float = 1e-4
    map: MapConfig = field(default_factory=MapConfig)
    allowed_volume: AllowedVolumeConfig = field(default_factory=AllowedVolumeConfig)
    compensation: CompensationConfig = field(default_factory=CompensationConfig)


# ---------------------------------------------------------------------------------------------- detector
@dataclass
class RigidBodyConfig:
    """One rigid body of the detector.  ``inertia_kg_m2``: principal moments (Ix, Iy, Iz) about its CM in its
    own axes [kg m²]; ``p_BoBcm_B_m``: CM offset from the body origin (its geometric centre), in B [m]."""
    mass_kg: float = 1.0
    inertia_kg_m2: list[float] = _vec(0.17, 0.17, 0.17)
    p_BoBcm_B_m: list[float] = _vec(0.0, 0.0, 0.0)


def _default_shape_A() -> ShapeConfig:
    # Proof mass A: a dumbbell (paper "Equations of motion": one proof mass is a dumbbell).
    return ShapeConfig(kind="dumbbell", density_kg_m3=8000.0, radius_m=0.03, length_m=0.02, rod_radius_m=0.01,
                       rod_length_m=0.04, equalize_second_moments=True)


def _default_shape_B() -> ShapeConfig:
    # Proof mass B: a hollow cylinder (paper "Equations of motion").
    return ShapeConfig(kind="hollow_cylinder", density_kg_m3=2700.0, radius_m=0.05, inner_radius_m=0.04,
                       length_m=0.1, equalize_second_moments=True)


@dataclass
class ProofMassBodyConfig(RigidBodyConfig):
    """A proof mass of the detector, described once: its ``mass_kg``, CM offset ``p_BoBcm_B_m`` and rigid-body
    ``inertia_kg_m2`` (what the dynamics use), and the ``shape`` its gravity is computed from (the same mass
    and CM: they are not stated again).

    ``inertia_differs_from_shape``: true says explicitly that ``inertia_kg_m2`` is not the shape's own central
    inertia (the paper's 0.17 kg m² is the inertia of no 1 kg shape of this size); false requires the two to
    agree (checked at load time, to 1e-9 relative)."""
    shape: ShapeConfig = field(default_factory=ShapeConfig)
    inertia_differs_from_shape: bool = True

    def proof_mass(self, *, centred: bool = False) -> ProofMassConfig:
        """This body as a :class:`ProofMassConfig` for the gravity engine: its shape with its mass, at its CM
        offset (``centred``: at the origin, the nominal placement the gravity analysis of the pair uses)."""
        return ProofMassConfig(**dataclasses.asdict(self.shape), mass_kg=self.mass_kg,
                               p_BoBcm_B_m=[0.0, 0.0, 0.0] if centred else list(self.p_BoBcm_B_m))


@dataclass
class SuspensionConfig:
    """The two springs joining a proof mass P to the case C (paper "Elastic forces", Figure 8).

    ``attachment_points_m``: the two attachment points, from the proof-mass origin Po, in P (at rest P's axes
    are C's and Po is at Co, so these are also the case points in C) [m].  ``spring_stiffness_N_per_m``:
    per-spring translational stiffness along (x, y, z) of P.  ``torsion_stiffness_Nm_per_rad``: torsional
    stiffness of the proof mass's suspension about (x, y, z), shared equally by its two springs.
    ``spring_damping_N_s_per_m`` (per spring, along x, y, z of the spring's frame) and
    ``torsion_damping_Nm_s_per_rad`` (per proof mass, about x, y, z, shared equally by its two springs): the
    springs' viscous damping, applied by the same law as the stiffness (Drake's LinearBushingRollPitchYaw: on
    the rate of the springs' displacement and of the roll-pitch-yaw angles); 0 (default) is the paper's
    undamped suspension.  A mode dominated by one axis of stiffness k and damping c on a mass m has
    Q ≈ √(k m)/c.

    Default geometry (this project's choice; the paper's Figure 8 gives none, see ``docs/detector.md``): the
    springs sit at x = ±0.05 m on a pivot line parallel to x, offset by d = 0.06 m along +z (perpendicular to
    the sensitive axis y) from the proof mass's centre, the same for A and B; it gives 2.9998 Hz (differential
    torsion) and 3.4857 Hz (common torsion) against the paper's 2.999 / 3.486 Hz.
    """
    attachment_points_m: list[list[float]] = field(
        default_factory=lambda: [[-0.05, 0.0, 0.06], [0.05, 0.0, 0.06]])
    spring_stiffness_N_per_m: list[float] = _vec(45000.0, 35000.0, 35000.0)
    torsion_stiffness_Nm_per_rad: list[float] = _vec(61.68, 1000.0, 1000.0)
    spring_damping_N_s_per_m: list[float] = _vec(0.0, 0.0, 0.0)
    torsion_damping_Nm_s_per_rad: list[float] = _vec(0.0, 0.0, 0.0)


@dataclass
class DetectorConfig:
    """The three-body detector (paper "Numerical cases"): proof masses A, B (each with its gravity shape) and
    case C (whose gravity is that of the uniform ellipsoid with its mass, CM and inertia)."""
    A: ProofMassBodyConfig = field(default_factory=lambda: ProofMassBodyConfig(
        mass_kg=1.0, inertia_kg_m2=[0.17, 0.17, 0.17], p_BoBcm_B_m=[1e-6, 0.0, 1e-6], shape=_default_shape_A()))
    B: ProofMassBodyConfig = field(default_factory=lambda: ProofMassBodyConfig(
        mass_kg=1.0, inertia_kg_m2=[0.17, 0.17, 0.17], p_BoBcm_B_m=[0.0, 0.0, 0.0], shape=_default_shape_B()))
    C: RigidBodyConfig = field(default_factory=lambda: RigidBodyConfig(
        mass_kg=30.0, inertia_kg_m2=[0.95, 1.46, 1.46], p_BoBcm_B_m=[0.0, 0.0, 0.0]))
    suspension_A: SuspensionConfig = field(default_factory=SuspensionConfig)
    suspension_B: SuspensionConfig = field(default_factory=SuspensionConfig)


def pair_proof_masses(detector: DetectorConfig) -> dict:
    """The differential pair for the gravity analysis: ``{"A": ProofMassConfig, "B": ProofMassConfig}``, the
    detector's proof masses (shape and mass) centred on their origins; their config field names are
    ``detector.A.shape`` and ``detector.B.shape``."""
    return {n: getattr(detector, n).proof_mass(centred=True) for n in ("A", "B")}


@dataclass
class ReleaseConfig:
    """Release state (paper "Numerical cases"): spin about Cx at ``spin_rate_hz`` (0.3 Hz = 1.885 rad/s) plus an
    angular-rate error ``rate_error_rad_s`` (in C at release, paper ω_y = 1e-2 rad/s); initial nutation 0;
    ``spin_phase_deg``: C's attitude at release, a rotation by this angle about Wx [deg] (0: C aligned with W)."""
    spin_rate_hz: float = 0.3
    rate_error_rad_s: list[float] = _vec(0.0, 1e-2, 0.0)
    spin_phase_deg: float = 0.0


@dataclass
class SensorConfig:
    """Capacitive pickups on a measurement bridge (paper "Introduction"): gap ``gap_m`` at lever arm
    ``lever_arm_m`` from the pivot, electrode area ``electrode_area_m2``; readout noise: white [m/√Hz] and 1/f
    corner [Hz], seeded."""
    gap_m: float = 1e-4
    lever_arm_m: float = 0.04
    electrode_area_m2: float = 4e-4
    white_noise_m_per_rthz: float = 0.0
    flicker_corner_hz: float = 0.0
    noise_seed: int = 1
    # ``accel_omega0_rad_s``: ω0 of the accelerometer transfer function a = ω0² y used for the sensor's
    # differential-acceleration output [rad/s]; 0: derived from the suspension's static compliance
    # (eptest_drake.model.sensor.static_compliance).
    accel_omega0_rad_s: float = 0.0


@dataclass
class SimulationConfig:
    """Free-fall simulation: ``duration_s`` (paper: up to 28 s), ``eta`` (injected EP violation on A),
    ``simulator`` (Drake's :class:`~pydrake.systems.analysis.SimulatorConfig`: ``integration_scheme``,
    ``max_step_size`` [s], ``use_error_control``, ``accuracy``; applied with ``ApplySimulatorConfig``; with fixed
    steps the step is shortened, if needed, to divide the sample period), output sample rate [Hz], gravity order
    in the Diagram."""
    duration_s: float = 28.0
    eta: float = 0.0
    simulator: SimulatorConfig = field(default_factory=default_simulator_config)
    sample_rate_hz: float = 100.0
    gravity_order: int = 4
    include_capsule_gravity: bool = True
    include_earth_gradient: bool = True
    altitude_m: float = 40000.0
    # Added for the free-fall Diagram (docs/simulation.md):
    # ``release_springs``: "relaxed" (the paper: springs unstretched at release, transients undamped) or
    # "equilibrium" (proof masses released in their quasi-static spinning equilibrium, as after a damping phase);
    # ``capsule_accel_W_m_s2``: constant acceleration of the capsule relative to W (drag) [m/s²];
    # ``gravity_extra_orders``/``gravity_lattice_m``: extra Taylor orders held about each expansion centre and
    # the centre lattice step [m] of the capsule-gravity system.
    release_springs: str = "equilibrium"
    capsule_accel_W_m_s2: list[float] = _vec(0.0, 0.0, 0.0)
    gravity_extra_orders: int = 5
    gravity_lattice_m: float = 0.01
    # ``capsule_motion``: the capsule's motion relative to the detector (:class:`CapsuleMotionConfig`)
    capsule_motion: CapsuleMotionConfig = field(default_factory=CapsuleMotionConfig)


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
    42 Hz release transient, see docs/sweeps.md; "" keeps ``simulation.simulator``); ``include_capsule_gravity``/``include_earth_gradient`` replace the ``simulation`` flags
    (capsule gravity off by default: it changes y_A − y_B by ~1e-5 of its peak and costs 3-6x the run time;
    Earth's gradient on: it costs little, and a release tolerance that tilts the spin axis acts through it, the
    release-tilt term).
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
    include_earth_gradient: bool = True


@dataclass
class LimitsConfig:
    """Resource limits the load-time pre-flight estimate (:mod:`eptest_drake.validation.resources`) checks each part of a
    run against (the gravity analysis, one fall, the whole sweep): ``max_memory_gb`` (0: the memory this machine
    has available when the configuration is loaded) and ``max_cpu_hours`` (CPU time, summed over workers)."""
    max_memory_gb: float = 0.0
    max_cpu_hours: float = 24.0


@dataclass
class DesignConfig:
    """Design exploration (``eptest-drake design``): the spin rate and case C's principal moments that maximise
    the commensurability margin (:mod:`eptest_drake.analysis.design`).

    Bounds: ``spin_rate_hz_range`` [lo, hi] [Hz]; ``inertia_C_min_kg_m2``/``inertia_C_max_kg_m2``: C's
    principal moments (I_x, I_y, I_z) [kg m²] (a bound with lo = hi fixes that variable); ``axisymmetric``: C
    keeps I_y = I_z (one transverse variable, whose bounds are the y ones; the z bounds must equal them).
    Constraints: a minor-axis (prograde) package, torsion modes at spin above ``min_torsion_hz`` [Hz].
    ``record_lengths_s``: record lengths [s] at which the margin is also reported and required (at least
    ``modes.flag_within_bins`` bins), beside ``modes.record_length_s``.  ``precession_order``: order of the
    precession family ``|n f_s + m λ|`` (harmonics of λ and f_s ± nλ) added to the modes' combination set.
    Optimiser: scipy's differential evolution with ``seed``, ``maxiter`` generations of ``popsize`` × (number
    of free variables) designs, then at most ``polish_evaluations`` Nelder–Mead evaluations (0: none); among the
    designs whose leaked η is within ``tie_tolerance_rel`` (relative) of the best, the one with the largest lowest
    torsion frequency is returned, and every one of them distinct by more than ``distinct_rel`` (relative, in some
    variable) is reported.  Objective: the η the lines leak into the f_s lock-in
    (:mod:`eptest_drake.analysis.line_leakage`; ``nonlinearity_length_m`` [m] the length over which the
    suspension and the sensor stay linear, which scales the combination lines).  Excluded outright: designs with
    m λ within ``resonance_exclusion_bins`` bins of a multiple of f_s for m ≤ ``resonance_order`` (a line of the
    precession family on f_s or 2 f_s), and designs failing ``modes``' paper condition.  Design-space figure: ``map_points`` [n_spin,
    n_ratio] grid points, elastic modes interpolated from ``map_nodes`` [n_spin, n_ratio] Drake linearisations.
    """
    spin_rate_hz_range: list[float] = _vec(0.2, 0.5)
    inertia_C_min_kg_m2: list[float] = _vec(0.5, 1.0, 1.0)
    inertia_C_max_kg_m2: list[float] = _vec(1.5, 2.0, 2.0)
    axisymmetric: bool = True
    min_torsion_hz: float = 2.5
    record_lengths_s: list[float] = _vec(20.0, 28.0)
    precession_order: int = 4
    seed: int = 20240601
    maxiter: int = 40
    popsize: int = 10
    polish_evaluations: int = 200
    tie_tolerance_rel: float = 0.01
    distinct_rel: float = 1e-3
    nonlinearity_length_m: float = 1e-3
    resonance_order: int = 6
    resonance_exclusion_bins: float = 1.0
    map_points: list[int] = _vec(81, 101)
    map_nodes: list[int] = _vec(7, 7)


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
    limits: LimitsConfig = field(default_factory=LimitsConfig)
    design: DesignConfig = field(default_factory=DesignConfig)
    noise: NoiseConfig = field(default_factory=NoiseConfig)
    campaign: CampaignConfig = field(default_factory=CampaignConfig)
    estimator: EstimatorConfig = field(default_factory=EstimatorConfig)
    common_mode: CommonModeConfig = field(default_factory=CommonModeConfig)
    tolerances: TolerancesConfig = field(default_factory=TolerancesConfig)


def default_config() -> Config:
    """The embedded default configuration (the paper's values and this project's documented choices)."""
    return Config()
