"""``eptest-drake sweep`` and ``eptest-drake bench sweep``: the default release-tolerance sweeps.

:func:`run` builds four sweeps from ``cfg.sweep`` (see :class:`~eptest_drake.config.SweepConfig`), runs them in
one Dask session with :func:`~eptest_drake.analysis.sweeps.run_sweeps` (store: ``sweep.store_dir`` or
``<out>/sweep_store``, so a second call only runs what is missing), and writes

- ``sweep_rate_error.png``: peak |y_A − y_B| against the release rate error, one curve per direction, with
  the precession-related (rigid-band) part, the end-of-scale and the paper's 0.1 deg/s;
- ``sweep_cm_offset.png``: peak |y_A − y_B| against the CM offset, with the end-of-scale;
- ``sweeps.json`` (everything returned) and ``sweeps.csv`` (one row per case).

Every case is a full free fall of ``simulation.duration_s`` (or ``sweep.duration_s``) seconds.
"""

from __future__ import annotations

import csv
import json
import math
from pathlib import Path
from typing import Callable, Optional

import numpy as np

from eptest_drake.config import Config, dump_config

from . import sweeps as S

__all__ = ["build_default_sweeps", "summarize", "run", "bench", "PAPER_RATE_TOLERANCE_DEG_S"]

#: the paper's release angular-rate tolerance ("Numerical cases": "smaller than about 0.1 deg/s")
PAPER_RATE_TOLERANCE_DEG_S = 0.1


def build_default_sweeps(cfg: Config) -> list:
    """The four default sweeps: ``rate_error`` (magnitude × direction grid), ``cm_offset`` (magnitude ×
    direction of the CM offset of ``sweep.cm_offset_body``), ``inertia_ratio`` (factor on C's I_x) and
    ``monte_carlo``; every other parameter at its configured (paper) value."""
    sw = cfg.sweep
    out = [
        S.grid_sweep("rate_error", {"rate_error_deg_s": sw.rate_error_deg_s,
                                    "rate_error_direction_deg": sw.rate_error_direction_deg}, seed=sw.seed),
        S.cm_offset_sweep("cm_offset", sw.cm_offset_body, sw.cm_offset_m, sw.cm_offset_directions, seed=sw.seed),
        S.grid_sweep("inertia_ratio", {"inertia_scale_Cx": sw.inertia_scale_Cx}, seed=sw.seed),
    ]
    if sw.mc_cases > 0:
        out.append(S.monte_carlo_sweep("monte_carlo", sw.mc_cases, seed=sw.seed,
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
    found, with the paper comparison for the rate error."""
    eos = float(cfg.budget.end_of_scale_m)
    T = None
    out = {"end_of_scale_m": eos, "criterion": "peak |y_A - y_B| <= budget.end_of_scale_m over the whole fall"}

    # ---- rate error
    rc = _cases(results["rate_error"])
    if rc:
        T = rc[0]["duration_s"]
    rates = [c["overrides"].get("rate_error_deg_s", c["rate_error_deg_s"]) for c in rc]   # the grid's own values
    tol = S.tolerance_from_grid(rates, [c["peak_m"] for c in rc], eos)
    tol_rb = S.tolerance_from_grid(rates, [c["peak_rigid_band_m"] for c in rc], eos)
    zero = [c for v, c in zip(rates, rc) if v == 0.0]
    rb0 = zero[0]["peak_rigid_band_m"] if zero else 0.0
    pos = [(v, c) for v, c in zip(rates, rc) if v > 0]
    excess = [max(c["peak_rigid_band_m"] - rb0, 0.0) for _, c in pos]
    scaling = S.power_law_fit([v for v, _ in pos], excess)
    tol_eta = S.tolerance_from_grid(rates, [c["eta_equivalent_fs"] for c in rc], float(cfg.budget.eta_goal))
    at_paper = _interp_loglog(tol["grid"], tol["worst_peak_m"], PAPER_RATE_TOLERANCE_DEG_S)
    at_paper_rb = _interp_loglog(tol_rb["grid"], tol_rb["worst_peak_m"], PAPER_RATE_TOLERANCE_DEG_S)
    # CM-offset tolerance at each rate, from the linearity of the response in the CM offset
    d_ref = float(np.linalg.norm(np.subtract(cfg.detector.A.p_BoBcm_B_m, cfg.detector.B.p_BoBcm_B_m)))
    cm_at_rate = [{"rate_error_deg_s": g, "cm_offset_diff_tolerable_m": (eos / w * d_ref) if w > 0 else None}
                  for g, w in zip(tol["grid"], tol["worst_peak_m"])]
    out["rate_error"] = {
        "parameter": "release angular-rate error perpendicular to the spin axis [deg/s]",
        "max_tolerable_deg_s": tol["max_tolerable"], "bounded": tol["bounded"],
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
        t = S.tolerance_from_grid(mags, [c["peak_m"] for c in sel], eos)
        fit = S.power_law_fit(mags, [c["peak_m"] for c in sel])
        for c in sel:
            c["cm_offset_direction"] = u.round(12).tolist()
            c["cm_offset_magnitude_m"] = float(np.linalg.norm(c[f"cm_offset_{body}_m"]))
        per_dir.append({"direction": u.round(12).tolist(), "max_tolerable_m": t["max_tolerable"],
                        "bounded": t["bounded"], "first_failing_m": t["first_failing"],
                        "interpolated_m": t["interpolated"], "extrapolated_m": t["extrapolated"],
                        "scaling": {"exponent": fit["exponent"], "coefficient_m_per_m": fit["coefficient"]},
                        "tolerance": t})
    # the tolerance is set by the most sensitive direction: the smallest tolerable magnitude among them
    def _key(p):
        return (p["interpolated_m"] if p["interpolated_m"] is not None else
                p["extrapolated_m"] if p["extrapolated_m"] is not None else math.inf)
    worst = min(per_dir, key=_key) if per_dir else None
    out["cm_offset"] = {
        "parameter": f"magnitude of proof mass {body}'s CM offset [m] along each direction (in {body}); "
                     f"rate error {cfg.release.rate_error_rad_s} rad/s, the other proof mass at its configured offset",
        "body": body,
        "max_tolerable_m": min((p["max_tolerable_m"] for p in per_dir if p["bounded"]),
                               default=worst["max_tolerable_m"] if worst else None),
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


_CSV_FIELDS = ["sweep", "index", "seed", "hash", "rate_error_deg_s", "rate_error_direction_deg",
               "cm_offset_A_x_m", "cm_offset_A_y_m", "cm_offset_A_z_m", "cm_offset_B_x_m", "cm_offset_B_y_m",
               "cm_offset_B_z_m", "inertia_C_x", "package_ratio", "lambda_over_spin", "peak_m", "peak_time_s",
               "peak_rigid_band_m", "amplitude_fs_m", "passed", "end_of_scale_m", "duration_s", "wall_s"]


def _write_csv(path: Path, summary: dict) -> None:
    with open(path, "w", newline="", encoding="utf-8") as f:
        w = csv.DictWriter(f, fieldnames=_CSV_FIELDS)
        w.writeheader()
        for name in ("rate_error", "cm_offset", "inertia_ratio", "monte_carlo"):
            for c in summary[name]["cases"]:
                row = {k: c.get(k) for k in _CSV_FIELDS}
                row["sweep"] = name
                for b in "AB":
                    for j, ax in enumerate("xyz"):
                        row[f"cm_offset_{b}_{ax}_m"] = repr(c[f"cm_offset_{b}_m"][j])
                row["package_ratio"] = c["package"]["ratio"]
                row["lambda_over_spin"] = c["package"]["lambda_over_spin"]
                w.writerow({k: (repr(v) if isinstance(v, float) else v) for k, v in row.items()})


def _plots(out: Path, summary: dict) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    eos = summary["end_of_scale_m"]
    r = summary["rate_error"]
    fig, ax = plt.subplots(figsize=(7, 4.5))

    def mag(c):
        return c["overrides"].get("rate_error_deg_s", c["rate_error_deg_s"])

    def ang(c):
        return c["overrides"].get("rate_error_direction_deg", c["rate_error_direction_deg"])

    dirs = sorted({ang(c) for c in r["cases"] if mag(c) > 0})
    zero = [c for c in r["cases"] if mag(c) == 0]
    for k, d in enumerate(dirs):
        cs = zero + sorted([c for c in r["cases"] if mag(c) > 0 and ang(c) == d], key=mag)
        x = [mag(c) for c in cs]
        ax.plot(x, [c["peak_m"] for c in cs], "o-", color=f"C{k}", label=f"peak, direction {d:g}° from Cy")
        ax.plot(x, [c["peak_rigid_band_m"] for c in cs], "s--", color=f"C{k}", alpha=0.6,
                label=f"rigid band (<{summary.get('rigid_band_hz', 1.0):g} Hz), {d:g}°")
    ax.axhline(eos, color="r", lw=1.5, label=f"end of scale {eos:g} m")
    ax.axvline(r["paper_deg_s"], color="k", ls=":", label=f"paper tolerance {r['paper_deg_s']} deg/s")
    lin = min([v for v in r["tolerance"]["grid"] if v > 0] or [0.01])
    ax.set_xscale("symlog", linthresh=lin)
    ax.set_xlim(-0.1 * lin, 1.5 * max(r["tolerance"]["grid"] + [r["paper_deg_s"]]))
    ax.set_yscale("log")
    ax.set_xlabel("release angular-rate error ⊥ spin axis [deg/s]")
    ax.set_ylabel("|y_A − y_B| [m]")
    ax.set_title(f"Release rate error: peak |y_A − y_B| ({summary['duration_s']:g} s fall, "
                 f"{r.get('release_springs')} release)", fontsize=10)
    ax.legend(fontsize=7, loc="center left")
    ax.grid(True, which="both", alpha=0.3)
    fig.tight_layout()
    fig.savefig(out / "sweep_rate_error.png", dpi=120)
    plt.close(fig)

    c = summary["cm_offset"]
    fig, ax = plt.subplots(figsize=(7, 4.5))
    for k, p in enumerate(c["directions"]):
        cs = sorted([q for q in c["cases"] if q.get("cm_offset_direction") == p["direction"]],
                    key=lambda q: q["cm_offset_magnitude_m"])
        x = [q["cm_offset_magnitude_m"] for q in cs]
        lab = "(" + ", ".join(f"{v:.2g}" for v in p["direction"]) + ")"
        ax.loglog(x, [q["peak_m"] for q in cs], "o-", color=f"C{k}", label=f"peak, direction {lab}")
        ax.loglog(x, [q["peak_rigid_band_m"] for q in cs], "s--", color=f"C{k}", alpha=0.5,
                  label=f"rigid band, {lab}")
        if p["interpolated_m"]:
            ax.axvline(p["interpolated_m"], color=f"C{k}", ls="-.", lw=1,
                       label=f"tolerance {lab} ≈ {p['interpolated_m']:.3g} m")
    ax.axhline(eos, color="r", lw=1.5, label=f"end of scale {eos:g} m")
    ax.axvline(1e-6, color="k", ls=":", label="paper's CM offsets (1e-6 m)")
    ax.set_xlabel(f"CM offset of proof mass {c['body']} [m]")
    ax.set_ylabel("|y_A − y_B| [m]")
    ax.set_title(f"CM offset: peak |y_A − y_B| ({summary['duration_s']:g} s fall, "
                 f"{r.get('release_springs')} release)", fontsize=10)
    ax.legend(fontsize=6.5)
    ax.grid(True, which="both", alpha=0.3)
    fig.tight_layout()
    fig.savefig(out / "sweep_cm_offset.png", dpi=120)
    plt.close(fig)


def run(cfg: Config, out_dir, workers: Optional[int] = None, scheduler: Optional[str] = None,
        progress: Optional[Callable[[str], None]] = S._stderr_progress) -> dict:
    """Run the default sweeps (:func:`build_default_sweeps`) on a local cluster of ``workers`` processes
    (default: cores) or on ``scheduler``; write the figures, ``sweeps.json`` and ``sweeps.csv`` to ``out_dir``
    and return the JSON dict (keys ``rate_error``, ``cm_offset``, ``inertia_ratio``, ``monte_carlo``, …)."""
    from eptest_drake.config import validate_sweep_grid

    S.check_workers(workers)
    validate_sweep_grid(cfg)
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    store = Path(cfg.sweep.store_dir) if cfg.sweep.store_dir else out / "sweep_store"
    sweeps = build_default_sweeps(cfg)
    text = dump_config(cfg)
    results = S.run_sweeps(text, sweeps, workers=workers, scheduler=scheduler, store=store, progress=progress)
    summary = summarize(cfg, results)
    summary["rigid_band_hz"] = cfg.sweep.rigid_band_hz
    summary["store"] = str(store)
    summary["n_cases"] = sum(len(s.cases) for s in sweeps)
    _plots(out, summary)
    (out / "sweeps.json").write_text(json.dumps(summary, indent=1), encoding="utf-8")
    _write_csv(out / "sweeps.csv", summary)
    return summary


def bench(cfg: Config, progress: Optional[Callable[[str], None]] = S._stderr_progress) -> dict:
    """Parallel efficiency of the sweep engine on this machine's cores (1 worker vs N, same small sweep, same
    run): {"one_worker_s", "n_workers_s", "workers", "parallel_efficiency", …}."""
    return S.bench_sweep(cfg, progress=progress)
