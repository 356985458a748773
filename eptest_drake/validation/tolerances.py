"""Load-time checks of the ``tolerances`` section (called by :func:`eptest_drake.config.validate`; each refusal
one line naming the field).  Whether each tolerance's finite-difference steps keep the configuration valid is
checked when the command builds its falls, before any runs (``eptest-drake tolerances``).

Limits: :data:`MAX_TOLERANCES` (each tolerance costs four falls and one per pair it is in),
:data:`MAX_TOLERANCE_FALLS`, :data:`MAX_SOBOL_SAMPLES`, :data:`MAX_ALLOCATION_DRAWS`.
"""

from __future__ import annotations

import dataclasses
import math
import re

from eptest_drake.schema.sections import Config, ConfigError

__all__ = ["validate_tolerances", "field_value", "tolerance_falls", "TOLERANCE_KINDS", "MAX_TOLERANCES",
           "MAX_TOLERANCE_FALLS", "MAX_SOBOL_SAMPLES", "MAX_ALLOCATION_DRAWS"]

#: The distributions a tolerance may have about its nominal value.
TOLERANCE_KINDS = ("normal", "uniform")
#: Resource bounds: tolerances, falls of one run (nominal, four per tolerance, one per pair, the check draws).
MAX_TOLERANCES = 40
MAX_TOLERANCE_FALLS = 2000
#: SALib's base sample (surrogate evaluations only: N (D + 2) of them) and the surrogate draws of the quantiles.
MAX_SOBOL_SAMPLES = 2 ** 20
MAX_ALLOCATION_DRAWS = 10 ** 7

_SEGMENT = re.compile(r"^([A-Za-z_]\w*)((?:\[\d+\])*)$")


def field_value(cfg: Config, path: str):
    """The value of the dotted configuration field ``path`` (a list element by index, ``detector.C.
    inertia_kg_m2[0]``), or raise :class:`ConfigError` naming ``path`` when it does not exist."""
    obj = cfg
    for part in path.split("."):
        m = _SEGMENT.match(part)
        if not (m and dataclasses.is_dataclass(obj) and m.group(1) in {f.name for f in dataclasses.fields(obj)}):
            raise ConfigError(f"no configuration field {path!r} ({part!r} does not exist there)")
        obj = getattr(obj, m.group(1))
        for k in (int(v) for v in re.findall(r"\[(\d+)\]", m.group(2))):
            if not isinstance(obj, list) or k >= len(obj):
                raise ConfigError(f"no configuration field {path!r} (index [{k}] beyond its list)")
            obj = obj[k]
    return obj


def tolerance_falls(cfg: Config) -> int:
    """The falls one run of the section takes: the nominal one, four per tolerance (±h, ±2h), one per pair and
    the check draws."""
    t = cfg.tolerances
    n = len(t.parameters)
    pairs = len(t.pairs) if t.pairs else n * (n - 1) // 2
    return 1 + 4 * n + pairs + int(t.check_draws)


def _integer(name, v, lo, hi):
    if isinstance(v, bool) or not isinstance(v, int) or not lo <= v <= hi:
        raise ConfigError(f"{name}: must be an integer in [{lo}, {hi}], got {v!r}")


def validate_tolerances(cfg: Config) -> None:
    """Every field of ``cfg.tolerances``: each tolerance a numeric configuration field (not a list, not a flag),
    listed once, of a known kind, with a width > 0 and a step >= 0; each pair two distinct listed paths, listed
    once; the allocation in (0, 1); the sizes within their bounds."""
    t = cfg.tolerances
    if not 1 <= len(t.parameters) <= MAX_TOLERANCES:
        raise ConfigError(f"tolerances.parameters: between 1 and {MAX_TOLERANCES} tolerances, got {len(t.parameters)}")
    seen = set()
    for i, p in enumerate(t.parameters):
        where = f"tolerances.parameters[{i}]"
        try:
            v = field_value(cfg, p.path)
        except ConfigError as e:
            raise ConfigError(f"{where}.path: {e}") from None
        if isinstance(v, bool) or not isinstance(v, (int, float)):
            raise ConfigError(f"{where}.path: {p.path} is not a numeric field (it holds {v!r}); name one element, "
                              f"e.g. {p.path}[0]" if isinstance(v, list) else
                              f"{where}.path: {p.path} is not a numeric field (it holds {v!r})")
        if isinstance(v, int):
            raise ConfigError(f"{where}.path: {p.path} is an integer field; a tolerance moves a continuous one")
        if p.path in seen:
            raise ConfigError(f"{where}.path: {p.path} is listed twice")
        seen.add(p.path)
        if p.kind not in TOLERANCE_KINDS:
            raise ConfigError(f"{where}.kind: must be one of {', '.join(TOLERANCE_KINDS)}, got {p.kind!r}")
        if not (math.isfinite(p.width) and p.width > 0):
            raise ConfigError(f"{where}.width: must be > 0, got {p.width}")
        if not (math.isfinite(p.step) and p.step >= 0):
            raise ConfigError(f"{where}.step: must be >= 0 (0: the width), got {p.step}")
    pairs = set()
    for i, pair in enumerate(t.pairs):
        if len(pair) != 2 or pair[0] == pair[1] or not set(pair) <= seen:
            raise ConfigError(f"tolerances.pairs[{i}]: must be two distinct paths of tolerances.parameters, got "
                              f"{list(pair)}")
        key = frozenset(pair)
        if key in pairs:
            raise ConfigError(f"tolerances.pairs[{i}]: the pair {list(pair)} is listed twice")
        pairs.add(key)
    if not (math.isfinite(t.allocation_eta) and 0 < t.allocation_eta < 1):
        raise ConfigError(f"tolerances.allocation_eta: must be in (0, 1), got {t.allocation_eta}")
    if not (math.isfinite(t.duration_s) and t.duration_s >= 0):
        raise ConfigError(f"tolerances.duration_s: must be >= 0 (0: simulation.duration_s), got {t.duration_s}")
    if not (math.isfinite(t.linearity_rtol) and 0 < t.linearity_rtol <= 1):
        raise ConfigError(f"tolerances.linearity_rtol: must be in (0, 1], got {t.linearity_rtol}")
    if not (math.isfinite(t.eta_floor) and 0 <= t.eta_floor < 1e-6):
        raise ConfigError(f"tolerances.eta_floor: must be in [0, 1e-6), got {t.eta_floor}")
    n = t.sobol_samples
    _integer("tolerances.sobol_samples", n, 64, MAX_SOBOL_SAMPLES)
    if n & (n - 1):
        raise ConfigError(f"tolerances.sobol_samples: must be a power of 2 (SALib's Sobol' sequence), got {n}")
    _integer("tolerances.allocation_draws", t.allocation_draws, 1000, MAX_ALLOCATION_DRAWS)
    _integer("tolerances.check_draws", t.check_draws, 0, 100)
    _integer("tolerances.seed", t.seed, 0, 2 ** 63 - 1)
    if tolerance_falls(cfg) > MAX_TOLERANCE_FALLS:
        raise ConfigError(f"tolerances.parameters: {tolerance_falls(cfg)} falls in one run, more than "
                          f"{MAX_TOLERANCE_FALLS}; list fewer tolerances or pairs")
