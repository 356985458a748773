"""The figure format of the running command (``--format``): the one piece of the figure style the command line
needs before it imports matplotlib.  :mod:`.figures` writes every figure in :func:`figure_format`."""

__all__ = ["FORMATS", "set_format", "figure_format", "figure_name"]

#: The output formats ``--format`` accepts.
FORMATS = ("png", "svg", "pdf")

_FORMAT = ["png"]


def set_format(fmt: str) -> None:
    """Choose the format :func:`.figures.save` writes (one of :data:`FORMATS`)."""
    if fmt not in FORMATS:
        raise ValueError(f"format: one of {', '.join(FORMATS)}, got {fmt!r}")
    _FORMAT[0] = fmt


def figure_format() -> str:
    """The format :func:`.figures.save` writes now."""
    return _FORMAT[0]


def figure_name(stem: str, fmt: str | None = None) -> str:
    """The file name :func:`.figures.save` gives the figure ``stem`` (``fmt`` default: the current format)."""
    return f"{stem}.{fmt or _FORMAT[0]}"
