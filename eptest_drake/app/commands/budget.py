"""``eptest-drake budget``: the error budget at the signal frequency (``budget.json``, ``budget.csv``,
``fig_budget.png`` (or ``.svg``/``.pdf``): each term as it is counted, an equivalent η with its error bar, against
the goal; and the line-leakage table)."""

import csv
from pathlib import Path

import numpy as np

from eptest_drake.analysis.budget import error_budget, pair_differential

from .. import jsonio
from ..figures import COLORS, new_figure, save
from ..outputs import atomic_open

__all__ = ["run"]


def _counted_terms(b: dict) -> list[dict]:
    """The budget's terms as its total counts them: the capsule once (the larger of the gravity engine's and the
    Diagram's estimate, which describe the same pull), the others as they are."""
    t = b["terms"]
    capsule = t[0] if abs(t[0]["eta_equiv"]) > abs(t[1]["eta_equiv"]) else t[1]
    return [capsule] + t[2:]


def _figure(b: dict, out_dir: Path) -> str:
    """Each counted term as |η| with its 1 σ error bar (where the term has one), the goal and the total; a term
    that is exactly zero (readout noise off) is named, not drawn as a bar."""
    terms = _counted_terms(b)
    fig, axes = new_figure(1, 1, figsize=(9, 4.8))
    ax = axes[0][0]
    y = np.arange(len(terms))[::-1]
    nonzero = [abs(t["eta_equiv"]) for t in terms if t["eta_equiv"] != 0]
    lo = min(nonzero + [b["goal_eta"]]) / 30
    for yi, t in zip(y, terms):
        v = abs(t["eta_equiv"])
        s = t.get("sigma_eta")
        if v == 0:
            ax.text(lo * 1.3, yi, "0 (off in this configuration)", va="center", fontsize=8, color="0.3")
            continue
        ax.barh(yi, v - lo, left=lo, color=COLORS["x"], height=0.6)
        if s:
            ax.errorbar(v, yi, xerr=[[min(s, v - lo * 1.0001)], [s]], fmt="none", ecolor="0.15", capsize=3,
                        lw=1)
    ax.axvline(b["goal_eta"], color=COLORS["goal"], ls="--", label=rf"goal $\eta$ = {b['goal_eta']:g}")
    ax.axvline(b["total_linear_eta"], color=COLORS["total"], ls=":",
               label=f"total (linear sum, capsule once, + 1σ noise) {b['total_linear_eta']:.2g}")
    names = [t["term"].split(" (")[0] for t in terms]
    names[0] = names[0] + "\n(larger of engine and Diagram)"
    ax.set_yticks(y, names, fontsize=8)
    ax.set_ylim(-0.6, len(terms) - 0.4)
    ax.set_axisbelow(True)
    ax.set_xscale("log")
    ax.set_xlim(lo, max([b["goal_eta"] * 3] + [abs(t["eta_equiv"]) + (t.get("sigma_eta") or 0) for t in terms]) * 1.5)
    ax.set_xlabel(r"equivalent $\eta$ at $f_s$ (error bars: 1σ of the EP fit)")
    ax.set_title("Error budget at the signal frequency")
    ax.legend(fontsize=7.5, loc="lower right")
    return save(fig, out_dir, "fig_budget")


def run(cfg, out_dir, progress=lambda m: None, gravity_result=None, modes=None) -> dict:
    """Compute the budget (three η = 0 falls), write its files, return the JSON-able dict."""
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    gravity_result = pair_differential(cfg) if gravity_result is None else gravity_result
    b = error_budget(cfg, gravity_result, progress=progress, modes=modes)
    jsonio.write(out_dir / "budget.json", b, cfg)
    with atomic_open(out_dir / "budget.csv", "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["term", "accel_m_s2", "accel_g", "eta_equiv", "source"])
        for t in b["terms"]:
            w.writerow([t["term"], t["accel_m_s2"], t["accel_g"], t["eta_equiv"], t["source"]])
    _figure(b, out_dir)
    progress(f"budget: total {b['total_linear_eta']:.3g} (linear), goal {b['goal_eta']:g}: "
             f"{'met' if b['ok'] else 'NOT met'}")
    return b
