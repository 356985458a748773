"""``eptest-drake budget``: the error budget at the signal frequency (``budget.json``, ``budget.csv``,
``fig_budget.png``: each term as an equivalent η against the goal, and the line-leakage table)."""

import csv
import json
from pathlib import Path

from eptest_drake.analysis.budget import error_budget, pair_differential

from ..figures import new_figure, save
from ..outputs import atomic_open, write_text

__all__ = ["run"]


def _figure(b: dict, path: Path):
    fig, axes = new_figure(1, 1, figsize=(9, 4.5))
    ax = axes[0][0]
    names = [t["term"].split(" (")[0] for t in b["terms"]]
    vals = [max(abs(t["eta_equiv"]), 1e-22) for t in b["terms"]]
    ax.barh(range(len(vals)), vals, color="tab:blue")
    ax.axvline(b["goal_eta"], color="r", ls="--", label=f"goal η = {b['goal_eta']:g}")
    ax.axvline(b["total_linear_eta"], color="k", ls=":", label=f"total (linear) {b['total_linear_eta']:.2g}")
    ax.set_yticks(range(len(vals)), names, fontsize=8)
    ax.set_xscale("log")
    ax.set_xlabel("equivalent η at f_s")
    ax.set_title("Error budget at the signal frequency")
    ax.legend(fontsize=8)
    save(fig, path)


def run(cfg, out_dir, progress=lambda m: None, gravity_result=None, modes=None) -> dict:
    """Compute the budget (three η = 0 falls), write its files, return the JSON-able dict."""
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    gravity_result = pair_differential(cfg) if gravity_result is None else gravity_result
    b = error_budget(cfg, gravity_result, progress=progress, modes=modes)
    write_text(out_dir / "budget.json", json.dumps(b, indent=1))
    with atomic_open(out_dir / "budget.csv", "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["term", "accel_m_s2", "accel_g", "eta_equiv", "source"])
        for t in b["terms"]:
            w.writerow([t["term"], t["accel_m_s2"], t["accel_g"], t["eta_equiv"], t["source"]])
    _figure(b, out_dir / "fig_budget.png")
    progress(f"budget: total {b['total_linear_eta']:.3g} (linear), goal {b['goal_eta']:g}: "
             f"{'met' if b['ok'] else 'NOT met'}")
    return b
