"""Checks of a simulated fall that do not use the EP fit: the torque-free invariants (energy and angular
momentum) and the step-halving convergence of y_A − y_B (paper "Detector Dynamics": the free fall "without
gravity perturbations"; the integrator settings are in docs/simulation.md).
"""

from __future__ import annotations

from typing import Dict, Optional, Sequence

import numpy as np
from pydrake.math import RollPitchYaw
from pydrake.systems.analysis import Simulator
from pydrake.systems.primitives import LinearSystem

from eptest_drake.systems.detector_forces import spring_laws
from eptest_drake.systems.suspension import spring_potential

from .fall import configure_integrator, fall_simulator_config, run_fall

__all__ = ["torque_free_invariants", "step_convergence", "integrator_damping", "DAMPING_WARN"]

#: Integrator damping (or growth) of an elastic mode over the record above which a fall warns.
DAMPING_WARN = 0.01


def torque_free_invariants(fd, X) -> Dict[str, np.ndarray]:
    """Energy [J] and angular momentum about the package CM in W [kg m²/s], (n,) and (n, 3), of plant states
    X (n, nx) — for the torque-free conservation checks.  Energy = kinetic + the springs' energy
    ½ Σ k p² + ½ Σ kθ rpy² (p [m], rpy [rad]: each spring's displacement and the roll-pitch-yaw of P relative to
    C, k [N/m], kθ [N m/rad]): Drake's bushings' (it does not implement
    LinearBushingRollPitchYaw::CalcPotentialEnergy) or the joint-coordinate springs'
    (:func:`~eptest_drake.systems.suspension.spring_potential`).

    Source: textbook closed forms (energy and angular momentum are conserved in torque-free motion; the
    potential of a linear spring is ½ k x²).
    Tested in: tests/test_simulate.py::test_torque_free_invariants_short
    """
    plant = fd.plant
    ctx = plant.CreateDefaultContext()
    E = np.zeros(X.shape[0])
    L = np.zeros((X.shape[0], 3))
    bushings = [b for bs in fd.detector.bushings.values() for b in bs]
    laws = spring_laws(fd.cfg.detector) if fd.detector.springs == "joint" else {}
    blocks = {b.body: b for b in fd.relative_blocks()}
    for i, x in enumerate(X):
        plant.SetPositionsAndVelocities(ctx, x)
        U = sum(spring_potential(law, x[blocks[k].q_start:blocks[k].q_start + 6]) for k, law in laws.items())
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


def integrator_damping(cfg, freqs_hz: Sequence[float], *, duration_s: Optional[float] = None,
                       simulator_config=None) -> list:
    """The integrator's own change of an undamped oscillation's amplitude over the record, per frequency:
    ``[{"frequency_hz", "amplitude_change"}]`` (the final over the initial amplitude, minus 1: negative when the
    scheme damps, positive when it amplifies).

    Measured with the fall's own integrator (``simulator_config``, default
    :func:`~eptest_drake.analysis.fall.fall_simulator_config` of ``cfg``: same scheme, step and error control)
    on harmonic oscillators ẍ = −ω² x, one per frequency in one Drake LinearSystem, released at x = 1, v = 0 and
    integrated for ``duration_s`` (default ``simulation.duration_s``); the amplitude is read from the energy,
    a = √(x² + (v/ω)²).  For a fixed-step explicit Runge-Kutta scheme of stability polynomial R the change is
    |R(iωh)|^(T/h) − 1 (RK3: |R|² = 1 − y⁴/12 + y⁶/36, y = ωh).

    Source: textbook (linear stability of Runge-Kutta schemes on y' = iω y).
    Tested in: tests/test_estimator.py::test_integrator_damping_against_the_stability_polynomial
    """
    freqs = np.asarray(list(freqs_hz), float)
    T = float(cfg.simulation.duration_s if duration_s is None else duration_s)
    sc = fall_simulator_config(cfg) if simulator_config is None else simulator_config
    n = freqs.size
    if n == 0:
        return []
    w = 2.0 * np.pi * freqs
    A = np.zeros((2 * n, 2 * n))
    for i, wi in enumerate(w):
        A[2 * i, 2 * i + 1] = 1.0
        A[2 * i + 1, 2 * i] = -wi * wi
    sys_ = LinearSystem(A, np.zeros((2 * n, 0)), np.eye(2 * n), np.zeros((2 * n, 0)))
    sim = Simulator(sys_)
    ctx = sim.get_mutable_context()
    x0 = np.zeros(2 * n)
    x0[0::2] = 1.0
    ctx.SetContinuousState(x0)
    configure_integrator(sim, sc)
    sim.Initialize()
    sim.AdvanceTo(T)
    x = ctx.get_continuous_state_vector().CopyToVector()
    amp = np.hypot(x[0::2], x[1::2] / w)
    return [{"frequency_hz": float(f), "amplitude_change": float(a - 1.0)} for f, a in zip(freqs, amp)]
