"""Drake systems and plant/Diagram builders (imported as ``eptest_drake.systems``).

``CapsuleField`` is the core's (:mod:`eptest_drake.capsule.field`), re-exported here for the systems' users.
"""
from eptest_drake.capsule.field import CapsuleField  # noqa: F401

from .capacitive_sensor import CapacitiveSensor, CapacitiveSensor_  # noqa: F401
from .capsule_gravity import CapsuleGravity, add_capsule_gravity, check_gravity_bodies  # noqa: F401
from .diagram import FallDiagram, build_fall_diagram  # noqa: F401
from .earth_gradient import EarthGravityGradient, EarthGravityGradient_, tidal_tensor  # noqa: F401
from .ep_violation import EpViolation, EpViolation_, local_gravity  # noqa: F401
from .multipole_gravity import CapsulePoseSource, GravityBody, MultipoleGravity, MultipoleGravity_  # noqa: F401
from .plant import DetectorPlant, build_detector_plant, package_inertia, release_state, steady_spin_state  # noqa: F401
