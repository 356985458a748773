"""The configuration schema: dataclass sections, data only (:mod:`.sections` the tree, :mod:`.capsule` the
capsule's parts and motion, :mod:`.noise` the instrument noise and the campaign).  Loading, checking and
dumping a configuration is :mod:`eptest_drake.config`'s job."""
