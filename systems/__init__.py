"""Drake systems and plant/Diagram builders (imported as ``eptest_drake.systems``)."""
from .plant import DetectorPlant, build_detector_plant, package_inertia, release_state, steady_spin_state  # noqa: F401
