"""What a sweep is made of: its cases, their seeds and the configuration each case runs.

A :class:`Case` is plain data (its sweep's name, its index, an overrides dict, a seed), so it crosses process
boundaries as it is.  The builders (:func:`grid_sweep`, :func:`cm_offset_sweep`, :func:`monte_carlo_sweep`)
check every parameter name and value once, in the driver; :func:`apply_overrides` turns a case's overrides into
a validated :class:`~eptest_drake.config.Config` and :func:`effective_config` adds the sweep's simulation
settings and the case seed: that configuration is what a case runs and what its store key hashes.

Sweep parameters (:data:`SWEEP_PARAMETERS`): the release angular-rate error perpendicular to the spin axis
(magnitude ``rate_error_deg_s`` and direction ``rate_error_direction_deg`` in the Cy–Cz plane, from Cy towards
Cz), the CM offsets of the proof masses A and B (per component, in the body's frame), and the package inertia
ratio (``inertia_scale_Cx``, a factor on the case's I_x).  Any scalar configuration field can also be
overridden by its dotted path (``"budget.end_of_scale_m"``), and an element of a list field by its index
(``"detector.C.inertia_kg_m2[0]"``).
"""

from __future__ import annotations

import copy
import dataclasses
import functools
import itertools
import json
import math
import re
import zlib
from dataclasses import dataclass, field
from typing import Dict, List, Optional, Sequence

import numpy as np
from pydrake.systems.analysis import SimulatorConfig

from eptest_drake.config import Config, ConfigError, load_config, validate, validate_draws

__all__ = ["SweepError", "SWEEP_PARAMETERS", "DEG", "Case", "Sweep", "case_seed", "check_parameter",
           "grid_sweep", "cm_offset_sweep", "monte_carlo_sweep", "apply_overrides", "effective_config"]

DEG = math.pi / 180.0


class SweepError(ConfigError):
    """Bad sweep input (unknown parameter, bad worker count, bad value); the message names the field."""


#: sweep parameter → meaning (units in the name).  Values are floats.
SWEEP_PARAMETERS: Dict[str, str] = {
    "rate_error_deg_s": "magnitude of the release angular-rate error perpendicular to Cx [deg/s] "
                        "(keeps the base direction, or Cy if the base error is zero)",
    "rate_error_direction_deg": "direction of that error in the Cy-Cz plane, from Cy towards Cz [deg]",
    "cm_offset_A_x_m": "A's CM offset, x component in A [m]",
    "cm_offset_A_y_m": "A's CM offset, y component in A [m]",
    "cm_offset_A_z_m": "A's CM offset, z component in A [m]",
    "cm_offset_B_x_m": "B's CM offset, x component in B [m]",
    "cm_offset_B_y_m": "B's CM offset, y component in B [m]",
    "cm_offset_B_z_m": "B's CM offset, z component in B [m]",
    "inertia_scale_Cx": "factor on the case C's I_x (changes the package inertia ratio I_x/I_t)",
}


@dataclass(frozen=True)
class Case:
    """One free fall: ``sweep`` (its sweep's name), ``index`` (within the sweep), ``overrides`` (sweep
    parameter or dotted config path → value), ``seed`` (from :func:`case_seed`)."""
    sweep: str
    index: int
    overrides: dict
    seed: int


@dataclass
class Sweep:
    """A named list of cases (``kind``: ``"grid"`` or ``"monte_carlo"``; ``axes``: the grid's parameter →
    values, in product order)."""
    name: str
    kind: str
    cases: List[Case]
    axes: Dict[str, list] = field(default_factory=dict)


def case_seed(sweep_seed: int, sweep_name: str, index: int) -> int:
    """Deterministic per-case seed (a 32-bit integer) from the sweep seed, the sweep's name and the case index:
    the first word of NumPy's ``SeedSequence([seed mod 2^32, crc32(name), index])``."""
    ss = np.random.SeedSequence([int(sweep_seed) & 0xFFFFFFFF, zlib.crc32(sweep_name.encode()), int(index)])
    return int(ss.generate_state(1, dtype=np.uint32)[0])


def check_parameter(name: str) -> None:
    """Raise :class:`SweepError` (one line, naming it) unless ``name`` is a sweep parameter or an existing
    dotted config field."""
    if name in SWEEP_PARAMETERS:
        return
    if "." in name:
        _config_field_path(Config(), name, check_index=False)    # raises naming the path
        return
    raise SweepError(f"sweep parameter {name!r}: unknown (known: {', '.join(SWEEP_PARAMETERS)}, "
                     f"or a dotted config field such as budget.end_of_scale_m)")


def _check_value(name, v) -> float:
    try:
        f = float(v)
    except (TypeError, ValueError):
        raise SweepError(f"sweep parameter {name!r}: value must be a number, got {v!r}") from None
    if not math.isfinite(f):
        raise SweepError(f"sweep parameter {name!r}: value must be finite, got {v!r}")
    return f


def grid_sweep(name: str, axes: Dict[str, Sequence[float]], *, seed: int, base: Optional[dict] = None,
               dedupe_zero_rate: bool = True) -> Sweep:
    """The Cartesian product of ``axes`` (parameter → values; the last axis varies fastest), each case with
    ``base`` overrides added.  With ``dedupe_zero_rate``, a zero ``rate_error_deg_s`` is kept once whatever
    the direction (the direction of a zero vector is meaningless).  Raises :class:`SweepError` for unknown
    parameters or non-numeric values."""
    base = dict(base or {})
    for k in list(axes) + list(base):
        check_parameter(k)
    axes = {k: [_check_value(k, v) for v in vals] for k, vals in axes.items()}
    for k, vals in axes.items():
        if not vals:
            raise SweepError(f"sweep parameter {k!r}: empty list of values")
    combos, seen = [], set()
    for values in itertools.product(*axes.values()):
        ov = dict(base)
        ov.update(zip(axes.keys(), values))
        if dedupe_zero_rate and ov.get("rate_error_deg_s", None) == 0.0 and "rate_error_direction_deg" in ov:
            key = tuple(sorted((k, v) for k, v in ov.items() if k != "rate_error_direction_deg"))
            if key in seen:
                continue
            seen.add(key)
            ov["rate_error_direction_deg"] = 0.0
        combos.append(ov)
    cases = [Case(name, i, ov, case_seed(seed, name, i)) for i, ov in enumerate(combos)]
    return Sweep(name=name, kind="grid", cases=cases, axes=axes)


def cm_offset_sweep(name: str, body: str, magnitudes: Sequence[float], directions: Sequence[Sequence[float]], *,
                    seed: int, base: Optional[dict] = None) -> Sweep:
    """CM offset of proof mass ``body`` (``"A"`` or ``"B"``) = magnitude × unit direction (in the body's
    frame), for every direction (outer loop) and magnitude (inner loop); the three components are set, so the
    body's configured offset is replaced; the other body keeps its own."""
    if body not in ("A", "B"):
        raise SweepError(f"sweep.cm_offset_body: must be A or B, got {body!r}")
    mags = [_check_value("cm_offset_m", m) for m in magnitudes]
    if any(m < 0 for m in mags):
        raise SweepError(f"sweep.cm_offset_m: every value must be >= 0, got {list(magnitudes)}")
    combos = []
    for i, d in enumerate(directions):
        u = np.asarray([_check_value(f"cm_offset_directions[{i}]", c) for c in d], float)
        if u.shape != (3,) or not np.linalg.norm(u) > 0:
            raise SweepError(f"sweep.cm_offset_directions[{i}]: must be a non-zero 3-vector, got {list(d)}")
        u = u / np.linalg.norm(u)
        for m in mags:
            ov = dict(base or {})
            ov.update({f"cm_offset_{body}_{c}_m": float(m * u[j]) for j, c in enumerate("xyz")})
            combos.append(ov)
    cases = [Case(name, i, ov, case_seed(seed, name, i)) for i, ov in enumerate(combos)]
    return Sweep(name=name, kind="grid", cases=cases,
                 axes={"cm_offset_direction": [list(map(float, d)) for d in directions], "cm_offset_m": mags})


def monte_carlo_sweep(name: str, n: int, *, seed: int, rate_sigma_deg_s: float, cm_sigma_m: float,
                      inertia_halfwidth: float, base: Optional[dict] = None) -> Sweep:
    """``n`` seeded draws; case i uses only its own generator (seeded by :func:`case_seed`), so a draw does not
    depend on ``n`` or on the order of evaluation.  Per case: rate-error components about Cy and Cz each
    N(0, σ_rate²) [deg/s] (so the magnitude is Rayleigh-distributed); each CM-offset component of A and B
    N(0, σ_cm²) [m]; C's I_x factor uniform in 1 ± ``inertia_halfwidth``."""
    if int(n) != n or n < 0:
        raise SweepError(f"sweep.mc_cases: must be an integer >= 0, got {n}")
    base = dict(base or {})
    for k in base:
        check_parameter(k)
    cases = []
    for i in range(int(n)):
        s = case_seed(seed, name, i)
        rng = np.random.default_rng(s)
        wy, wz = rng.normal(0.0, rate_sigma_deg_s, 2)
        cm = rng.normal(0.0, cm_sigma_m, 6)
        scale = 1.0 + rng.uniform(-inertia_halfwidth, inertia_halfwidth)
        ov = dict(base)
        ov.update({"rate_error_deg_s": float(math.hypot(wy, wz)),
                   "rate_error_direction_deg": float(math.degrees(math.atan2(wz, wy))),
                   "inertia_scale_Cx": float(scale)})
        for j, (b, c) in enumerate(itertools.product("AB", "xyz")):
            ov[f"cm_offset_{b}_{c}_m"] = float(cm[j])
        cases.append(Case(name, i, ov, s))
    return Sweep(name=name, kind="monte_carlo", cases=cases)


# ---------------------------------------------------------------------------------------------- configs
_SEGMENT = re.compile(r"^([A-Za-z_]\w*)((?:\[\d+\])*)$")


def _get(container, key):
    return getattr(container, key) if isinstance(key, str) else container[key]


def _config_field_path(cfg, path: str, *, check_index: bool = True):
    """(container, key) of a dotted config path: a dataclass and an attribute name, or a list and an index for
    an element path such as ``detector.C.inertia_kg_m2[0]``; raises naming the path if it does not exist
    (with ``check_index`` false an index beyond the list's end ends the check and gives None)."""
    obj = cfg
    parts = path.split(".")
    for i, p in enumerate(parts):
        m = _SEGMENT.match(p)
        if not (m and dataclasses.is_dataclass(obj) and m.group(1) in {f.name for f in dataclasses.fields(obj)}):
            raise SweepError(f"sweep parameter {path!r}: unknown config field "
                             f"({'.'.join(parts[:i + 1])} does not exist)")
        container, key = obj, m.group(1)
        for k in (int(v) for v in re.findall(r"\[(\d+)\]", m.group(2))):
            val = _get(container, key)
            if not isinstance(val, list):
                raise SweepError(f"sweep parameter {path!r}: {'.'.join(parts[:i] + [p])} indexes a field that is "
                                 f"not a list")
            if k >= len(val):
                if not check_index:
                    return None          # the rest of the path is checked on the config it is applied to
                raise SweepError(f"sweep parameter {path!r}: index [{k}] out of range (the list has {len(val)} "
                                 f"entries)")
            container, key = val, k
        if i == len(parts) - 1:
            return container, key
        obj = _get(container, key)


def _set_dotted(cfg: Config, path: str, v) -> None:
    """Set a dotted config field or list element, coerced to the type of its current value (bool, int,
    float)."""
    obj, attr = _config_field_path(cfg, path)
    cur = _get(obj, attr)
    if isinstance(cur, bool) or isinstance(v, bool):
        v = bool(v)
    elif isinstance(cur, int) and not isinstance(cur, bool):
        if float(v) != int(v):
            raise SweepError(f"sweep parameter {path!r}: must be an integer, got {v!r}")
        v = int(v)
    elif isinstance(cur, float):
        v = float(v)
    if isinstance(attr, str):
        setattr(obj, attr, v)
    else:
        obj[attr] = v


def _set_rate_error(cfg: Config, ov: dict) -> None:
    """Release rate error ω = (ω_x, |ω_⊥| cos θ, |ω_⊥| sin θ) [rad/s] in C, from the magnitude/direction
    overrides (each kept from the base vector if not overridden; ω_x untouched)."""
    rel = cfg.release
    wx, wy, wz = (float(c) for c in rel.rate_error_rad_s)
    mag = math.hypot(wy, wz)
    ang = math.atan2(wz, wy) if mag > 0 else 0.0
    if "rate_error_deg_s" in ov:
        mag = ov["rate_error_deg_s"] * DEG
        if mag < 0:
            raise SweepError(f"sweep parameter 'rate_error_deg_s': must be >= 0, got {ov['rate_error_deg_s']}")
    if "rate_error_direction_deg" in ov:
        ang = ov["rate_error_direction_deg"] * DEG
    rel.rate_error_rad_s = [wx, mag * math.cos(ang), mag * math.sin(ang)]


def apply_overrides(cfg: Config, overrides: dict, *, check=None) -> Config:
    """A new :class:`Config` with the sweep parameters and dotted-path overrides applied (``cfg`` untouched);
    validated (``check``: the validation to run, default the whole case's).  Raises :class:`SweepError` (one
    line, naming the parameter) for unknown names or bad values."""
    cfg = copy.deepcopy(cfg)
    for k in overrides:
        check_parameter(k)
    ov = {k: v for k, v in overrides.items()}
    for k, v in list(ov.items()):
        if not isinstance(v, (list, tuple, str, bool)):
            ov[k] = _check_value(k, v)
    # dotted paths first, so named parameters act on the overridden base
    for k, v in ov.items():
        if "." in k:
            _set_dotted(cfg, k, v)
    if "rate_error_deg_s" in ov or "rate_error_direction_deg" in ov:
        _set_rate_error(cfg, ov)
    for b in ("A", "B"):
        body = getattr(cfg.detector, b)
        for j, ck in enumerate(f"cm_offset_{b}_{c}_m" for c in "xyz"):
            if ck in ov:
                p = list(body.p_BoBcm_B_m)
                p[j] = float(ov[ck])
                body.p_BoBcm_B_m = p
    if "inertia_scale_Cx" in ov:
        s = ov["inertia_scale_Cx"]
        if s <= 0:
            raise SweepError(f"sweep parameter 'inertia_scale_Cx': must be > 0, got {s}")
        I = list(cfg.detector.C.inertia_kg_m2)
        I[0] = I[0] * s
        cfg.detector.C.inertia_kg_m2 = I
    try:
        (check or _validate_case)(cfg)
    except SweepError:
        raise
    except ConfigError as e:
        raise SweepError(f"overrides {json.dumps(overrides, sort_keys=True)} give a bad config: {e}") from None
    return cfg


#: the overrides of a fall's draws (a campaign fall, a rate-error or CM-offset sweep case): a case with these only
#: is its validated base plus draws, and only the draws are checked (:func:`~eptest_drake.config.validate_draws`)
DRAW_OVERRIDES = frozenset(["rate_error_deg_s", "rate_error_direction_deg", "release.spin_phase_deg",
                            "simulation.eta", "noise.active"]
                           + [f"cm_offset_{b}_{c}_m" for b in "AB" for c in "xyz"]
                           + [f"gravity.p_KB_K_m[{j}]" for j in range(3)])


def _with_sweep_settings(cfg: Config) -> Config:
    """``cfg`` with the sweep's simulation settings (``sweep.duration_s`` when > 0, ``sweep.integrator``/``step_s``
    when set, the two gravity flags), in place."""
    sw, sim = cfg.sweep, cfg.simulation
    if sw.duration_s > 0:
        sim.duration_s = float(sw.duration_s)
    if sw.integrator:      # a known scheme: checked with the configuration
        sim.simulator = SimulatorConfig(integration_scheme=sw.integrator, max_step_size=float(sw.step_s),
                                        accuracy=sim.simulator.accuracy, use_error_control=False)
    sim.include_capsule_gravity = bool(sw.include_capsule_gravity)
    sim.include_earth_gradient = bool(sw.include_earth_gradient)
    return cfg


@functools.lru_cache(maxsize=4)
def _validated_case_base(config_yaml: str) -> Config:
    """The base of a run's cases with the sweep's simulation settings, loaded and validated whole once per
    process (callers copy it)."""
    cfg = _with_sweep_settings(load_config(text=config_yaml))
    _validate_case(cfg)
    return cfg


def effective_config(config_yaml: str, overrides: dict, seed: int) -> Config:
    """The configuration a case runs: the base YAML, its overrides, then the sweep's simulation settings
    (``sweep.duration_s`` when > 0, ``sweep.integrator``/``step_s`` when set, the two gravity flags) and the
    case seed as the sensor-noise seed.  A case whose overrides are draws only (:data:`DRAW_OVERRIDES`) is the
    base validated once per process plus its draws, and only the draws are checked; any other case is
    validated whole.

    Tested in: tests/test_campaign.py::test_a_fall_from_a_validated_base_checks_only_its_draws
    """
    if set(overrides) <= DRAW_OVERRIDES:
        cfg = apply_overrides(_validated_case_base(config_yaml), overrides, check=lambda c: None)
        cfg.sensor.noise_seed = int(seed)
        try:
            validate_draws(cfg)
        except ConfigError as e:
            raise SweepError(f"overrides {json.dumps(overrides, sort_keys=True)} give a bad config: {e}") from None
        return cfg
    cfg = _with_sweep_settings(apply_overrides(load_config(text=config_yaml), overrides))
    cfg.sensor.noise_seed = int(seed)
    _validate_case(cfg)
    return cfg


def _validate_case(cfg: Config) -> None:
    """:func:`validate` for a case's config: the sweep's grid of inertia factors is checked against the base
    case's inertia (in the driver), not against a case whose I_x has already been scaled."""
    validate(dataclasses.replace(cfg, sweep=dataclasses.replace(cfg.sweep, inertia_scale_Cx=[1.0])), sweep_case=True)
