"""Tolerances from sweep results: the pass/fail boundary along one swept magnitude, power-law scaling, and a
bisection on single in-process simulations that is the grid's independent reference."""

from __future__ import annotations

import math
from typing import Optional

import numpy as np

from .cases import SweepError, check_parameter
from .metrics import run_case

__all__ = ["power_law_fit", "tolerance_from_grid", "bisect_tolerance", "verdict", "VERDICTS"]

#: what a grid says about its tolerance: some values pass and a larger one fails; every value passes (the
#: tolerance is only a lower bound); the smallest value already fails (no tolerance on this grid)
VERDICTS = ("bounded", "not bounded (passes at every value)", "fails at every value")


def verdict(n_passing: int, n_values: int) -> str:
    """One of :data:`VERDICTS` for a grid whose ``n_passing`` smallest of ``n_values`` values pass."""
    if n_values == 0 or n_passing == 0:
        return VERDICTS[2] if n_values else "no values"
    return VERDICTS[0] if n_passing < n_values else VERDICTS[1]


def power_law_fit(x, y) -> dict:
    """Fit y = c·x^p over the points with x > 0 and y > 0; returns {"exponent": p, "coefficient": c, "n"}
    (NaN if fewer than two points).

    Source: ordinary least squares of ln y = p ln x + ln c (a straight line in log-log).
    Tested in: tests/test_sweeps.py::test_power_law_fit_is_the_least_squares_line_in_log_log
    """
    x = np.asarray(x, float)
    y = np.asarray(y, float)
    ok = (x > 0) & (y > 0)
    if ok.sum() < 2:
        return {"exponent": float("nan"), "coefficient": float("nan"), "n": int(ok.sum())}
    p, lc = np.polyfit(np.log(x[ok]), np.log(y[ok]), 1)
    return {"exponent": float(p), "coefficient": float(math.exp(lc)), "n": int(ok.sum())}


def tolerance_from_grid(values, peaks, end_of_scale: float) -> dict:
    """The pass/fail boundary along one swept magnitude.

    ``values``/``peaks``: per case (several cases may share a value, e.g. different directions; the worst
    one counts).  ``max_tolerable``: the largest grid value v such that every case with value ≤ v passes
    (``None`` if the smallest already fails); ``first_failing``: the next grid value (``None`` if every case
    passes: then ``bounded`` is False and ``max_tolerable`` is only a lower bound); ``interpolated``: where
    the worst-case peak crosses the end-of-scale E between those two grid values (x0, y0), (x1, y1):
    v* = exp(ln x0 + ln(E/y0)/ln(y1/y0) · (ln x1 − ln x0)), linear instead if x0 or y0 is 0;
    ``extrapolated``: if unbounded, v* = ((E − floor)/c)^(1/p) where ``floor + c·v^p`` reaches E, with
    ``floor`` the worst peak at v = 0 (if the grid has 0, else 0) and c, p from :func:`power_law_fit` of the
    excess over the upper half of the positive grid (``extrapolation_fit``; an indication only, outside the
    simulated range).

    Source: log-log linear interpolation, exact for a power law y = c x^p between the two grid points;
    inversion of the fitted power law for the extrapolation.
    Tested in: tests/test_sweeps.py::test_tolerance_from_grid_on_a_known_power_law
    """
    v = np.asarray(values, float)
    pk = np.asarray(peaks, float)
    grid = np.unique(v)
    worst = np.array([pk[v == g].max() for g in grid])
    ok = worst <= end_of_scale
    n_ok = int(np.argmin(ok)) if not ok.all() else len(grid)
    out = {"grid": grid.tolist(), "worst_peak_m": worst.tolist(), "end_of_scale_m": float(end_of_scale),
           "max_tolerable": float(grid[n_ok - 1]) if n_ok > 0 else None,
           "first_failing": float(grid[n_ok]) if n_ok < len(grid) else None,
           "bounded": bool(n_ok < len(grid)), "verdict": verdict(n_ok, len(grid)),
           "interpolated": None, "extrapolated": None}
    if 0 < n_ok < len(grid):
        x0, x1, y0, y1 = grid[n_ok - 1], grid[n_ok], worst[n_ok - 1], worst[n_ok]
        if x0 > 0 and y0 > 0:
            f = math.log(end_of_scale / y0) / math.log(y1 / y0)
            out["interpolated"] = float(math.exp(math.log(x0) + f * (math.log(x1) - math.log(x0))))
        else:
            out["interpolated"] = float(x0 + (end_of_scale - y0) / (y1 - y0) * (x1 - x0))
    elif n_ok == len(grid):
        # fit the part that grows with the value: the excess over the value-0 case if the grid has one
        floor = float(worst[0]) if grid[0] == 0 else 0.0
        pos = grid > 0
        upper = grid[pos][len(grid[pos]) // 2:]
        fit = power_law_fit(upper, [worst[grid == g][0] - floor for g in upper])
        fit["floor_m"] = floor
        if math.isfinite(fit["exponent"]) and fit["exponent"] > 0 and end_of_scale > floor:
            out["extrapolated"] = float(((end_of_scale - floor) / fit["coefficient"]) ** (1.0 / fit["exponent"]))
        out["extrapolation_fit"] = fit
    return out


def bisect_tolerance(config_yaml: str, parameter: str, lo: float, hi: float, *, tol: float,
                     base: Optional[dict] = None, seed: int = 0, max_iter: int = 40) -> dict:
    """Bisection on single in-process simulations (:func:`~.metrics.run_case`) for the value of ``parameter``
    where the case stops passing (``lo`` must pass, ``hi`` must fail); stops when ``hi − lo <= tol`` or after
    ``max_iter`` halvings.  Returns {"last_pass", "first_fail", "iterations"}.  Independent of the grid and
    of Dask: it is the reference the sweep's boundary is tested against.

    Tested in: tests/test_sweeps.py::test_rate_error_boundary_agrees_with_bisection_on_single_simulations
    """
    check_parameter(parameter)
    base = dict(base or {})

    def passes(x):
        return run_case(config_yaml, {**base, parameter: x}, seed)["passed"]

    if not passes(lo):
        raise SweepError(f"bisect: {parameter}={lo} does not pass")
    if passes(hi):
        raise SweepError(f"bisect: {parameter}={hi} passes")
    n = 0
    while hi - lo > tol and n < max_iter:
        mid = 0.5 * (lo + hi)
        if passes(mid):
            lo = mid
        else:
            hi = mid
        n += 1
    return {"last_pass": lo, "first_fail": hi, "iterations": n}
