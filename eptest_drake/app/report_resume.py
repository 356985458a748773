"""A resumable ``report``: the steps that finished before an interrupt (Ctrl-C) or a failure are kept, and a
rerun on the same configuration reuses them instead of computing them again (the sweep and campaign steps
resume case by case from their stores, as ``sweep`` and ``campaign`` do).

When a report run stops early, the files of each step that finished (the command's outputs in its
sub-directory) are moved into ``<out>/.eptest-report-steps/<step>/`` with ``<step>.json`` beside them (the
step's JSON result, its wall time and the key it was computed under), before ``--out`` is put back as it was
(:class:`~eptest_drake.app.outputs.ReplaceTogether`).  The key is the SHA-256 of the effective configuration,
the noise option, the source of every module of the package (:func:`code_fingerprint`) and the library
versions: a rerun whose key differs computes every step again (and drops the kept ones).  A rerun with the
same key moves the kept files back into place and takes the result from ``<step>.json``; a successful run
removes ``.eptest-report-steps``.

Tested in: tests/test_report_resume.py::test_an_interrupted_report_keeps_its_finished_steps_and_a_rerun_reuses_them
"""

from __future__ import annotations

import contextlib
import functools
import hashlib
import json
import math
import os
import shutil
from pathlib import Path
from typing import List, Optional, Tuple

import numpy as np

from eptest_drake import atomic
from eptest_drake.analysis.sweeps.store import fingerprint_files, library_versions
from eptest_drake.config import Config, dump_config

from .outputs import OUTPUTS, REPORT_STEPS, _with_formats

__all__ = ["StepStore", "code_fingerprint", "RESUME_DIR"]

#: where an interrupted report keeps its finished steps, inside --out
RESUME_DIR = ".eptest-report-steps"
#: the layout of a kept step (another is recomputed)
STEP_FORMAT = "eptest-report-step-1"


@functools.lru_cache(maxsize=1)
def code_fingerprint() -> str:
    """SHA-256 (16 hex digits) over the names and bytes of every module of the package, the app layer included
    (the report's steps are its commands)."""
    app = Path(__file__).resolve().parent
    files = fingerprint_files() + [("app/" + f.relative_to(app).as_posix(), f) for f in sorted(app.rglob("*.py"))]
    h = hashlib.sha256()
    for name, f in files:
        h.update(name.encode())
        h.update(f.read_bytes() if f.exists() else b"")
    return h.hexdigest()[:16]


def _plain(obj):
    """What ``json`` cannot write, as plain data: numpy scalars and arrays, tuples."""
    if isinstance(obj, np.ndarray):
        return obj.tolist()
    if isinstance(obj, np.generic):
        return obj.item()
    if isinstance(obj, (set, frozenset)):
        return sorted(obj)
    raise TypeError(f"not JSON: {type(obj).__name__}")


def _non_finite_ok(text: str):
    return json.loads(text, parse_constant=lambda c: {"NaN": math.nan, "Infinity": math.inf,
                                                      "-Infinity": -math.inf}[c])


class StepStore:
    """The kept steps of an interrupted report in ``out`` for ``cfg`` (see the module docstring)."""

    def __init__(self, out, cfg: Config, noise: bool):
        self.out = Path(out)
        self.root = self.out / RESUME_DIR
        text = dump_config(cfg) + f"\n# noise={bool(noise)} code={code_fingerprint()} " + json.dumps(
            library_versions(), sort_keys=True)
        self.key = hashlib.sha256(text.encode()).hexdigest()
        self.finished: List[Tuple[str, dict, float]] = []
        self.reused: List[str] = []

    def _files(self, name: str) -> list:
        return list(_with_formats(OUTPUTS[REPORT_STEPS[name]]))

    def take(self, name: str, sub: Path) -> Optional[Tuple[dict, float]]:
        """The kept result and wall time of step ``name`` if it was kept under this key (its files moved back
        into ``sub``), else None (a step kept under another key is dropped)."""
        meta, files = self.root / f"{name}.json", self.root / name
        if not meta.is_file() or meta.is_symlink():
            return None
        try:
            rec = _non_finite_ok(meta.read_text(encoding="utf-8"))
            ok = isinstance(rec, dict) and rec.get("format") == STEP_FORMAT and rec.get("key") == self.key \
                and isinstance(rec.get("result"), dict)
        except (OSError, ValueError, KeyError):
            ok = False
        if not ok:
            self._drop(name)
            return None
        sub.mkdir(parents=True, exist_ok=True)
        for rel in self._files(name):
            src = files / rel
            if src.is_file() and not src.is_symlink():
                (sub / rel).parent.mkdir(parents=True, exist_ok=True)
                os.replace(src, sub / rel)
        self._drop(name)
        wall = float(rec.get("wall_s") or 0.0)
        self.finished.append((name, rec["result"], wall))
        self.reused.append(name)
        return rec["result"], wall

    def done(self, name: str, result: dict, wall_s: float) -> None:
        """Step ``name`` finished in this run (its files in ``out/<name>/``)."""
        self.finished.append((name, result, wall_s))

    def keep(self) -> List[str]:
        """The run stops early: move each finished step's files into the resume directory with its result;
        returns the names kept."""
        kept = []
        for name, result, wall in self.finished:
            try:
                text = json.dumps({"format": STEP_FORMAT, "key": self.key, "step": name, "wall_s": wall,
                                   "result": result}, default=_plain, allow_nan=True)
            except (TypeError, ValueError):
                continue                     # a result that cannot be kept is recomputed
            self._drop(name)
            dest = self.root / name
            dest.mkdir(parents=True, exist_ok=True)
            sub = self.out / name
            for rel in self._files(name):
                src = sub / rel
                if src.is_file() and not src.is_symlink():
                    (dest / rel).parent.mkdir(parents=True, exist_ok=True)
                    os.replace(src, dest / rel)
            atomic.write_text(self.root / f"{name}.json", text)
            kept.append(name)
        return kept

    def _drop(self, name: str) -> None:
        with contextlib.suppress(OSError):
            (self.root / f"{name}.json").unlink()
        shutil.rmtree(self.root / name, ignore_errors=True)

    def clear(self) -> None:
        """The report finished: nothing is kept."""
        if self.root.is_symlink():
            self.root.unlink()
        shutil.rmtree(self.root, ignore_errors=True)

    def prepare(self) -> None:
        """A link standing at the resume directory's name is removed (never followed)."""
        if self.root.is_symlink():
            self.root.unlink()
