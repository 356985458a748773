"""Drake systems and plant/Diagram builders (imported as ``eptest_drake.systems``)."""
from .capacitive_sensor import CapacitiveSensor, CapacitiveSensor_  # noqa: F401,E402
from .diagram import FallDiagram, build_fall_diagram  # noqa: F401,E402
from .earth_gradient import EarthGravityGradient, EarthGravityGradient_, tidal_tensor  # noqa: F401,E402
from .ep_violation import EpViolation, EpViolation_, local_gravity  # noqa: F401,E402

# Free-fall Diagram (issue 4): force sources, sensor and the builder.
from .multipole_gravity import CapsuleField, CapsulePoseSource, MultipoleGravity, MultipoleGravity_  # noqa: F401,E402
from .plant import DetectorPlant, build_detector_plant, package_inertia, release_state, steady_spin_state  # noqa: F401
