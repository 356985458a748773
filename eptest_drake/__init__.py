"""eptest-drake: a Drake model of a free-fall Equivalence Principle test in an "Einstein elevator".

Core modules (numpy/scipy only): :mod:`~eptest_drake.config`, :mod:`~eptest_drake.model.constants`,
:mod:`~eptest_drake.model.inertia`, :mod:`~eptest_drake.shapes`, :mod:`~eptest_drake.capsule`,
:mod:`~eptest_drake.model.multipole`, :mod:`~eptest_drake.model.harmonics`, :mod:`~eptest_drake.engines.similarity`,
:mod:`~eptest_drake.engines.requirements`.  Drake systems live in :mod:`eptest_drake.systems`, analyses of them in
:mod:`eptest_drake.analysis`.
"""

__version__ = "0.1.0"
