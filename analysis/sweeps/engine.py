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

import contextlib
import json
import logging
import os
import shutil
import signal
import sys
import tempfile
import threading
import time
import warnings
from pathlib import Path
from typing import Callable, Dict, List, Optional, Sequence

import dask
import numpy as np
from distributed import Client, LocalCluster, WorkerPlugin, as_completed

from eptest_drake.atomic import pid_alive
from eptest_drake.progress import advance
from eptest_drake.systems import forces_kernel

from .cases import Case, Sweep, SweepError, effective_config
from .metrics import RESULT_KEYS, run_case
from .scheduler import SchedulerError, check_scheduler
from .store import CaseLock, check_record, config_hash, record_path, write_record

__all__ = ["check_workers", "check_scheduler", "stderr_progress", "Cluster", "SchedulerError", "SweepInterrupted", "warm_up",
           "run_case_task", "run_cases", "run_sweeps"]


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


class CompiledKernels(WorkerPlugin):
    """A Dask worker plugin: each worker compiles the fall's force kernels (or loads them from numba's cache)
    when it starts, or when the plugin is registered with a running worker, before its first case
    (:func:`eptest_drake.systems.forces_kernel.warm_up`)."""

    name = "eptest-drake-compiled-kernels"

    def setup(self, worker):
        forces_kernel.warm_up()


class SweepInterrupted(KeyboardInterrupt):
    """Ctrl-C during a sweep, after the cluster was shut down quietly; ``cases_kept``: how many of the sweep's
    cases are in the store (a rerun resumes from them)."""

    def __init__(self, cases_kept: int):
        super().__init__(f"{cases_kept} cases kept in the store")
        self.cases_kept = cases_kept


@contextlib.contextmanager
def _sigint_ignored():
    """SIGINT ignored while the local cluster's processes start: they inherit the disposition, so Ctrl-C at a
    terminal (sent to the whole process group) reaches only this process, which shuts them down quietly."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    old = signal.signal(signal.SIGINT, signal.SIG_IGN)
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, old)


def _scratch_dir(store: Optional[Path]) -> Path:
    """Dask's local directory for a local cluster: ``<store>/.dask-scratch-<pid>`` (inside ``--out`` for the
    commands' default stores; a killed run's is removed here), else a private ``eptest-drake-dask-*``
    directory of the temporary directory (mode 0700); removed when the cluster closes."""
    if store is None:
        return Path(tempfile.mkdtemp(prefix="eptest-drake-dask-"))
    for old in Path(store).glob(".dask-scratch-*"):
        pid = old.name.rsplit("-", 1)[-1]
        if pid.isdigit() and not pid_alive(int(pid)) and old.is_dir() and not old.is_symlink():
            shutil.rmtree(old, ignore_errors=True)
    d = Path(store) / f".dask-scratch-{os.getpid()}"
    if d.is_symlink():
        d.unlink()
    d.mkdir(mode=0o700, exist_ok=True)
    return d


#: multiprocessing's resource tracker (a process of its own, started with this interpreter's -W options) warns
#: of "leaked semaphore objects" when a run is killed before its workers exit; it removes them all the same
_QUIET_TRACKER = "ignore::UserWarning:multiprocessing.resource_tracker"


class Cluster:
    """A Dask client on a local cluster (``workers`` processes, one thread each) or on ``scheduler``; a context
    manager that closes what it started, quietly (Dask's shutdown logging is silenced, and stays so).  Its
    workers compile the force kernels at start (:class:`CompiledKernels`).

    The local cluster listens on 127.0.0.1 only (scheduler, workers, nannies and the dashboard); its scratch
    space (Dask's ``local_directory``) is ``local_directory`` (default :func:`_scratch_dir` of no store: a
    private temporary directory), removed when the cluster closes."""

    def __init__(self, workers: Optional[int], scheduler: Optional[str], local_directory: Optional[Path] = None):
        self.cluster = None
        self.scratch = None
        if scheduler:
            check_scheduler(scheduler)
            try:
                with dask.config.set({"distributed.comm.timeouts.connect": "20s"}):
                    self.client = Client(scheduler, timeout="20s")
            except (OSError, TimeoutError, ValueError) as e:
                raise SchedulerError(f"scheduler: cannot connect to {scheduler!r} "
                                     f"({' '.join(str(e).split())})") from None
        else:
            n = workers or os.cpu_count() or 1
            self.scratch = Path(local_directory) if local_directory is not None else _scratch_dir(None)
            self.scratch.mkdir(mode=0o700, parents=True, exist_ok=True)
            if _QUIET_TRACKER not in sys.warnoptions:
                sys.warnoptions.append(_QUIET_TRACKER)
            warnings.filterwarnings("ignore", category=UserWarning, module="multiprocessing.resource_tracker")
            try:
                with _sigint_ignored(), dask.config.set({"temporary-directory": str(self.scratch)}):
                    self.cluster = LocalCluster(n_workers=n, processes=True, threads_per_worker=1,
                                                silence_logs=logging.ERROR, host="127.0.0.1",
                                                dashboard_address="127.0.0.1:0",
                                                local_directory=str(self.scratch))
                self.client = Client(self.cluster)
            except BaseException:
                if self.cluster is not None:
                    with _quiet_dask(restore=False):
                        self.cluster.close()
                shutil.rmtree(self.scratch, ignore_errors=True)
                raise
        self.client.register_plugin(CompiledKernels())     # every worker compiles the kernels before its first case

    def close(self):
        # the loggers stay at CRITICAL: a worker's last heartbeat, handled after the close returned, is not news
        with _quiet_dask(restore=self.cluster is None):
            try:
                self.client.close()
            finally:
                if self.cluster is not None:
                    self.cluster.close()
                if self.scratch is not None:
                    shutil.rmtree(self.scratch, ignore_errors=True)

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()


@contextlib.contextmanager
def _quiet_dask(restore: bool = True):
    """Dask's loggers at CRITICAL while a cluster shuts down (an interrupted sweep's cancelled tasks and closed
    comms are not news), and after it unless ``restore``."""
    loggers = [logging.getLogger(n) for n in ("distributed", "tornado", "asyncio")]
    levels = [lg.level for lg in loggers]
    for lg in loggers:
        lg.setLevel(logging.CRITICAL)
    try:
        yield
    finally:
        if restore:
            for lg, lv in zip(loggers, levels):
                lg.setLevel(lv)


def _records(config_yaml: str, cases: Sequence[Case]) -> List[dict]:
    recs = []
    for c in cases:
        cfg = effective_config(config_yaml, c.overrides, c.seed)
        recs.append({"sweep": c.sweep, "index": c.index, "seed": c.seed, "hash": config_hash(cfg),
                     "overrides": dict(c.overrides), "result": None, "wall_s": None})
    return recs


def _use(r: dict, old: dict) -> None:
    r["result"] = old["result"]
    r["wall_s"] = old.get("wall_s")


def _stored(store, r, warn, keys=RESULT_KEYS) -> Optional[dict]:
    """The sound stored record of ``r``'s case (its result holding ``keys``), or None (a damaged one reported
    through ``warn``)."""
    if store is None:
        return None
    rec, why = check_record(record_path(store, r["hash"]), r["hash"], keys)
    if why:
        warn(f"stored case {r['sweep']}[{r['index']}] ({r['hash']}) is recomputed: {why}")
    return rec


def run_cases(config_yaml: str, cases: Sequence[Case], *, workers: Optional[int] = None,
              scheduler: Optional[str] = None, store: Optional[os.PathLike] = None,
              progress: Optional[Callable[[str], None]] = stderr_progress, client=None,
              label: str = "sweep", task: Callable[[dict], dict] = None,
              result_keys: Sequence[str] = RESULT_KEYS) -> List[dict]:
    """Evaluate ``cases`` (with the base configuration ``config_yaml``) on Dask; return one record per case in
    the order given: {"sweep", "index", "seed", "hash", "overrides", "result", "wall_s"} (``wall_s``: the
    case's wall time on its worker when it ran, kept in the store; ``result`` is
    :func:`~.metrics.evaluate_case`'s dict).

    ``store``: directory of finished cases (``<hash>.json``); sound records found there are not run again (a
    damaged one is recomputed with a warning, :func:`~.store.check_record`), and each case is written there as
    soon as it finishes, so an interrupted call resumes.  Each case is computed under its :class:`~.store.CaseLock`:
    a case another run is computing is waited for and taken from the store, so two runs on one store never
    compute a case twice.  ``workers``: local cluster size (default: cores); ``scheduler``: address of an existing
    scheduler; ``client``: an existing ``distributed.Client`` (neither is started nor closed here).  If a case
    raises, the other cases still finish and are stored, then the first error is raised.  Ctrl-C shuts the
    cluster down and raises :class:`SweepInterrupted` (how many cases the store keeps).  Progress (cases done /
    total) and warnings go to ``progress`` (warnings to stderr when it is None).  ``task``: the function run per case (default
    :func:`run_case_task`; tests wrap it); ``result_keys``: the keys a stored result of ``task`` must hold to be
    reused (default: :func:`~.metrics.evaluate_case`'s).
    """
    task = task or run_case_task
    workers = check_workers(workers)
    if scheduler is not None and not isinstance(scheduler, str):
        raise SchedulerError(f"scheduler: must be an address string such as tcp://host:8786, got {scheduler!r}")
    silent = progress is None
    progress = progress or (lambda m: None)

    def warn(msg):                  # through progress, or on stderr when progress is silenced: never lost
        if silent:
            print(f"[sweep] warning: {msg}", file=sys.stderr, flush=True)
        else:
            progress(f"{label}: warning: {msg}")

    store = Path(store) if store is not None else None
    if store is not None:
        store.mkdir(parents=True, exist_ok=True)
    recs = _records(config_yaml, cases)
    total = len(recs)
    todo = []
    for i, r in enumerate(recs):
        old = _stored(store, r, warn, result_keys)
        if old is not None:
            _use(r, old)
        else:
            todo.append(i)
    done = total - len(todo)
    progress(f"{label}: {done}/{total} cases done ({done} from the store), {len(todo)} to run")
    advance(progress, label, done, total, "cases")
    if not todo:
        return recs
    state = {"done": done, "owner": None, "client": client}
    errors = []
    try:
        _compute(config_yaml, recs, todo, store, task, workers, scheduler, state, errors, progress, warn, label,
                 result_keys)
    except KeyboardInterrupt:
        if state["owner"] is not None:
            state["owner"].close()
            state["owner"] = None
        raise SweepInterrupted(state["done"]) from None
    finally:
        if state["owner"] is not None:
            state["owner"].close()
    if errors:
        r, e = errors[0]
        raise RuntimeError(f"{len(errors)} of {total} sweep cases failed; first: {r['sweep']}[{r['index']}] "
                           f"overrides {r['overrides']}: {type(e).__name__}: {e}") from e
    return recs


def _compute(config_yaml, recs, todo, store, task, workers, scheduler, state, errors, progress, warn, label,
             result_keys=RESULT_KEYS):
    """Run the cases ``todo`` (indices into ``recs``), a window of them at a time, each under its case lock."""
    total = len(recs)
    locks: Dict[int, CaseLock] = {}
    futs = {}

    def client():
        if state["client"] is None:
            state["owner"] = Cluster(workers, scheduler, None if scheduler or store is None else _scratch_dir(store))
            state["client"] = state["owner"].client
            progress(f"{label}: Dask dashboard at {state['client'].dashboard_link}")
        return state["client"]

    def claim(i, blocking) -> bool:
        """True if this run is to compute case i (its lock held, no sound record appeared meanwhile)."""
        r = recs[i]
        if store is None:
            return True
        lock = CaseLock(store, r["hash"])
        if not lock.acquire(blocking):
            lock.release()
            return False
        old = _stored(store, r, lambda m: None, result_keys)     # (a damaged record was reported before)
        if old is not None:                 # another run finished it while we waited
            lock.release()
            _use(r, old)
            state["done"] += 1
            progress(f"{label}: {state['done']}/{total} cases done ({r['sweep']}[{r['index']}] by another run)")
            return None
        locks[i] = lock
        return True

    ac = None                                # as_completed over the futures in flight (made with the client)

    def submit(i):
        nonlocal ac
        r = recs[i]
        payload = {"config_yaml": config_yaml, "overrides": r["overrides"], "seed": r["seed"]}
        f = client().submit(task, payload, key=f"eptest-case-{r['hash']}-{i}", pure=False)
        futs[f] = i
        if ac is None:
            ac = as_completed([f])
        else:
            ac.add(f)

    try:
        pending, waiting = list(todo), []
        window = None
        while pending or waiting or futs:
            if window is None and (pending or waiting):
                window = 2 * max(1, sum(client().nthreads().values()))
            while pending and len(futs) < window:
                i = pending.pop(0)
                got = claim(i, blocking=False)
                if got:
                    submit(i)
                elif got is False:
                    waiting.append(i)
            if not futs and waiting:        # only cases another run holds: wait for it, then take or compute
                i = waiting.pop(0)
                progress(f"{label}: waiting for another run computing {recs[i]['sweep']}[{recs[i]['index']}]")
                if claim(i, blocking=True):
                    submit(i)
                continue
            if not futs:
                continue
            f = next(ac)
            i = futs.pop(f)
            r = recs[i]
            try:
                out = f.result()
            except Exception as e:                               # noqa: BLE001 - reported after the others
                errors.append((r, e))
                progress(f"{label}: case {r['sweep']}[{r['index']}] failed: {type(e).__name__}: {e}")
            else:
                r["result"] = json.loads(json.dumps(out["result"], sort_keys=True))  # as a stored record reads
                r["wall_s"] = float(out["wall_s"])
                if store is not None:
                    write_record(record_path(store, r["hash"]), r)
                state["done"] += 1
                advance(progress, label, state["done"], total, "cases", f"{label}: {state['done']}/{total} cases done")
            if i in locks:
                locks.pop(i).release()
    finally:
        for lock in locks.values():
            lock.release()
        for f in futs:
            f.cancel()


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
