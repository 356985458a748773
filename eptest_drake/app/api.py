"""The Python front door: one call per command, each taking a configuration and returning a typed result.

    import eptest_drake as ep
    res = ep.simulate({"simulation": {"duration_s": 28.0, "eta": 1e-13}})
    print(res.eta, res.sigma)          # the EP estimate and its σ
    res.plot()                         # the spectrum of y_A − y_B
    print(res.to_json())               # what ``eptest-drake --json simulate`` prints

``config`` is a :class:`~eptest_drake.config.Config`, a (partial) dictionary, YAML text, the path of a YAML file
or the name of a shipped configuration (``"paper"``), each over the embedded default and validated in full
(a :class:`~eptest_drake.config.ConfigError` naming the field otherwise); None is the default.  The calls write
no file (the command line's commands are these calls followed by the writing of their files in ``--out``); a
campaign keeps its falls' store only when ``campaign.store_dir`` names one.  Each result's qualifications are
issued as :func:`warnings.warn` with category :class:`~eptest_drake.app.results.EptestWarning` (a record too
short for its estimate: :class:`~eptest_drake.app.results.RecordTooShortWarning`); ``progress`` is True (plain
lines and bars on stderr), False/None (silent) or a callable taking a line.
"""

from __future__ import annotations

import copy
from pathlib import Path
from typing import Any, Callable, Optional, Union

import yaml

from eptest_drake.config import Config, ConfigError, config_text, dump_config, load_config, shipped_configs, validate

from .commands import budget as _budget
from .commands import campaign as _campaign
from .commands import design as _design
from .commands import gravity as _gravity
from .commands import modes as _modes
from .commands import simulate as _simulate
from .progress import Progress
from .results import (
    BudgetResult,
    CampaignResult,
    DesignResult,
    EptestWarning,
    GravityResult,
    ModesResult,
    RecordTooShortWarning,
    SimulateResult,
    emit_warnings,
)

#: The calls, one per command.  A ``tolerances`` command gets its call here, in the same form (a function
#: ``tolerances(config=None, *, progress=True) -> TolerancesResult``, its result class in results.py).
__all__ = ["gravity", "modes", "simulate", "budget", "campaign", "design", "as_config", "EptestWarning",
           "RecordTooShortWarning"]

ConfigLike = Union[Config, dict, str, Path, None]


def as_config(config: ConfigLike = None) -> Config:
    """The validated :class:`~eptest_drake.config.Config` of ``config`` (see the module's docstring)."""
    if config is None:
        return load_config()
    if isinstance(config, Config):
        out = copy.deepcopy(config)
        validate(out)
        return out
    if isinstance(config, dict):
        return load_config(text=yaml.safe_dump(config, sort_keys=False))
    if isinstance(config, Path) or (isinstance(config, str) and "\n" not in config and ":" not in config):
        if isinstance(config, Path) or Path(config).exists() or config in shipped_configs():
            return load_config(text=config_text(config))
        raise ConfigError(f"config: no such file, and no shipped configuration named {config!r}")
    if isinstance(config, str):
        return load_config(text=config)
    raise ConfigError(f"config: a Config, a dict, YAML text or a path, got {type(config).__name__}")


def _sink(progress) -> Optional[Callable[[str], None]]:
    if progress is True:
        return Progress()
    if progress is False or progress is None:
        return None
    if callable(progress):
        return progress
    raise ValueError(f"progress: True, False, None or a callable, got {progress!r}")


def _quiet(progress):
    return progress or (lambda m: None)


def gravity(config: ConfigLike = None, *, progress: Any = True) -> GravityResult:
    """Capsule gravity per order at the worst location, spin harmonics, the A − B differential, the spherical
    multipole moments, the interior map and the detector's path (``eptest-drake gravity``)."""
    cfg = as_config(config)
    sink = _sink(progress)
    try:
        result, _ = _gravity.compute(cfg, progress=_quiet(sink))
    finally:
        getattr(sink, "close", lambda: None)()
    return GravityResult(result, dump_config(cfg))


def modes(config: ConfigLike = None) -> ModesResult:
    """Linearised modes at rest and at steady spin, precession and commensurability (``eptest-drake modes``)."""
    cfg = as_config(config)
    summary, _, analysis = _modes.compute(cfg)
    emit_warnings(summary["warnings"])
    return ModesResult(summary, dump_config(cfg), analysis=analysis, spin_rate_hz=float(cfg.release.spin_rate_hz))


def simulate(config: ConfigLike = None, *, duration_s: Optional[float] = None, eta: Optional[float] = None,
             progress: Any = True) -> SimulateResult:
    """The free fall of the full Diagram, its lines and the EP estimate (``eptest-drake simulate``);
    ``duration_s`` and ``eta`` override ``simulation.duration_s`` and ``simulation.eta`` (``--duration``,
    ``--eta``).  A record shorter than 2/(f_s − λ) warns with :class:`RecordTooShortWarning`: its estimate means
    nothing."""
    cfg = as_config(config)
    if duration_s is not None or eta is not None:
        cfg = copy.deepcopy(cfg)
        cfg.simulation.duration_s = cfg.simulation.duration_s if duration_s is None else float(duration_s)
        cfg.simulation.eta = cfg.simulation.eta if eta is None else float(eta)
        validate(cfg)
    sink = _sink(progress)
    try:
        result, rec, ana = _simulate.compute(cfg, progress=sink)
    finally:
        getattr(sink, "close", lambda: None)()
    emit_warnings(result["warnings"])
    return SimulateResult(result, dump_config(cfg), record=rec, analysis=ana)


def budget(config: ConfigLike = None, *, progress: Any = True) -> BudgetResult:
    """The error budget at the signal frequency, each term in g and as η (``eptest-drake budget``)."""
    cfg = as_config(config)
    sink = _sink(progress)
    try:
        b = _budget.compute(cfg, progress=_quiet(sink))
    finally:
        getattr(sink, "close", lambda: None)()
    emit_warnings(b.get("warnings"))
    return BudgetResult(b, dump_config(cfg))


def campaign(config: ConfigLike = None, *, falls: Optional[int] = None, eta: Optional[float] = None,
             noise: bool = True, workers: Optional[int] = None, scheduler: Optional[str] = None,
             progress: Any = True) -> CampaignResult:
    """N noisy falls on Dask and what they say about η (``eptest-drake campaign``); ``falls`` and ``eta``
    override ``campaign.falls`` and ``campaign.eta``; ``noise`` false: falls without the instrument's noise."""
    cfg = _campaign.with_options(as_config(config), falls, eta)
    sink = _sink(progress)
    store = Path(cfg.campaign.store_dir) if cfg.campaign.store_dir else None
    try:
        res = _campaign.compute(cfg, noise=noise, workers=workers, scheduler=scheduler, progress=sink, store=store)
    finally:
        getattr(sink, "close", lambda: None)()
    emit_warnings(res.get("warnings"))
    return CampaignResult(res, dump_config(cfg))


def design(config: ConfigLike = None, *, confirm: bool = True, progress: Any = True) -> DesignResult:
    """The spin rate and C's principal moments that maximise the commensurability margin, with the design space
    and (``confirm``) a confirming fall and budget (``eptest-drake design``)."""
    cfg = as_config(config)
    sink = _sink(progress)
    try:
        result, _ = _design.compute(cfg, confirm=confirm, progress=_quiet(sink))
    finally:
        getattr(sink, "close", lambda: None)()
    emit_warnings(result.get("warnings"))
    return DesignResult(result, dump_config(cfg))
