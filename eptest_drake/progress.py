"""Progress reporting shared by the layers.

A progress sink is any callable taking one line of text (``print``-like; ``None``: silent).  A sink that also
has a method ``advance(task, done, total, unit)`` is told the numbers of a long task as well (the command
line's progress bar, :class:`eptest_drake.app.progress.Progress`); :func:`advance` is how the analyses talk to
either kind, so a plain callable keeps getting its plain lines.
"""

from typing import Callable, Optional

__all__ = ["advance", "has_bar"]


def has_bar(progress) -> bool:
    """Whether ``progress`` takes numbers (has an ``advance`` method) rather than only lines."""
    return callable(getattr(progress, "advance", None))


def advance(progress: Optional[Callable[[str], None]], task: str, done: float, total: float, unit: str = "",
            line: Optional[str] = None) -> None:
    """Report ``done`` of ``total`` (in ``unit``) of ``task``: a sink with ``advance`` gets the numbers, a plain
    callable gets ``line`` (nothing when ``line`` is None), ``None`` gets nothing."""
    if progress is None:
        return
    if has_bar(progress):
        progress.advance(task, done, total, unit)
    elif line is not None:
        progress(line)
