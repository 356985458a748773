"""Checks of a simulated fall that do not use the EP fit: the torque-free invariants (energy and angular
momentum) and the step-halving convergence of y_A − y_B (paper "Detector Dynamics": the free fall "without
gravity perturbations"; the integrator settings are in docs/simulation.md).
"""

from __future__ import annotations

from typing import Dict, Optional

import numpy as np
from pydrake.math import RollPitchYaw

from .fall import run_fall

__all__ = ["torque_free_invariants", "step_convergence"]


def torque_free_invariants(fd, X) -> Dict[str, np.ndarray]:
    """Energy [J] and angular momentum about the package CM in W [kg m²/s], (n,) and (n, 3), of plant states
    X (n, nx) — for the torque-free conservation checks.  Energy = kinetic + the bushings' spring energy
    ½ Σ k p² + ½ Σ kθ rpy² (p [m], rpy [rad]: each bushing's frame on P relative to its frame on C, k [N/m],
    kθ [N m/rad]; Drake does not implement LinearBushingRollPitchYaw::CalcPotentialEnergy).

    Source: textbook closed forms (energy and angular momentum are conserved in torque-free motion; the
    potential of a linear spring is ½ k x²).
    Tested in: tests/test_simulate.py::test_torque_free_invariants_short
    """
    plant = fd.plant
    ctx = plant.CreateDefaultContext()
    E = np.zeros(X.shape[0])
    L = np.zeros((X.shape[0], 3))
    bushings = [b for bs in fd.detector.bushings.values() for b in bs]
    for i, x in enumerate(X):
        plant.SetPositionsAndVelocities(ctx, x)
        U = 0.0
        for b in bushings:
            X_AC = b.frameC().CalcPose(ctx, b.frameA())
            p = X_AC.translation()
            rpy = RollPitchYaw(X_AC.rotation()).vector()
            U += 0.5 * (np.asarray(b.force_stiffness_constants()) @ (p * p) +
                        np.asarray(b.torque_stiffness_constants()) @ (rpy * rpy))
        E[i] = plant.CalcKineticEnergy(ctx) + U
        p_cm = plant.CalcCenterOfMassPositionInWorld(ctx)
        L[i] = plant.CalcSpatialMomentumInWorldAboutPoint(ctx, p_cm).rotational()
    return {"energy_J": E, "angular_momentum": L}


def step_convergence(cfg, step_s: float, *, duration_s: Optional[float] = None, progress=None, **kw) -> dict:
    """Run the fall at ``step_s`` and ``step_s/2`` [s] (same everything else, ``kw`` passed to
    :func:`~eptest_drake.analysis.fall.run_fall`) and return both records and the time-domain change of
    y_A − y_B [m]: ``{"coarse", "fine", "max_abs_change_m", "rms_change_m"}``.  For a scheme of order p in its
    asymptotic range the change shrinks by 2^p per halving.

    Source: textbook (global error of a p-th order integrator ∝ h^p).
    Tested in: tests/test_simulate.py::test_step_convergence_shrinks_at_the_schemes_order
    """
    a = run_fall(cfg, step_s=step_s, duration_s=duration_s, progress=progress, **kw)
    b = run_fall(cfg, step_s=step_s / 2, duration_s=duration_s, progress=progress, **kw)
    d = a.dy - b.dy
    return {"coarse": a, "fine": b, "max_abs_change_m": float(np.abs(d).max()),
            "rms_change_m": float(np.sqrt(np.mean(d * d)))}
