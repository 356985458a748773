"""Measure how long each command takes and write the README's table of durations.

    python docs/command_durations.py [--commands NAME ...] [--readme README.md] [--dry-run]

Each command runs in a fresh interpreter (``python -m eptest_drake.app.cli -q ... --out <temporary directory>``)
on the embedded default; its wall time and its CPU time (its own and its children's: Dask workers included)
are measured, with the 1-minute load average just before it started.  The table between the README's
``<!-- durations:begin -->`` and ``<!-- durations:end -->`` markers is rewritten: the rows of the measured
commands are replaced, the others kept as they were (each row says the load and the date it was measured at).
"""

from __future__ import annotations

import argparse
import datetime
import os
import re
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
BEGIN, END = "<!-- durations:begin -->", "<!-- durations:end -->"

#: the table's rows: name → the command's arguments after the CLI
COMMANDS = {
    "config": ["config"],
    "gravity": ["gravity"],
    "similarity": ["similarity"],
    "modes": ["modes"],
    "simulate": ["simulate"],
    "budget": ["budget"],
    "golden": ["golden"],
    "campaign": ["campaign"],
    "noise": ["noise"],
    "tolerances": ["tolerances"],
    "sweep": ["sweep"],
    "sweep --param release.spin_rate_hz=0.2:0.5:4 --measure modes":
        ["sweep", "--param", "release.spin_rate_hz=0.2:0.5:4", "--measure", "modes"],
    "design": ["design"],
    "report": ["report"],
    "bench gravity": ["bench", "gravity"],
    "bench map": ["bench", "map"],
    "bench modes": ["bench", "modes"],
    "bench simulate": ["bench", "simulate"],
    "bench sweep": ["bench", "sweep"],
    "bench campaign": ["bench", "campaign"],
    "bench startup": ["bench", "startup"],
}


def fmt_seconds(s: float) -> str:
    """``12 s``, ``4.3 min`` (two significant digits below 10, whole seconds up to 3 min)."""
    if s < 10:
        return f"{s:.2g} s"
    if s < 180:
        return f"{s:.0f} s"
    return f"{s / 60:.1f} min"


def measure(args, workdir: str) -> dict:
    """Run one command; ``{"wall_s", "cpu_s", "load", "rc"}`` (CPU: the children's user + system time)."""
    load = os.getloadavg()[0]
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    t0 = time.perf_counter()
    r = subprocess.run([sys.executable, "-m", "eptest_drake.app.cli", "-q", *args, "--out", workdir],
                       stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    wall = time.perf_counter() - t0
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    return {"wall_s": wall, "cpu_s": cpu, "load": load, "rc": r.returncode, "err": r.stderr.strip()[-300:]}


def row(name: str, m: dict, date: str) -> str:
    return (f"| `{name}` | {fmt_seconds(m['wall_s'])} wall, {fmt_seconds(m['cpu_s'])} CPU "
            f"(load {m['load']:.1f}, {date}) |")


def rewrite(readme: str, rows: dict) -> str:
    """The README with the table's rows of ``rows`` (name → row text) replaced or added, in :data:`COMMANDS`'
    order; the other rows kept."""
    if BEGIN not in readme or END not in readme:
        raise SystemExit(f"README: no {BEGIN} … {END} block")
    head, rest = readme.split(BEGIN, 1)
    block, tail = rest.split(END, 1)
    old = {m.group(1): ln for ln in block.splitlines() if (m := re.match(r"\| `([^`]+)` \|", ln))}
    old.update(rows)
    lines = ["| command | time |", "|---|---|"] + [old[n] for n in COMMANDS if n in old]
    return head + BEGIN + "\n" + "\n".join(lines) + "\n" + END + tail


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--commands", nargs="*", default=list(COMMANDS), help="the rows to measure (default: all)")
    p.add_argument("--readme", default=str(ROOT / "README.md"))
    p.add_argument("--dry-run", action="store_true", help="print the rows, leave the README as it is")
    a = p.parse_args(argv)
    unknown = [c for c in a.commands if c not in COMMANDS]
    if unknown:
        p.error(f"--commands: unknown {unknown}; known: {list(COMMANDS)}")
    date = datetime.date.today().isoformat()
    rows = {}
    for name in a.commands:
        with tempfile.TemporaryDirectory() as d:
            m = measure(COMMANDS[name], d)
        if m["rc"] not in (0, 1):
            print(f"{name}: exit {m['rc']}: {m['err']}", file=sys.stderr)
            return 1
        rows[name] = row(name, m, date)
        print(rows[name], flush=True)
    if not a.dry_run:
        path = Path(a.readme)
        path.write_text(rewrite(path.read_text(encoding="utf-8"), rows), encoding="utf-8")
    return 0


if __name__ == "__main__":
    sys.exit(main())
