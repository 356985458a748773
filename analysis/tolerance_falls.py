"""The falls behind the joint tolerances (``eptest-drake tolerances``, ``docs/tolerances.md``): which falls measure
each sensitivity ∂η̂/∂p_i and each interaction ∂²η̂/∂p_i∂p_j, the Dask task of one fall, and the finite differences
with their linearity check.

Each fall is a full fall of the Diagram (``simulation``'s integrator and gravity flags, noise off, record
``tolerances.duration_s`` or ``simulation.duration_s``) run as a case of the sweeps' engine and store
(:func:`~eptest_drake.analysis.sweeps.run_cases`), its η̂ the estimator's least-squares EP estimate
(:func:`~.fall_analysis.analyse_record`; the release-tilt gradient template is not subtracted: the table is the
requirement without it).  With f(δ) = η̂ at the tolerances δ (others nominal), h_i = ``step`` (or ``width``):

    g_i = [f(h_i) − f(−h_i)] / (2 h_i),     g_i' = [f(2h_i) − f(−2h_i)] / (4 h_i)    (linear if they agree),
    H_ii = [f(h_i) + f(−h_i) − 2 f(0)] / h_i²,
    H_ij = [f(h_i, h_j) − f(h_i) − f(h_j) + f(0)] / (h_i h_j)

(central differences, truncation O(h²) for g and H_ii; the one-sided product difference, O(h) from the third
derivatives f_iij, f_ijj; one fall per pair).  Each fall also carries the release-tilt closed form
(:func:`~eptest_drake.model.earth_tilt.earth_tilt_eta`) at its own configuration, so every coefficient has the
closed form's beside it, by the same differences.

Source: textbook central and product finite differences; the closed form of :mod:`eptest_drake.model.earth_tilt`.
Tested in: tests/test_tolerances.py::test_tolerances_command_json_on_two_tolerances,
tests/test_tolerances.py::test_sensitivities_and_tilt_interaction_from_28s_falls,
tests/test_tolerances.py::test_differences_recover_a_known_quadratic_and_flag_a_cubic
"""

from __future__ import annotations

import copy
import itertools
import math
import time
from typing import Dict, List

import numpy as np

from eptest_drake.config import Config
from eptest_drake.model.earth_tilt import earth_tilt_eta
from eptest_drake.validation.tolerances import field_value

from .campaign import linear_analysis_of_detector
from .fall import run_fall
from .fall_analysis import analyse_record
from .sweeps.cases import DEG, Case, effective_config

__all__ = ["TOLERANCES_VERSION", "RESULT_KEYS", "tolerance_base", "steps", "pairs", "case_overrides",
           "plan", "tolerance_task", "differences", "unit_of"]

#: Version of what :func:`tolerance_task` computes (part of the store directory's name).
TOLERANCES_VERSION = "tolerances-1"
#: The keys of a fall's result (what a stored record must hold to be reused).
RESULT_KEYS = ("eta_estimate", "eta_sigma", "eta_tilt_closed_form", "duration_s")

_UNITS = (("_rad_s", "rad/s"), ("_deg_s", "deg/s"), ("_deg", "deg"), ("_kg_m2", "kg m^2"), ("_hz", "Hz"),
          ("_kg", "kg"), ("_m", "m"), ("_s", "s"))


def unit_of(path: str) -> str:
    """The unit a configuration field's name states (``release.rate_error_rad_s[2]`` → ``rad/s``; ``1`` when
    its name names none)."""
    name = path.split(".")[-1].split("[")[0]
    for suffix, unit in _UNITS:
        if name.endswith(suffix):
            return unit
    return "1"


def tolerance_base(cfg: Config) -> Config:
    """The configuration the falls run: ``cfg`` with the noise off and a sweep section that keeps the
    ``simulation`` settings (its integrator and gravity flags), the fall ``tolerances.duration_s`` when > 0."""
    out = copy.deepcopy(cfg)
    sw, sim = out.sweep, out.simulation
    out.noise.active = False
    sw.duration_s = float(out.tolerances.duration_s)
    sw.integrator = ""
    sw.include_capsule_gravity, sw.include_earth_gradient = sim.include_capsule_gravity, sim.include_earth_gradient
    return out


def steps(cfg: Config) -> np.ndarray:
    """h_i (n,): each tolerance's ``step``, or its ``width`` when the step is 0 [its units]."""
    return np.array([p.step if p.step > 0 else p.width for p in cfg.tolerances.parameters], float)


def pairs(cfg: Config) -> List[tuple]:
    """The (i, j), i < j, whose interaction is measured: ``tolerances.pairs`` by path, or every pair."""
    paths = [p.path for p in cfg.tolerances.parameters]
    if not cfg.tolerances.pairs:
        return list(itertools.combinations(range(len(paths)), 2))
    return sorted(tuple(sorted((paths.index(a), paths.index(b)))) for a, b in cfg.tolerances.pairs)


_CM = {f"detector.{b}.p_BoBcm_B_m[{j}]": f"cm_offset_{b}_{c}_m" for b in "AB" for j, c in enumerate("xyz")}


def case_overrides(cfg: Config, deltas: Dict[str, float]) -> dict:
    """The case overrides of the tolerances' deviations ``deltas`` (path → δ) from ``cfg``'s nominal values: the
    rate error's Cy and Cz components as the sweeps' magnitude and direction, the CM offsets as the sweeps'
    ``cm_offset_*`` parameters (draws: validated as such, :func:`~.sweeps.cases.effective_config`), any other
    path by its dotted name; each value the nominal one plus δ."""
    ov = {}
    w = [float(v) for v in cfg.release.rate_error_rad_s]
    rate = False
    for path, d in deltas.items():
        if path in ("release.rate_error_rad_s[1]", "release.rate_error_rad_s[2]"):
            w[int(path[-2])] += float(d)
            rate = True
        elif path in _CM:
            ov[_CM[path]] = float(field_value(cfg, path)) + float(d)
        else:
            ov[path] = float(field_value(cfg, path)) + float(d)
    if rate:
        ov["rate_error_deg_s"] = math.hypot(w[1], w[2]) / DEG
        ov["rate_error_direction_deg"] = math.degrees(math.atan2(w[2], w[1])) if (w[1] or w[2]) else 0.0
    return ov


def plan(cfg: Config) -> List[tuple]:
    """The finite-difference falls: ``[(label, deltas)]`` with label ``"nominal"``, ``(i, k)`` for δ_i = k h_i
    (k = ±1, ±2) and ``(i, j)`` as ``("pair", i, j)`` for δ_i = h_i, δ_j = h_j."""
    ps = [p.path for p in cfg.tolerances.parameters]
    h = steps(cfg)
    out = [("nominal", {})]
    for i, p in enumerate(ps):
        out += [((i, k), {p: k * h[i]}) for k in (1, -1, 2, -2)]
    out += [(("pair", i, j), {ps[i]: h[i], ps[j]: h[j]}) for i, j in pairs(cfg)]
    return out


def cases(cfg: Config, falls: List[tuple], name: str = "tolerances") -> List[Case]:
    """The engine's cases of ``falls`` (:func:`plan`'s form), seed 0 (no noise)."""
    return [Case(name, k, case_overrides(cfg, d), 0) for k, (_, d) in enumerate(falls)]


def tolerance_task(payload: dict) -> dict:
    """The Dask task of one fall: the case's configuration (:func:`~.sweeps.cases.effective_config`), its fall
    and EP estimate; ``{"result": {"eta_estimate", "eta_sigma", "eta_tilt_closed_form", "duration_s"},
    "wall_s"}`` (the closed form of the release-tilt term at the case's own release, CM offsets and inertia)."""
    t0 = time.perf_counter()
    cfg = effective_config(payload["config_yaml"], payload["overrides"], payload["seed"])
    rec = run_fall(cfg, progress=None, record_states=False)
    est = analyse_record(cfg, rec, modes=linear_analysis_of_detector(cfg))["estimate"]
    tilt = float(earth_tilt_eta(cfg)) if cfg.simulation.include_earth_gradient else 0.0
    return {"result": {"eta_estimate": float(est.eta), "eta_sigma": float(est.sigma), "eta_tilt_closed_form": tilt,
                       "duration_s": float(rec.t[-1] - rec.t[0])},
            "wall_s": time.perf_counter() - t0}


def differences(cfg: Config, values: dict) -> dict:
    """The finite differences (module docstring) of ``values`` (label → η, :func:`plan`'s labels): ``{"g" (n,),
    "g_2h" (n,), "H" (n, n) (the measured pairs and the diagonal, 0 elsewhere), "H_ii_2h" (n,), "linear" (n,)
    bools, "linearity_rel" (n,) |g − g'| / |g|, "measured" (n, n) bools (H_ij measured)}``; a sensitivity is linear
    when |g − g'| ≤ ``linearity_rtol`` |g| + ``eta_floor`` / h."""
    t = cfg.tolerances
    n = len(t.parameters)
    h = steps(cfg)
    f0 = values["nominal"]
    g, g2, H, H2 = np.zeros(n), np.zeros(n), np.zeros((n, n)), np.zeros(n)
    for i in range(n):
        fp, fm, fp2, fm2 = (values[(i, k)] for k in (1, -1, 2, -2))
        g[i] = (fp - fm) / (2 * h[i])
        g2[i] = (fp2 - fm2) / (4 * h[i])
        H[i, i] = (fp + fm - 2 * f0) / h[i] ** 2
        H2[i] = (fp2 + fm2 - 2 * f0) / (4 * h[i] ** 2)
    measured = np.eye(n, dtype=bool)
    for i, j in pairs(cfg):
        H[i, j] = H[j, i] = (values[("pair", i, j)] - values[(i, 1)] - values[(j, 1)] + f0) / (h[i] * h[j])
        measured[i, j] = measured[j, i] = True
    diff = np.abs(g - g2)
    linear = diff <= t.linearity_rtol * np.abs(g) + t.eta_floor / h
    with np.errstate(divide="ignore", invalid="ignore"):
        rel = np.where(np.abs(g) > 0, diff / np.abs(g), np.where(diff > 0, np.inf, 0.0))
    return {"g": g, "g_2h": g2, "H": H, "H_ii_2h": H2, "linear": linear, "linearity_rel": rel, "measured": measured}
