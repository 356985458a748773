"""The default release-tolerance sweeps and their summary: which cases the four sweeps hold
(:func:`build_default_sweeps`), and what their records say (:func:`summarize`: the largest tolerable rate error
and CM offset, the paper comparison, the Monte Carlo's pass fraction)."""

from __future__ import annotations

import math

import numpy as np

from eptest_drake.config import Config

from .cases import cm_offset_sweep, grid_sweep, monte_carlo_sweep
from .tolerances import power_law_fit, tolerance_from_grid

__all__ = ["build_default_sweeps", "summarize", "PAPER_RATE_TOLERANCE_DEG_S"]

#: the paper's release angular-rate tolerance ("Numerical cases": "smaller than about 0.1 deg/s")
PAPER_RATE_TOLERANCE_DEG_S = 0.1


def build_default_sweeps(cfg: Config) -> list:
    """The four default sweeps: ``rate_error`` (magnitude × direction grid), ``cm_offset`` (magnitude ×
    direction of the CM offset of ``sweep.cm_offset_body``), ``inertia_ratio`` (factor on C's I_x) and
    ``monte_carlo``; every other parameter at its configured (paper) value."""
    sw = cfg.sweep
    out = [
        grid_sweep("rate_error", {"rate_error_deg_s": sw.rate_error_deg_s,
                                    "rate_error_direction_deg": sw.rate_error_direction_deg}, seed=sw.seed),
        cm_offset_sweep("cm_offset", sw.cm_offset_body, sw.cm_offset_m, sw.cm_offset_directions, seed=sw.seed),
        grid_sweep("inertia_ratio", {"inertia_scale_Cx": sw.inertia_scale_Cx}, seed=sw.seed),
    ]
    if sw.mc_cases > 0:
        out.append(monte_carlo_sweep("monte_carlo", sw.mc_cases, seed=sw.seed,
                                       rate_sigma_deg_s=sw.mc_rate_error_sigma_deg_s,
                                       cm_sigma_m=sw.mc_cm_offset_sigma_m,
                                       inertia_halfwidth=sw.mc_inertia_scale_halfwidth))
    return out


def _cases(recs):
    rows = []
    for r in recs:
        d = {"index": r["index"], "seed": r["seed"], "hash": r["hash"], "overrides": r["overrides"]}
        d.update(r["result"])
        d["wall_s"] = r.get("wall_s")
        rows.append(d)
    return rows


def _interp_loglog(x, y, x0):
    """log-log interpolation of the worst-case curve (x > 0) at x0 (None outside the grid)."""
    x = np.asarray(x, float)
    y = np.asarray(y, float)
    ok = x > 0
    x, y = x[ok], y[ok]
    if x.size == 0 or not (x[0] <= x0 <= x[-1]):
        return None
    return float(np.exp(np.interp(np.log(x0), np.log(x), np.log(y))))


def _same_direction(v, u) -> bool:
    v = np.asarray(v, float)
    n = np.linalg.norm(v)
    return bool(n > 0 and np.allclose(v / n, u, atol=1e-9))


def summarize(cfg: Config, results: dict) -> dict:
    """The sweeps' JSON from their records (sweep name → records): per sweep its cases and the tolerance
    found, with the paper comparison for the rate error.

    The peak at the paper's 0.1 deg/s is the log-log interpolation of the worst-case curve; the tolerable
    |p_A − p_B| at each rate uses the response's linearity in the CM offset, d_tol = EoS · d_ref / y(v); an
    end-of-scale in g is ω0² y / g.

    Source: linear response of the precession-related displacement in the CM offset (rigid-body model, see
    :mod:`.metrics`); log-log interpolation, exact for a power law.
    Tested in: tests/test_sweeps.py::test_summary_of_records_that_follow_known_laws
    """
    eos = float(cfg.budget.end_of_scale_m)
    T = None
    out = {"end_of_scale_m": eos, "criterion": "peak |y_A - y_B| <= budget.end_of_scale_m over the whole fall"}

    # ---- rate error
    rc = _cases(results["rate_error"])
    if rc:
        T = rc[0]["duration_s"]
    rates = [c["overrides"].get("rate_error_deg_s", c["rate_error_deg_s"]) for c in rc]   # the grid's own values
    tol = tolerance_from_grid(rates, [c["peak_m"] for c in rc], eos)
    tol_rb = tolerance_from_grid(rates, [c["peak_rigid_band_m"] for c in rc], eos)
    zero = [c for v, c in zip(rates, rc) if v == 0.0]
    rb0 = zero[0]["peak_rigid_band_m"] if zero else 0.0
    pos = [(v, c) for v, c in zip(rates, rc) if v > 0]
    excess = [max(c["peak_rigid_band_m"] - rb0, 0.0) for _, c in pos]
    scaling = power_law_fit([v for v, _ in pos], excess)
    tol_eta = tolerance_from_grid(rates, [c["eta_equivalent_fs"] for c in rc], float(cfg.budget.eta_goal))
    at_paper = _interp_loglog(tol["grid"], tol["worst_peak_m"], PAPER_RATE_TOLERANCE_DEG_S)
    at_paper_rb = _interp_loglog(tol_rb["grid"], tol_rb["worst_peak_m"], PAPER_RATE_TOLERANCE_DEG_S)
    # CM-offset tolerance at each rate, from the linearity of the response in the CM offset
    d_ref = float(np.linalg.norm(np.subtract(cfg.detector.A.p_BoBcm_B_m, cfg.detector.B.p_BoBcm_B_m)))
    cm_at_rate = [{"rate_error_deg_s": g, "cm_offset_diff_tolerable_m": (eos / w * d_ref) if w > 0 else None}
                  for g, w in zip(tol["grid"], tol["worst_peak_m"])]
    out["rate_error"] = {
        "parameter": "release angular-rate error perpendicular to the spin axis [deg/s]",
        "max_tolerable_deg_s": tol["max_tolerable"], "bounded": tol["bounded"], "verdict": tol["verdict"],
        "first_failing_deg_s": tol["first_failing"], "interpolated_deg_s": tol["interpolated"],
        "extrapolated_deg_s": tol["extrapolated"], "paper_deg_s": PAPER_RATE_TOLERANCE_DEG_S,
        "worst_peak_at_paper_m": at_paper, "worst_rigid_band_peak_at_paper_m": at_paper_rb,
        "margin_at_paper": (eos / at_paper) if at_paper else None,
        "end_of_scale_reproducing_paper": (
            {"m": at_paper, "g": at_paper * rc[0]["omega0_sq"] / rc[0]["g_local_m_s2"],
             "what": "the end-of-scale for which the paper's 0.1 deg/s would be the boundary (the worst peak "
                     "there), in m and as omega0^2 y / g"} if at_paper and rc else None),
        "end_of_scale_g": eos * rc[0]["omega0_sq"] / rc[0]["g_local_m_s2"] if rc else None,
        "precession_related": {
            "what": "peak of the rigid-band (< sweep.rigid_band_hz) part of y_A - y_B, minus its value at "
                    "zero rate error, fitted as c * rate^p",
            "exponent": scaling["exponent"], "coefficient_m": scaling["coefficient"],
            "max_tolerable_deg_s": tol_rb["max_tolerable"], "bounded": tol_rb["bounded"],
            "extrapolated_deg_s": tol_rb["extrapolated"]},
        "signal_frequency": {
            "what": "amplitude of y_A - y_B at f_s as an EP-like acceleration, eta_equivalent = omega0^2 A / g, "
                    "against budget.eta_goal (a second criterion, not the end-of-scale one)",
            "eta_goal": float(cfg.budget.eta_goal),
            "max_eta_equivalent": max(c["eta_equivalent_fs"] for c in rc) if rc else None,
            "max_tolerable_deg_s": tol_eta["max_tolerable"], "bounded": tol_eta["bounded"],
            "interpolated_deg_s": tol_eta["interpolated"]},
        "release_springs": rc[0]["release_springs"] if rc else None,
        "cm_offset_tolerance_at_rate": cm_at_rate,
        "tolerance": tol, "cases": rc,
    }

    # ---- CM offset
    cc = _cases(results["cm_offset"])
    body = cfg.sweep.cm_offset_body
    per_dir = []
    for i, d in enumerate(cfg.sweep.cm_offset_directions):
        u = np.asarray(d, float) / np.linalg.norm(d)
        sel = [c for c in cc if _same_direction(c[f"cm_offset_{body}_m"], u)]
        mags = [float(np.linalg.norm(c[f"cm_offset_{body}_m"])) for c in sel]
        t = tolerance_from_grid(mags, [c["peak_m"] for c in sel], eos)
        fit = power_law_fit(mags, [c["peak_m"] for c in sel])
        for c in sel:
            c["cm_offset_direction"] = u.round(12).tolist()
            c["cm_offset_magnitude_m"] = float(np.linalg.norm(c[f"cm_offset_{body}_m"]))
        per_dir.append({"direction": u.round(12).tolist(), "max_tolerable_m": t["max_tolerable"],
                        "bounded": t["bounded"], "verdict": t["verdict"], "first_failing_m": t["first_failing"],
                        "interpolated_m": t["interpolated"], "extrapolated_m": t["extrapolated"],
                        "scaling": {"exponent": fit["exponent"], "coefficient_m_per_m": fit["coefficient"]},
                        "tolerance": t})
    # the tolerance is set by the most sensitive direction: the smallest tolerable magnitude among them
    def _key(p):
        return (p["interpolated_m"] if p["interpolated_m"] is not None else
                p["extrapolated_m"] if p["extrapolated_m"] is not None else math.inf)
    worst = min(per_dir, key=_key) if per_dir else None
    failing = [p["direction"] for p in per_dir if p["max_tolerable_m"] is None]
    if failing:          # some direction fails at its smallest offset: no tolerance on this grid
        max_tol, verdict = None, f"fails at every value along {failing}"
    else:
        bounded = [p["max_tolerable_m"] for p in per_dir if p["bounded"]]
        max_tol = min(bounded) if bounded else min((p["max_tolerable_m"] for p in per_dir), default=None)
        verdict = "bounded" if bounded else "not bounded (passes at every value)"
    out["cm_offset"] = {
        "parameter": f"magnitude of proof mass {body}'s CM offset [m] along each direction (in {body}); "
                     f"rate error {cfg.release.rate_error_rad_s} rad/s, the other proof mass at its configured offset",
        "body": body,
        "max_tolerable_m": max_tol, "verdict": verdict,
        "bounded": any(p["bounded"] for p in per_dir),
        "interpolated_m": worst["interpolated_m"] if worst else None,
        "most_sensitive_direction": worst["direction"] if worst else None,
        "paper_cm_offset_m": 1e-6, "directions": per_dir, "cases": cc,
    }

    # ---- inertia ratio
    ic = _cases(results["inertia_ratio"])
    for c in ic:
        lam_hz = abs(c["package"]["lambda_rad_s"]) / (2 * math.pi)
        f_s = cfg.release.spin_rate_hz
        best = min(range(1, 5), key=lambda k: abs(k * lam_hz - f_s))
        c["nearest_precession_harmonic"] = {"k": best, "bins_from_fs": abs(best * lam_hz - f_s) * c["duration_s"]}
    worst_fs = max(ic, key=lambda c: c["amplitude_fs_m"]) if ic else None
    out["inertia_ratio"] = {
        "parameter": "factor on C's I_x (package inertia ratio I_x/I_t)",
        "max_peak_m": max(c["peak_m"] for c in ic) if ic else None,
        "all_passed": all(c["passed"] for c in ic),
        "largest_amplitude_fs": ({"inertia_scale_Cx": worst_fs["overrides"]["inertia_scale_Cx"],
                                  "ratio": worst_fs["package"]["ratio"], "amplitude_fs_m": worst_fs["amplitude_fs_m"]}
                                 if worst_fs else None),
        "cases": ic,
    }

    # ---- Monte Carlo
    if "monte_carlo" in results:
        mc = _cases(results["monte_carlo"])
        pk = np.array([c["peak_m"] for c in mc])
        afs = np.array([c["amplitude_fs_m"] for c in mc])
        sw = cfg.sweep
        out["monte_carlo"] = {
            "n": len(mc), "seed": sw.seed,
            "distribution": {"rate_error_sigma_deg_s_per_axis": sw.mc_rate_error_sigma_deg_s,
                             "cm_offset_sigma_m_per_component": sw.mc_cm_offset_sigma_m,
                             "inertia_scale_Cx_halfwidth": sw.mc_inertia_scale_halfwidth},
            "pass_fraction": float(np.mean([c["passed"] for c in mc])) if mc else None,
            "peak_m": ({"median": float(np.median(pk)), "p90": float(np.quantile(pk, 0.9)), "max": float(pk.max())}
                       if mc else None),
            "amplitude_fs_m": ({"median": float(np.median(afs)), "max": float(afs.max())} if mc else None),
            "margin": float(eos / pk.max()) if mc else None,
            "cases": mc,
        }
    else:
        out["monte_carlo"] = {"n": 0, "cases": []}
    out["duration_s"] = T
    return out
