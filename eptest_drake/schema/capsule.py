"""The configuration schema's sections for the capsule's detail (end caps, rings), the interior map, the
allowed volume, the compensation masses and the capsule's motion relative to the detector.

Re-exported by :mod:`eptest_drake.schema.sections` (one schema); validation: :mod:`eptest_drake.validation.capsule`, called
by :func:`eptest_drake.config.validate`.  Units are SI unless the field name says otherwise.
"""

from dataclasses import dataclass, field

__all__ = ["CapConfig", "RingConfig", "AllowedVolumeConfig", "EnvelopeConfig", "MapConfig", "ENVELOPES", "CompensationCandidateConfig",
           "CompensationConfig", "CapsuleMotionConfig", "MOTION_PROFILES", "ALLOWED_VOLUMES",
           "COMPENSATION_OBJECTIVES", "CANDIDATE_KINDS"]

#: ``gravity.allowed_volume.kind``, ``gravity.compensation.objective``, ``gravity.compensation.candidates[i].kind``.
ALLOWED_VOLUMES = ("interior", "cylinder")
#: ``gravity.map.envelope.kind``.
ENVELOPES = ("case", "cylinder")
COMPENSATION_OBJECTIVES = ("path", "allowed_volume")
CANDIDATE_KINDS = ("ring", "point")


def _vec(*v):
    return field(default_factory=lambda: list(v))


@dataclass
class CapConfig:
    """One flat end cap of the capsule shell.

    ``areal_density_kg_m2``: the cap's own mass per unit area [kg/m²] (0: it shares the side wall's density, as
    in the default, where one density covers wall and caps); ``thickness_m``: 0 is a thin sheet at z = ±H/2,
    > 0 a slab from the outer face z = ±H/2 inwards [m], its mass spread over ``layers`` Gauss–Legendre layers
    through the thickness (the proof masses must then stay clear of its inner face).
    """
    areal_density_kg_m2: float = 0.0
    thickness_m: float = 0.0
    layers: int = 3


@dataclass
class RingConfig:
    """A thin ring of mass fixed to the capsule, coaxial with Kz: ``mass_kg`` [kg] (> 0) at height ``z_m`` [m]
    and radius ``radius_m`` [m], lumped into ``n_lumps`` equal point masses at equally spaced azimuths
    starting at ``phase_deg`` from Kx."""
    mass_kg: float = 1.0
    z_m: float = 0.0
    radius_m: float = 0.75
    n_lumps: int = 360
    phase_deg: float = 0.0


@dataclass
class AllowedVolumeConfig:
    """Where the detector may be inside the capsule (the map's worst location and the path are judged in it).

    ``kind``: ``"interior"`` (the whole interior the proof masses reach with the series trusted, see
    :class:`MapConfig`) or ``"cylinder"`` (coaxial with Kz: ``radius_m`` [m], heights ``z_min_m`` … ``z_max_m``
    [m] in K, e.g. the cryostat's bore).
    """
    kind: str = "interior"
    radius_m: float = 0.0
    z_min_m: float = 0.0
    z_max_m: float = 0.0


@dataclass
class EnvelopeConfig:
    """What of the detector must fit in the allowed volume: its centre can be only where all of it fits.

    ``kind``: ``"case"`` (the case C as the uniform ellipsoid of its mass and principal moments, swept about the
    spin axis Kx: a spheroid of semi-axis a along Kx and b across it, a² = 5 (I_y + I_z − I_x)/(2 m) and b² the
    larger of 5 (I_x + I_z − I_y)/(2 m) and 5 (I_x + I_y − I_z)/(2 m)) or ``"cylinder"`` (a cryostat around the
    detector: ``radius_m`` [m], ``height_m`` [m], coaxial with Kz and centred on the detector's centre).
    """
    kind: str = "case"
    radius_m: float = 0.0
    height_m: float = 0.0


@dataclass
class MapConfig:
    """The map of the f_s error over the capsule's interior (the gravity command's ``map``).

    ``enabled``: compute it; ``spacing_m``: grid step on every slice [m]; ``axial_planes_deg``: slices through
    the capsule axis Kz, each the plane holding Kz and the horizontal direction at that azimuth from Kx [deg]
    (90: the plane x = 0 of the assumed location); ``cross_heights_m``: horizontal slices z = const [m];
    ``max_series_ratio``: a point is mapped when the largest proof mass's bounding radius is at most this
    fraction of its distance to the nearest lump (the ratio the multipole series' terms fall by: 1 is its
    convergence limit); ``refine_worst``: search the worst location off the slices too (scipy, in the allowed
    volume).  The worst location is searched where the detector can be: its ``envelope`` inside the allowed
    volume.  Where that puts the bodies beyond ``max_series_ratio``, the series' order is raised by 2 up to
    ``max_series_order`` until the value changes by at most ``series_tolerance`` (relative); else, with
    ``brute_force``, the pairwise sum over ``brute_force_nodes`` quadrature nodes per axis gives it.
    """
    enabled: bool = True
    spacing_m: float = 0.025
    axial_planes_deg: list[float] = _vec(90.0, 0.0)
    cross_heights_m: list[float] = _vec(-0.5)
    max_series_ratio: float = 0.5
    refine_worst: bool = True
    envelope: EnvelopeConfig = field(default_factory=EnvelopeConfig)
    max_series_order: int = 12
    series_tolerance: float = 1e-4
    brute_force: bool = True
    brute_force_nodes: int = 12


@dataclass
class CompensationCandidateConfig:
    """A candidate compensation mass: ``kind`` ``"ring"`` (coaxial with Kz at ``z_m``, ``radius_m``, lumped into
    ``n_lumps``) or ``"point"`` (at ``p_KM_K_m`` in K); its mass is chosen in [``mass_min_kg``, ``mass_max_kg``]."""
    kind: str = "ring"
    z_m: float = 0.0
    radius_m: float = 0.75
    n_lumps: int = 360
    p_KM_K_m: list[float] = _vec(0.0, 0.0, 0.0)
    mass_min_kg: float = 0.0
    mass_max_kg: float = 10.0


@dataclass
class CompensationConfig:
    """Compensation masses: the masses of ``candidates`` that minimise the f_s differential (A − B) over the
    ``objective``: ``"path"`` (the detector's path during the fall) or ``"allowed_volume"`` (a grid over the
    allowed volume).  ``allow_negative_masses``: let a bound go below 0 (mass removed from the design)."""
    candidates: list[CompensationCandidateConfig] = field(default_factory=list)
    objective: str = "path"
    allow_negative_masses: bool = False


#: The capsule's relative-acceleration profiles (``simulation.capsule_motion.profile``).
MOTION_PROFILES = ("constant", "table", "ballistic")


@dataclass
class CapsuleMotionConfig:
    """The capsule's motion relative to the freely falling detector during the fall (frame W falls with it).

    ``profile``: the capsule's acceleration relative to W:

    - ``"constant"``: ``simulation.capsule_accel_W_m_s2`` [m/s²] (zero: the paper's case, no relative motion);
    - ``"table"``: ``table_accel_W_m_s2`` (one 3-vector [m/s²] per time), linear between ``table_times_s`` [s]
      (strictly increasing, from 0 to at least ``simulation.duration_s``);
    - ``"ballistic"``: the drag deceleration ρ(h) v²/(2β) of a capsule of ballistic coefficient
      β = ``ballistic_coefficient_kg_m2`` [kg/m²] falling vertically from ``simulation.altitude_m`` with
      vertical velocity ``capsule_velocity_at_release_m_s`` [m/s, up positive] through the ICAO standard
      atmosphere.

    ``release_velocity_K_m_s``: the detector's velocity relative to the capsule at release, in K [m/s];
    ``angular_velocity_W_rad_s``: the capsule's slow rotation relative to W, constant [rad/s].
    """
    profile: str = "constant"
    table_times_s: list[float] = field(default_factory=list)
    table_accel_W_m_s2: list[list[float]] = field(default_factory=list)
    ballistic_coefficient_kg_m2: float = 5000.0
    capsule_velocity_at_release_m_s: float = 0.0
    release_velocity_K_m_s: list[float] = _vec(0.0, 0.0, 0.0)
    angular_velocity_W_rad_s: list[float] = _vec(0.0, 0.0, 0.0)
