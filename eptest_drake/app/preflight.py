"""What one command needs of a valid configuration beyond what every command needs, checked by the CLI after
the configuration is loaded and before any work (one ``error:`` line, exit 2, nothing written):

- ``sweep`` (the default sweeps) and ``report``: the sweep section's grids against the detector, the release
  and the sampling (:func:`~eptest_drake.config.validate_sweep_grid`); ``config`` reports a failure of these
  as a warning only, since no other command runs the grids;
- ``simulate``, ``budget``, ``campaign``, ``report`` and ``golden``: a package with a precession line (not
  spinning about its intermediate principal axis);
- ``budget``, ``report`` and ``golden``: a record long enough to tell λ from f_s for the budget; ``campaign``,
  ``report`` and ``golden``: the same for the campaign's falls (the linear analysis, about a second, once);
- ``tolerances``: the same for its falls, and every tolerance's ±2h step within the valid configuration.
"""

from __future__ import annotations

from eptest_drake.analysis.budget import BUDGET_REFUSAL
from eptest_drake.analysis.fall_analysis import precession_line_hz, record_length_refusal
from eptest_drake.analysis.linear_analysis import linear_analysis
from eptest_drake.config import Config, ConfigError, intermediate_axis_message, validate_sweep_grid

from .commands.campaign import check_record as check_campaign_record
from .commands.tolerances import check as check_tolerances

__all__ = ["check", "config_warnings"]

_PRECESSION = ("simulate", "budget", "campaign", "report", "golden", "tolerances")
_BUDGET = ("budget", "report")
_CAMPAIGN = ("campaign", "report", "golden")


def config_warnings(cfg: Config) -> list:
    """The warnings ``config`` prints: a sweep grid that ``sweep`` and ``report`` would refuse."""
    try:
        validate_sweep_grid(cfg)
    except ConfigError as e:
        return [f"{' '.join(str(e).split())} (sweep and report refuse this grid)"]
    return []


def check(command: str, cfg: Config, scan: bool = False) -> None:
    """Refuse (:class:`ConfigError`, one line naming the field) what ``command`` cannot run on ``cfg`` (see the
    module docstring); ``scan``: a ``sweep --param`` scan, which runs no default grid."""
    if command == "report" or (command == "sweep" and not scan):
        validate_sweep_grid(cfg)
    if command not in _PRECESSION:
        return
    msg = intermediate_axis_message(cfg)
    if msg:
        raise ConfigError(f"{msg}: a fall's lines and EP estimate need a precession line")
    if command == "tolerances":
        check_tolerances(cfg)
        return
    if command not in _BUDGET + _CAMPAIGN:
        return
    la = linear_analysis(cfg)
    if command in ("budget", "report"):
        why = record_length_refusal(cfg, cfg.simulation.duration_s, precession_line_hz(cfg, la))
        if why:
            raise ConfigError(why + BUDGET_REFUSAL)
    if command in _CAMPAIGN:
        check_campaign_record(cfg, la)
