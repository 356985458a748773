"""Capsule gravity on a body of your own MultibodyPlant (Drake), compared with Newton's law.

Run: python docs/examples/own_plant_capsule_gravity.py
A 2 kg ball under a ring of 8 lumps (the "capsule"); add_capsule_gravity adds the MultipoleGravity system and the
capsule's pose source to the builder and connects the force to the plant.  Every order above the monopole
vanishes for a uniform ball, so the force is the sum of G M m / r^2 over the lumps.
"""

import numpy as np
from pydrake.math import RigidTransform
from pydrake.multibody.plant import MultibodyPlant
from pydrake.multibody.tree import SpatialInertia
from pydrake.systems.framework import DiagramBuilder

from eptest_drake.model.constants import G
from eptest_drake.shapes import sphere
from eptest_drake.systems import add_capsule_gravity

builder = DiagramBuilder()
plant = builder.AddSystem(MultibodyPlant(time_step=0.0))
plant.mutable_gravity_field().set_gravity_vector([0.0, 0.0, 0.0])      # W falls freely
ball = plant.AddRigidBody("ball", SpatialInertia.SolidSphereWithMass(2.0, 0.05))
plant.Finalize()
angles = np.linspace(0.0, 2 * np.pi, 8, endpoint=False)
p_KL_K = np.column_stack([0.6 * np.cos(angles), 0.6 * np.sin(angles), np.full(8, 0.3)])   # [m], in K
mass = np.full(8, 50.0)                                                                      # [kg]
capsule = add_capsule_gravity(builder, plant, {"ball": sphere(2.0, 0.05, 4)}, (p_KL_K, mass), max_order=4,
                              X_WK=RigidTransform())                     # K = W at t = 0
diagram = builder.Build()
context = diagram.CreateDefaultContext()
F_W = capsule.spatial_forces_output_port.Eval(capsule.gravity.GetMyContextFromRoot(context))[0].F_Bq_W
newton = sum(G * m * 2.0 * p / np.linalg.norm(p) ** 3 for p, m in zip(p_KL_K, mass))
print(f"force on the ball [N]: {F_W.translational()}")
print(f"Newton's law      [N]: {newton}")
print(f"relative difference: {np.linalg.norm(F_W.translational() - newton) / np.linalg.norm(newton):.1e}")
