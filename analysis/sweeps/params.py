"""Scans of any numeric configuration field: ``PATH=START:STOP:N`` specifications, their grids and the sweep of
their Cartesian product (``eptest-drake sweep --param …``).

PATH is a dotted field of the configuration (``budget.end_of_scale_m``) or an element of a list field by its
index (``detector.C.inertia_kg_m2[0]``, ``detector.suspension_A.attachment_points_m[1][2]``); the field must be a
number (float or integer; booleans and strings are not scanned).  The grid is ``numpy.linspace(START, STOP, N)``
or, with ``log``, ``numpy.geomspace`` (START and STOP of one sign, non-zero); an integer field takes only grids of
integers.  Every case of the product is applied to the base configuration and validated here, in the driver,
before anything runs, so a grid that leaves a field's valid range is refused with one line that names the
option and the value.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass
from typing import List, Sequence

import numpy as np

from eptest_drake.config import Config

from .cases import Sweep, SweepError, _config_field_path, _get, apply_overrides, grid_sweep

__all__ = ["ParamAxis", "MAX_SCAN_CASES", "parse_param", "scan_sweep"]

#: Resource bound on one scan (the product of the grids).
MAX_SCAN_CASES = 10_000

_SPEC = re.compile(r"^\s*([^=\s]+)\s*=\s*([^:]+):([^:]+):([^:]+)\s*$")


@dataclass(frozen=True)
class ParamAxis:
    """One scanned field: ``path``, its grid ``values``, ``integer`` (an integer field), ``log`` (geometric grid)
    and ``spec`` (the option as given)."""
    path: str
    values: List[float]
    integer: bool
    log: bool
    spec: str

    def to_dict(self) -> dict:
        return {"path": self.path, "values": list(self.values), "integer": self.integer, "log": self.log,
                "spec": self.spec}


def _err(spec: str, msg: str) -> SweepError:
    return SweepError(f"--param {spec}: {msg}")


def parse_param(spec: str, cfg: Config, *, log: bool = False) -> ParamAxis:
    """Parse ``PATH=START:STOP:N`` against ``cfg``; raises :class:`~.cases.SweepError` (one line, naming the
    option) for a bad form, an unknown or non-numeric field, a non-integer N < 1, non-finite bounds, a
    geometric grid through zero, or non-integer values of an integer field."""
    m = _SPEC.match(spec or "")
    if not m:
        raise _err(spec, "must be PATH=START:STOP:N (e.g. release.spin_rate_hz=0.2:0.5:7)")
    path, a, b, n = m.groups()
    try:
        obj, key = _config_field_path(cfg, path)
    except SweepError as e:
        raise _err(spec, str(e).split(": ", 1)[1]) from None
    cur = _get(obj, key)
    if isinstance(cur, list):
        raise _err(spec, f"{path} is a list of {len(cur)} values; scan one element, e.g. {path}[0]")
    if isinstance(cur, bool) or not isinstance(cur, (int, float)):
        raise _err(spec, f"{path} is not a numeric field (it holds {cur!r})")
    try:
        start, stop = float(a), float(b)
    except ValueError:
        raise _err(spec, f"START and STOP must be numbers, got {a!r} and {b!r}") from None
    if not (math.isfinite(start) and math.isfinite(stop)):
        raise _err(spec, "START and STOP must be finite")
    try:
        count = int(n)
    except ValueError:
        raise _err(spec, f"N must be an integer, got {n!r}") from None
    if count < 1 or (count == 1 and start != stop):
        raise _err(spec, f"N must be >= 2 (or 1 with START = STOP), got {count}")
    if log and (start == 0 or stop == 0 or (start > 0) != (stop > 0)):
        raise _err(spec, f"--log needs START and STOP non-zero and of one sign, got {start:g} and {stop:g}")
    vals = np.geomspace(start, stop, count) if log else np.linspace(start, stop, count)
    integer = isinstance(cur, int)
    if integer:
        if not np.all(vals == np.round(vals)):
            raise _err(spec, f"{path} is an integer field; the grid {np.round(vals, 4).tolist()} is not")
        vals = np.round(vals)
    return ParamAxis(path=path, values=[float(v) for v in vals], integer=integer, log=bool(log), spec=spec)


def scan_sweep(cfg: Config, specs: Sequence[str], *, log: bool = False, name: str = "scan") -> tuple:
    """``(axes, sweep)``: the parsed :class:`ParamAxis` list and the :class:`~.cases.Sweep` of their product
    (the last axis varies fastest; case seeds from ``sweep.seed``).  Every case's configuration is built and
    validated here; the first invalid one raises a one-line :class:`~.cases.SweepError` naming its options."""
    if not specs:
        raise SweepError("--param: give at least one PATH=START:STOP:N")
    axes = [parse_param(s, cfg, log=log) for s in specs]
    seen = set()
    for ax in axes:
        if ax.path in seen:
            raise _err(ax.spec, f"{ax.path} is scanned twice")
        seen.add(ax.path)
    n = math.prod(len(ax.values) for ax in axes)
    if n > MAX_SCAN_CASES:
        raise SweepError(f"--param: the grid has {n} cases, more than {MAX_SCAN_CASES}; use fewer points")
    for ax in axes:                                   # each value alone, so the message names one option
        for v in ax.values:
            _check_case(cfg, {ax.path: v}, [ax])
    sweep: Sweep = grid_sweep(name, {ax.path: ax.values for ax in axes}, seed=cfg.sweep.seed,
                              dedupe_zero_rate=False)
    if len(axes) > 1:
        for c in sweep.cases:                         # and in combination
            _check_case(cfg, c.overrides, axes)
    return axes, sweep


def _check_case(cfg: Config, overrides: dict, axes: Sequence[ParamAxis]) -> None:
    try:
        apply_overrides(cfg, overrides)
    except SweepError as e:
        msg = " ".join(str(e).split())
        msg = msg.split(" give a bad config: ", 1)[-1]
        opts = " ".join(f"--param {ax.spec}" for ax in axes)
        vals = ", ".join(f"{k} = {v:g}" for k, v in overrides.items())
        raise SweepError(f"{opts}: {vals} leaves the valid range ({msg})") from None
