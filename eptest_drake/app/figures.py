"""The one figure style of every command: matplotlib with math text, one resolution, one output format.

The style is the style sheet ``eptest.mplstyle`` beside this module (:data:`STYLE_FILE`, applied when this
module is imported); the command line selects the file-only Agg backend (:func:`use_file_backend`), a Python
session keeps its own.  Every figure is made with :func:`new_figure` and written with :func:`save`, which
writes ``<stem>.<format>`` at :data:`DPI` (format ``png``, ``svg`` or ``pdf``: :func:`set_format`, the CLI's
``--format``); a PDF figure also gets a PNG beside it, for pages that cannot show a PDF inline (the report).
Labels use matplotlib's math text (``$f_s$``, ``$\\omega_0^2$``); :data:`COLORS` fixes one colour per
quantity across figures (x, y, z components; perfect/imperfect bodies; the goal; the signal frequency).
"""

from pathlib import Path

import matplotlib
import matplotlib.pyplot as plt
import numpy as np

from .formats import FORMATS, figure_format, figure_name, set_format
from .outputs import atomic_open

__all__ = ["DPI", "FORMATS", "COLORS", "STYLE", "STYLE_FILE", "new_figure", "save", "set_format", "figure_format",
           "figure_name", "math_label", "label_lines", "plt", "use_file_backend"]

#: The resolution of every raster figure [dots per inch].
DPI = 150
#: One colour per quantity, the same in every figure.
COLORS = {"x": "tab:blue", "y": "tab:orange", "z": "tab:green", "perfect": "tab:blue", "imperfect": "tab:orange",
          "goal": "tab:red", "f_s": "tab:red", "floor": "0.45", "total": "black", "lines": "0.75",
          "tolerance": "tab:red", "paper": "black"}
#: The style sheet of every figure.
STYLE_FILE = Path(__file__).with_name("eptest.mplstyle")
#: The rcParams the style sheet sets.
STYLE = dict(matplotlib.rc_params_from_file(str(STYLE_FILE), use_default_template=False))

plt.style.use(str(STYLE_FILE))


def use_file_backend() -> None:
    """Select matplotlib's Agg backend (figures to files only, no window): the command line's choice."""
    matplotlib.use("Agg")


def new_figure(nrows=1, ncols=1, figsize=(8, 5), squeeze=False, **kw):
    """A figure and its axes grid (2-D array unless ``squeeze``) in the style; constrained layout."""
    return plt.subplots(nrows, ncols, figsize=figsize, squeeze=squeeze, layout="constrained", **kw)


def save(fig, out_dir, stem: str) -> str:
    """Write ``out_dir/<stem>.<format>`` (plus a PNG beside a PDF), close the figure, return the file name."""
    out_dir = Path(out_dir)
    fmt = figure_format()
    for f in (fmt, "png") if fmt == "pdf" else (fmt,):       # each through a temporary file and a rename
        with atomic_open(out_dir / figure_name(stem, f), "wb") as fh:
            fig.savefig(fh, format=f, dpi=DPI)
    plt.close(fig)
    return figure_name(stem, fmt)


def math_label(name: str) -> str:
    """A line name of :mod:`eptest_drake.analysis.lines` (``"2f_s+λ"``, ``"f[differential torsion]"``) as math
    text for a figure (``"2$f_s$+$\\lambda$"``, ``"differential torsion"``)."""
    if name.startswith("f[") and name.endswith("]"):
        return name[2:-1]
    return name.replace("f_s", "$f_s$").replace("λ", r"$\lambda$").replace("-", "\u2212")


def label_lines(ax, marks, log: bool, fontsize: float = 6.5) -> None:
    """Label vertical lines above the axes, never over the data: ``marks`` = [(x, text)]; each label stands
    upright above the top edge, pushed sideways just enough not to overlap its neighbours, and a thin leader joins
    it to its line.  ``log``: the x axis is logarithmic."""
    lo, hi = ax.get_xlim()
    tf = (lambda v: np.log10(v)) if log else (lambda v: v)
    inside = sorted((x, t) for x, t in marks if lo <= x <= hi)
    if not inside:
        return
    u = np.array([(tf(x) - tf(lo)) / (tf(hi) - tf(lo)) for x, _ in inside])
    fig = ax.figure
    width_pt = ax.get_position().width * fig.get_figwidth() * 72.0
    sep = 1.25 * fontsize / width_pt
    v = u.copy()
    for i in range(1, v.size):                      # push right, then pull back inside [0, 1]
        v[i] = max(v[i], v[i - 1] + sep)
    if v[-1] > 1.0:
        v[-1] = 1.0
        for i in range(v.size - 2, -1, -1):
            v[i] = min(v[i], v[i + 1] - sep)
    for (x, text), a, b in zip(inside, u, v):
        ax.plot([a, a, b], [0.985, 1.0, 1.03], transform=ax.transAxes, color="0.5", lw=0.5, clip_on=False)
        ax.text(b, 1.035, text, transform=ax.transAxes, rotation=90, ha="center", va="bottom",
                fontsize=fontsize, color="0.25")
