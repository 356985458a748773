"""A Meshcat recording of the fall, exported as one self-contained static HTML file (works offline).

The three bodies are drawn from the recorded plant states: the case C as a translucent cylinder along its spin
axis Cx, proof mass A (dumbbell) and B (hollow cylinder) as coaxial cylinders inside it; an arrow-like thin rod
marks Cx.  The relative displacements of A and B are nanometres and invisible at this scale: the animation
shows the spin and the precession/nutation of the package (what the release errors do), not the signal.
"""

from pathlib import Path

import numpy as np
from pydrake.geometry import Cylinder, Meshcat, MeshcatAnimation, Rgba
from pydrake.math import RigidTransform, RotationMatrix

from eptest_drake.systems.plant import build_detector_plant

from .outputs import write_text

__all__ = ["body_poses", "write_animation"]


def body_poses(cfg, x, stride: int = 1) -> dict:
    """World poses X_WB (as 4x4 arrays) of C, A, B for every ``stride``-th row of the plant states ``x`` (n, nx).

    The states are those of the detector plant built by :func:`eptest_drake.systems.plant.build_detector_plant`
    with its default joints (the Diagram's plant has the same layout).
    """

    dp = build_detector_plant(cfg.detector)
    plant = dp.plant
    if x.shape[1] != plant.num_multibody_states():
        raise ValueError(f"x: expected {plant.num_multibody_states()} plant states per row, got {x.shape[1]}")
    ctx = plant.CreateDefaultContext()
    names = ("C", "A", "B")
    bodies = {n: plant.GetBodyByName(n) for n in names}
    out = {n: [] for n in names}
    for row in x[::stride]:
        plant.SetPositionsAndVelocities(ctx, row)
        for n, b in bodies.items():
            out[n].append(plant.EvalBodyPoseInWorld(ctx, b).GetAsMatrix4())
    return {n: np.array(v) for n, v in out.items()}


def write_animation(cfg, t, x, path, fps: float = 25.0, max_seconds: float | None = None) -> Path:
    """Record the fall sampled at times ``t`` (n,) with plant states ``x`` (n, nx) and write ``path`` (HTML)."""

    t = np.asarray(t)
    if max_seconds is not None:
        keep = t <= t[0] + max_seconds
        t, x = t[keep], x[keep]
    dt = np.median(np.diff(t))
    stride = max(1, int(round(1.0 / (fps * dt))))
    poses = body_poses(cfg, x, stride)
    meshcat = Meshcat()
    z_to_x = RigidTransform(RotationMatrix.MakeYRotation(np.pi / 2))  # Drake cylinders lie along z
    shapes = {"C": (Cylinder(0.15, 0.40), Rgba(0.6, 0.6, 0.7, 0.25)),
              "A": (Cylinder(0.04, 0.09), Rgba(0.85, 0.45, 0.1, 1.0)),
              "B": (Cylinder(0.055, 0.12), Rgba(0.2, 0.5, 0.85, 0.5))}
    for n, (shape, color) in shapes.items():
        meshcat.SetObject(f"/fall/{n}/shape", shape, color)
        meshcat.SetTransform(f"/fall/{n}/shape", z_to_x)
    meshcat.SetObject("/fall/C/axis", Cylinder(0.004, 0.8), Rgba(0.9, 0.1, 0.1, 1.0))
    meshcat.SetTransform("/fall/C/axis", z_to_x)
    anim = MeshcatAnimation(fps)
    for k in range(poses["C"].shape[0]):
        for n in ("C", "A", "B"):
            anim.SetTransform(k, f"/fall/{n}", RigidTransform(poses[n][k]))
    meshcat.SetAnimation(anim)
    path = Path(path)
    write_text(path, meshcat.StaticHtml())
    return path
