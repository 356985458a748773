"""How every command writes its files: each through a temporary file in its own directory and a rename (never
half-written, never through a symbolic link: the rename replaces the link itself), and the files of one run
replaced together (:class:`ReplaceTogether`: the previous run's outputs and its ``config.yaml`` are set aside
first and put back if the run fails or is interrupted, so a stale file never sits beside a new configuration).

A failure to write is a one-line :class:`OutputError` naming ``--out`` (exit status 2 in the CLI).
"""

from __future__ import annotations

import contextlib
import os
import shutil
import tempfile
from pathlib import Path

import numpy as np
from filelock import FileLock, Timeout

from eptest_drake import atomic
from eptest_drake.config import ConfigError

__all__ = ["OutputError", "store_root", "atomic_open", "write_text", "write_bytes", "save_png", "save_npz", "probe_writable",
           "OUTPUTS", "outputs_of", "ReplaceTogether", "lock_out"]


class OutputError(ConfigError):
    """An output that cannot be written where it should; the message names ``--out`` (or ``--write``)."""


def _fail(path, e: OSError, option: str = "--out"):
    raise OutputError(f"{option}: cannot write {path} ({e.strerror or e})") from None


@contextlib.contextmanager
def atomic_open(path, mode: str = "w", option: str = "--out", **kw):
    """:func:`eptest_drake.atomic.atomic_open` (a new temporary file beside ``path``, synced and renamed onto it,
    a link at ``path`` replaced and never followed), with a failed write as a one-line :class:`OutputError`
    naming ``option``."""
    try:
        with atomic.atomic_open(path, mode, **kw) as f:
            yield f
    except OSError as e:
        _fail(path, e, option)


def write_text(path, text: str, encoding: str = "utf-8", option: str = "--out") -> None:
    """Write ``text`` at ``path`` atomically (:func:`atomic_open`)."""
    with atomic_open(path, "w", option=option, encoding=encoding) as f:
        f.write(text)


def write_bytes(path, data: bytes, option: str = "--out") -> None:
    """Write ``data`` at ``path`` atomically (:func:`atomic_open`)."""
    with atomic_open(path, "wb", option=option) as f:
        f.write(data)


def save_png(fig, path, **kw) -> None:
    """``fig.savefig`` as PNG, atomically."""
    with atomic_open(path, "wb") as f:
        fig.savefig(f, format="png", **kw)


def save_npz(path, **arrays) -> None:
    """``numpy.savez_compressed``, atomically."""
    with atomic_open(path, "wb") as f:
        np.savez_compressed(f, **arrays)


def store_root(out: Path, configured: str, section: str, name: str) -> Path:
    """The store directory of a sweep or campaign: ``configured`` (``<section>.store_dir``) when set, else
    ``out/<name>``; the default inside ``--out`` may not be a symbolic link (it would lead the store's records
    outside ``--out``).  Raises :class:`OutputError`."""
    root = Path(configured) if configured else Path(out) / name
    if not configured and root.is_symlink():
        raise OutputError(f"--out: {root} is a symbolic link; set {section}.store_dir to keep the store elsewhere")
    return root


def lock_out(out: Path) -> FileLock:
    """The exclusive lock of one run per ``--out`` (``out/.eptest-lock``, a ``filelock`` lock: released by the
    kernel when its process dies); a link standing at the lock's name is removed, never followed
    (:func:`eptest_drake.atomic.lock_file_path`).  Another run holding it is a one-line :class:`OutputError`."""
    path = Path(out) / ".eptest-lock"
    try:
        lock = FileLock(str(atomic.lock_file_path(path)))
        lock.acquire(blocking=False)
    except Timeout:
        raise OutputError(f"--out: another eptest-drake run is writing in {out}") from None
    except OSError as e:
        raise OutputError(f"--out: cannot lock {out} ({e.strerror or e})") from None
    return lock


def probe_writable(directory: Path, option: str = "--out") -> None:
    """Create and remove a temporary file in ``directory``: the one test of writability that every file system
    answers truthfully (permissions, read-only mounts, /proc, the superuser)."""
    try:
        fd, tmp = tempfile.mkstemp(dir=directory, prefix=".eptest-probe.")
        os.close(fd)
        os.unlink(tmp)
    except OSError as e:
        raise OutputError(f"{option}: {directory} is not writable ({e.strerror or e})") from None


#: What each command writes in ``--out`` (paths relative to it), besides ``config.yaml``.
OUTPUTS = {
    "gravity": ("fig4_forces.png", "fig5_torques.png", "gravity.json", "gravity_orders.csv",
                "capsule_convergence.csv", "fig_map.png", "fig_map_orders.png", "map.npz", "fig_path.png",
                "fig_compensation.png"),
    "similarity": ("table1.csv", "fig6_similarity.png", "requirements.json", "similarity.json"),
    "modes": ("fig9_modes.png", "modes.json", "modes.csv", "lines.csv"),
    "simulate": ("fig10_dy_time.png", "fig11_spectrum.png", "fig12_zoom.png", "fig13_fit_residual.png", "fall.npz",
                 "fall.csv", "peaks.json"),
    "budget": ("budget.json", "budget.csv", "fig_budget.png", "fig_tilt_requirement.png"),
    "sweep": ("sweeps.json", "sweeps.csv", "sweep_rate_error.png", "sweep_cm_offset.png", "sweep_inertia_ratio.png",
              "sweep_monte_carlo.png", "scan.png", "scan.json", "scan.csv"),
    "campaign": ("campaign.json", "campaign.csv", "fig_campaign_eta.png", "fig_campaign_sensitivity.png",
                 "fig_noise_asd.png"),
    "tolerances": ("tolerances.json", "tolerances.csv"),
    "design": ("fig_design_space.png", "fig_design_cuts.png", "design.json", "design.csv", "design_space.csv",
               "design_config.yaml"),
    "noise": ("noise.json", "fig_noise_asd.png"),
}
#: The report's own files and its sub-directories (one per analysis, each holding that command's outputs).
REPORT_FILES = ("report.html", "report.md", "report.json", "animation.html", "config.yaml")
REPORT_STEPS = {"gravity": "gravity", "similarity": "similarity", "modes": "modes", "simulate": "simulate",
                "budget": "budget", "sweeps": "sweep", "design": "design", "campaign": "campaign"}
#: a figure may be written in any of these formats (``--format``; a PDF gets a PNG beside it)
_FIGURE_FORMATS = ("png", "svg", "pdf")


def _with_formats(names) -> tuple:
    out = []
    for n in names:
        out += [n[:-4] + "." + f for f in _FIGURE_FORMATS] if n.endswith(".png") else [n]
    return tuple(out)


#: The documentation of a source checkout, which the report copies into ``docs/`` (absent from an installed wheel).
DOCS_DIR = Path(__file__).resolve().parents[2] / "docs"


def _report_docs() -> tuple:
    return tuple(f"docs/{f.name}" for f in sorted(DOCS_DIR.glob("*.md"))) if DOCS_DIR.is_dir() else ()


def outputs_of(command: str) -> tuple:
    """Every file ``command`` writes in ``--out`` (relative paths; the sweep store is not an output)."""
    if command == "report":
        return REPORT_FILES + _report_docs() + tuple(f"{sub}/{f}" for sub, cmd in REPORT_STEPS.items()
                                                     for f in _with_formats(OUTPUTS[cmd]))
    return _with_formats(OUTPUTS.get(command, ()))


def _entries(root: Path):
    """Files and symbolic links under ``root`` (links to directories are not followed)."""
    out = []
    for dirpath, dirnames, filenames in os.walk(root, followlinks=False):
        d = Path(dirpath)
        out += [d / n for n in filenames] + [d / n for n in dirnames if (d / n).is_symlink()]
    return out


class ReplaceTogether:
    """Replace the outputs ``names`` of one run in ``out`` together with its ``config.yaml``.

    On entry: one run at a time per directory (an exclusive lock on ``out/.eptest-lock``); a run killed earlier
    is undone (its set-aside outputs put back); every destination is checked (a directory where a file is
    wanted, or a file where a directory is wanted, is refused before any work); the previous outputs, their
    ``config.yaml`` and any symbolic link on the way are moved into ``out/.eptest-previous-<pid>/``.  On
    :meth:`commit`: ``config.yaml`` is written and the set-aside files are deleted.  On an error or an
    interrupt: the new files are removed and the previous ones put back.
    """

    def __init__(self, out: Path, names, fresh: bool = False):
        self.out = Path(out)
        self.names = tuple(names) + ("config.yaml",)
        self.backup = self.out / f".eptest-previous-{os.getpid()}"
        self.fresh = fresh              # --out was made by this run: a failed run removes it again
        self._lock = None
        self._done = False
        self._subdirs = sorted({str(q) for n in self.names for q in list(Path(n).parents)[:-1]},
                               key=lambda q: -len(Path(q).parts))
        self._subdirs_before = set()

    # ------------------------------------------------------------------ entry
    def __enter__(self):
        self._lock = lock_out(self.out)
        self._subdirs_before = {q for q in self._subdirs if (self.out / q).is_dir()}
        try:
            for old in self.out.glob(".eptest-previous-*"):
                pid = old.name.rsplit("-", 1)[-1]
                if old.is_dir() and not old.is_symlink() and pid.isdigit() and not atomic.pid_alive(int(pid)):
                    self._restore(old)
            self._check()
            self._set_aside()
        except BaseException:
            self._unlock()
            raise
        return self

    def _check(self) -> None:
        for name in self.names:
            dest = self.out / name
            for parent in list(Path(name).parents)[:-1]:
                p = self.out / parent
                if (p.exists() or p.is_symlink()) and not p.is_dir() and not p.is_symlink():
                    raise OutputError(f"--out: {p} is a file where a directory of outputs is wanted")
            if dest.is_dir() and not dest.is_symlink():
                raise OutputError(f"--out: {dest} is a directory where a file is wanted")

    def _set_aside(self) -> None:
        moved_links = set()
        for name in self.names:
            rel = Path(name)
            for parent in reversed(list(rel.parents)[:-1]):       # a linked sub-directory is replaced
                p = self.out / parent
                if p.is_symlink() and parent not in moved_links:
                    self._move(p, self.backup / parent)
                    moved_links.add(parent)
            dest = self.out / rel
            if dest.exists() or dest.is_symlink():
                self._move(dest, self.backup / rel)

    def _move(self, src: Path, dst: Path) -> None:
        try:
            dst.parent.mkdir(parents=True, exist_ok=True)
            os.replace(src, dst)
        except OSError as e:
            raise OutputError(f"--out: cannot set aside {src} ({e.strerror})") from None

    # ------------------------------------------------------------------ exit
    def commit(self, config_text: str) -> None:
        """The run succeeded: write ``config.yaml``, drop the previous outputs."""
        write_text(self.out / "config.yaml", config_text)
        shutil.rmtree(self.backup, ignore_errors=True)
        self._done = True

    def _restore(self, backup: Path) -> None:
        """Remove what a failed run wrote and put the set-aside files (and links) back."""
        for name in self.names:
            dest = self.out / name
            if (dest.exists() or dest.is_symlink()) and not dest.is_dir():
                dest.unlink()
        for src in sorted(_entries(backup), key=lambda p: len(p.parts)):
            rel = src.relative_to(backup)
            dst = self.out / rel
            if src.is_symlink() or not src.is_dir():
                if dst.is_dir() and not dst.is_symlink():
                    with contextlib.suppress(OSError):
                        dst.rmdir()                  # a sub-directory the run created in place of a link
                dst.parent.mkdir(parents=True, exist_ok=True)
                with contextlib.suppress(OSError):
                    os.replace(src, dst)
        shutil.rmtree(backup, ignore_errors=True)

    def _unlock(self) -> None:
        if self._lock is not None:
            with contextlib.suppress(OSError):
                self._lock.release()
            self._lock = None

    def _tidy(self) -> None:
        """After a failed run: the sub-directories it made that stayed empty go, and in an --out this run made
        the lock file goes, and --out itself if nothing is left in it (a store or a report's kept steps keep it)."""
        for q in self._subdirs:
            if q not in self._subdirs_before:
                with contextlib.suppress(OSError):
                    (self.out / q).rmdir()
        if self.fresh:                  # (no run waits for this lock: a second run is refused, not queued)
            with contextlib.suppress(OSError):
                (self.out / ".eptest-lock").unlink()
            with contextlib.suppress(OSError):
                self.out.rmdir()

    def __exit__(self, exc_type, exc, tb):
        try:
            if not self._done:
                self._restore(self.backup)
        finally:
            self._unlock()
        if not self._done:
            self._tidy()
        return False
