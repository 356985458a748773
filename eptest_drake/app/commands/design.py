"""``eptest-drake design``: choose the spin rate and case C's principal moments that maximise the
commensurability margin (:func:`~eptest_drake.analysis.design.optimise_design`), map the design space, and
confirm the chosen design with the linear analysis, a full fall and its error budget.

Outputs in ``out_dir``:

- ``fig_design_space.png``: the margin over (spin rate, package I_x/I_t) at the chosen design's transverse
  moments, for the whole line set and for the paper's lines, with the rational resonances λ/f_s = p/q, the
  requirement contour and the default and chosen designs marked;
- ``fig_design_cuts.png``: exact 1-D cuts through the chosen design (margin against the spin rate and against
  I_x/I_t), the default's values marked;
A configuration under which no design within the bounds is feasible (say an unreachable
``design.min_torsion_hz``) ends after the search with one ``error: design.<field>: …`` line and exit status 2,
``--out`` as it was.

- ``design.json`` (everything returned), ``design.csv`` (every design the optimiser evaluated),
  ``design_space.csv`` (the map), ``design_config.yaml`` (the chosen design as a partial configuration for
  ``--config``).
"""

from __future__ import annotations

import csv
from pathlib import Path
from typing import Callable, Optional

import numpy as np
import yaml

from eptest_drake.analysis.design import design_config, optimise_design, validate_design_config
from eptest_drake.analysis.design_confirm import confirm_design
from eptest_drake.analysis.design_space import design_cuts, design_space_map
from eptest_drake.config import ConfigError

from .. import jsonio
from ..figures import new_figure, save
from ..outputs import atomic_open, write_text

__all__ = ["run", "compute", "write", "FILES"]

FILES = ["fig_design_space.png", "fig_design_cuts.png", "design.json", "design.csv", "design_space.csv",
         "design_config.yaml"]


def _ratio_of_lambda(m: dict, lam_over_fs: float) -> float:
    """The map's I_x/I_t at which λ/f_s takes a value (λ/f_s decreases along the ratio axis)."""
    return float(np.interp(lam_over_fs, m["lambda_over_fs"][::-1], m["ratio"][::-1]))


def _space_figure(m: dict, chosen: dict, default: dict, flag_bins: float, path: Path) -> None:
    fig, axes = new_figure(1, 2, figsize=(14, 5.8))
    S, R = m["spin_rate_hz"], m["ratio"]
    vmax = float(max(np.nanmax(m["paper_margin_bins"]), np.nanmax(m["margin_bins"]), flag_bins))
    panels = (("margin_bins", "whole line set (combinations, precession family)"),
              ("paper_margin_bins", "the paper's lines (λ harmonics, f_s ± nλ, elastic modes)"))
    for ax, (key, title) in zip(axes[0], panels):
        Z = np.where(m["feasible"], m[key], np.nan).T
        pc = ax.pcolormesh(S, R, Z, shading="auto", cmap="viridis", vmin=0.0, vmax=vmax)
        if (~m["feasible"]).any():
            ax.contourf(S, R, (~m["feasible"]).T.astype(float), levels=[0.5, 1.5], colors="none", hatches=["//"])
        if np.nanmax(Z) >= flag_bins:
            ax.contour(S, R, Z, levels=[flag_bins], colors="w", linewidths=1.0, linestyles="--")
        for p, q in m["resonances"]:
            r = _ratio_of_lambda(m, p / q)
            ax.axhline(r, color="tab:red", lw=0.7, ls=":")
            ax.text(S[0], r, f" λ/f_s = {p}/{q}", color="tab:red", fontsize=7, va="bottom", ha="left")
        for d, mk, lab in ((default, "X", "default"), (chosen, "*", "chosen")):
            ax.plot(d["spin_rate_hz"], d["package"]["ratio"], mk, ms=13, mec="k", mfc="w" if lab == "default"
                    else "gold", label=f"{lab}: {d[key]:.3g} bins")
        ax.set_xlabel("spin rate f_s [Hz]")
        ax.set_ylabel("package I_x / I_t")
        ax.set_title(title, fontsize=10)
        ax.legend(fontsize=8, loc="lower left")
        fig.colorbar(pc, ax=ax, label=f"margin [bins of 1/{m['record_length_s']:g} s]")
    tv = m["transverse_kg_m2"]
    fig.suptitle(f"Design space: distance of the closest line to f_s or 2 f_s (C's I_y, I_z = {tv[0]:.4g}, "
                 f"{tv[1]:.4g} kg m²; hatched: infeasible; dashed: {flag_bins:g} bins)", fontsize=10)
    save(fig, path.parent, path.stem)


def _cuts_figure(cuts: dict, chosen: dict, default: dict, path: Path) -> None:
    fig, axes = new_figure(1, 2, figsize=(12, 4.2))
    for ax, (name, xlabel, xc, xd) in zip(axes[0], (
            ("spin", "spin rate f_s [Hz]", chosen["spin_rate_hz"], default["spin_rate_hz"]),
            ("ratio", "package I_x / I_t", chosen["package"]["ratio"], default["package"]["ratio"]))):
        c = cuts[name]
        ax.plot(c["x"], c["margin_bins"], "o-", ms=3, label="whole line set")
        ax.plot(c["x"], c["paper_margin_bins"], "s--", ms=3, alpha=0.7, label="paper's lines")
        ax.axvline(xc, color="gold", lw=2, label=f"chosen ({chosen['margin_bins']:.3g} bins)")
        ax.axvline(xd, color="k", ls=":", label=f"default ({default['margin_bins']:.3g} bins)")
        ax.set_xlabel(xlabel)
        ax.set_ylabel("margin [bins]")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7)
    axes[0][0].set_title("through the chosen design, its inertia fixed", fontsize=10)
    axes[0][1].set_title("through the chosen design, its spin rate fixed (C's I_x varied)", fontsize=10)
    save(fig, path.parent, path.stem)


def _write_tables(out: Path, evals, m: dict) -> None:
    with atomic_open(out / "design.csv", "w", newline="", encoding="utf-8") as f:
        w = csv.writer(f)
        w.writerow(["index", "spin_rate_hz", "I_Cx_kg_m2", "I_Cy_kg_m2", "I_Cz_kg_m2", "package_ratio",
                    "lambda_over_fs", "feasible", "margin_bins", "paper_margin_bins", "closest_line", "violations"])
        for i, e in enumerate(evals):
            w.writerow([i, repr(e.point.spin_rate_hz), *map(repr, e.point.inertia_C_kg_m2), repr(e.package["ratio"]),
                        repr(e.precession_hz / e.point.spin_rate_hz), e.feasible, repr(e.margin_bins),
                        repr(e.paper_margin_bins), (e.closest_line or {}).get("name", ""),
                        ";".join(f"{k}={v:.3g}" for k, v in e.violations.items())])
    with atomic_open(out / "design_space.csv", "w", newline="", encoding="utf-8") as f:
        w = csv.writer(f)
        w.writerow(["spin_rate_hz", "package_ratio", "I_Cx_kg_m2", "lambda_over_fs", "feasible", "margin_bins",
                    "paper_margin_bins"])
        for i, s in enumerate(m["spin_rate_hz"]):
            for j, r in enumerate(m["ratio"]):
                w.writerow([f"{s:.9g}", f"{r:.9g}", f"{m['inertia_C_x_kg_m2'][j]:.9g}",
                            f"{m['lambda_over_fs'][j]:.9g}", bool(m["feasible"][i, j]),
                            f"{m['margin_bins'][i, j]:.6g}", f"{m['paper_margin_bins'][i, j]:.6g}"])


def run(cfg, out_dir, *, confirm: bool = True, gravity_result: Optional[dict] = None,
        progress: Callable[[str], None] = lambda m: None) -> dict:
    """Optimise, map, confirm (unless ``confirm`` is false: ``"confirmed"`` is then None), write the files and
    return :func:`compute`'s JSON-able result."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    result, parts = compute(cfg, confirm=confirm, gravity_result=gravity_result, progress=progress)
    write(cfg, result, parts, out)
    return result


def write(cfg, result: dict, parts: dict, out: Path) -> None:
    """Write the figures, tables, ``design_config.yaml`` and ``design.json`` of :func:`compute`'s output."""
    chosen, default, m = result["chosen"], result["default"], parts["map"]
    flag = result["flag_within_bins"]
    _space_figure(m, chosen, default, flag, out / "fig_design_space.png")
    _cuts_figure(parts["cuts"], chosen, default, out / "fig_design_cuts.png")
    _write_tables(out, parts["evaluations"], m)
    write_text(out / "design_config.yaml",
        "# the design chosen by eptest-drake design (use with --config, over the configuration it started from)\n"
        + yaml.safe_dump({"release": {"spin_rate_hz": chosen["spin_rate_hz"]},
                          "detector": {"C": {"inertia_kg_m2": chosen["inertia_kg_m2"]}}}, sort_keys=False),
        encoding="utf-8")
    jsonio.write(out / "design.json", result, cfg)


def compute(cfg, *, confirm: bool = True, gravity_result: Optional[dict] = None,
            progress: Callable[[str], None] = lambda m: None):
    """Optimise, map and confirm the design of ``cfg``, writing nothing: ``(result, parts)``, the JSON-able
    result (``spin_rate_hz``, ``inertia_kg_m2`` (C's principal moments), ``margin_bins``,
    ``default_margin_bins``, ``confirmed`` ``{"eta_estimate", "eta_uncertainty", "budget", …}`` or None without
    ``confirm``, ``chosen`` and ``default`` (each design's evaluation), ``optimiser`` (settings, designs
    evaluated, timings)) and what the files need (``map``, ``cuts``, ``evaluations``)."""
    progress = progress or (lambda m: None)
    d = cfg.design
    progress(f"design: differential evolution over {', '.join(n for n, lo, hi in _free(cfg))} (seed {d.seed})")
    res = optimise_design(cfg, progress=progress)
    _refuse_infeasible(cfg, res)
    flag = float(cfg.modes.flag_within_bins)
    chosen, default = (res[k].to_dict(d.record_lengths_s, flag) for k in ("chosen", "default"))
    alternatives = [e.to_dict(d.record_lengths_s, flag) for e in res["alternatives"]]
    progress(f"design: {res['nfev']} designs in {res['wall_s']:.1f} s ({res['ms_per_design']:.1f} ms each); "
             f"leaked eta {chosen['leaked_eta']:.4g} (default {default['leaked_eta']:.4g}), margin "
             f"{chosen['margin_bins']:.4g} bins; {len(alternatives)} distinct designs tied")
    m = design_space_map(cfg, res["chosen"].point.inertia_C_kg_m2[1:], progress=progress)
    cuts = design_cuts(cfg, res["chosen"].point)
    dcfg = design_config(cfg, res["chosen"].point)
    validate_design_config(dcfg)
    confirmed = confirm_design(dcfg, gravity_result=gravity_result, progress=progress) if confirm else None
    result = {
        "spin_rate_hz": chosen["spin_rate_hz"], "inertia_kg_m2": chosen["inertia_kg_m2"],
        "margin_bins": chosen["margin_bins"], "default_margin_bins": default["margin_bins"],
        "paper_margin_bins": chosen["paper_margin_bins"], "default_paper_margin_bins": default["paper_margin_bins"],
        "closest_line": chosen["closest_line"], "meets_requirement": chosen["meets_requirement"],
        "leaked_eta": chosen["leaked_eta"], "default_leaked_eta": default["leaked_eta"],
        "leak_line": chosen["leak_line"], "paper_condition": chosen["feasible"],
        "alternatives": [{"spin_rate_hz": a["spin_rate_hz"], "inertia_kg_m2": a["inertia_kg_m2"],
                          "margin_bins": a["margin_bins"], "leaked_eta": a["leaked_eta"],
                          "torsion_hz": a["torsion_hz"], "lambda_over_fs": a["lambda_over_fs"]}
                         for a in alternatives],
        "ties": {"tolerance_rel": d.tie_tolerance_rel, "distinct_rel": d.distinct_rel,
                 "rule": "among the designs whose leaked eta is within tolerance_rel of the best, the largest "
                         "lowest torsion frequency at spin, then the smaller leaked eta, then the larger margin"},
        "flag_within_bins": flag, "confirmed": confirmed, "chosen": chosen, "default": default,
        "default_within_bounds": res["default_within_bounds"],
        "bounds": [{"variable": n, "lo": lo, "hi": hi} for n, lo, hi in res["variables"]],
        "optimiser": {"method": "scipy.optimize.differential_evolution, then Nelder-Mead", "seed": d.seed,
                      "maxiter": d.maxiter, "popsize": d.popsize, "free_variables": res["free"],
                      "n_designs": res["nfev"], "wall_s": res["wall_s"], "ms_per_design": res["ms_per_design"],
                      "history_objective": res["history"],
                      "objective": "log10 of the leaked eta (lock-in leakage of every line), quantised to 1e-4"},
        "design_space": {"resonances": [f"{p}/{q}" for p, q in m["resonances"]],
                         "max_margin_bins": float(np.nanmax(np.where(m["feasible"], m["margin_bins"], np.nan))),
                         "points": [len(m["spin_rate_hz"]), len(m["ratio"])],
                         "nodes": [len(m["node_spin_rate_hz"]), len(m["node_ratio"])]},
        "files": FILES,
    }
    return result, {"map": m, "cuts": cuts, "evaluations": res["evaluations"]}


def _refuse_infeasible(cfg, res: dict) -> None:
    """No design the search evaluated meets the constraints: one line naming the constraint's field (exit 2,
    nothing written), instead of a result with ``feasible: false``.  The constraints are known only once the
    designs are linearised, so this refusal comes after the search (seconds), not at load."""
    evals = res["evaluations"]
    if any(e.feasible for e in evals):
        return
    d = cfg.design
    n = len(evals)
    if any("torsion_above_min" in e.violations for e in evals):
        best = max((min(e.torsion_hz) for e in evals if e.torsion_hz), default=float("nan"))
        raise ConfigError(f"design.min_torsion_hz: no design within the bounds reaches {d.min_torsion_hz:g} Hz: the "
                          f"highest lowest-torsion mode of the {n} designs searched is {best:.4g} Hz")
    if all("minor_axis" in e.violations or "C_triangle_inequality" in e.violations for e in evals):
        raise ConfigError("design.inertia_C_min_kg_m2, design.inertia_C_max_kg_m2: no design within the bounds is a "
                          f"minor-axis package with C's moments obeying the triangle inequality ({n} designs searched)")
    kinds = sorted({k for e in evals for k in e.violations})
    raise ConfigError(f"design: none of the {n} designs searched within the bounds is feasible (violated: "
                      f"{', '.join(kinds)})")


def _free(cfg):
    d = cfg.design
    names = [("spin rate", *d.spin_rate_hz_range), ("C's I_x", d.inertia_C_min_kg_m2[0], d.inertia_C_max_kg_m2[0])]
    names += [("C's I_y = I_z", d.inertia_C_min_kg_m2[1], d.inertia_C_max_kg_m2[1])] if d.axisymmetric else [
        ("C's I_y", d.inertia_C_min_kg_m2[1], d.inertia_C_max_kg_m2[1]),
        ("C's I_z", d.inertia_C_min_kg_m2[2], d.inertia_C_max_kg_m2[2])]
    return [v for v in names if v[2] > v[1]]
