"""eptest-drake: a Drake model of a free-fall Equivalence Principle test in an "Einstein elevator".

The front door is one call per command, each taking a configuration (a :class:`~eptest_drake.config.Config`, a
dictionary, YAML text or a path) and returning a typed result with ``.to_json()`` and ``.plot(ax=None)``:
:func:`gravity`, :func:`modes`, :func:`simulate`, :func:`budget`, :func:`campaign`, :func:`design`
(:mod:`eptest_drake.app.api`); their warnings are :class:`EptestWarning`.

Core modules (numpy/scipy only): :mod:`~eptest_drake.config`, :mod:`~eptest_drake.model.constants`,
:mod:`~eptest_drake.model.inertia`, :mod:`~eptest_drake.shapes`, :mod:`~eptest_drake.capsule`,
:mod:`~eptest_drake.model.multipole`, :mod:`~eptest_drake.model.harmonics`, :mod:`~eptest_drake.engines.similarity`,
:mod:`~eptest_drake.engines.requirements`.  Drake systems live in :mod:`eptest_drake.systems`, analyses of them in
:mod:`eptest_drake.analysis`.
"""

__version__ = "0.1.0"

#: the names of the front door (:mod:`eptest_drake.app.api`), loaded on first use
_API = ("gravity", "modes", "simulate", "budget", "campaign", "design", "as_config", "EptestWarning",
        "RecordTooShortWarning")
__all__ = list(_API)


def __getattr__(name):
    if name in _API:
        # Deferred: the front door is the app layer (Drake, Dask, matplotlib); the core imports nothing above it
        # at module top, and ``import eptest_drake`` loads nothing until a call is made
        import eptest_drake.app.api as api
        return getattr(api, name)
    raise AttributeError(f"module 'eptest_drake' has no attribute {name!r}")


def __dir__():
    return sorted(list(globals()) + list(_API))
