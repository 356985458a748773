"""``bench startup``: the CPU time of ``eptest-drake --version`` and of ``eptest-drake config``, each a fresh
interpreter, as ratios to ``python -c "import numpy"`` measured in the same run (targets: 2 and 6).

CPU time (user + system) of the child processes, from :func:`os.wait4`'s resource usage, so a busy machine
lengthens the wall time but not the measure; each command is run ``repeats`` times and the smallest time kept
(the one least disturbed by other work).
"""

from __future__ import annotations

import os
import subprocess
import sys
import time

__all__ = ["bench_startup", "child_cpu_s"]

#: the commands timed, each after the interpreter: the baseline first
COMMANDS = {"numpy": ["-c", "import numpy"],
            "version": ["-m", "eptest_drake.app.cli", "--version"],
            "config": ["-m", "eptest_drake.app.cli", "config"]}
TARGETS = {"version_ratio": 2.0, "config_ratio": 6.0}


def child_cpu_s(argv) -> tuple[float, float]:
    """(CPU seconds, wall seconds) of one run of ``argv`` (its stdout discarded; a failure raises)."""
    t0 = time.perf_counter()
    p = subprocess.Popen(argv, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    _, status, ru = os.wait4(p.pid, 0)
    wall = time.perf_counter() - t0
    p.returncode = os.waitstatus_to_exitcode(status)
    err = p.stderr.read().decode(errors="replace")
    p.stderr.close()
    if p.returncode != 0:
        raise RuntimeError(f"{' '.join(argv)} exited {p.returncode}: {err.strip()[-300:]}")
    return ru.ru_utime + ru.ru_stime, wall


def bench_startup(cfg=None, progress=lambda m: None, repeats: int = 3) -> dict:
    """``{"<name>_cpu_s", "<name>_wall_s"}`` for numpy, version and config (smallest of ``repeats`` runs),
    ``version_ratio`` and ``config_ratio`` (CPU, against numpy's) and their ``targets``."""
    out = {}
    for name, args in COMMANDS.items():
        runs = [child_cpu_s([sys.executable, *args]) for _ in range(repeats)]
        out[f"{name}_cpu_s"] = min(c for c, _ in runs)
        out[f"{name}_wall_s"] = min(w for _, w in runs)
        progress(f"bench startup: {name}: {out[f'{name}_cpu_s']:.3f} s CPU")
    out["version_ratio"] = out["version_cpu_s"] / out["numpy_cpu_s"]
    out["config_ratio"] = out["config_cpu_s"] / out["numpy_cpu_s"]
    out["targets"] = dict(TARGETS)
    out["repeats"] = int(repeats)
    return out
