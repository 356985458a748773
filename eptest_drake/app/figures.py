"""Matplotlib (Agg) helpers shared by every command that writes a figure."""

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

from .outputs import save_png  # noqa: E402

__all__ = ["new_figure", "save", "plt"]


def new_figure(nrows=1, ncols=1, figsize=(8, 5), squeeze=False):
    """A figure and its axes grid (2-D array unless ``squeeze``)."""
    return plt.subplots(nrows, ncols, figsize=figsize, squeeze=squeeze)


def save(fig, path, dpi=110):
    """Save as PNG (atomically, :func:`~.outputs.save_png`) and close the figure."""
    fig.tight_layout()
    save_png(fig, path, dpi=dpi)
    plt.close(fig)
