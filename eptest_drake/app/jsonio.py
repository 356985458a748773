"""Strict JSON for every output: no ``NaN`` or ``Infinity`` (they become ``null`` with the reason beside them,
under ``<key>_null_reason``), numpy scalars and arrays as plain numbers and lists, and provenance.  Every JSON file a command writes goes through :func:`write`.

``json.dumps(..., allow_nan=False)`` is the final guard: anything the cleaning missed is an error, never a
file another tool cannot parse.
"""

import datetime
import hashlib
import json
import math
import subprocess
from pathlib import Path

import numpy as np

from eptest_drake.config import dump_config

from .outputs import write_text
from .versions import versions

__all__ = ["strict", "dumps", "provenance", "versions", "write"]


def _reason(v: float) -> str:
    return "not a number (NaN)" if math.isnan(v) else ("+infinity" if v > 0 else "-infinity")


def strict(obj):
    """A copy of ``obj`` that strict JSON accepts: non-finite floats → ``None`` (with ``<key>_null_reason`` in
    a mapping), numpy types → Python types, tuples → lists, other objects → ``str``."""
    if isinstance(obj, dict):
        out = {}
        for k, v in obj.items():
            k = str(k)
            if isinstance(v, (float, np.floating)) and not math.isfinite(float(v)):
                out[k] = None
                out[f"{k}_null_reason"] = _reason(float(v))
            else:
                out[k] = strict(v)
        return out
    if isinstance(obj, (list, tuple)):
        return [strict(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return strict(obj.tolist())
    if isinstance(obj, (bool, np.bool_)):
        return bool(obj)
    if isinstance(obj, (int, np.integer)):
        return int(obj)
    if isinstance(obj, (float, np.floating)):
        v = float(obj)
        return v if math.isfinite(v) else None
    if isinstance(obj, complex):
        return [obj.real, obj.imag]
    if obj is None or isinstance(obj, str):
        return obj
    return str(obj)


def dumps(obj, indent: int = 2) -> str:
    """Strict JSON text of ``obj`` (see :func:`strict`)."""
    return json.dumps(strict(obj), indent=indent, allow_nan=False, ensure_ascii=False)


def _git_commit() -> str | None:
    here = Path(__file__).resolve().parent
    try:
        r = subprocess.run(["git", "rev-parse", "HEAD"], cwd=here, capture_output=True, text=True, timeout=5)
    except (OSError, subprocess.SubprocessError):
        return None
    return r.stdout.strip() or None if r.returncode == 0 else None


def provenance(config_yaml: str) -> dict:
    """Where a result came from: package and library versions, the git commit of the source when there is one,
    the SHA-256 of the effective configuration (the ``config.yaml`` written beside it) and the UTC date."""
    return {"versions": versions(), "git_commit": _git_commit(),
            "config_sha256": hashlib.sha256(config_yaml.encode("utf-8")).hexdigest(),
            "date_utc": datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds")}


def write(path, obj: dict, config) -> Path:
    """Write the mapping ``obj`` to ``path`` as strict JSON with ``"provenance"`` (:func:`provenance` of
    ``config``: a :class:`~eptest_drake.config.Config` or the effective configuration's YAML text) through the
    package's one atomic writer (:func:`eptest_drake.app.outputs.write_text`: a new temporary file, synced and
    renamed, never written through a link), so a reader never sees half a file; returns the path."""
    text = config if isinstance(config, str) else dump_config(config)
    path = Path(path)
    write_text(path, dumps({**obj, "provenance": provenance(text)}) + "\n")
    return path
