"""The on-disk store of finished cases: one ``<store>/<hash>.json`` per case, keyed by what determines its result.

The key (:func:`config_hash`) hashes the case's effective configuration (without the sweep section's grids, the
design section and, without readout noise, without the noise seed), the metric settings, the metric version and
runner name (:data:`~.metrics.METRIC_VERSION`, :data:`~.metrics.RUNNER_NAME`) and a fingerprint of the source of every
module a case runs (:func:`code_fingerprint`), so a stored case computed by other code or other settings is
never reused.  Each record also carries a SHA-256 checksum of its result (:func:`result_checksum`) and the
versions of the package, Drake, NumPy and SciPy that computed it (:func:`library_versions`).

:func:`check_record` trusts nothing: a record that is torn, foreign, of another format, fails its checksum, lacks
a result key (:data:`~.metrics.RESULT_KEYS`), holds a non-finite number or was computed with other library
versions is reported (the engine recomputes it with a warning); a directory in a record's place is moved aside.
Records are written atomically (a temporary file with a unique name, then a rename).  :class:`CaseLock` is the
per-case lock that keeps two runs on one store from computing the same case twice.
"""

from __future__ import annotations

import dataclasses
import functools
import hashlib
import importlib.util
import json
import math
import os
from importlib import metadata
from pathlib import Path
from typing import List, Optional, Tuple

from filelock import FileLock, Timeout

from eptest_drake.atomic import atomic_open, lock_file_path
from eptest_drake.config import (CampaignConfig, Config, DesignConfig, LimitsConfig, SweepConfig, TolerancesConfig,
                                 dump_config)

from .metrics import METRIC_VERSION, RESULT_KEYS, RUNNER_NAME

__all__ = ["config_hash", "code_fingerprint", "fingerprint_files", "record_path", "read_record", "write_record",
           "check_record", "result_checksum", "library_versions", "RECORD_FORMAT", "CaseLock"]

#: the record layout (a record of another format is recomputed)
RECORD_FORMAT = "eptest-sweep-record-2"

#: the installed packages whose modules a case runs (the app layer is not among them)
_FINGERPRINT_PACKAGES = ("eptest_drake.analysis", "eptest_drake", "eptest_drake.systems")


def config_hash(cfg: Config) -> str:
    """Hex SHA-256 (first 24 digits) of what determines a case's result: the effective configuration without
    the sweep, design, resource-limit, campaign and tolerances sections (grid sizes, design bounds, limits and a campaign's
    size do not change a case: a fall's draws are already in its configuration) and, without noise (no readout
    noise, ``noise.active`` false), without the case's noise seed; the metric settings it uses, :data:`~.metrics.METRIC_VERSION` and :func:`code_fingerprint`."""
    core = dataclasses.replace(cfg, sweep=SweepConfig(), design=DesignConfig(), limits=LimitsConfig())
    core = dataclasses.replace(core, campaign=CampaignConfig(),     # a fall's draws are in its configuration
                               tolerances=TolerancesConfig())       # and so are a tolerance fall's deviations
    if cfg.sensor.white_noise_m_per_rthz == 0 and not cfg.noise.active:
        # without noise the case seed cannot change the result: leave it out, so the same physical
        # case is reused whatever its position in a grid
        core = dataclasses.replace(core, sensor=dataclasses.replace(cfg.sensor, noise_seed=0))
    text = dump_config(core) + "\n# " + METRIC_VERSION + f" rigid_band_hz={cfg.sweep.rigid_band_hz!r}" \
        + f" runner={RUNNER_NAME} code={code_fingerprint()}\n"
    return hashlib.sha256(text.encode()).hexdigest()[:24]


def fingerprint_files() -> List[Tuple[str, Path]]:
    """(name, path) of every source file the fingerprint covers, in hashing order: every ``.py`` file under
    ``eptest_drake.analysis`` (this subpackage included), the core ``eptest_drake`` (without its ``app``
    layer, which no case runs) and ``eptest_drake.systems``, each package's files sorted by path; ``name`` is
    the path relative to its package's directory (``simulate.py``, ``sweeps/engine.py``)."""
    out = []
    for pkg in _FINGERPRINT_PACKAGES:
        spec = importlib.util.find_spec(pkg)
        if spec is None or not spec.submodule_search_locations:
            continue
        for loc in spec.submodule_search_locations:
            root = Path(loc)
            for f in sorted(root.rglob("*.py")):
                rel = f.relative_to(root)
                if pkg == "eptest_drake" and rel.parts[0] == "app":
                    continue
                out.append((rel.as_posix(), f))
    return out


@functools.lru_cache(maxsize=1)
def code_fingerprint() -> str:
    """SHA-256 (16 hex digits) over the names and bytes of :func:`fingerprint_files` (computed once per
    process), so a stored case computed by other code is not reused."""
    h = hashlib.sha256()
    for name, f in fingerprint_files():
        h.update(name.encode())
        h.update(f.read_bytes() if f.exists() else b"")
    return h.hexdigest()[:16]


def record_path(store: Path, h: str) -> Path:
    """Where the case with key ``h`` is kept in ``store``."""
    return Path(store) / f"{h}.json"


@functools.lru_cache(maxsize=1)
def library_versions() -> dict:
    """Versions of the package and of the libraries a case's numbers depend on (eptest-drake, drake, numpy,
    scipy); ``None`` for one that is not installed."""
    out = {}
    for dist in ("eptest-drake", "drake", "numpy", "scipy"):
        try:
            out[dist] = metadata.version(dist)
        except metadata.PackageNotFoundError:
            out[dist] = None
    return out


def result_checksum(h: str, result: dict, wall_s) -> str:
    """SHA-256 of the canonical JSON of a record's key, result and wall time."""
    text = json.dumps({"hash": h, "result": result, "wall_s": wall_s}, sort_keys=True, allow_nan=True)
    return hashlib.sha256(text.encode()).hexdigest()


def _non_finite(obj, where=""):
    """The path of the first non-finite float in ``obj`` (None if every number is finite)."""
    if isinstance(obj, float):
        return None if math.isfinite(obj) else (where or "value")
    if isinstance(obj, dict):
        for k, v in obj.items():
            bad = _non_finite(v, f"{where}.{k}" if where else k)
            if bad:
                return bad
    if isinstance(obj, list):
        for i, v in enumerate(obj):
            bad = _non_finite(v, f"{where}[{i}]")
            if bad:
                return bad
    return None


def check_record(path: Path, h: str, result_keys=RESULT_KEYS) -> Tuple[Optional[dict], Optional[str]]:
    """(record, None) if the record at ``path`` is sound and carries key ``h``; (None, None) if there is none;
    (None, why) if there is one that must not be trusted (see the module docstring; ``result_keys``: the keys
    its result must hold, by default a release-tolerance case's).  A directory in the record's place is renamed
    to ``<name>.damaged-<n>`` (nothing is deleted)."""
    path = Path(path)
    if path.is_dir():
        n = 0
        while path.with_name(f"{path.name}.damaged-{n}").exists():
            n += 1
        try:
            os.replace(path, path.with_name(f"{path.name}.damaged-{n}"))
        except OSError as e:
            return None, f"a directory stands in its place and cannot be moved aside ({e.strerror})"
        return None, f"a directory stood in its place (moved aside to {path.name}.damaged-{n})"
    try:
        text = path.read_text(encoding="utf-8")
    except FileNotFoundError:
        return None, None
    except (OSError, UnicodeDecodeError) as e:
        return None, f"unreadable ({getattr(e, 'strerror', None) or type(e).__name__})"
    try:
        rec = json.loads(text)
    except ValueError:
        return None, "not whole JSON (a torn write?)"
    if not isinstance(rec, dict) or rec.get("hash") != h:
        return None, "not the record of this case (another key)"
    if rec.get("format") != RECORD_FORMAT:
        return None, f"of another format ({rec.get('format')!r})"
    res = rec.get("result")
    if not isinstance(res, dict):
        return None, "no result"
    missing = [k for k in result_keys if k not in res]
    if missing:
        return None, f"its result lacks {', '.join(missing[:4])}{' …' if len(missing) > 4 else ''}"
    if rec.get("checksum") != result_checksum(h, res, rec.get("wall_s")):
        return None, "its checksum does not match its result (changed after it was written)"
    bad = _non_finite(res) or _non_finite({"wall_s": rec.get("wall_s")})
    if bad:
        return None, f"a non-finite number at {bad}"
    if rec.get("versions") != library_versions():
        old = rec.get("versions") or {}
        diff = [f"{k} {old.get(k)} (now {v})" for k, v in library_versions().items() if old.get(k) != v]
        return None, f"computed with {', '.join(diff)}"
    return rec, None


def read_record(path: Path, h: str) -> Optional[dict]:
    """The stored record at ``path`` if :func:`check_record` finds it sound, else ``None``."""
    return check_record(path, h)[0]


def write_record(path: Path, rec: dict) -> None:
    """Write ``rec`` as JSON at ``path`` through the package's one atomic writer
    (:func:`eptest_drake.atomic.atomic_open`: a new temporary file beside it, synced, then renamed; never written
    through a link), with its format, checksum and library versions added."""
    path = Path(path)
    rec = dict(rec, format=RECORD_FORMAT, versions=library_versions(),
               checksum=result_checksum(rec["hash"], rec["result"], rec.get("wall_s")))
    with atomic_open(path, "w", encoding="utf-8") as f:
        f.write(json.dumps(rec, sort_keys=True, indent=1))


class CaseLock:
    """An exclusive lock on one case of a store (``<store>/.locks/<hash>.lock``, a ``filelock`` lock on
    ``flock``): the run holding it computes the case; the lock dies with its process (a killed run leaves no
    stale lock).  Lock files are never deleted (deleting one could let two runs hold "the" lock at once); a
    symbolic link standing at a lock's name, or at ``.locks``, is removed, never followed
    (:func:`eptest_drake.atomic.lock_file_path`)."""

    def __init__(self, store: Path, h: str):
        d = Path(store) / ".locks"
        if d.is_symlink():
            d.unlink()
        d.mkdir(exist_ok=True)
        self._lock = FileLock(str(lock_file_path(d / f"{h}.lock")))

    def acquire(self, blocking: bool) -> bool:
        try:
            self._lock.acquire(blocking=blocking)
        except Timeout:
            return False
        return True

    def release(self) -> None:
        if self._lock.is_locked:
            self._lock.release()
