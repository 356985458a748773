"""The sweep engine: cases evaluated on Dask, finished cases kept in the store, records returned in case order.

Tasks carry the base YAML text, the case's overrides dict and its seed, never pydrake objects
(:func:`run_case_task`); each finished case is written to the store (:mod:`.store`) by the client, so an
interrupted sweep resumes by running only the missing cases and workers need no shared file system.  Results
come back ordered by case index and do not depend on the number of workers (each case is a deterministic
single-threaded computation; per-case seeds come from the sweep seed, the sweep name and the case index,
:func:`~.cases.case_seed`).  A local ``LocalCluster`` (processes, one thread each) is started for ``workers=N``;
``scheduler="tcp://host:port"`` uses an existing cluster (its workers must have this package installed).
"""

from __future__ import annotations

import json
import logging
import os
import sys
import time
from pathlib import Path
from typing import Callable, Dict, List, Optional, Sequence

import numpy as np
from distributed import Client, LocalCluster, as_completed

from eptest_drake.progress import advance

from .cases import Case, Sweep, SweepError, effective_config
from .metrics import run_case
from .store import config_hash, read_record, record_path, write_record

__all__ = ["check_workers", "stderr_progress", "Cluster", "warm_up", "run_case_task", "run_cases", "run_sweeps"]


def check_workers(workers) -> Optional[int]:
    """``None`` (→ this machine's cores) or an integer ≥ 1; anything else a one-line :class:`SweepError`."""
    if workers is None:
        return None
    if isinstance(workers, bool) or not isinstance(workers, (int, np.integer)):
        raise SweepError(f"workers: must be an integer >= 1, got {workers!r}")
    if workers < 1:
        raise SweepError(f"workers: must be >= 1, got {workers}")
    return int(workers)


def stderr_progress(msg: str) -> None:
    """Default progress sink: ``[sweep] msg`` on stderr."""
    print(f"[sweep] {msg}", file=sys.stderr, flush=True)


def run_case_task(payload: dict) -> dict:
    """The Dask task: ``payload`` = {"config_yaml", "overrides", "seed"} (plain data only); returns
    {"result": :func:`~.metrics.run_case`'s dict, "wall_s": its wall time on the worker}."""
    t0 = time.perf_counter()
    res = run_case(payload["config_yaml"], payload["overrides"], payload["seed"])
    return {"result": res, "wall_s": time.perf_counter() - t0}


def warm_up() -> bool:
    """A no-op task (run on every worker with ``client.run``): the worker has imported this package, and
    pydrake with it, before anything is timed."""
    return True


class Cluster:
    """A Dask client on a local cluster (``workers`` processes, one thread each) or on ``scheduler``; a context
    manager that closes what it started."""

    def __init__(self, workers: Optional[int], scheduler: Optional[str]):
        self.cluster = None
        if scheduler:
            try:
                self.client = Client(scheduler, timeout="20s")
            except (OSError, TimeoutError) as e:
                raise SweepError(f"scheduler: cannot connect to {scheduler!r} ({' '.join(str(e).split())})") from None
        else:
            n = workers or os.cpu_count() or 1
            self.cluster = LocalCluster(n_workers=n, processes=True, threads_per_worker=1,
                                        silence_logs=logging.ERROR, dashboard_address=":0")
            self.client = Client(self.cluster)

    def close(self):
        try:
            self.client.close()
        finally:
            if self.cluster is not None:
                self.cluster.close()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()


def _records(config_yaml: str, cases: Sequence[Case]) -> List[dict]:
    recs = []
    for c in cases:
        cfg = effective_config(config_yaml, c.overrides, c.seed)
        recs.append({"sweep": c.sweep, "index": c.index, "seed": c.seed, "hash": config_hash(cfg),
                     "overrides": dict(c.overrides), "result": None, "wall_s": None})
    return recs


def run_cases(config_yaml: str, cases: Sequence[Case], *, workers: Optional[int] = None,
              scheduler: Optional[str] = None, store: Optional[os.PathLike] = None,
              progress: Optional[Callable[[str], None]] = stderr_progress, client=None,
              label: str = "sweep", task: Callable[[dict], dict] = None) -> List[dict]:
    """Evaluate ``cases`` (with the base configuration ``config_yaml``) on Dask; return one record per case in
    the order given: {"sweep", "index", "seed", "hash", "overrides", "result", "wall_s"} (``wall_s``: the
    case's wall time on its worker when it ran, kept in the store; ``result`` is
    :func:`~.metrics.evaluate_case`'s dict).

    ``store``: directory of finished cases (``<hash>.json``); cases found there are not run again, and each
    case is written there as soon as it finishes, so an interrupted call resumes.  ``workers``: local cluster
    size (default: cores); ``scheduler``: address of an existing scheduler; ``client``: an existing
    ``distributed.Client`` (neither is started nor closed here).  If a case raises, the other cases still
    finish and are stored, then the first error is raised.  Progress (cases done / total) goes to
    ``progress``.  ``task``: the function run per case (default :func:`run_case_task`; tests wrap it).
    """
    task = task or run_case_task
    workers = check_workers(workers)
    if scheduler is not None and not isinstance(scheduler, str):
        raise SweepError(f"scheduler: must be an address string such as tcp://host:8786, got {scheduler!r}")
    progress = progress or (lambda m: None)
    store = Path(store) if store is not None else None
    if store is not None:
        store.mkdir(parents=True, exist_ok=True)
    recs = _records(config_yaml, cases)
    total = len(recs)
    todo = []
    for i, r in enumerate(recs):
        old = read_record(record_path(store, r["hash"]), r["hash"]) if store is not None else None
        if old is not None:
            r["result"] = old["result"]
            r["wall_s"] = old.get("wall_s")
            continue
        todo.append(i)
    done = total - len(todo)
    progress(f"{label}: {done}/{total} cases done ({done} from the store), {len(todo)} to run")
    advance(progress, label, done, total, "cases")
    if not todo:
        return recs
    owner = None
    if client is None:
        owner = Cluster(workers, scheduler)
        client = owner.client
        progress(f"{label}: Dask dashboard at {client.dashboard_link}")
    errors = []
    try:
        futs = {}
        for i in todo:
            r = recs[i]
            payload = {"config_yaml": config_yaml, "overrides": r["overrides"], "seed": r["seed"]}
            f = client.submit(task, payload, key=f"eptest-case-{r['hash']}-{i}", pure=False)
            futs[f] = i
        for f in as_completed(futs):
            i = futs[f]
            r = recs[i]
            try:
                out = f.result()
            except Exception as e:                               # noqa: BLE001 - reported after the others
                errors.append((r, e))
                progress(f"{label}: case {r['sweep']}[{r['index']}] failed: {type(e).__name__}: {e}")
                continue
            r["result"] = json.loads(json.dumps(out["result"], sort_keys=True))  # as a stored record reads
            r["wall_s"] = float(out["wall_s"])
            if store is not None:
                write_record(record_path(store, r["hash"]), r)
            done += 1
            advance(progress, label, done, total, "cases", f"{label}: {done}/{total} cases done")
    finally:
        if owner is not None:
            owner.close()
    if errors:
        r, e = errors[0]
        raise RuntimeError(f"{len(errors)} of {total} sweep cases failed; first: {r['sweep']}[{r['index']}] "
                           f"overrides {r['overrides']}: {type(e).__name__}: {e}") from e
    return recs


def run_sweeps(config_yaml: str, sweeps: Sequence[Sweep], **kw) -> Dict[str, List[dict]]:
    """Run several sweeps in one Dask session (one cluster); returns sweep name → its records in case order.
    Keyword arguments as for :func:`run_cases`."""
    cases = [c for s in sweeps for c in s.cases]
    recs = run_cases(config_yaml, cases, **kw)
    out, k = {}, 0
    for s in sweeps:
        out[s.name] = recs[k:k + len(s.cases)]
        k += len(s.cases)
    return out
