"""Run the free fall of the full Diagram and log the sensor outputs (paper "Detector Dynamics", Figures 10-12).

:func:`run_fall` builds (or takes) a :class:`~eptest_drake.systems.diagram.FallDiagram`, sets the release
state, integrates for ``simulation.duration_s`` with the configured integrator and samples the Diagram outputs
at ``simulation.sample_rate_hz`` into a :class:`FallRecord` (progress on stderr through ``progress``).

Integrator (docs/simulation.md): Drake's error control weighs all states together, and the large spin and
attitude states (O(1) rad, rad/s) hide the error on the tiny relative states of A and B (1e-10 m); so the
default is a *fixed-step* explicit Runge-Kutta 5 (Drake's ``runge_kutta5``, Dormand-Prince, in fixed-step
mode) whose step is set by the fastest elastic mode (≈ 50 Hz), and the error on y_A − y_B is verified by
halving the step (:func:`step_convergence`).  The step is shortened if needed so it divides the sample period
(the samples then fall on step boundaries and the steps stay equal).
"""

from __future__ import annotations

import dataclasses
import math
import sys
import time
from dataclasses import dataclass, field
from typing import Callable, Dict, Optional

import numpy as np

__all__ = ["FallRecord", "run_fall", "print_to_stderr", "configure_integrator", "ep_template",
           "step_convergence", "torque_free_invariants"]


def print_to_stderr(msg: str) -> None:
    """Default progress sink: one line on stderr."""
    print(f"[eptest-drake] {msg}", file=sys.stderr, flush=True)


@dataclass
class FallRecord:
    """Sampled outputs of one free fall (all SI; sensor quantities in C).

    ``t`` (n,) [s]; ``gap`` (n, 3): y_A, y_B, y_A − y_B [m] (noise-free); ``measured`` (n, 3): the same read
    through the bridge with readout noise [m]; ``capacitances`` (n, 4) [F]; ``bridge`` (n, 2) [1];
    ``accel`` (n,): the equivalent differential acceleration ω0² (y_A − y_B)_measured [m/s²];
    ``x`` (n, nx): plant states (or None); ``R_WC`` (n, 3, 3): C's attitude; ``gravity`` (n, ·): the gravity
    system's per-order diagnostics (or None); ``eta``: the injected η; ``integrator``: name, step, accuracy,
    counts; ``wall_time_s``: integration wall time; ``springs``: release spring state.
    """
    t: np.ndarray
    gap: np.ndarray
    measured: np.ndarray
    capacitances: np.ndarray
    bridge: np.ndarray
    accel: np.ndarray
    x: Optional[np.ndarray]
    R_WC: np.ndarray
    gravity: Optional[np.ndarray]
    eta: float
    integrator: Dict[str, object]
    wall_time_s: float
    springs: str
    g_local: float
    omega0_sq: float

    @property
    def dy(self) -> np.ndarray:
        """y_A − y_B (n,) [m], noise-free."""
        return self.gap[:, 2]


def configure_integrator(simulator, name: str, step_s: float, *, fixed_step: bool = True,
                         accuracy: float = 1e-10):
    """Reset ``simulator``'s integrator to the Drake scheme ``name`` with maximum (or fixed) step ``step_s``;
    error-controlled at ``accuracy`` unless ``fixed_step``.  Returns the integrator."""
    from pydrake.systems.analysis import ResetIntegratorFromFlags

    integ = ResetIntegratorFromFlags(simulator, name, float(step_s))
    if name in _FIXED_ONLY:
        if not fixed_step:
            raise ValueError(f"simulation.integrator: {name} has no error control; set simulation.fixed_step")
        return integ
    integ.set_fixed_step_mode(bool(fixed_step))
    if not fixed_step:
        integ.set_target_accuracy(float(accuracy))
    return integ


#: Drake schemes without error estimation (always fixed step).
_FIXED_ONLY = ("explicit_euler", "runge_kutta2", "semi_explicit_euler")


def run_fall(cfg, *, fd=None, duration_s: Optional[float] = None, eta: Optional[float] = None,
             springs: Optional[str] = None, integrator: Optional[str] = None, step_s: Optional[float] = None,
             fixed_step: Optional[bool] = None, accuracy: Optional[float] = None,
             sample_rate_hz: Optional[float] = None, record_states: bool = True, record_gravity: bool = False,
             progress: Optional[Callable[[str], None]] = print_to_stderr, context=None) -> FallRecord:
    """Simulate the free fall and sample the outputs.

    Every option defaults to ``cfg.simulation`` (``duration_s``, ``eta``, ``release_springs``, ``integrator``,
    ``max_step_s``, ``fixed_step``, ``accuracy``, ``sample_rate_hz``).  ``fd``: a built FallDiagram to reuse
    (else :func:`~eptest_drake.systems.diagram.build_fall_diagram`); ``context``: a Diagram context holding
    the initial state to start from (else ``fd.release_context``).  ``progress``: called with a line about
    every 10 % (None: silent).
    """
    from pydrake.systems.analysis import Simulator

    from eptest_drake.systems.diagram import build_fall_diagram

    sim = cfg.simulation
    T = float(sim.duration_s if duration_s is None else duration_s)
    fs = float(sim.sample_rate_hz if sample_rate_hz is None else sample_rate_hz)
    name = sim.integrator if integrator is None else integrator
    h = float(sim.max_step_s if step_s is None else step_s)
    fixed = bool(sim.fixed_step if fixed_step is None else fixed_step)
    acc = float(sim.accuracy if accuracy is None else accuracy)
    springs = sim.release_springs if springs is None else springs
    if fd is None:
        if progress:
            progress("building the free-fall Diagram")
        fd = build_fall_diagram(cfg)
    ctx = fd.release_context(springs=springs, eta=sim.eta if eta is None else eta) if context is None else context
    eta_v = float(fd.ep.eta(fd.ep.GetMyContextFromRoot(ctx)))
    dt = 1.0 / fs
    if fixed:
        h = dt / math.ceil(dt / h - 1e-9)          # equal steps that land on every sample
    simulator = Simulator(fd.diagram, ctx)
    integ = configure_integrator(simulator, name, h, fixed_step=fixed, accuracy=acc)
    simulator.set_publish_every_time_step(False)
    simulator.Initialize()
    n = int(math.floor(T * fs + 1e-9)) + 1
    t = np.arange(n) * dt
    ports = fd.outputs
    nx = fd.plant.num_multibody_states()
    gap = np.zeros((n, 3))
    meas = np.zeros((n, 3))
    caps = np.zeros((n, 4))
    br = np.zeros((n, 2))
    acc_out = np.zeros(n)
    X = np.zeros((n, nx))
    grav = None
    if record_gravity and "gravity_per_order" in ports:
        grav = np.zeros((n, ports["gravity_per_order"].size()))
    jC = fd.detector.joints["C"]
    t0 = time.perf_counter()
    next_report = 0.1
    for i in range(n):
        if i:
            simulator.AdvanceTo(t[i])
        gap[i] = ports["gap_changes"].Eval(ctx)
        meas[i] = ports["measured_displacement"].Eval(ctx)
        caps[i] = ports["capacitances"].Eval(ctx)
        br[i] = ports["bridge"].Eval(ctx)
        acc_out[i] = ports["differential_acceleration"].Eval(ctx)[0]
        X[i] = ports["plant_state"].Eval(ctx)
        if grav is not None:
            grav[i] = ports["gravity_per_order"].Eval(ctx)
        if progress and t[i] >= next_report * T - 1e-12 and i:
            progress(f"simulate: t = {t[i]:.1f}/{T:g} s ({100 * t[i] / T:.0f} %), "
                     f"wall {time.perf_counter() - t0:.1f} s")
            next_report += 0.1
    wall = time.perf_counter() - t0
    R_WC = _attitudes(fd, X)
    info = {"name": name, "step_s": h, "fixed_step": fixed, "accuracy": None if fixed else acc,
            "num_steps": int(integ.get_num_steps_taken()),
            "num_derivative_evaluations": int(integ.get_num_derivative_evaluations())}
    return FallRecord(t=t, gap=gap, measured=meas, capacitances=caps, bridge=br, accel=acc_out,
                      x=X if record_states else None, R_WC=R_WC, gravity=grav, eta=eta_v, integrator=info,
                      wall_time_s=wall, springs=springs, g_local=fd.g_local, omega0_sq=fd.omega0_sq)


def _attitudes(fd, X) -> np.ndarray:
    """R_WC (n, 3, 3) from C's quaternion in the sampled plant states."""
    b = [b for b in fd.detector.joint_blocks() if b.detector == 0 and b.body == "C"][0]
    q = X[:, b.q_start:b.q_start + 4]
    q = q / np.linalg.norm(q, axis=1, keepdims=True)
    w, x, y, z = q.T
    R = np.empty((X.shape[0], 3, 3))
    R[:, 0, 0] = 1 - 2 * (y * y + z * z)
    R[:, 0, 1] = 2 * (x * y - w * z)
    R[:, 0, 2] = 2 * (x * z + w * y)
    R[:, 1, 0] = 2 * (x * y + w * z)
    R[:, 1, 1] = 1 - 2 * (x * x + z * z)
    R[:, 1, 2] = 2 * (y * z - w * x)
    R[:, 2, 0] = 2 * (x * z - w * y)
    R[:, 2, 1] = 2 * (y * z + w * x)
    R[:, 2, 2] = 1 - 2 * (x * x + y * y)
    return R


def ep_template(rec: FallRecord, response_y: float, response_z: float = 0.0, down_W=(0.0, 0.0, -1.0)) -> np.ndarray:
    """The expected y_A − y_B per unit η (n,) [m]: the EP acceleration g·down_W seen in C,
    a_C(t) = g R_WC(t)ᵀ down_W, through the accelerometer's response at the spin frequency to an acceleration of
    A along Cy (``response_y`` [s²]) and along Cz (``response_z``)."""
    d = np.asarray(down_W, float)
    a_C = rec.g_local * np.einsum("nji,j->ni", rec.R_WC, d)
    return response_y * a_C[:, 1] + response_z * a_C[:, 2]


def torque_free_invariants(fd, X) -> Dict[str, np.ndarray]:
    """Energy (kinetic + spring potential) [J] and angular momentum about the package CM in W [kg m²/s],
    (n,) and (n, 3), of the plant states X (n, nx) — for the torque-free conservation checks."""
    plant = fd.plant
    ctx = plant.CreateDefaultContext()
    E = np.zeros(X.shape[0])
    L = np.zeros((X.shape[0], 3))
    mi = [b.index() for b in fd.detector.bodies.values()]
    for i, x in enumerate(X):
        plant.SetPositionsAndVelocities(ctx, x)
        E[i] = plant.CalcKineticEnergy(ctx) + plant.CalcPotentialEnergy(ctx)
        p_cm = plant.CalcCenterOfMassPositionInWorld(ctx)
        L[i] = plant.CalcSpatialMomentumInWorldAboutPoint(ctx, p_cm).rotational()
    return {"energy_J": E, "angular_momentum": L}


def step_convergence(cfg, step_s: float, *, duration_s: Optional[float] = None, progress=None, **kw) -> dict:
    """Run the fall at ``step_s`` and ``step_s/2`` (same everything else) and return both records and the
    time-domain change of y_A − y_B: ``{"coarse", "fine", "max_abs_change_m", "rms_change_m"}``."""
    a = run_fall(cfg, step_s=step_s, duration_s=duration_s, progress=progress, **kw)
    b = run_fall(cfg, step_s=step_s / 2, duration_s=duration_s, progress=progress, **kw)
    d = a.dy - b.dy
    return {"coarse": a, "fine": b, "max_abs_change_m": float(np.abs(d).max()),
            "rms_change_m": float(np.sqrt(np.mean(d * d)))}
