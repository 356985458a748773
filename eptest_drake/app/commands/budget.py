"""``eptest-drake budget``: the error budget at the signal frequency (``budget.json``, ``budget.csv``,
``fig_budget.png``: each term as an equivalent η against the goal, and the line-leakage table)."""

import csv
import json
import sys
from pathlib import Path

from eptest_drake.analysis.budget import error_budget, pair_differential

from ..figures import new_figure, save

__all__ = ["run"]


def _figure(b: dict, path: Path):
    fig, axes = new_figure(1, 1, figsize=(9, 4.5))
    ax = axes[0][0]
    names = [t["term"].split(" (")[0] for t in b["terms"]]
    vals = [max(abs(t["eta_equiv"]), 1e-22) for t in b["terms"]]
    up = [max(t["upper_95_eta"], 1e-22) for t in b["terms"]]
    ax.barh(range(len(vals)), vals, color=["tab:blue" if t["resolved"] else "0.7" for t in b["terms"]],
            label="|η̂| (grey: below 3σ)")
    ax.plot(up, range(len(up)), "k|", ms=12, label="95 % upper bound")
    ax.axvline(b["goal_eta"], color="r", ls="--", label=f"goal η = {b['goal_eta']:g}")
    ax.axvline(b["total_upper_95_eta"], color="k", ls=":",
               label=f"total, 95 % upper bound {b['total_upper_95_eta']:.2g}")
    ax.set_yticks(range(len(vals)), names, fontsize=8)
    ax.set_xscale("log")
    ax.set_xlabel("equivalent η at f_s")
    ax.set_title(f"Error budget at the signal frequency: goal {b['verdict']}")
    ax.legend(fontsize=7)
    save(fig, path)


def run(cfg, out_dir, progress=lambda m: None, gravity_result=None, modes=None) -> dict:
    """Compute the budget (three η = 0 falls at two steps), write its files, return the JSON-able dict."""
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    gravity_result = pair_differential(cfg) if gravity_result is None else gravity_result
    b = error_budget(cfg, gravity_result, progress=progress, modes=modes)
    (out_dir / "budget.json").write_text(json.dumps(b, indent=1))
    with open(out_dir / "budget.csv", "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["key", "term", "accel_m_s2", "accel_g", "eta_equiv", "sigma_eta", "resolved", "upper_95_eta",
                    "source"])
        for t in b["terms"]:
            w.writerow([t["key"], t["term"], t["accel_m_s2"], t["accel_g"], t["eta_equiv"], t["sigma_eta"],
                        t["resolved"], t["upper_95_eta"], t["source"]])
    _figure(b, out_dir / "fig_budget.png")
    for w in b["warnings"]:                          # on stderr even with -q: they qualify the result
        print(f"warning: {w}", file=sys.stderr, flush=True)
    progress(f"budget: total {b['total_eta']:.3g} ± {b['total_sigma_eta']:.2g} (95 % upper bound "
             f"{b['total_upper_95_eta']:.3g}), goal {b['goal_eta']:g}: {b['verdict']}")
    return b
