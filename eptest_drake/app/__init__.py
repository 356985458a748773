"""The application layer: the command line, one thin module per command, the report, the golden check, the
benchmarks and the figure style.  It imports every layer below it (core, systems, analysis); nothing imports it."""

import os as _os

from eptest_drake.atomic import private_temp_dir as _private_temp_dir
from eptest_drake.atomic import writable_dir as _writable_dir


def _matplotlib_dirs() -> None:
    """Matplotlib keeps its font cache in ``$XDG_CACHE_HOME/matplotlib`` (``~/.cache/matplotlib``) and reads
    ``$XDG_CONFIG_HOME/matplotlib``; a user who can write neither (no home, a read-only one) gets
    ``MPLCONFIGDIR`` set to a private directory (:func:`eptest_drake.atomic.private_temp_dir`) instead of
    Matplotlib's warning and a new temporary directory left behind by every run."""
    if "MPLCONFIGDIR" in _os.environ:
        return
    home = _os.path.expanduser("~")
    dirs = [_os.path.join(_os.environ.get(v) or _os.path.join(home, sub), "matplotlib")
            for v, sub in (("XDG_CONFIG_HOME", ".config"), ("XDG_CACHE_HOME", ".cache"))]
    if all(_writable_dir(d) for d in dirs):
        return
    d = _private_temp_dir("matplotlib")
    if d is not None:
        _os.environ["MPLCONFIGDIR"] = d


_matplotlib_dirs()
