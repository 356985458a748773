"""Field checks of the configuration's sections, each raising :class:`~eptest_drake.schema.sections.ConfigError` with a
one-line message that names the field.  They are the building blocks of :func:`eptest_drake.config.validate`
(the one place a whole configuration is validated, at load time); the shape and capsule modules call the
section checks too when used directly from Python.
"""

import dataclasses
import math

import numpy as np

from eptest_drake.model.suspension import suspension_stiffness
from eptest_drake.schema.sections import ConfigError, DesignConfig, RigidBodyConfig, SuspensionConfig
from eptest_drake.shapes.arguments import nonnegative, positive, vector

__all__ = ["validate_rigid_body",
           "validate_suspension", "combination_line_count", "check_numbers", "INT64_MAX",
           "MAX_SPRING_N_PER_M", "MAX_TORSION_NM_PER_RAD", "validate_design", "MAX_DESIGN_MAP_POINTS"]

#: the largest integer any field may hold (the numerical libraries index with 64-bit integers)
INT64_MAX = 2 ** 63 - 1
#: Plausibility bounds of the suspension: far stiffer than a 1 mm long steel rod of 1 cm² section (2e10 N/m) or
#: a 1 cm thick one in torsion (1e6 N m/rad), i.e. beyond any spring of the detector's size.
MAX_SPRING_N_PER_M = 1e12
MAX_TORSION_NM_PER_RAD = 1e10


def _fields(obj):
    """(name, value) of a dataclass's fields, or of Drake's SimulatorConfig (``__fields__``); None otherwise."""
    if dataclasses.is_dataclass(obj):
        return [(f.name, getattr(obj, f.name)) for f in dataclasses.fields(obj)]
    if hasattr(obj, "__fields__"):
        return [(f.name, getattr(obj, f.name)) for f in obj.__fields__]
    return None


def _check_number(where: str, v) -> None:
    if isinstance(v, (bool, str)) or v is None:
        return
    if isinstance(v, float) and not math.isfinite(v):
        raise ConfigError(f"{where}: must be a finite number, got {v}")
    if isinstance(v, int) and abs(v) > INT64_MAX:
        raise ConfigError(f"{where}: {v} is beyond the 64-bit integer range (|n| <= {INT64_MAX})")
    if isinstance(v, list):
        if all(isinstance(x, (int, float)) for x in v):
            bad = [x for x in v if not isinstance(x, bool) and
                   ((isinstance(x, float) and not math.isfinite(x)) or (isinstance(x, int) and abs(x) > INT64_MAX))]
            if bad:
                raise ConfigError(f"{where}: every value must be a finite number, got {v}")
            return
        for i, x in enumerate(v):
            _check_number(f"{where}[{i}]", x)
        return
    sub = _fields(v)
    if sub is not None:
        for name, x in sub:
            _check_number(f"{where}.{name}", x)


def check_numbers(cfg) -> None:
    """Every float of the configuration finite and every integer within the 64-bit range, walking the whole
    dataclass tree (Drake's SimulatorConfig included); the message names the dotted field."""
    for name, v in _fields(cfg):
        _check_number(name, v)

#: Resource bound on the design-space figure's grid (``design.map_points``) and its Drake linearisations
#: (``design.map_nodes``).
MAX_DESIGN_MAP_POINTS = 1_000_000
MAX_DESIGN_MAP_NODES = 2_500


def validate_rigid_body(name: str, b: RigidBodyConfig) -> None:
    """Positive mass; principal moments positive and obeying the triangle inequality; finite CM offset."""
    positive(f"{name}.mass_kg", b.mass_kg)
    vector(f"{name}.inertia_kg_m2", b.inertia_kg_m2)
    I = b.inertia_kg_m2
    for v in I:
        positive(f"{name}.inertia_kg_m2", v)
    for i in range(3):
        j, k = (i + 1) % 3, (i + 2) % 3
        if I[i] > I[j] + I[k] * (1 + 1e-12):
            raise ConfigError(f"{name}.inertia_kg_m2: violates the triangle inequality "
                              f"(I[{i}]={I[i]} > I[{j}]+I[{k}]={I[j] + I[k]})")
    vector(f"{name}.p_BoBcm_B_m", b.p_BoBcm_B_m)


def validate_suspension(name: str, s: SuspensionConfig) -> None:
    """Two distinct finite attachment points, non-negative stiffnesses and dampings, stiffnesses not all zero on
    any one proof mass."""
    if len(s.attachment_points_m) != 2:
        raise ConfigError(f"{name}.attachment_points_m: must hold 2 points, got {len(s.attachment_points_m)}")
    for i, p in enumerate(s.attachment_points_m):
        vector(f"{name}.attachment_points_m[{i}]", p)
    d = math.dist(s.attachment_points_m[0], s.attachment_points_m[1])
    if d < 1e-9:
        raise ConfigError(f"{name}.attachment_points_m: the two attachment points coincide")
    vector(f"{name}.spring_stiffness_N_per_m", s.spring_stiffness_N_per_m)
    vector(f"{name}.torsion_stiffness_Nm_per_rad", s.torsion_stiffness_Nm_per_rad)
    for field_name in ("spring_damping_N_s_per_m", "torsion_damping_Nm_s_per_rad"):
        vals = getattr(s, field_name)
        vector(f"{name}.{field_name}", vals)
        if not all(v >= 0 for v in vals):
            raise ConfigError(f"{name}.{field_name}: must be >= 0 (a damping), got {vals}")
    for k in s.spring_stiffness_N_per_m:
        if not 0 <= k <= MAX_SPRING_N_PER_M:
            raise ConfigError(f"{name}.spring_stiffness_N_per_m: must be >= 0 and at most {MAX_SPRING_N_PER_M:g} N/m "
                              f"(beyond any spring of the detector's size), got {s.spring_stiffness_N_per_m}")
    for k in s.torsion_stiffness_Nm_per_rad:
        if not 0 <= k <= MAX_TORSION_NM_PER_RAD:
            raise ConfigError(f"{name}.torsion_stiffness_Nm_per_rad: must be >= 0 and at most "
                              f"{MAX_TORSION_NM_PER_RAD:g} N m/rad (beyond any spring of the detector's size), "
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


def combination_line_count(n_bases: int, order: int) -> int:
    """How many lines ``|n_0 f_s + Σ_k n_k b_k|`` (``n_bases`` bases b_k besides f_s, Σ|n| ≤ ``order``, some
    n_k ≠ 0 for k ≥ 1, one per ± pair) the commensurability set holds, without building it.

    The integer points of Z^d with L1 norm ≤ n number D(d, n) = Σ_i 2^i C(d, i) C(n, i) (choose the i non-zero
    coordinates and their signs, then a composition of at most n into i positive parts); removing the 2n + 1
    pure multiples of f_s and halving for the ± pairs gives the count.
    Source: the cross-polytope lattice-point count (Ehrhart polynomial of the L1 ball).
    Tested in: tests/test_lines.py::test_combination_line_count_matches_the_enumeration
    """
    d, n = int(n_bases) + 1, int(order)
    D = sum(2 ** i * math.comb(d, i) * math.comb(n, i) for i in range(min(d, n) + 1))
    return (D - (2 * n + 1)) // 2


def _integer(name, value, lo, hi=None):
    if isinstance(value, bool) or not isinstance(value, int) or value < lo or (hi is not None and value > hi):
        rng = f">= {lo}" if hi is None else f"in [{lo}, {hi}]"
        raise ConfigError(f"{name}: must be an integer {rng}, got {value!r}")


def validate_design(d: DesignConfig) -> None:
    """The design section: ordered bounds (spin rate > 0, C's moments > 0), equal transverse bounds when
    ``axisymmetric``, positive record lengths, optimiser settings and the design-space grid within bounds."""
    vector("design.spin_rate_hz_range", d.spin_rate_hz_range, 2)
    lo, hi = d.spin_rate_hz_range
    if not 0 < lo <= hi:
        raise ConfigError(f"design.spin_rate_hz_range: must be [lo, hi] with 0 < lo <= hi, got {d.spin_rate_hz_range}")
    vector("design.inertia_C_min_kg_m2", d.inertia_C_min_kg_m2)
    vector("design.inertia_C_max_kg_m2", d.inertia_C_max_kg_m2)
    for v in d.inertia_C_min_kg_m2:
        positive("design.inertia_C_min_kg_m2", v)
    for i, (a, b) in enumerate(zip(d.inertia_C_min_kg_m2, d.inertia_C_max_kg_m2)):
        if b < a:
            raise ConfigError(f"design.inertia_C_max_kg_m2: [{i}] = {b} is below design.inertia_C_min_kg_m2[{i}] = {a}")
    for name in ("inertia_C_min_kg_m2", "inertia_C_max_kg_m2"):
        v = getattr(d, name)
        if d.axisymmetric and v[1] != v[2]:
            raise ConfigError(f"design.{name}: with design.axisymmetric the y and z bounds must be equal, got {v}")
    nonnegative("design.min_torsion_hz", d.min_torsion_hz)
    for v in d.record_lengths_s:
        positive("design.record_lengths_s", v)
    _integer("design.precession_order", d.precession_order, 1, 64)
    _integer("design.seed", d.seed, 0, 2 ** 32 - 1)
    _integer("design.maxiter", d.maxiter, 1)
    _integer("design.popsize", d.popsize, 2)
    _integer("design.polish_evaluations", d.polish_evaluations, 0)
    nonnegative("design.tie_tolerance_rel", d.tie_tolerance_rel)
    positive("design.distinct_rel", d.distinct_rel)
    positive("design.nonlinearity_length_m", d.nonlinearity_length_m)
    _integer("design.resonance_order", d.resonance_order, 1, 64)
    nonnegative("design.resonance_exclusion_bins", d.resonance_exclusion_bins)
    # the map's elastic modes are cubic interpolants of the Drake linearisations at the nodes: 4 per axis at least
    for name, least, lim in (("map_points", 2, MAX_DESIGN_MAP_POINTS), ("map_nodes", 4, MAX_DESIGN_MAP_NODES)):
        v = getattr(d, name)
        if len(v) != 2:
            raise ConfigError(f"design.{name}: must be [n_spin, n_ratio], got {v}")
        for n in v:
            _integer(f"design.{name}", n, least)
        if v[0] * v[1] > lim:
            raise ConfigError(f"design.{name}: at most {lim} points in all, got {v[0]} x {v[1]}")
