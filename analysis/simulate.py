"""Run the free fall of the full Diagram and log the sensor outputs (paper "Detector Dynamics", Figures 10-12).

:func:`run_fall` builds (or takes) a :class:`~eptest_drake.systems.diagram.FallDiagram`, sets the release
state, integrates for ``simulation.duration_s`` with the configured integrator and samples the Diagram outputs
at ``simulation.sample_rate_hz`` into a :class:`FallRecord` (progress on stderr through ``progress``).

Integrator (docs/simulation.md): Drake's error control weighs all states together, and the large spin and
attitude states (O(1) rad, rad/s) hide the error on the tiny relative states of A and B (1e-10 m); so the
default is a *fixed-step* explicit Runge-Kutta 3 (Drake's ``runge_kutta3`` with ``use_error_control: false``,
2 ms) whose step is set by the fastest elastic mode (≈ 50 Hz), and the error on y_A − y_B is verified by
halving the step (:func:`step_convergence`).  The settings are Drake's ``SimulatorConfig``
(``simulation.simulator``), applied with ``ApplySimulatorConfig``; the step is shortened if needed so it divides
the sample period (the samples then fall on step boundaries and the steps stay equal).
"""

from __future__ import annotations

import math
import sys
import time
from dataclasses import dataclass, field
from typing import Callable, Dict, Optional, Sequence

import numpy as np
from pydrake.math import RollPitchYaw
from pydrake.multibody.math import SpatialForce
from pydrake.multibody.plant import ExternallyAppliedSpatialForce
from pydrake.systems.analysis import ApplySimulatorConfig, Simulator, SimulatorConfig
from scipy.optimize import least_squares

from eptest_drake.analysis.linearize import linearize_detector
from eptest_drake.config import FIXED_STEP_ONLY_SCHEMES, ConfigError
from eptest_drake.progress import advance
from eptest_drake.systems.capacitive_sensor import electrode_point, readout_noise
from eptest_drake.systems.diagram import build_fall_diagram
from eptest_drake.systems.plant import build_detector_plant, steady_spin_state

from .lines import F_S, LAMBDA, elastic_lines, harmonics, precession_combinations
from .spectra import amplitude_spectrum, find_peaks, fit_lines, local_floor, window

__all__ = ["FallRecord", "run_fall", "print_to_stderr", "configure_integrator", "ep_template",
           "step_convergence", "torque_free_invariants", "fall_simulator_config"]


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


def fall_simulator_config(cfg, *, integrator: Optional[str] = None, step_s: Optional[float] = None,
                          fixed_step: Optional[bool] = None, accuracy: Optional[float] = None,
                          sample_rate_hz: Optional[float] = None) -> SimulatorConfig:
    """The :class:`~pydrake.systems.analysis.SimulatorConfig` a fall runs with: ``cfg.simulation.simulator`` with
    any of the overrides (``integrator`` → ``integration_scheme``, ``step_s`` → ``max_step_size`` [s],
    ``fixed_step`` → ``not use_error_control``, ``accuracy``).  With fixed steps the step is shortened, if
    needed, to the largest that divides the sample period (``sample_rate_hz``, default
    ``cfg.simulation.sample_rate_hz``), so samples fall on step boundaries and every step is equal."""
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

    Every option defaults to ``cfg.simulation`` (``duration_s``, ``eta``, ``release_springs``,
    ``sample_rate_hz``; the integrator options override ``simulation.simulator``, see
    :func:`fall_simulator_config`).  ``fd``: a built FallDiagram to reuse
    (else :func:`~eptest_drake.systems.diagram.build_fall_diagram`); ``context``: a Diagram context holding
    the initial state to start from (else ``fd.release_context``).  ``progress``: a sink of
    :mod:`eptest_drake.progress`: a plain callable gets a line about every 10 %, a bar gets the simulated time
    at every sample (None: silent).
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
        grav = np.zeros((n, ports["gravity_per_order"].size()))
    t0 = time.perf_counter()
    next_report = 0.1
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
        if grav is not None:
            grav[i] = ports["gravity_per_order"].Eval(ctx)
        if progress and i:
            line = None
            if t[i] >= next_report * T - 1e-12:
                line = (f"simulate: t = {t[i]:.1f}/{T:g} s ({100 * t[i] / T:.0f} %), "
                        f"wall {time.perf_counter() - t0:.1f} s")
                next_report += 0.1
            advance(progress, "fall", T if i == n - 1 else float(t[i]), T, "s simulated", line)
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
    """Energy [J] and angular momentum about the package CM in W [kg m²/s], (n,) and (n, 3), of plant states
    X (n, nx) — for the torque-free conservation checks.  Energy = kinetic + the bushings' spring energy
    ½ Σ k p² + ½ Σ kθ rpy² (p, rpy: each bushing's frame on P relative to its frame on C; Drake does not
    implement LinearBushingRollPitchYaw::CalcPotentialEnergy)."""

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
    """Run the fall at ``step_s`` and ``step_s/2`` (same everything else) and return both records and the
    time-domain change of y_A − y_B: ``{"coarse", "fine", "max_abs_change_m", "rms_change_m"}``."""
    a = run_fall(cfg, step_s=step_s, duration_s=duration_s, progress=progress, **kw)
    b = run_fall(cfg, step_s=step_s / 2, duration_s=duration_s, progress=progress, **kw)
    d = a.dy - b.dy
    return {"coarse": a, "fine": b, "max_abs_change_m": float(np.abs(d).max()),
            "rms_change_m": float(np.sqrt(np.mean(d * d)))}


# ============================================================================================ EP estimate
def accelerometer_response(cfg, f_hz, *, electrodes=None, spinning: bool = True) -> Dict[str, complex]:
    """Linear response of the sensor reading y_A − y_B [m] to an acceleration of A along Cy and along Cz
    [per m/s², i.e. s²] at frequency ``f_hz``, from Drake's linearisation of the detector plant.

    The force ``m_A a`` acts at A's CM.  ``spinning``: linearise about the steady spin and use the spinning-frame
    Jacobian ``A_body`` (what the body-fixed sensor sees: centrifugal and gyroscopic terms included); else at
    rest.  ``H(iω) = c (iω I − A)⁻¹ b`` with ``b`` the plant's velocity response to the force (finite
    difference of its time derivatives through the applied-force input) and ``c`` the electrode reading in
    minimal coordinates.  Returns ``{"y": H_y, "z": H_z}`` (complex; the imaginary parts are the phase lag the
    gyroscopic coupling adds, ~1e-4 of the real part at f_s).
    """


    dp = build_detector_plant(cfg.detector)
    plant = dp.plant
    ws = 2 * np.pi * cfg.release.spin_rate_hz if spinning else 0.0
    x0 = steady_spin_state(dp, ws)
    lin = linearize_detector(dp, x0)
    A = lin.A_body if spinning else lin.A
    nv = plant.num_velocities()
    if electrodes is None:
        electrodes = {k: electrode_point(getattr(cfg.detector, f"suspension_{k}").attachment_points_m,
                                         cfg.sensor.lever_arm_m) for k in ("A", "B")}
    c = np.zeros(2 * nv)
    for i, (d, body, qty) in enumerate(lin.keys[:nv]):
        if d != 0 or body not in ("A", "B"):
            continue
        sgn = 1.0 if body == "A" else -1.0
        E = np.asarray(electrodes[body], float)
        ax = "xyz".index(qty[-1])
        if qty.startswith("p_"):
            c[i] = sgn * (1.0 if ax == 1 else 0.0)
        else:                                    # ĉ_y · (dθ × E) = dθ · (E × ĉ_y)
            c[i] = sgn * np.cross(E, [0.0, 1.0, 0.0])[ax]
    ctx = plant.CreateDefaultContext()
    plant.SetPositionsAndVelocities(ctx, x0)
    port = plant.get_applied_spatial_force_input_port()
    bodyA = dp.bodies["A"]
    p_cm = np.asarray(cfg.detector.A.p_BoBcm_B_m, float)
    m = float(cfg.detector.A.mass_kg)

    def vdot(f_W):
        F = ExternallyAppliedSpatialForce()
        F.body_index = bodyA.index()
        F.p_BoBq_B = p_cm
        F.F_Bq_W = SpatialForce(np.zeros(3), np.asarray(f_W, float))
        port.FixValue(ctx, [F])
        return plant.EvalTimeDerivatives(ctx).CopyToVector()[plant.num_positions():]

    out = {}
    eps = 1e-3
    # In the spinning frame a uniform translation of the whole package in W is a mode at exactly ±i ω_s, so
    # (iω − A) is singular at the spin frequency; the relative reading does not couple to that mode, and the
    # response is evaluated as the mean at ω (1 ± 1e-3) (smooth there: error O(1e-6) relative).
    w0 = 2 * np.pi * float(f_hz)
    ws_ = (w0 * (1 - 1e-3), w0 * (1 + 1e-3)) if spinning and w0 > 0 else (w0,)
    for name, axis in (("y", [0.0, 1.0, 0.0]), ("z", [0.0, 0.0, 1.0])):
        bv = (vdot(eps * m * np.asarray(axis)) - vdot(-eps * m * np.asarray(axis))) / (2 * eps)
        b = np.concatenate([np.zeros(nv), bv])
        out[name] = complex(np.mean([c @ np.linalg.solve(1j * w * np.eye(2 * nv) - A, b) for w in ws_]))
    return out


@dataclass
class EtaEstimate:
    """The EP estimate from one fall.  ``eta``: estimated η; ``sigma``: its uncertainty (see
    :func:`estimate_eta`), from ``sigma_floor`` (the residual's floor around f_s) and ``eta_quadrature`` (the
    same fit for a horizontal Wy force, in quadrature with the EP signal: junk at f_s);
    ``sigma_formal``: the least-squares sandwich value; ``response``:
    the accelerometer response used [s²]; ``lines``: the nuisance lines fitted (``[(f_hz, amplitude_m,
    tied)]``); ``named_lines``: ``[(name, f_hz, amplitude_m, amplitude_sigma_m, kind)]`` with kind
    ``lambda``/``comb``/``fixed``/``elastic``/``extra``; ``precession_hz``: λ refined from the record;
    ``residual_floor_m``: the residual's amplitude floor near f_s; ``fit``: the final LineFit."""
    eta: float
    sigma: float
    sigma_formal: float
    response: complex
    lines: list
    precession_hz: float
    residual_floor_m: float
    fit: object = None
    named_lines: list = field(default_factory=list)
    eta_quadrature: float = 0.0
    sigma_floor: float = 0.0

    def to_dict(self) -> dict:
        return {"eta": self.eta, "sigma": self.sigma, "sigma_formal": self.sigma_formal,
                "sigma_floor": self.sigma_floor, "eta_quadrature": self.eta_quadrature,
                "response_s2": [self.response.real, self.response.imag], "precession_hz": self.precession_hz,
                "residual_floor_m": self.residual_floor_m,
                "nuisance_lines": [{"frequency_hz": f, "amplitude_m": a, "combination_of_fs_and_lambda": fx}
                                   for f, a, fx in self.lines]}


def estimate_eta(rec: FallRecord, response: Dict[str, complex], f_s: float, lam_hz: float, *,
                 elastic: Sequence = (), signal: Optional[np.ndarray] = None, win: str = "hann2",
                 comb_order: int = 4, poly: int = 2, extra_rel: float = 1e-6,
                 band_hz: Optional[float] = None, resolve: float = 1.0) -> EtaEstimate:
    """Least-squares estimate of η from y_A − y_B in one fall, fitting the known lines with it.

    Model (weights: the window ``win``):  ``y(t) = η s(t) + Σ_k (a_k cos + b_k sin)(2π f_k t) + P(t)`` with

    - ``s(t)``: the EP template (:func:`ep_template`: g·down_W seen in C through the accelerometer response
      ``response`` at f_s — the signal at f_s with the exact spin phase and the nutation of the spin axis);
    - the precession λ (frequency fitted from ``lam_hz``, the linear prediction) and every combination
      |n f_s + m λ| (|n| + |m| ≤ ``comb_order``, m ≠ 0) up to ``band_hz`` (default 2 f_s + 12/T), at
      frequencies tied to f_s and the fitted λ — the rigid-body lines, among them those next to f_s;
    - 2 f_s (Earth's gradient on the CM offsets) and the ``elastic`` mode lines ``[(label, f_hz)]`` at spin
      (frequencies fitted when the line is clearly present);
    - every other spectral peak above ``extra_rel`` × the strongest and clear of the lines above ("unexplained",
      frequency fitted);
    - a Legendre polynomial of degree ``poly`` (slow drifts).

    Lines closer than ``resolve``/T to f_s or to a line already in the model (listed in that order: λ, then the
    combinations by order, 2 f_s, the elastic modes) are left out: they cannot be told apart in one record and
    would make the fit degenerate (for the 28 s fall the nearest kept to f_s are 3λ and 4λ, 1.3 and 1.4 bins
    away).  ``signal``: the record to
    fit (default ``rec.measured[:, 2]``, the bridge reading with its readout noise).  A second template, the
    response to a *horizontal* force (along Wy, in quadrature with the EP signal at f_s), is fitted too: no EP
    violation puts anything there, so its coefficient ``eta_quadrature`` measures the coherent junk at f_s that
    a line fit cannot separate from the signal (the spin-phase-locked rounding of the plant's relative poses,
    ~1e-16; the capsule's horizontal differential pull).  Uncertainty: ``sigma = hypot(sigma_floor,
    eta_quadrature)`` with ``sigma_floor`` the residual's amplitude floor around f_s
    (:func:`~eptest_drake.analysis.spectra.local_floor`, ±8 bins) divided by √2 |s|, the per-quadrature error
    of a line fit in noise at that floor; the formal sandwich value is kept as ``sigma_formal`` (it counts
    residual power anywhere, including far lines the window rejects).
    """

    t = rec.t
    y = rec.measured[:, 2] if signal is None else np.asarray(signal, float)
    T = t[-1] - t[0]
    fs = (t.size - 1) / T
    b = 1.0 / T
    band = 2 * f_s + 12 * b if band_hz is None else float(band_hz)
    s = ep_template(rec, response["y"].real, response["z"].real)
    # the same signal for a force along the horizontal Wy: in quadrature with the EP signal at f_s.  An EP
    # violation cannot put anything there; what the fit finds there measures the coherent junk at f_s
    # (numerical rounding that follows the spin phase, the capsule's horizontal differential pull)
    sq = ep_template(rec, response["y"].real, response["z"].real, down_W=(0.0, 1.0, 0.0))
    tmpl = [s, sq]

    # lines as (name, kind, n, m, f): frequency |n f_s + m λ| for λ and its combinations, f otherwise
    lines = [(LAMBDA, "lambda", 0, 1, lam_hz)]
    for ln in precession_combinations(f_s, lam_hz, comb_order):
        n_, m_ = ln.coefficient(F_S), ln.coefficient(LAMBDA)
        if ln.frequency_hz <= band and (n_, m_) != (0, 1):
            lines.append((ln.name, "comb", n_, m_, ln.frequency_hz))
    two_fs = harmonics(f_s, 2)[1]
    lines.append((two_fs.name, "fixed", 2, 0, two_fs.frequency_hz))
    for ln in elastic_lines(elastic):
        lines.append((ln.name, "elastic", 0, 0, ln.frequency_hz))
    kept = []
    for ln in lines:                       # drop unresolved lines: within `resolve` bins of f_s or of a kept line
        if ln[4] < 0.5 * b or abs(ln[4] - f_s) < resolve * b or any(abs(ln[4] - o[4]) < resolve * b for o in kept):
            continue
        kept.append(ln)
    lines = kept
    f, A = amplitude_spectrum(y, fs, win="nuttall_c1")
    pk = find_peaks(f, A, min_rel=extra_rel, max_peaks=60, win="nuttall_c1", n_samples=t.size,
                    min_separation_hz=1.5 * b, fmin=0.5 * b)
    # a peak is a line only well above the spectrum's broadband floor (the median over the band: readout noise
    # when there is some, the numerical floor otherwise); noise peaks fitted as lines would absorb the noise
    inband = (f > 0.5 * b) & (f < band)
    broadband = float(np.median(A[inband])) if np.any(inband) else 0.0
    for p in pk:
        if p.amplitude < 5.0 * broadband:
            continue
        if abs(p.frequency_hz - f_s) > 1.5 * b and all(abs(p.frequency_hz - ln[4]) > 1.5 * b for ln in lines):
            lines.append((f"unexplained {p.frequency_hz:.4f} Hz", "extra", 0, 0, p.frequency_hz))
    fit0 = fit_lines(t, y, [ln[4] for ln in lines], templates=tmpl, poly=poly, win=win)
    big = max(fit0.amplitudes.max(), 1e-300)
    # parameters: λ, and the frequency of every clearly present elastic/unexplained line
    free = [i for i, ln in enumerate(lines) if ln[1] in ("elastic", "extra")
            and fit0.amplitudes[i] > max(1e-7 * big, 30 * fit0.amplitude_sigma[i])]

    def freqs_of(p):
        out = []
        for i, (_, kind, n_, m_, f0) in enumerate(lines):
            if kind in ("lambda", "comb"):
                out.append(abs(n_ * f_s + m_ * p[0]))
            elif i in free:
                out.append(p[1 + free.index(i)])
            else:
                out.append(f0)
        return out

    sw = np.sqrt(window(win, t.size))
    scale = max(np.abs(y).max(), 1e-300)

    def resid(p):
        return fit_lines(t, y, freqs_of(p), templates=tmpl, poly=poly, win=win).residual * sw / scale


    p0 = np.array([lam_hz] + [lines[i][4] for i in free])
    sol = least_squares(resid, p0, bounds=(p0 - b, p0 + b), x_scale=np.full(p0.size, 0.01 * b),
                        xtol=1e-15, ftol=1e-15, gtol=1e-15, diff_step=1e-9, max_nfev=30 * (p0.size + 1))
    lam = float(sol.x[0])
    final = [(ln[0], fr, ln[1]) for ln, fr in zip(lines, freqs_of(sol.x))]
    fit = fit_lines(t, y, [ln[1] for ln in final], templates=tmpl, poly=poly, win=win)
    eta = float(fit.templates[0])
    eta_q = float(fit.templates[1])
    wts = window(win, t.size)
    smag = float(np.sqrt(2.0 * np.sum(wts * s * s) / np.sum(wts)))
    floor = local_floor(t, fit.residual, f_s, halfwidth_bins=8.0, win=win)
    sigma_floor = floor / np.sqrt(2.0) / max(smag, 1e-300)
    # the local floor is read from the residual after the lines near f_s were fitted, which also removed part
    # of any noise there: never report less than the fit's formal (sandwich) error
    sigma = float(np.hypot(max(sigma_floor, float(fit.template_sigma[0])), eta_q))
    out_lines = [(name, float(fr), float(a), float(sa), kind)
                 for (name, fr, kind), a, sa in zip(final, fit.amplitudes, fit.amplitude_sigma)]
    est = EtaEstimate(eta=eta, sigma=sigma, sigma_formal=float(fit.template_sigma[0]),
                      response=response["y"], lines=[(l[1], l[2], l[4] == "comb") for l in out_lines],
                      precession_hz=lam, residual_floor_m=floor, fit=fit, eta_quadrature=eta_q,
                      sigma_floor=float(sigma_floor))
    est.named_lines = out_lines
    return est


def noise_sigma_mc(rec: "FallRecord", response, f_s: float, lam_hz: float, asd_m_per_rthz: float, *,
                   elastic: Sequence = (), corner_hz: float = 0.0, n: int = 16, seed: int = 7919) -> float:
    """Standard deviation of :func:`estimate_eta` over ``n`` readout-noise realisations of one-sided ASD
    ``asd_m_per_rthz`` per electrode channel (1/f corner ``corner_hz``), added to the noise-free reading
    ``rec.gap[:, 2]`` as the sensor adds it (channel A minus channel B).  This is the noise error of *this*
    estimator, nuisance lines next to f_s included; the single-line formula of
    :func:`eptest_drake.analysis.budget.noise_sigma_amplitude` is its lower bound."""

    fs = (rec.t.size - 1) / (rec.t[-1] - rec.t[0])
    etas = []
    for k in range(int(n)):
        N = readout_noise(rec.t.size, fs, asd_m_per_rthz, corner_hz, seed + k)
        y = rec.gap[:, 2] + N[:, 0] - N[:, 1]
        etas.append(estimate_eta(rec, response, f_s, lam_hz, elastic=elastic, signal=y).eta)
    return float(np.std(etas, ddof=1))
