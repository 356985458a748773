"""The on-disk store of finished cases: one ``<store>/<hash>.json`` per case, keyed by what determines its result.

The key (:func:`config_hash`) hashes the case's effective configuration (without the sweep section's grids, the
design section and, without readout noise, without the noise seed), the metric settings, the metric version and
runner name (:data:`~.metrics.METRIC_VERSION`, :data:`~.metrics.RUNNER_NAME`) and a fingerprint of the source of every
module a case runs (:func:`code_fingerprint`), so a stored case computed by other code or other settings is
never reused.  Records are written atomically (a temporary file, then a rename); a missing, torn or foreign
file reads as absent, so its case simply runs again.
"""

from __future__ import annotations

import dataclasses
import functools
import hashlib
import importlib.util
import json
import os
from pathlib import Path
from typing import List, Optional, Tuple

from eptest_drake.config import Config, DesignConfig, SweepConfig, dump_config

from .metrics import METRIC_VERSION, RUNNER_NAME

__all__ = ["config_hash", "code_fingerprint", "fingerprint_files", "record_path", "read_record", "write_record"]

#: the installed packages whose modules a case runs (the app layer is not among them)
_FINGERPRINT_PACKAGES = ("eptest_drake.analysis", "eptest_drake", "eptest_drake.systems")


def config_hash(cfg: Config) -> str:
    """Hex SHA-256 (first 24 digits) of what determines a case's result: the effective configuration without
    the sweep and design sections (grid sizes and design bounds do not change a case) and, without readout
    noise, without the case's noise seed; the metric settings it uses, :data:`~.metrics.METRIC_VERSION` and :func:`code_fingerprint`."""
    core = dataclasses.replace(cfg, sweep=SweepConfig(), design=DesignConfig())
    if cfg.sensor.white_noise_m_per_rthz == 0:
        # without readout noise the case seed cannot change the result: leave it out, so the same physical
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


def read_record(path: Path, h: str) -> Optional[dict]:
    """The stored record at ``path`` if it is whole and carries key ``h`` and a result dict, else ``None``."""
    try:
        rec = json.loads(Path(path).read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return None                       # missing or half-written: run again
    if not isinstance(rec, dict) or rec.get("hash") != h or not isinstance(rec.get("result"), dict):
        return None
    return rec


def write_record(path: Path, rec: dict) -> None:
    """Write ``rec`` as JSON at ``path`` atomically: a temporary file beside it, then :func:`os.replace`."""
    path = Path(path)
    tmp = path.with_name(path.name + f".tmp{os.getpid()}")
    tmp.write_text(json.dumps(rec, sort_keys=True, indent=1), encoding="utf-8")
    os.replace(tmp, path)
