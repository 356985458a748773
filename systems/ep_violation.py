"""The Equivalence-Principle violation as a force on one proof mass (paper "Introduction": the experiment measures
the differential acceleration Δg = η g of two falling bodies).

In W (falling freely with the detector, Earth's uniform g absent), a violation η shows as an extra acceleration
``η g`` of one proof mass along the local vertical, downwards (−Wz; Wz is up, the capsule's symmetry axis Kz):

    F_Bcm_W = −η m g ẑ_W,       applied at the body's CM Bcm (so it exerts no torque about the CM).

``g`` is the local gravity at the release altitude, ``GM_E/(R_E + h)²`` (:func:`local_gravity`), the common
acceleration the Eötvös ratio η = Δg/g refers to.  Seen from the spinning body the force turns at the spin
frequency: that is the signal.

Source: the definition of the Eötvös ratio η = Δg/g (paper "Introduction"); g from Newton's law for a spherical
Earth.
Tested in: tests/test_systems_sources.py::test_local_gravity_closed_form,
tests/test_systems_sources.py::test_ep_force_value_point_and_parameter
"""

from __future__ import annotations

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.multibody.plant import ExternallyAppliedSpatialForce_
from pydrake.systems.framework import BasicVector_, LeafSystem_, NumericParameterIndex

from eptest_drake.model.constants import EARTH_GM, EARTH_RADIUS

from .leaf_helpers import make_spatial_force, template_system

__all__ = ["EpViolation_", "EpViolation", "local_gravity"]


def local_gravity(altitude_m: float) -> float:
    """Magnitude of Earth's gravity at ``altitude_m`` h [m] above the equatorial radius, spherical Earth:
    ``GM_E / (R_E + h)²`` [m/s²] (IERS 2010 GM_E and a_E; 9.677 m/s² at 40 km).

    Source: Newton's law of gravitation for a spherical Earth (textbook); the release altitude "typically 40 km"
    (paper "Introduction").
    Tested in: tests/test_systems_sources.py::test_local_gravity_closed_form,
    tests/test_systems_sources.py::test_ep_force_accelerates_the_package_cm_by_eta_g_m_over_M
    """
    r = EARTH_RADIUS + float(altitude_m)
    return EARTH_GM / (r * r)


@template_system("EpViolation_")
def EpViolation_(T):
    """A differential force ``η m g`` along W's downward vertical on one body (TemplateSystem: float, AutoDiffXd).

    .. pydrake_system::

        name: EpViolation
        output_ports:
        - spatial_forces

    Construction: ``EpViolation(body_index, mass_kg, p_BoBcm_B, eta, g_m_s2, down_W=(0, 0, -1))``;
    ``p_BoBcm_B`` (3,) the body's CM from its origin, in B [m]; ``eta`` is held as a numeric parameter
    (index 0, one element) so it can be changed in a Context (and differentiated).

    No input port.  Output port ``spatial_forces``: ``List[ExternallyAppliedSpatialForce_[T]]`` with one entry,
    the force ``F_Bcm_W = η m g down_W`` [N] applied at Bcm, zero torque.  It depends on the parameter only, so
    Drake computes it once per parameter change, not at every derivative evaluation.

    Source: the definition of the Eötvös ratio η = Δg/g (paper "Introduction": the differential acceleration of
    two falling bodies), Newton's second law F = m Δg.
    Tested in: tests/test_systems_sources.py::test_ep_force_value_point_and_parameter,
    tests/test_systems_sources.py::test_ep_force_accelerates_the_package_cm_by_eta_g_m_over_M (the momentum
    theorem: the package CM accelerates by η g m_A / M)
    """

    class Impl(LeafSystem_[T]):
        def _construct(self, body_index, mass_kg: float, p_BoBcm_B, eta: float, g_m_s2: float,
                       down_W=(0.0, 0.0, -1.0), converter=None):
            LeafSystem_[T].__init__(self, converter)
            self._body_index = body_index
            self._m = float(mass_kg)
            self._p = np.asarray(p_BoBcm_B, dtype=float).reshape(3)
            self._g = float(g_m_s2)
            d = np.asarray(down_W, dtype=float).reshape(3)
            self._down = d / np.linalg.norm(d)
            self._eta0 = float(eta)
            self._eta_index = self.DeclareNumericParameter(BasicVector_[T]([self._eta0]))
            self._spatial_forces_port = self.DeclareAbstractOutputPort(
                "spatial_forces", lambda: AbstractValue.Make([ExternallyAppliedSpatialForce_[T]()]),
                self.CalcSpatialForces,
                prerequisites_of_calc={self.numeric_parameter_ticket(NumericParameterIndex(self._eta_index))})

        def _construct_copy(self, other, converter=None):
            Impl._construct(self, other._body_index, other._m, other._p, other._eta0, other._g, other._down,
                            converter=converter)

        def get_spatial_forces_output_port(self):
            return self._spatial_forces_port

        @property
        def g_m_s2(self) -> float:
            return self._g

        def eta(self, context):
            """The η held in ``context``."""
            return context.get_numeric_parameter(self._eta_index).GetAtIndex(0)

        def set_eta(self, context, eta: float) -> None:
            """Set η in ``context`` (this system's context)."""
            context.get_mutable_numeric_parameter(self._eta_index).SetAtIndex(0, eta)

        def force_W(self, eta):
            """The force F_Bcm_W = η m g down_W, (3,) in W [N], for a given η (float or AutoDiffXd)."""
            return eta * self._m * self._g * self._down

        def CalcSpatialForces(self, context, output):
            eta = self.eta(context)
            f = self.force_W(eta)
            output.set_value([make_spatial_force(T, self._body_index, self._p, np.zeros(3), f)])

    return Impl


EpViolation = EpViolation_[None]
