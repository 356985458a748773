"""``eptest-drake sweep --param PATH=START:STOP:N [--param …] [--log] [--measure modes,budget,simulate]``: a scan
of any numeric configuration fields (their grids' Cartesian product), each case evaluated with the named
analyses on the sweeps' Dask engine and store (resumable; results independent of the number of workers).

Outputs in ``out_dir``:

- ``scan.png``: one figure for the scan, a panel per measured quantity: curves against the field for one
  ``--param``, maps over the two fields for two, curves against the first field (one per combination of the
  others) for more;
- ``scan.json`` (the grids, the measures and every case's results) and ``scan.csv`` (one row per case).

Each case runs the configuration's own ``simulation`` settings (the ``sweep`` section's fall settings are for
the release-tolerance sweeps and are not applied); with readout noise each case draws its own noise seed.
The store is ``sweep.store_dir`` (or ``<out>/sweep_store``), one sub-directory per set of measures.
"""

from __future__ import annotations

import copy
import csv
import functools
import itertools
import math
from pathlib import Path
from typing import Callable, Optional, Sequence

import numpy as np

from eptest_drake.analysis import sweeps
from eptest_drake.analysis.sweeps.measures import HEADLINE, MEASURE_VERSION, check_measures, measure_task
from eptest_drake.analysis.sweeps.params import scan_sweep
from eptest_drake.config import Config, dump_config

from .. import jsonio
from ..figures import new_figure, save
from ..outputs import atomic_open
from ..outputs import store_root as store_dir_of

__all__ = ["run", "scan_config", "FILES"]

FILES = ["scan.png", "scan.json", "scan.csv"]


def scan_config(cfg: Config) -> Config:
    """``cfg`` with a sweep section that keeps the ``simulation`` settings (no fall duration, integrator or
    gravity-flag override), so a case runs what the named commands run."""
    out = copy.deepcopy(cfg)
    sw, sim = out.sweep, out.simulation
    sw.duration_s, sw.integrator = 0.0, ""
    sw.include_capsule_gravity, sw.include_earth_gradient = sim.include_capsule_gravity, sim.include_earth_gradient
    return out


def _flat(result: dict) -> dict:
    row = {}
    for m, vals in result.items():
        for k, v in vals.items():
            row[f"{m}.{k}"] = ";".join(repr(x) for x in v) if isinstance(v, list) else v
    return row


def _value(case: dict, measure: str, key: str) -> float:
    v = case["result"].get(measure, {}).get(key)
    return float(v) if isinstance(v, (int, float)) and not isinstance(v, bool) else math.nan


def _log_y(y: np.ndarray) -> bool:
    y = y[np.isfinite(y)]
    return y.size > 1 and bool(np.all(y > 0)) and y.max() / y.min() > 100


def _guides(ax, measure: str, key: str, cfg: Config) -> None:
    if measure == "modes" and key in ("closest_bins", "paper_closest_bins"):
        ax.axhline(cfg.modes.flag_within_bins, color="r", ls="--", lw=1, label="commensurate below")
    if measure == "budget" and key in ("total_linear_eta", "total_upper_95_eta"):
        ax.axhline(cfg.budget.eta_goal, color="r", ls="--", lw=1, label="goal")


def _figure(cfg: Config, axes_: Sequence, cases: list, measures: Sequence[str], path: Path) -> None:
    heads = [(m, k, lab) for m in measures for k, lab in HEADLINE[m]]
    ncol = min(len(heads), 3)
    nrow = math.ceil(len(heads) / ncol)
    fig, axs = new_figure(nrow, ncol, figsize=(5.2 * ncol, 4.0 * nrow))
    shape = [len(a.values) for a in axes_]
    for i, (m, k, lab) in enumerate(heads):
        ax = axs[i // ncol][i % ncol]
        Z = np.array([_value(c, m, k) for c in cases]).reshape(shape)
        x0 = np.asarray(axes_[0].values)
        if len(axes_) == 2:
            x1 = np.asarray(axes_[1].values)
            pc = ax.pcolormesh(x0, x1, Z.T, shading="auto", cmap="viridis")
            fig.colorbar(pc, ax=ax, label=lab)
            ax.set_ylabel(axes_[1].path)
            if axes_[1].log:
                ax.set_yscale("log")
        else:
            others = list(itertools.product(*[range(n) for n in shape[1:]]))
            for j, idx in enumerate(others[:10]):
                y = Z[(slice(None),) + idx] if idx else Z
                tag = ", ".join(f"{a.path} = {a.values[t]:.4g}" for a, t in zip(axes_[1:], idx))
                ax.plot(x0, y, "o-", ms=3, color=f"C{j}", label=tag or None)
            if _log_y(Z.ravel()):
                ax.set_yscale("log")
            _guides(ax, m, k, cfg)
            ax.set_ylabel(lab)
            ax.grid(alpha=0.3, which="both")
            if len(axes_) > 1 or ax.get_legend_handles_labels()[0]:
                ax.legend(fontsize=6)
        ax.set_xlabel(axes_[0].path)
        if axes_[0].log:
            ax.set_xscale("log")
        ax.set_title(f"{m}: {lab}", fontsize=9)
        if ax.get_yscale() == "linear" and len(axes_) != 2:
            ax.ticklabel_format(axis="y", useOffset=False)
    for j in range(len(heads), nrow * ncol):
        axs[j // ncol][j % ncol].set_visible(False)
    more = "" if len(axes_) < 3 else f" (first 10 combinations of {len(axes_) - 1} further fields)"
    fig.suptitle(f"Scan of {' × '.join(a.path for a in axes_)}: {len(cases)} cases{more}", fontsize=10)
    save(fig, path.parent, path.stem)


def run(cfg: Config, out_dir, params: Sequence[str], *, log: bool = False, measures: str = "modes",
        workers: Optional[int] = None, scheduler: Optional[str] = None,
        progress: Optional[Callable[[str], None]] = sweeps.stderr_progress) -> dict:
    """Build the scan (:func:`~eptest_drake.analysis.sweeps.params.scan_sweep`, every case validated first), run
    it with :func:`~eptest_drake.analysis.sweeps.run_cases` and the task of the named ``measures``, write the
    figure and tables, and return ``{"params", "measures", "n_cases", "store", "cases": [{"index",
    "overrides", "hash", "result", "wall_s"}], "files"}``."""
    meas = check_measures(measures)
    sweeps.check_workers(workers)
    axes_, sweep = scan_sweep(cfg, params, log=log)
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    root = store_dir_of(out, cfg.sweep.store_dir, "sweep", "sweep_store")
    store = root / f"{MEASURE_VERSION}_{'-'.join(meas)}"
    text = dump_config(scan_config(cfg))
    recs = sweeps.run_cases(text, sweep.cases, workers=workers, scheduler=scheduler, store=store, progress=progress,
                       label="scan", task=functools.partial(measure_task, measures=meas), result_keys=meas)
    cases = [{"index": r["index"], "overrides": r["overrides"], "hash": r["hash"], "result": r["result"],
              "wall_s": r["wall_s"]} for r in recs]
    _figure(cfg, axes_, cases, meas, out / "scan.png")
    rows = [{**{a.path: c["overrides"][a.path] for a in axes_}, **_flat(c["result"])} for c in cases]
    cols = list(dict.fromkeys(k for r in rows for k in r))
    with atomic_open(out / "scan.csv", "w", newline="", encoding="utf-8") as f:
        w = csv.DictWriter(f, fieldnames=["index"] + cols + ["hash"])
        w.writeheader()
        for c, r in zip(cases, rows):
            w.writerow({"index": c["index"], "hash": c["hash"],
                        **{k: repr(v) if isinstance(v, float) else v for k, v in r.items()}})
    summary = {"params": [a.to_dict() for a in axes_], "measures": list(meas), "n_cases": len(cases),
               "store": str(store), "cases": cases, "files": FILES}
    jsonio.write(out / "scan.json", summary, cfg)
    return summary
