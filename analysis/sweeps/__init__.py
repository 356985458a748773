"""Release-tolerance sweeps on Dask: every case a full free fall of the detector.

One module per job:

- :mod:`.cases`: what a case is (:class:`Case`, :class:`Sweep`), the builders (:func:`grid_sweep`,
  :func:`cm_offset_sweep`, :func:`monte_carlo_sweep`), per-case seeds, :func:`apply_overrides` and the
  :func:`effective_config` a case runs;
- :mod:`.metrics`: what one case measures (:func:`evaluate_case`: the peak, the rigid-band peak, the lock-in
  amplitude at f_s) and :func:`run_case` (one case in this process);
- :mod:`.store`: the on-disk store of finished cases, keyed by :func:`config_hash`;
- :mod:`.engine`: :func:`run_cases` / :func:`run_sweeps` on a Dask cluster, resumable from the store;
- :mod:`.scheduler`: :func:`check_scheduler`, whether a scheduler address is a Dask scheduler (bounded probe);
- :mod:`.tolerances`: the pass/fail boundary (:func:`tolerance_from_grid`), :func:`power_law_fit` and the
  reference :func:`bisect_tolerance`;
- :mod:`.summary`: the four default sweeps and the summary of their records;
- :mod:`.params`: scans of any numeric config field (``PATH=START:STOP:N``, :func:`scan_sweep`);
- :mod:`.measures`: what a scan case measures (:func:`measure_case`: the modes, simulate and budget analyses)
  and its task (:func:`measure_task`).

Every function returns its results; no module keeps state between calls (apart from the code fingerprint,
computed once per process).
"""

from .cases import (
    DEG,
    SWEEP_PARAMETERS,
    Case,
    Sweep,
    SweepError,
    apply_overrides,
    case_seed,
    check_parameter,
    cm_offset_sweep,
    effective_config,
    grid_sweep,
    monte_carlo_sweep,
)
from .engine import (
    Cluster,
    SweepInterrupted,
    check_workers,
    run_case_task,
    run_cases,
    run_sweeps,
    stderr_progress,
    warm_up,
)
from .measures import MEASURES, check_measures, measure_case, measure_task
from .metrics import (
    METRIC_VERSION,
    RESULT_KEYS,
    RUNNER_NAME,
    detected_lines,
    differential_displacement,
    evaluate_case,
    lockin_fit,
    package_mass_properties,
    plant_differential_displacement,
    rigid_band_peak,
    run_case,
    simulate_case,
)
from .params import MAX_SCAN_CASES, ParamAxis, parse_param, scan_sweep
from .scheduler import SchedulerError, check_scheduler
from .store import (
    CaseLock,
    check_record,
    code_fingerprint,
    config_hash,
    fingerprint_files,
    library_versions,
    read_record,
    record_path,
    result_checksum,
    write_record,
)
from .summary import PAPER_RATE_TOLERANCE_DEG_S, build_default_sweeps, summarize
from .tolerances import bisect_tolerance, power_law_fit, tolerance_from_grid, verdict

__all__ = [
    "SweepError", "SWEEP_PARAMETERS", "DEG", "METRIC_VERSION", "RUNNER_NAME", "Case", "Sweep", "grid_sweep",
    "monte_carlo_sweep", "cm_offset_sweep", "case_seed", "check_parameter", "apply_overrides", "effective_config",
    "config_hash", "code_fingerprint", "fingerprint_files", "record_path", "read_record", "write_record",
    "package_mass_properties", "simulate_case", "differential_displacement", "plant_differential_displacement",
    "lockin_fit", "detected_lines", "rigid_band_peak", "evaluate_case", "run_case", "run_case_task",
    "check_workers", "check_scheduler", "stderr_progress", "Cluster", "SchedulerError", "SweepInterrupted", "warm_up",
    "run_cases", "run_sweeps", "check_record", "result_checksum", "library_versions", "CaseLock", "RESULT_KEYS",
    "verdict",
    "tolerance_from_grid", "power_law_fit", "bisect_tolerance",
    "build_default_sweeps", "summarize", "PAPER_RATE_TOLERANCE_DEG_S",
    "ParamAxis", "MAX_SCAN_CASES", "parse_param", "scan_sweep", "MEASURES", "check_measures", "measure_case",
    "measure_task",
]
