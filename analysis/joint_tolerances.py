"""Joint release and construction tolerances (``eptest-drake tolerances``, ``docs/tolerances.md``): the
sensitivities and interactions of η̂ from full falls (:mod:`.tolerance_falls`), the quadratic surrogate, its
Sobol' indices (SALib, beside their closed forms), the joint allocation and the one-at-a-time limits
(:mod:`.tolerance_surrogate`), and the surrogate against full falls at joint draws.

Source: the modules named above.
Tested in: tests/test_tolerances.py::test_tolerances_command_json_on_two_tolerances
"""

from __future__ import annotations

from typing import Callable, Optional

import numpy as np

from eptest_drake.config import Config, dump_config

from .sweeps import Cluster, run_cases, stderr_progress
from .tolerance_falls import RESULT_KEYS, cases, differences, plan, steps, tolerance_base, tolerance_task, unit_of
from .tolerance_surrogate import (Quadratic, closed_form_sobol, input_variance, joint_limits, one_at_a_time_limits,
                                  q95_abs, salib_sobol, standard_draws)

__all__ = ["compute", "DEFINITIONS"]

#: What the table's columns mean (carried in the JSON).
DEFINITIONS = {
    "eta_hat": "the estimator's least-squares EP estimate of a noise-free full fall (no gradient template)",
    "sensitivity_eta_per_unit": "central difference (f(h) - f(-h)) / 2h, in 1/(the path's unit)",
    "systematic_95": "the 95 % quantile of |eta_hat - eta_hat(nominal)| over the joint tolerance distribution, "
                     "on the quadratic surrogate",
    "joint_limit": "common-factor allocation: every width scaled by one factor until the combined 95 % systematic "
                   "meets allocation_eta; the scaled width (sigma of a normal, half-width of a uniform tolerance)",
    "one_at_a_time_limit": "the width the tolerance may have alone (every other at nominal) for its own 95 % "
                           "systematic to meet allocation_eta",
    "sobol": "first- and total-order Sobol' indices over the configured distributions (SALib, Saltelli sample)",
}


class _LazyClient:
    """A Dask client started on first use (a local cluster of ``workers``, or ``scheduler``'s), shared by the run's
    two batches of falls and closed by :meth:`close`: a run whose falls are all in the store starts none."""

    def __init__(self, workers, scheduler, progress):
        self.workers, self.scheduler, self.progress, self.cluster = workers, scheduler, progress, None

    def __getattr__(self, name):
        if self.cluster is None:
            self.cluster = Cluster(self.workers, self.scheduler)
            if self.progress:
                self.progress(f"tolerances: Dask dashboard at {self.cluster.client.dashboard_link}")
        return getattr(self.cluster.client, name)

    def close(self):
        if self.cluster is not None:
            self.cluster.close()
            self.cluster = None


def _run(text, falls, base, name, *, client, store, progress):
    recs = run_cases(text, cases(base, falls, name), task=tolerance_task, result_keys=RESULT_KEYS, label=name,
                     client=client, store=store, progress=progress)
    return [r["result"] for r in recs]


def compute(cfg: Config, *, workers: Optional[int] = None, scheduler: Optional[str] = None, store=None,
            progress: Optional[Callable[[str], None]] = stderr_progress) -> dict:
    """The joint tolerances of ``cfg`` (module docstring): runs the finite-difference falls (and the check
    draws at the joint limits) on the sweeps' engine (``store``: the finished falls' directory, None: none),
    returns ``{"allocation_eta", "tolerances": [...], "interactions": [...], "joint", "surrogate_check",
    "gradient_tilt", "nominal_eta", "n_falls", "duration_s", "definitions"}``."""
    t = cfg.tolerances
    base = tolerance_base(cfg)
    text = dump_config(base)
    client = _LazyClient(workers, scheduler, progress)
    try:
        return _compute(cfg, base, text, {"client": client, "store": store, "progress": progress})
    finally:
        client.close()


def _compute(cfg, base, text, kw) -> dict:
    t = cfg.tolerances
    falls = plan(base)
    res = _run(text, falls, base, "tolerances", **kw)
    eta = {lab: r["eta_estimate"] for (lab, _), r in zip(falls, res)}
    tilt = {lab: r["eta_tilt_closed_form"] for (lab, _), r in zip(falls, res)}
    d, dt = differences(base, eta), differences(base, tilt)
    surr = Quadratic(d["g"], d["H"])
    P = t.parameters
    paths = [p.path for p in P]
    kinds = [p.kind for p in P]
    widths = np.array([p.width for p in P], float)
    A = float(t.allocation_eta)
    sob = salib_sobol(surr, kinds, widths, n_base=t.sobol_samples, seed=t.seed, names=paths)
    cf = closed_form_sobol(surr, kinds, widths)
    U = standard_draws(kinds, t.allocation_draws, t.seed)
    joint = joint_limits(surr, widths, U, A)
    oat = one_at_a_time_limits(surr, widths, U, A)
    h = steps(base)
    rows = []
    for i, p in enumerate(P):
        u = unit_of(p.path)
        row = {"path": p.path, "unit": u, "kind": p.kind, "width": float(p.width), "step": float(h[i]),
               "sensitivity_eta_per_unit": float(d["g"][i]), "sensitivity_unit": f"1/({u})",
               "sensitivity_2h_eta_per_unit": float(d["g_2h"][i]), "linearity_rel": float(d["linearity_rel"][i]),
               "linear": bool(d["linear"][i]), "second_derivative_eta_per_unit2": float(d["H"][i, i]),
               "second_derivative_2h_eta_per_unit2": float(d["H_ii_2h"][i]),
               "tilt_closed_form_sensitivity": float(dt["g"][i]),
               "sobol_first": None if sob is None else float(sob["S1"][i]),
               "sobol_first_conf": None if sob is None else float(sob["S1_conf"][i]),
               "sobol_total": None if sob is None else float(sob["ST"][i]),
               "sobol_total_conf": None if sob is None else float(sob["ST_conf"][i]),
               "sobol_first_closed_form": None if cf is None else float(cf["S1"][i]),
               "sobol_total_closed_form": None if cf is None else float(cf["ST"][i]),
               "joint_limit": None if joint["limits"] is None else float(joint["limits"][i]),
               "one_at_a_time_limit": oat[i]}
        if oat[i] is None:
            row["one_at_a_time_limit_null_reason"] = ("no first- or second-order effect alone at the nominal release: "
                                                      "one at a time it is unbounded")
        if joint["limits"] is None:
            row["joint_limit_null_reason"] = "the surrogate is zero: nothing limits the tolerances"
        if sob is None:
            row["sobol_first_null_reason"] = row["sobol_total_null_reason"] = "the surrogate is constant"
        rows.append(row)
    s2 = np.array([input_variance(k, w)[0] for k, w in zip(kinds, widths)])
    inter = []
    for i in range(len(P)):
        for j in range(i + 1, len(P)):
            if not d["measured"][i, j]:
                continue
            c = float(d["H"][i, j])
            inter.append({"paths": [paths[i], paths[j]], "coefficient": c,
                          "unit": f"1/({rows[i]['unit']} {rows[j]['unit']})",
                          "eta_at_widths": abs(c) * float(np.sqrt(s2[i] * s2[j])),
                          "variance_share": None if cf is None else float(cf["V_pair"][i, j] / cf["V"]),
                          "tilt_closed_form_coefficient": float(dt["H"][i, j])})
    inter.sort(key=lambda x: -x["eta_at_widths"])
    out = {"allocation_eta": A, "definitions": DEFINITIONS, "tolerances": rows, "interactions": inter,
           "nominal_eta": float(eta["nominal"]), "n_falls": len(falls),
           "duration_s": float(res[0]["duration_s"]),
           "joint": {"scale": joint["scale"], "q95_at_configured_widths": joint["q95_at_unit"],
                     "q95_at_joint_limits": (None if joint["limits"] is None else
                                             q95_abs(surr(U * joint["limits"]))),
                     "allocation_draws": int(t.allocation_draws), "rule": DEFINITIONS["joint_limit"]},
           "sobol": {"n_evaluations": None if sob is None else sob["n_evaluations"],
                     "n_base": int(t.sobol_samples), "variance_eta2": None if cf is None else cf["V"]},
           "gradient_tilt": _tilt_pair(inter),
           "surrogate_check": _check(text, base, surr, kinds, joint, eta["nominal"], t, kw, paths)}
    out["n_falls"] += len(out["surrogate_check"]["draws"])
    return out


def _tilt_pair(inter: list) -> Optional[dict]:
    """The interaction the release-tilt closed form predicts largest, with the measured value and the ratio."""
    tp = [x for x in inter if x["tilt_closed_form_coefficient"] != 0]
    if not tp:
        return None
    x = max(tp, key=lambda x: abs(x["tilt_closed_form_coefficient"]))
    return {"paths": x["paths"], "coefficient": x["coefficient"], "closed_form": x["tilt_closed_form_coefficient"],
            "ratio": x["coefficient"] / x["tilt_closed_form_coefficient"], "unit": x["unit"]}


def _check(text, base, surr, kinds, joint, f0, t, kw, paths) -> dict:
    """Full falls at ``tolerances.check_draws`` joint draws at the joint limits against the surrogate."""
    if not t.check_draws or joint["limits"] is None:
        return {"draws": [], "max_abs_error_eta": None, "max_abs_error_eta_null_reason": "no check draws"}
    D = standard_draws(kinds, t.check_draws, t.seed + 1) * joint["limits"]
    falls = [(("check", k), dict(zip(paths, D[k].tolist()))) for k in range(D.shape[0])]
    res = _run(text, falls, base, "tolerances_check", **kw)
    lin, quad = surr.parts(D)
    draws = [{"deltas": dict(zip(paths, D[k].tolist())), "eta_full": float(r["eta_estimate"] - f0),
              "eta_surrogate": float(lin[k] + quad[k]), "eta_linear": float(lin[k])} for k, r in enumerate(res)]
    err = [abs(x["eta_full"] - x["eta_surrogate"]) for x in draws]
    err_lin = [abs(x["eta_full"] - x["eta_linear"]) for x in draws]
    return {"draws": draws, "max_abs_error_eta": max(err), "max_abs_error_linear_only_eta": max(err_lin),
            "where": "draws of the joint distribution at the joint limits (every width times the common factor)"}
