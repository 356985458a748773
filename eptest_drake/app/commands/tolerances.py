"""``eptest-drake tolerances [--workers N] [--scheduler ADDRESS]``: the release and construction tolerances
jointly (:mod:`eptest_drake.analysis.joint_tolerances`, ``docs/tolerances.md``): each tolerance's sensitivity
∂η̂/∂p from full falls (±h and ±2h), the interactions ∂²η̂/∂p_i∂p_j, the Sobol' indices of η̂ over the
``tolerances`` distributions (SALib, on the quadratic surrogate), the joint limits (one common factor on every
width, until the combined 95 % systematic meets ``tolerances.allocation_eta``) beside the one-at-a-time limits,
and the surrogate against full falls at joint draws.

The falls are cases of the sweeps' Dask engine and store (``tolerances.store_dir`` or
``<out>/tolerances_store``; resumable).  Outputs in ``out_dir``: ``tolerances.json`` (everything returned; strict
JSON with provenance) and ``tolerances.csv`` (one row per tolerance).
"""

from __future__ import annotations

import csv
from pathlib import Path
from typing import Callable, Optional

from eptest_drake.analysis import sweeps
from eptest_drake.analysis.fall_analysis import check_estimable
from eptest_drake.analysis.joint_tolerances import compute as compute_tolerances
from eptest_drake.analysis.sweeps.cases import apply_overrides
from eptest_drake.analysis.tolerance_falls import TOLERANCES_VERSION, case_overrides, steps, tolerance_base
from eptest_drake.config import Config, ConfigError, dump_config

from .. import jsonio
from ..outputs import atomic_open
from ..outputs import store_root as store_dir_of

__all__ = ["run", "compute", "check", "table", "FILES"]

FILES = ["tolerances.json", "tolerances.csv"]
#: The surrogate is trusted when it meets every check fall to this fraction of the allocation.
SURROGATE_TRUST = 0.1
_CSV = ["path", "unit", "kind", "width", "step", "sensitivity_eta_per_unit", "sensitivity_2h_eta_per_unit",
        "linear", "second_derivative_eta_per_unit2", "sobol_first", "sobol_total", "joint_limit",
        "one_at_a_time_limit"]


def check(cfg: Config, la: Optional[dict] = None) -> None:
    """Refuse (one line, before any fall) a package with no precession line, a fall too short to tell λ from
    f_s, and a tolerance whose ±2h step leaves the valid configuration."""
    check_estimable(cfg, "tolerances", "the tolerances' EP estimates", la)
    base = tolerance_base(cfg)
    h = steps(base)
    for i, p in enumerate(base.tolerances.parameters):
        for k in (2, -2):
            try:
                apply_overrides(base, case_overrides(base, {p.path: k * h[i]}))
            except ConfigError as e:
                raise ConfigError(f"tolerances.parameters[{i}].step: {p.path} moved by {k * h[i]:+g} leaves the "
                                  f"valid configuration ({' '.join(str(e).split())})") from None


def compute(cfg: Config, *, workers: Optional[int] = None, scheduler: Optional[str] = None,
            progress: Optional[Callable[[str], None]] = sweeps.stderr_progress, store=None) -> dict:
    """The joint tolerances of ``cfg`` (:func:`~eptest_drake.analysis.joint_tolerances.compute`, its falls kept in
    ``store``/<version>), writing nothing else."""
    sweeps.check_workers(workers)
    check(cfg)
    store = Path(store) / TOLERANCES_VERSION if store is not None else None
    out = compute_tolerances(cfg, workers=workers, scheduler=scheduler, store=store, progress=progress)
    out["store"] = None if store is None else str(store)
    return out


def run(cfg: Config, out_dir, *, workers: Optional[int] = None, scheduler: Optional[str] = None,
        progress: Optional[Callable[[str], None]] = sweeps.stderr_progress) -> dict:
    """:func:`compute` with the store ``tolerances.store_dir`` or ``<out_dir>/tolerances_store``, then
    ``tolerances.json`` and ``tolerances.csv`` in ``out_dir``."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    root = store_dir_of(out, cfg.tolerances.store_dir, "tolerances", "tolerances_store")
    result = compute(cfg, workers=workers, scheduler=scheduler, progress=progress, store=root)
    result["files"] = list(FILES)
    with atomic_open(out / "tolerances.csv", "w", newline="", encoding="utf-8") as fh:
        w = csv.DictWriter(fh, fieldnames=_CSV)
        w.writeheader()
        for r in result["tolerances"]:
            w.writerow({k: repr(r[k]) if isinstance(r[k], float) else ("" if r[k] is None else r[k]) for k in _CSV})
    jsonio.write(out / "tolerances.json", result, dump_config(cfg))
    return result


def _g(v, fmt=".3g") -> str:
    return "unbounded" if v is None else format(v, fmt)


def table(r: dict, n_interactions: int = 6) -> str:
    """The table ``tolerances`` prints: per tolerance its sensitivity (η per unit of the path, the unit named),
    its first- and total-order Sobol' indices, its joint limit and its one-at-a-time limit (both in the path's
    unit: σ of a normal, half-width of a uniform tolerance); then the largest interactions, the gradient-tilt pair
    against its closed form and the surrogate's check against full falls."""
    A = r["allocation_eta"]
    lines = [f"tolerances: {len(r['tolerances'])} tolerances from {r['n_falls']} falls of {r['duration_s']:g} s; "
             f"allocation {A:g} (95 % systematic of |eta_hat - eta_hat(nominal)|), common factor "
             f"{_g(r['joint']['scale'])} on every width",
             f"{'tolerance':32s} {'sensitivity [eta/unit]':>26s} {'S1':>6s} {'ST':>6s} {'width':>9s} "
             f"{'joint limit':>11s} {'alone':>10s}"]
    for t in r["tolerances"]:
        s1 = "-" if t["sobol_first"] is None else f"{t['sobol_first']:.3f}"
        st = "-" if t["sobol_total"] is None else f"{t['sobol_total']:.3f}"
        sens = f"{t['sensitivity_eta_per_unit']:+.3e} /{t['unit']}" + ("" if t["linear"] else " (nonlinear)")
        lines.append(f"{t['path']:32s} {sens:>26s} {s1:>6s} {st:>6s} {t['width']:9.3g} {_g(t['joint_limit']):>11s} "
                     f"{_g(t['one_at_a_time_limit']):>10s}")
    lines.append("largest interactions (d2 eta / dp_i dp_j; eta at one width of each):")
    for x in r["interactions"][:n_interactions]:
        lines.append(f"  {x['paths'][0]} x {x['paths'][1]}: {x['coefficient']:+.3e} {x['unit']} "
                     f"(eta {x['eta_at_widths']:.2g}; release-tilt closed form {x['tilt_closed_form_coefficient']:+.3e})")
    gt = r.get("gradient_tilt")
    if gt:
        lines.append(f"gradient-tilt pair {gt['paths'][0]} x {gt['paths'][1]}: {gt['coefficient']:+.4e} against the "
                     f"closed form {gt['closed_form']:+.4e} (ratio {gt['ratio']:.4f})")
    sc = r["surrogate_check"]
    if sc["draws"]:
        lines.append(f"surrogate against {len(sc['draws'])} full falls at joint draws at the joint limits: largest "
                     f"error {sc['max_abs_error_eta']:.2g} (linear part alone {sc['max_abs_error_linear_only_eta']:.2g})")
        if sc["max_abs_error_eta"] > SURROGATE_TRUST * A:
            lines.append(f"warning: the surrogate misses a full fall by more than {SURROGATE_TRUST:g} of the allocation: "
                         "the joint limits and Sobol' indices are not to be trusted at these widths (see the "
                         "tolerances marked nonlinear)")
    return "\n".join(lines)
