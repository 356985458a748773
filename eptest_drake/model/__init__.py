"""The physics of the core, numpy and scipy only: constants, inertia integrals, spin harmonics, multipole
series, the suspension's stiffness and small-motion modes, the package's mass properties and the instrument's
noise model.  Nothing here checks a configuration; :mod:`eptest_drake.validation` does."""
