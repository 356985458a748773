"""Small helpers the LeafSystems share: defining a TemplateSystem (float, AutoDiffXd) that keeps its docstring,
and building Drake's ``ExternallyAppliedSpatialForce_[T]`` for the force sources (capsule gravity, EP violation,
Earth's gravity gradient)."""

from __future__ import annotations

import sys
from typing import Dict

from pydrake.autodiffutils import AutoDiffXd
from pydrake.multibody.math import SpatialForce_
from pydrake.multibody.plant import ExternallyAppliedSpatialForce_
from pydrake.multibody.tree import BodyIndex
from pydrake.systems.scalar_conversion import TemplateSystem

__all__ = ["template_system", "make_spatial_force"]


def template_system(name: str):
    """Like ``TemplateSystem.define(name, T_list=(float, AutoDiffXd))``, but the decorated function's docstring
    (with its ``.. pydrake_system::`` block) becomes the template's and every instantiation's docstring, so
    ``help()`` and documentation tools see it (pydrake's decorator leaves the template's empty)."""

    def decorator(fn):
        def instantiate(T):
            cls = fn(T)
            cls.__doc__ = fn.__doc__
            return cls

        template = TemplateSystem.define(name, T_list=(float, AutoDiffXd),
                                         scope=sys.modules[fn.__module__])(instantiate)
        template.__doc__ = fn.__doc__
        return template

    return decorator


_CLASSES: Dict[object, tuple] = {}


def _force_classes(T):
    """(ExternallyAppliedSpatialForce_[T], SpatialForce_[T]), looked up once per scalar type."""
    c = _CLASSES.get(T)
    if c is None:
        c = _CLASSES[T] = (ExternallyAppliedSpatialForce_[T], SpatialForce_[T])
    return c


def make_spatial_force(T, body_index, p_BoBq_B, tau_W, f_W):
    """An ExternallyAppliedSpatialForce_[T] on ``body_index`` at point Bq (``p_BoBq_B`` (3,), in B [m]) with
    torque ``tau_W`` (about Bq) [N m] and force ``f_W`` [N], both (3,) expressed in W."""
    E, S = _force_classes(T)
    F = E()
    F.body_index = body_index if isinstance(body_index, BodyIndex) else BodyIndex(int(body_index))
    F.p_BoBq_B = p_BoBq_B
    F.F_Bq_W = S(tau_W, f_W)
    return F
