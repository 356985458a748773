"""``eptest-drake sweep``: the default release-tolerance sweeps (``bench sweep`` is in :mod:`eptest_drake.app.bench`).

:func:`run` builds four sweeps from ``cfg.sweep`` (see :class:`~eptest_drake.config.SweepConfig`), runs them in
one Dask session with :func:`~eptest_drake.analysis.sweeps.run_sweeps` (store: ``sweep.store_dir`` or
``<out>/sweep_store``, so a second call only runs what is missing), and writes

- ``sweep_rate_error.png``: peak |y_A − y_B| against the release rate error, one curve per direction (and their
  relative differences), with the precession-related (rigid-band) part, the end-of-scale, our tolerance and the
  paper's 0.1 deg/s;
- ``sweep_cm_offset.png``: peak |y_A − y_B| against the CM offset, with the end-of-scale and the tolerances;
- ``sweep_inertia_ratio.png``: peak and f_s content against the package inertia ratio, commensurate ratios marked;
- ``sweep_monte_carlo.png``: the Monte Carlo draws against the end-of-scale and the η goal
  (figures in ``--format``; :mod:`.sweep_figures`);
- ``sweeps.json`` (everything returned; strict JSON with provenance) and ``sweeps.csv`` (one row per case).

Every case is a full free fall of ``simulation.duration_s`` (or ``sweep.duration_s``) seconds.
"""

from __future__ import annotations

import csv
from pathlib import Path
from typing import Callable, Optional

from eptest_drake.analysis import sweeps
from eptest_drake.analysis.sweeps import PAPER_RATE_TOLERANCE_DEG_S, build_default_sweeps, summarize
from eptest_drake.config import Config, dump_config, validate_sweep_grid

from .. import jsonio
from ..outputs import atomic_open
from ..outputs import store_root as store_dir_of
from .sweep_figures import figure_captions, sweep_figures

__all__ = ["build_default_sweeps", "summarize", "run", "figure_captions", "PAPER_RATE_TOLERANCE_DEG_S"]

_CSV_FIELDS = ["sweep", "index", "seed", "hash", "rate_error_deg_s", "rate_error_direction_deg",
               "cm_offset_A_x_m", "cm_offset_A_y_m", "cm_offset_A_z_m", "cm_offset_B_x_m", "cm_offset_B_y_m",
               "cm_offset_B_z_m", "inertia_C_x", "package_ratio", "lambda_over_spin", "peak_m", "peak_time_s",
               "peak_rigid_band_m", "amplitude_fs_m", "passed", "end_of_scale_m", "duration_s", "wall_s"]


def _write_csv(path: Path, summary: dict) -> None:
    with atomic_open(path, "w", newline="", encoding="utf-8") as f:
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


def run(cfg: Config, out_dir, workers: Optional[int] = None, scheduler: Optional[str] = None,
        progress: Optional[Callable[[str], None]] = sweeps.stderr_progress) -> dict:
    """Run the default sweeps (:func:`build_default_sweeps`) on a local cluster of ``workers`` processes
    (default: cores) or on ``scheduler``; write the figures, ``sweeps.json`` and ``sweeps.csv`` to ``out_dir``
    and return the JSON dict (keys ``rate_error``, ``cm_offset``, ``inertia_ratio``, ``monte_carlo``, …)."""

    sweeps.check_workers(workers)
    validate_sweep_grid(cfg)
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    store = store_dir_of(out, cfg.sweep.store_dir, "sweep", "sweep_store")
    todo = build_default_sweeps(cfg)
    text = dump_config(cfg)
    results = sweeps.run_sweeps(text, todo, workers=workers, scheduler=scheduler, store=store, progress=progress)
    summary = summarize(cfg, results)
    summary["rigid_band_hz"] = cfg.sweep.rigid_band_hz
    summary["store"] = str(store)
    summary["n_cases"] = sum(len(s.cases) for s in todo)
    sweep_figures(summary, out, cfg.release.spin_rate_hz, cfg.budget.eta_goal)
    jsonio.write(out / "sweeps.json", summary, text)
    _write_csv(out / "sweeps.csv", summary)
    return summary
