"""An external force on the case C in the free-fall Diagram: the way a common-mode acceleration enters (the
capsule's pull on C relative to the proof masses, residual drag on the package) when one is injected to measure
the detector's common-mode rejection (:mod:`eptest_drake.model.common_mode`, ``docs/budget.md``).

The force F_W(t) (in W, at C's origin Co) is given on a sample grid and interpolated linearly (a first-order
hold) by a Drake ``TrajectorySource`` of the plant's generalized forces: C's floating joint in W has the
velocities (w_WC_W, v_WCo_W), so F_W is its force block and the torque block is zero (a force at Co: no torque
about Co; C's CM is at Co by default).  It is summed with the Diagram's other generalized forces by an
``Adder``.  The proof masses then feel the package's acceleration F/M relative to their suspensions' reaction:
a common-mode acceleration F/M of the proof masses relative to the case.

Source: Drake's floating-joint generalized forces (the velocities' conjugate forces in the parent frame).
Tested in: tests/test_common_mode.py::test_case_force_accelerates_the_package_by_f_over_m
"""

from __future__ import annotations

import numpy as np
from pydrake.systems.primitives import Adder, TrajectorySource
from pydrake.trajectories import PiecewisePolynomial

__all__ = ["add_case_force", "add_force_source"]


def add_case_force(builder, dp, t_s, F_W, forces_port=None):
    """Add the force ``F_W`` (n, 3) [N] in W at Co on the samples ``t_s`` (n,) [s] (n ≥ 2, increasing; held at
    its end values outside) on detector 0's case C to ``builder``, summed with ``forces_port`` (the other
    generalized forces (nv,), or None).  Returns the output port to connect to the plant's
    ``applied_generalized_force`` input.

    Tested in: tests/test_common_mode.py::test_case_force_accelerates_the_package_by_f_over_m
    """
    t = np.asarray(t_s, float)
    F = np.asarray(F_W, float).reshape(t.size, 3)
    nv = dp.plant.num_velocities()
    block = next(b for b in dp.joint_blocks() if b.detector == 0 and b.body == "C")
    G = np.zeros((nv, t.size))
    G[block.v_start + 3:block.v_start + 6] = F.T          # (w_WC_W, v_WCo_W): the force block
    return add_force_source(builder, PiecewisePolynomial.FirstOrderHold(t, G), "case_force", forces_port)


def add_force_source(builder, trajectory, name: str, forces_port=None):
    """Add a ``TrajectorySource`` of the plant's generalized forces (nv,) playing ``trajectory`` (a
    ``PiecewisePolynomial`` of nv rows) named ``name`` to ``builder``, summed with ``forces_port`` (the other
    generalized forces, or None) by an ``Adder`` named ``<name>_sum``.  Returns the output port to connect to
    the plant's ``applied_generalized_force`` input: the one way an external force enters the Diagram."""
    source = builder.AddSystem(TrajectorySource(trajectory))
    source.set_name(name)
    if forces_port is None:
        return source.get_output_port(0)
    add = builder.AddSystem(Adder(2, trajectory.rows()))
    add.set_name(f"{name}_sum")
    builder.Connect(forces_port, add.get_input_port(0))
    builder.Connect(source.get_output_port(0), add.get_input_port(1))
    return add.get_output_port(0)
