"""Run one free fall of the full Diagram and sample its outputs into a :class:`FallRecord` (paper "Detector
Dynamics", Figures 10-12: the differential displacement y_A − y_B of a fall from the release state).

:func:`run_fall` builds (or takes) a :class:`~eptest_drake.systems.diagram.FallDiagram`, sets the release
state, integrates for ``simulation.duration_s`` with the configured integrator and samples the Diagram outputs
at ``simulation.sample_rate_hz`` (progress on stderr through ``progress``).

Integrator (docs/simulation.md): the settings are Drake's ``SimulatorConfig`` (``simulation.simulator``),
applied with ``ApplySimulatorConfig``.  Drake's error control weighs all states together, and the large spin
and attitude states (O(1) rad, rad/s) hide the error on the tiny relative states of A and B (1e-10 m); so the
default is a *fixed-step* explicit Runge-Kutta 3 (``runge_kutta3`` with ``use_error_control: false``, 2 ms)
whose step is set by the fastest elastic mode (≈ 50 Hz), and the error on y_A − y_B is verified by halving the
step (:func:`~eptest_drake.analysis.fall_checks.step_convergence`).  With fixed steps the step is shortened if
needed so it divides the sample period (the samples then fall on step boundaries and the steps stay equal).
"""

from __future__ import annotations

import math
import sys
import time
from dataclasses import dataclass
from typing import Callable, Dict, Optional

import numpy as np
from scipy.spatial.transform import Rotation
from pydrake.systems.analysis import ApplySimulatorConfig, Simulator, SimulatorConfig

from eptest_drake.config import FIXED_STEP_ONLY_SCHEMES, ConfigError
from eptest_drake.progress import advance
from eptest_drake.systems.diagram import build_fall_diagram

__all__ = ["FallRecord", "run_fall", "print_to_stderr", "configure_integrator", "fall_simulator_config",
           "attitudes_from_states"]


def print_to_stderr(msg: str) -> None:
    """Default progress sink: one line on stderr."""
    print(f"[eptest-drake] {msg}", file=sys.stderr, flush=True)


@dataclass
class FallRecord:
    """Sampled outputs of one free fall (all SI; sensor quantities in C).

    ``t`` (n,) [s]; ``gap`` (n, 3): y_A, y_B, y_A − y_B [m] (noise-free); ``measured`` (n, 3): the same read
    through the bridge with readout noise [m]; ``capacitances`` (n, 4) [F]; ``bridge`` (n, 2) [1];
    ``accel`` (n,): the equivalent differential acceleration ω0² (y_A − y_B)_measured [m/s²];
    ``x`` (n, nx): plant states (or None); ``R_WC`` (n, 3, 3): C's attitude in W; ``gravity`` (n, ·): the
    gravity system's per-order diagnostics (or None); ``eta``: the injected η [1]; ``integrator``: name, step
    [s], accuracy, counts; ``wall_time_s``: integration wall time [s]; ``springs``: release spring state;
    ``g_local`` [m/s²]: the EP violation's reference gravity; ``omega0_sq`` [1/s²]: the sensor's ω0².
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


def fall_simulator_config(cfg, *, integrator: Optional[str] = None, step_s: Optional[float] = None,
                          fixed_step: Optional[bool] = None, accuracy: Optional[float] = None,
                          sample_rate_hz: Optional[float] = None) -> SimulatorConfig:
    """The :class:`~pydrake.systems.analysis.SimulatorConfig` a fall runs with: ``cfg.simulation.simulator`` with
    any of the overrides (``integrator`` → ``integration_scheme``, ``step_s`` → ``max_step_size`` [s],
    ``fixed_step`` → ``not use_error_control``, ``accuracy``).  With fixed steps the step is shortened, if
    needed, to the largest ``dt / ceil(dt / h)`` that divides the sample period ``dt = 1/sample_rate_hz``
    (default ``cfg.simulation.sample_rate_hz``), so samples fall on step boundaries and every step is equal.

    Tested in: tests/test_simulate.py::test_fixed_step_divides_the_sample_period
    """
    base = cfg.simulation.simulator
    sc = SimulatorConfig(
        integration_scheme=base.integration_scheme if integrator is None else integrator,
        max_step_size=float(base.max_step_size if step_s is None else step_s),
        accuracy=float(base.accuracy if accuracy is None else accuracy),
        use_error_control=bool(base.use_error_control if fixed_step is None else not fixed_step),
        start_time=base.start_time, target_realtime_rate=base.target_realtime_rate,
        publish_every_time_step=base.publish_every_time_step)
    if sc.integration_scheme in FIXED_STEP_ONLY_SCHEMES and sc.use_error_control:
        raise ConfigError(f"simulation.simulator.use_error_control: {sc.integration_scheme} has no error estimate; "
                          f"set it to false (fixed steps)")
    if not sc.use_error_control:
        dt = 1.0 / float(cfg.simulation.sample_rate_hz if sample_rate_hz is None else sample_rate_hz)
        sc.max_step_size = dt / math.ceil(dt / sc.max_step_size - 1e-9)   # equal steps that land on every sample
    return sc


def configure_integrator(simulator, config: SimulatorConfig):
    """Apply ``config`` to ``simulator`` with Drake's ``ApplySimulatorConfig``; returns the integrator."""
    ApplySimulatorConfig(config, simulator)
    return simulator.get_mutable_integrator()


def run_fall(cfg, *, fd=None, duration_s: Optional[float] = None, eta: Optional[float] = None,
             springs: Optional[str] = None, integrator: Optional[str] = None, step_s: Optional[float] = None,
             fixed_step: Optional[bool] = None, accuracy: Optional[float] = None,
             sample_rate_hz: Optional[float] = None, record_states: bool = True, record_gravity: bool = False,
             progress: Optional[Callable[[str], None]] = print_to_stderr, context=None) -> FallRecord:
    """Simulate the free fall and sample the outputs.

    Every option defaults to ``cfg.simulation`` (``duration_s`` [s], ``eta`` [1], ``release_springs``,
    ``sample_rate_hz`` [Hz]; the integrator options override ``simulation.simulator``, see
    :func:`fall_simulator_config`).  ``fd``: a built FallDiagram to reuse
    (else :func:`~eptest_drake.systems.diagram.build_fall_diagram`); ``context``: a Diagram context holding
    the initial state to start from (else ``fd.release_context``).  ``progress``: a sink of
    :mod:`eptest_drake.progress`: a plain callable gets a line about every 10 %, a bar gets the simulated time
    at every sample (None: silent).  Returns a :class:`FallRecord` of n = ⌊T f_samp⌋ + 1 samples.
    """
    sim = cfg.simulation
    T = float(sim.duration_s if duration_s is None else duration_s)
    fs = float(sim.sample_rate_hz if sample_rate_hz is None else sample_rate_hz)
    sc = fall_simulator_config(cfg, integrator=integrator, step_s=step_s, fixed_step=fixed_step, accuracy=accuracy,
                               sample_rate_hz=fs)
    name, h, fixed, acc = sc.integration_scheme, sc.max_step_size, not sc.use_error_control, sc.accuracy
    springs = sim.release_springs if springs is None else springs
    if fd is None:
        if progress:
            progress("building the free-fall Diagram")
        fd = build_fall_diagram(cfg)
    ctx = fd.release_context(springs=springs, eta=sim.eta if eta is None else eta) if context is None else context
    eta_v = float(fd.ep.eta(fd.ep.GetMyContextFromRoot(ctx)))
    dt = 1.0 / fs
    simulator = Simulator(fd.diagram, ctx)
    integ = configure_integrator(simulator, sc)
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
        # the per-order diagnostics are computed after the fall, batched over the samples, from the bodies'
        # poses in K recorded at each sample (the same inputs as the port's, one evaluation for the record)
        gctx = fd.gravity.GetMyContextFromRoot(ctx)
        B = len(fd.gravity.bodies)
        R_KB, p_KB = np.zeros((n, B, 3, 3)), np.zeros((n, B, 3))
    t0 = time.perf_counter()
    next_report = 0.1
    hold = getattr(fd.forces, "hold_eta", None)         # η read once for the fall, not at every derivative
    if hold is not None:
        hold(eta_v)
    try:
        for i in range(n):
            if i:
                if fixed:
                    # a hair short of the sample period: exactly dt/h equal steps, never an extra sliver step
                    # (the sample then falls 1e-10 dt early; the actual times are recorded)
                    simulator.AdvanceTo(ctx.get_time() + dt * (1.0 - 1e-10))
                    t[i] = ctx.get_time()
                else:
                    simulator.AdvanceTo(t[i])
            gap[i] = ports["gap_changes"].Eval(ctx)
            meas[i] = ports["measured_displacement"].Eval(ctx)
            caps[i] = ports["capacitances"].Eval(ctx)
            br[i] = ports["bridge"].Eval(ctx)
            acc_out[i] = ports["differential_acceleration"].Eval(ctx)[0]
            X[i] = ports["plant_state"].Eval(ctx)
            if record_gravity and "gravity_per_order" in ports:
                _, R_KB[i], p_KB[i] = fd.gravity.body_states(gctx)
            if progress and i:
                line = None
                if t[i] >= next_report * T - 1e-12:
                    line = (f"simulate: t = {t[i]:.1f}/{T:g} s ({100 * t[i] / T:.0f} %), "
                            f"wall {time.perf_counter() - t0:.1f} s")
                    next_report += 0.1
                advance(progress, "fall", T if i == n - 1 else float(t[i]), T, "s simulated", line)
    finally:
        if hold is not None:
            hold(None)
    if record_gravity and "gravity_per_order" in ports:
        grav = fd.gravity.per_order(R_KB, p_KB)
    wall = time.perf_counter() - t0
    R_WC = attitudes_from_states(fd, X)
    info = {"name": name, "step_s": h, "fixed_step": fixed, "accuracy": None if fixed else acc,
            "num_steps": int(integ.get_num_steps_taken()),
            "num_derivative_evaluations": int(integ.get_num_derivative_evaluations())}
    return FallRecord(t=t, gap=gap, measured=meas, capacitances=caps, bridge=br, accel=acc_out,
                      x=X if record_states else None, R_WC=R_WC, gravity=grav, eta=eta_v, integrator=info,
                      wall_time_s=wall, springs=springs, g_local=fd.g_local, omega0_sq=fd.omega0_sq)


def attitudes_from_states(fd, X) -> np.ndarray:
    """R_WC (n, 3, 3) from C's quaternion q_WC = (w, x, y, z) in the sampled plant states X (n, nx), normalised
    first (scipy's :class:`~scipy.spatial.transform.Rotation`, scalar first).

    Tested in: tests/test_simulate.py::test_attitudes_match_drakes_rotation_matrix
    """
    b = [b for b in fd.detector.joint_blocks() if b.detector == 0 and b.body == "C"][0]
    return Rotation.from_quat(X[:, b.q_start:b.q_start + 4], scalar_first=True).as_matrix().reshape(-1, 3, 3)
