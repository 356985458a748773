"""Load-time checks of the ``common_mode`` section (called by :func:`eptest_drake.config.validate`; each refusal
one line naming the field).

Limits: :data:`MAX_RELATIVE_MISMATCH` (the transfer is computed for a mismatch, not for a different proof mass),
:data:`MAX_CM_MISMATCH_M`.
"""

from __future__ import annotations

import math

from eptest_drake.model.common_mode import RELATIVE_MISMATCHES
from eptest_drake.schema.sections import Config, ConfigError
from eptest_drake.validation.noise import draw_extent

__all__ = ["validate_common_mode", "MAX_RELATIVE_MISMATCH", "MAX_CM_MISMATCH_M", "MISMATCH_KINDS"]

#: The largest relative mismatch a draw may plausibly reach (|mean| + 6 widths for a normal): beyond it B is
#: another proof mass, not a mismatched twin.
MAX_RELATIVE_MISMATCH = 0.5
#: The largest CM mismatch a draw may plausibly reach [m] (a proof mass of a few centimetres).
MAX_CM_MISMATCH_M = 1e-2
#: The distributions a mismatch may take (a signed quantity: no Rayleigh magnitude).
MISMATCH_KINDS = ("fixed", "normal", "uniform")


def _finite(name: str, v) -> float:
    if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
        raise ConfigError(f"{name}: must be a finite number, got {v!r}")
    return float(v)


def validate_common_mode(cfg: Config) -> None:
    """``common_mode``: ``drag_g`` in [0, 1e-3) g, ``allocation_eta`` in (0, 1), ``seed`` an integer >= 0, each
    mismatch a fixed/normal/uniform distribution of finite mean, width >= 0 and plausible extent below
    :data:`MAX_RELATIVE_MISMATCH` (relative) or :data:`MAX_CM_MISMATCH_M` (the CM)."""
    c = cfg.common_mode
    drag = _finite("common_mode.drag_g", c.drag_g)
    if not 0.0 <= drag < 1e-3:
        raise ConfigError(f"common_mode.drag_g: a residual drag in [0, 1e-3) g (a freely falling package), got {drag:g}")
    a = _finite("common_mode.allocation_eta", c.allocation_eta)
    if not 0.0 < a < 1.0:
        raise ConfigError(f"common_mode.allocation_eta: a share of the goal in (0, 1), got {a:g}")
    if isinstance(c.seed, bool) or not isinstance(c.seed, int) or c.seed < 0:
        raise ConfigError(f"common_mode.seed: must be an integer >= 0 (a seed of NumPy's generator), got {c.seed!r}")
    for name in RELATIVE_MISMATCHES + ("cm_offset_m",):
        d = getattr(c.mismatch, name)
        where = f"common_mode.mismatch.{name}"
        if d.kind not in MISMATCH_KINDS:
            raise ConfigError(f"{where}.kind: must be one of {', '.join(MISMATCH_KINDS)} (a signed mismatch), "
                              f"got {d.kind!r}")
        _finite(f"{where}.mean", d.mean)
        if _finite(f"{where}.width", d.width) < 0:
            raise ConfigError(f"{where}.width: must be >= 0, got {d.width:g}")
        lim, unit = (MAX_CM_MISMATCH_M, " m") if name == "cm_offset_m" else (MAX_RELATIVE_MISMATCH, "")
        if draw_extent(d) >= lim:
            raise ConfigError(f"{where}: its draws reach {draw_extent(d):.3g}{unit} (|mean| + 6 widths for a normal), "
                              f"at least {lim:g}{unit}: a mismatch, not another proof mass")
