"""The one way every output of the package is written: a temporary file made with ``mkstemp`` in the
destination's own directory (``O_CREAT | O_EXCL | O_NOFOLLOW``: a new inode, never an existing file or the
target of a link), written, flushed and ``fsync``-ed, then renamed over the destination with
:func:`os.replace` (which replaces a symbolic link standing at the destination, never its target) and the
directory synced.  A reader never sees half a file, and nothing is ever written through a link.

The app's figures, CSV, NPZ, YAML and JSON files (``eptest_drake.app.outputs``, ``eptest_drake.app.jsonio``) and
the sweep store's records (``eptest_drake.analysis.sweeps.store``) all go through :func:`atomic_open`.
:func:`lock_file_path` prepares a lock file the same way (a link standing at its name is removed, never
followed), for the ``filelock`` locks of ``--out`` and of the store's cases.

Standard library only: the bottom floor of the core, importable by every layer.

Source: POSIX rename(2) atomicity and open(2) ``O_EXCL`` semantics (the usual write-then-rename pattern).
Tested in: tests/test_preflight.py::test_every_output_is_written_past_a_planted_link
"""

from __future__ import annotations

import contextlib
import os
import stat
import tempfile
from pathlib import Path

__all__ = ["FILE_MODE", "atomic_open", "write_text", "write_bytes", "lock_file_path", "private_temp_dir",
           "writable_dir", "pid_alive"]


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


#: permissions of a new output file (what ``open`` would give it under the process's umask; mkstemp's own are 0600)
FILE_MODE = 0o666 & ~_umask()


def _fsync_dir(directory: Path) -> None:
    """Sync the directory entry of a rename (where the file system allows opening a directory)."""
    try:
        fd = os.open(directory, os.O_RDONLY | getattr(os, "O_DIRECTORY", 0))
    except OSError:
        return
    try:
        os.fsync(fd)
    except OSError:
        pass
    finally:
        os.close(fd)


@contextlib.contextmanager
def atomic_open(path, mode: str = "w", *, file_mode: int | None = None, **kw):
    """Open a new temporary file beside ``path`` for writing (``mode``: ``"w"`` or ``"wb"``; ``kw`` for
    :func:`open`); on a clean exit it is flushed, synced and renamed onto ``path``, on any error or interrupt it
    is removed and the error propagates (an :class:`OSError` for a failed write).  ``file_mode``: the new file's
    permissions (default :data:`FILE_MODE`)."""
    path = Path(path)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        os.fchmod(fd, FILE_MODE if file_mode is None else file_mode)
        f = os.fdopen(fd, mode, **kw)
    except BaseException:
        os.close(fd)
        with contextlib.suppress(OSError):
            os.unlink(tmp)
        raise
    try:
        with f:
            yield f
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except BaseException:
        with contextlib.suppress(OSError):
            os.unlink(tmp)
        raise
    _fsync_dir(path.parent)


def write_text(path, text: str, encoding: str = "utf-8", **kw) -> Path:
    """Write ``text`` at ``path`` through :func:`atomic_open`; returns the path."""
    with atomic_open(path, "w", encoding=encoding, **kw) as f:
        f.write(text)
    return Path(path)


def write_bytes(path, data: bytes, **kw) -> Path:
    """Write ``data`` at ``path`` through :func:`atomic_open`; returns the path."""
    with atomic_open(path, "wb", **kw) as f:
        f.write(data)
    return Path(path)


def lock_file_path(path) -> Path:
    """``path`` made ready for a lock file: a symbolic link (or any other non-regular entry but a directory)
    standing at that name is removed, never followed, and a regular file is created there if none is
    (``O_CREAT | O_EXCL | O_NOFOLLOW``, mode 0644 under the umask), so a lock never creates, truncates or
    locks a file outside its directory.  A directory there raises :class:`IsADirectoryError`."""
    path = Path(path)
    try:
        st = os.lstat(path)
    except FileNotFoundError:
        st = None
    if st is not None and stat.S_ISDIR(st.st_mode):
        raise IsADirectoryError(21, "a directory stands where a lock file is wanted", str(path))
    if st is not None and not stat.S_ISREG(st.st_mode):
        with contextlib.suppress(FileNotFoundError):
            os.unlink(path)
        st = None
    if st is None:
        try:
            fd = os.open(path, os.O_RDWR | os.O_CREAT | os.O_EXCL | getattr(os, "O_NOFOLLOW", 0), 0o644)
        except FileExistsError:     # another process made it meanwhile: a regular file unless it is a link
            if os.path.islink(path):
                raise OSError(40, "a symbolic link appeared where the lock file is made", str(path)) from None
        else:
            os.close(fd)
    return path


def writable_dir(path) -> bool:
    """Whether ``path`` is (or can be made) a directory this process can create files in (tested by creating
    one: the one test every file system answers truthfully)."""
    try:
        os.makedirs(path, exist_ok=True)
        tempfile.TemporaryFile(dir=path).close()
    except OSError:
        return False
    return True


def private_temp_dir(tag: str):
    """``$TMPDIR/eptest-drake-<tag>-<uid>`` for a cache that has nowhere else to go: created with mode 0700 if
    absent, and used only if it is a real directory (not a link) owned by this user, closed to others and
    writable; else None.  (A cache another account could write is never read: numba's holds compiled code.)"""
    uid = os.getuid() if hasattr(os, "getuid") else 0
    d = os.path.join(tempfile.gettempdir(), f"eptest-drake-{tag}-{uid}")
    try:
        os.mkdir(d, 0o700)
    except FileExistsError:
        pass
    except OSError:
        return None
    try:
        st = os.lstat(d)
    except OSError:
        return None
    if not stat.S_ISDIR(st.st_mode) or st.st_uid != uid or st.st_mode & 0o077 or not writable_dir(d):
        return None
    return d


def pid_alive(pid: int) -> bool:
    """Whether a process ``pid`` exists on this machine (signal 0; a process of another user counts as alive):
    how a stale lock's or scratch directory's owner is told from a running one."""
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True
