"""Checks of a configuration, physics-free: each module refuses what its sections cannot mean, in one line
naming the field (:class:`~eptest_drake.schema.sections.ConfigError`).  The physics they compare against
comes from :mod:`eptest_drake.model`, :mod:`eptest_drake.shapes` and :mod:`eptest_drake.capsule`."""
