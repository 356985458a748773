"""The versions of the package and of the libraries its numbers depend on, read from the installed
distributions' metadata (nothing is imported: ``--version`` and every result's provenance use it)."""

from importlib import metadata

__all__ = ["DISTRIBUTIONS", "versions"]

#: the distributions whose versions a result names
DISTRIBUTIONS = ("eptest-drake", "drake", "numpy", "scipy", "matplotlib", "dask")


def versions() -> dict:
    """Distribution name → installed version (``None`` when it is not installed)."""
    out = {}
    for dist in DISTRIBUTIONS:
        try:
            out[dist] = metadata.version(dist)
        except metadata.PackageNotFoundError:
            out[dist] = None
    return out
