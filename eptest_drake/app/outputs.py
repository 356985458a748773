"""How every command writes its files: each through a temporary file in its own directory and a rename (never
half-written, never through a symbolic link: the rename replaces the link itself), and the files of one run
replaced together (:class:`ReplaceTogether`: the previous run's outputs and its ``config.yaml`` are set aside
first and put back if the run fails or is interrupted, so a stale file never sits beside a new configuration).

A failure to write is a one-line :class:`OutputError` naming ``--out`` (exit status 2 in the CLI).
"""

from __future__ import annotations

import contextlib
import errno
import fcntl
import os
import shutil
import tempfile
from pathlib import Path

import numpy as np

from eptest_drake.config import ConfigError

__all__ = ["OutputError", "atomic_open", "write_text", "save_png", "save_npz", "probe_writable", "OUTPUTS",
           "outputs_of", "ReplaceTogether"]


class OutputError(ConfigError):
    """An output that cannot be written where it should; the message names ``--out`` (or ``--write``)."""


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


#: permissions of a new output file (what ``open`` would give it; mkstemp's own are 0600)
_FILE_MODE = 0o666 & ~_umask()


def _fail(path, e: OSError, option: str = "--out"):
    raise OutputError(f"{option}: cannot write {path} ({e.strerror or e})") from None


@contextlib.contextmanager
def atomic_open(path, mode: str = "w", option: str = "--out", **kw):
    """Open a temporary file beside ``path`` for writing; on a clean exit it is flushed, synced and renamed onto
    ``path`` (replacing a symbolic link there, not its target); on an error it is removed."""
    path = Path(path)
    try:
        fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
        os.fchmod(fd, _FILE_MODE)
    except OSError as e:
        _fail(path, e, option)
    try:
        with os.fdopen(fd, mode, **kw) as f:
            yield f
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except OSError as e:
        Path(tmp).unlink(missing_ok=True)
        _fail(path, e, option)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def write_text(path, text: str, encoding: str = "utf-8", option: str = "--out") -> None:
    """Write ``text`` at ``path`` atomically (:func:`atomic_open`)."""
    with atomic_open(path, "w", option=option, encoding=encoding) as f:
        f.write(text)


def save_png(fig, path, **kw) -> None:
    """``fig.savefig`` as PNG, atomically."""
    with atomic_open(path, "wb") as f:
        fig.savefig(f, format="png", **kw)


def save_npz(path, **arrays) -> None:
    """``numpy.savez_compressed``, atomically."""
    with atomic_open(path, "wb") as f:
        np.savez_compressed(f, **arrays)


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
    "budget": ("budget.json", "budget.csv", "fig_budget.png"),
    "sweep": ("sweeps.json", "sweeps.csv", "sweep_rate_error.png", "sweep_cm_offset.png", "sweep_inertia_ratio.png",
              "sweep_monte_carlo.png", "scan.png", "scan.json", "scan.csv"),
    "campaign": ("campaign.json", "campaign.csv", "fig_campaign_eta.png", "fig_campaign_sensitivity.png",
                 "fig_noise_asd.png"),
    "design": ("fig_design_space.png", "fig_design_cuts.png", "design.json", "design.csv", "design_space.csv",
               "design_config.yaml"),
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


def outputs_of(command: str) -> tuple:
    """Every file ``command`` writes in ``--out`` (relative paths; the sweep store is not an output)."""
    if command == "report":
        return REPORT_FILES + tuple(f"{sub}/{f}" for sub, cmd in REPORT_STEPS.items()
                                    for f in _with_formats(OUTPUTS[cmd]))
    return _with_formats(OUTPUTS.get(command, ()))


def _entries(root: Path):
    """Files and symbolic links under ``root`` (links to directories are not followed)."""
    out = []
    for dirpath, dirnames, filenames in os.walk(root, followlinks=False):
        d = Path(dirpath)
        out += [d / n for n in filenames] + [d / n for n in dirnames if (d / n).is_symlink()]
    return out


def _pid_alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


class ReplaceTogether:
    """Replace the outputs ``names`` of one run in ``out`` together with its ``config.yaml``.

    On entry: one run at a time per directory (an exclusive lock on ``out/.eptest-lock``); a run killed earlier
    is undone (its set-aside outputs put back); every destination is checked (a directory where a file is
    wanted, or a file where a directory is wanted, is refused before any work); the previous outputs, their
    ``config.yaml`` and any symbolic link on the way are moved into ``out/.eptest-previous-<pid>/``.  On
    :meth:`commit`: ``config.yaml`` is written and the set-aside files are deleted.  On an error or an
    interrupt: the new files are removed and the previous ones put back.
    """

    def __init__(self, out: Path, names):
        self.out = Path(out)
        self.names = tuple(names) + ("config.yaml",)
        self.backup = self.out / f".eptest-previous-{os.getpid()}"
        self._lock = None
        self._done = False

    # ------------------------------------------------------------------ entry
    def __enter__(self):
        self._lock = open(self.out / ".eptest-lock", "a+")
        try:
            fcntl.flock(self._lock, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError as e:
            self._lock.close()
            if e.errno in (errno.EAGAIN, errno.EACCES):
                raise OutputError(f"--out: another eptest-drake run is writing in {self.out}") from None
            raise OutputError(f"--out: cannot lock {self.out} ({e.strerror})") from None
        try:
            for old in self.out.glob(".eptest-previous-*"):
                pid = old.name.rsplit("-", 1)[-1]
                if old.is_dir() and not old.is_symlink() and pid.isdigit() and not _pid_alive(int(pid)):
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
                fcntl.flock(self._lock, fcntl.LOCK_UN)
            self._lock.close()
            self._lock = None

    def __exit__(self, exc_type, exc, tb):
        try:
            if not self._done:
                self._restore(self.backup)
        finally:
            self._unlock()
        return False
