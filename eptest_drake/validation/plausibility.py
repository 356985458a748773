"""Physical plausibility of a configuration, checked at load time: CM offsets inside their bodies, a spin well
below the lowest elastic mode, an integrator step that resolves the highest one.

The detector's elastic modes at rest come from the exact small-motion model of the three free bodies (C, A, B)
joined by the suspensions: an 18×18 generalised eigenproblem K v = ω² M v (:func:`rest_elastic_frequencies`),
six zero (rigid-body) eigenvalues and twelve elastic ones.  Every message is one line naming the field
(:class:`~eptest_drake.schema.sections.ConfigError`).
"""

from __future__ import annotations

import math

import numpy as np

from eptest_drake.model.constants import STANDARD_GRAVITY
from eptest_drake.model.integrator import step_growth
from eptest_drake.model.rest_modes import case_ellipsoid_semi_axes, rest_elastic_modes, rest_modal_damping
from eptest_drake.validation.resources import runner_step
from eptest_drake.schema.sections import Config, ConfigError, DetectorConfig, RigidBodyConfig

__all__ = ["validate_sweep_against_detector", "check_body_density", "check_body_extent",
           "MIN_INERTIA_RATIO", "validate_plausibility", "MIN_SAMPLES", "MIN_GAP_M", "MAX_ACCEL_OMEGA0_RAD_S",
           "MAX_ALTITUDE_M", "MIN_LATTICE_M", "check_cm_inside_ellipsoid", "check_case_body",
           "MAX_DENSITY_KG_M3",
           "check_spin_below_modes", "check_step_resolves_modes", "MAX_SPIN_FRACTION",
           "MAX_STEP_CYCLES", "MAX_GROWTH", "MAX_DAMPING_RATIO",
           "check_damping"]

#: the densest material (osmium, 22 590 kg/m³), rounded up: no body of the detector can be denser
MAX_DENSITY_KG_M3 = 23000.0
#: the smallest principal moment of a body relative to its largest (a cylinder with r/L ≈ 1e-5)
MIN_INERTIA_RATIO = 1e-9
#: the spin must stay below this fraction of the lowest elastic mode at rest (the paper's case: 0.3 / 3.0 Hz)
MAX_SPIN_FRACTION = 0.5
#: a fixed step must take at least 8 steps per period of the highest elastic mode: h · f_max ≤ 1/8
MAX_STEP_CYCLES = 1.0 / 8.0
#: the largest damping ratio ζ = 1/(2Q) of any elastic mode at rest: critical damping (an EP accelerometer's
#: suspension is lightly damped; beyond critical the mode is no longer a mode, and its decay rate outruns the step)
MAX_DAMPING_RATIO = 1.0
#: the numerical growth of an undamped mode over the whole fall must stay below a factor 2
MAX_GROWTH = 2.0

def check_damping(d: DetectorConfig) -> None:
    """Every elastic mode at rest damped at most critically (:data:`MAX_DAMPING_RATIO`), naming the damping
    fields of the suspension that dominates the mode."""
    if not any(any(getattr(s, k)) for s in (d.suspension_A, d.suspension_B)
               for k in ("spring_damping_N_s_per_m", "torsion_damping_Nm_s_per_rad")):
        return
    f, zeta, labels = rest_modal_damping(d)
    k = int(np.argmax(zeta))
    if not zeta[k] <= MAX_DAMPING_RATIO:
        susp = labels[k].rsplit(" on ", 1)[1]
        raise ConfigError(f"{susp}.spring_damping_N_s_per_m, {susp}.torsion_damping_Nm_s_per_rad: the mode at "
                          f"{f[k]:.4g} Hz ({labels[k]}) is damped {zeta[k]:.3g} times critically (Q = "
                          f"{0.5 / zeta[k]:.3g}); at most critical damping (Q >= 0.5)")


def check_body_density(name: str, b: RigidBodyConfig) -> None:
    """No body is denser than :data:`MAX_DENSITY_KG_M3`: its polar moment about the CM, ½ (I_x + I_y + I_z) =
    ∫ r² dm, is then at least that of a ball of that density, (3/5) m r_b² with r_b = (3 m / (4π ρ_max))^(1/3).
    Source: closed form (a ball of the densest material minimises ∫ r² dm at a given mass).
    Tested in: tests/test_bad_input.py::test_density_and_extent_bounds_at_a_ball_and_a_shell"""
    r_b = (3.0 * b.mass_kg / (4.0 * math.pi * MAX_DENSITY_KG_M3)) ** (1.0 / 3.0)
    need = 0.6 * b.mass_kg * r_b ** 2
    if 0.5 * float(sum(b.inertia_kg_m2)) < need:
        raise ConfigError(f"{name}.mass_kg, {name}.inertia_kg_m2: {b.mass_kg:g} kg with these moments would be "
                          f"denser than any material (half the trace of the inertia must be >= {need:.3g} kg m^2, "
                          f"a ball of {MAX_DENSITY_KG_M3:g} kg/m^3)")


def check_body_extent(name: str, b: RigidBodyConfig, radius_m: float, where: str) -> None:
    """A body inside a ball of ``radius_m`` has ∫ r² dm ≤ m R² about its CM, i.e. ½ (I_x + I_y + I_z) ≤ m R²;
    and no principal moment below :data:`MIN_INERTIA_RATIO` of the largest (thinner than a wire).
    Source: closed form (every mass element within R of the CM).
    Tested in: tests/test_bad_input.py::test_density_and_extent_bounds_at_a_ball_and_a_shell"""
    I = np.asarray(b.inertia_kg_m2, float)
    if 0.5 * I.sum() > b.mass_kg * radius_m ** 2:
        raise ConfigError(f"{name}.mass_kg, {name}.inertia_kg_m2: {b.mass_kg:g} kg with these moments has a radius "
                          f"of gyration of {math.sqrt(0.5 * I.sum() / b.mass_kg):.3g} m, larger than {where} "
                          f"({radius_m:.3g} m)")
    if I.min() < MIN_INERTIA_RATIO * I.max():
        raise ConfigError(f"{name}.inertia_kg_m2: {I.tolist()} has a principal moment below {MIN_INERTIA_RATIO:g} of "
                          f"the largest (a body thinner than a wire)")


def check_case_body(C: RigidBodyConfig, capsule_radius_m: float, capsule_height_m: float) -> np.ndarray:
    """The case C as its equivalent uniform ellipsoid (:func:`case_ellipsoid_semi_axes`): it must be no denser
    than :data:`MAX_DENSITY_KG_M3` and fit inside the capsule; returns its semi-axes [m]."""
    ax = case_ellipsoid_semi_axes(C)
    vol = 4.0 / 3.0 * math.pi * float(np.prod(ax))
    rho = C.mass_kg / vol if vol > 0 else math.inf
    if rho > MAX_DENSITY_KG_M3:
        raise ConfigError(f"detector.C.mass_kg, detector.C.inertia_kg_m2: a uniform ellipsoid with {C.mass_kg:g} kg "
                          f"and these moments (semi-axes {np.round(ax, 9).tolist()} m) has {rho:.3g} kg/m^3, denser "
                          f"than any material ({MAX_DENSITY_KG_M3:g} kg/m^3)")
    if ax.max() >= min(capsule_radius_m, 0.5 * capsule_height_m):
        raise ConfigError(f"detector.C.inertia_kg_m2, detector.C.mass_kg, gravity.capsule.radius_m, "
                          f"gravity.capsule.height_m: the case's equivalent uniform ellipsoid (semi-axes "
                          f"{np.round(ax, 6).tolist()} m for {C.mass_kg:g} kg) does not fit in the capsule "
                          f"(R = {capsule_radius_m:g} m, H = {capsule_height_m:g} m)")
    return ax


def check_cm_inside_ellipsoid(field: str, p, semi_axes, what: str) -> None:
    """Raise naming ``field`` unless the point ``p`` (3,) [m] lies strictly inside the ellipsoid."""
    ax = np.asarray(semi_axes, float)
    p = np.asarray(p, float)
    if np.any(ax <= 0) or float(np.sum((p / ax) ** 2)) >= 1.0:
        raise ConfigError(f"{field}: {p.tolist()} m lies outside {what} (semi-axes {np.round(ax, 6).tolist()} m)")


def check_spin_below_modes(spin_hz: float, f_elastic, labels=None, field: str = "release.spin_rate_hz") -> None:
    """The spin must be at most :data:`MAX_SPIN_FRACTION` of the lowest elastic mode at rest (faster, the
    centrifugal softening m ω_s² is no longer small against the suspension and the detector is no longer the
    paper's linear accelerometer; at ω_s = ω_e it is unstable)."""
    i = int(np.argmin(f_elastic))
    f_lo = float(f_elastic[i])
    where = f", mostly {labels[i]}" if labels else ""
    if spin_hz > MAX_SPIN_FRACTION * f_lo:
        raise ConfigError(f"{field}: {spin_hz:g} Hz is not well below the lowest elastic mode of the detector "
                          f"({f_lo:.4g} Hz at rest{where}); at most {MAX_SPIN_FRACTION:g} x that, "
                          f"{MAX_SPIN_FRACTION * f_lo:.4g} Hz")


def check_step_resolves_modes(field: str, scheme: str, h: float, f_elastic, duration_s: float,
                              labels=None) -> None:
    """A fixed step ``h`` [s] must resolve the highest elastic mode (h · f_max ≤ :data:`MAX_STEP_CYCLES`) and
    the explicit scheme must not amplify any undamped mode by more than :data:`MAX_GROWTH` over the fall."""
    i = int(np.argmax(f_elastic))
    f_max = float(f_elastic[i])
    where = f", mostly {labels[i]}" if labels else ""
    if not math.isfinite(f_max):
        raise ConfigError(f"{field}: no step resolves the highest elastic mode (infinitely fast{where}: a mass or "
                          f"moment of inertia is numerically zero against the suspension)")
    if h * f_max > MAX_STEP_CYCLES:
        raise ConfigError(f"{field}: a fixed step of {h:g} s does not resolve the highest elastic mode "
                          f"({f_max:.4g} Hz{where}); at most {MAX_STEP_CYCLES / f_max:.3g} s (8 steps per period)")
    g = step_growth(scheme, h, f_elastic, duration_s)
    if g > MAX_GROWTH:
        # the largest step that keeps the growth below the bound: growth ~ h^p, so bisect on log h
        lo, hi = 0.0, h
        for _ in range(60):
            mid = 0.5 * (lo + hi)
            lo, hi = (mid, hi) if step_growth(scheme, mid, f_elastic, duration_s) <= MAX_GROWTH else (lo, mid)
        raise ConfigError(f"{field}: {scheme} at fixed steps of {h:g} s amplifies the undamped "
                          f"{f_max:.4g} Hz mode{where} {g:.3g} times over the {duration_s:g} s fall (numerical "
                          f"instability); at most {lo:.3g} s, or a scheme stable on the imaginary axis")


#: Bounds of the operating point (each with its reason in docs/robustness.md).
MIN_SAMPLES = 16                 # a fall's spectrum and line fits need a record
MIN_GAP_M = 1e-9                 # below a nanometre a capacitor gap is atomic contact
MAX_ACCEL_OMEGA0_RAD_S = 1e6     # a 160 kHz accelerometer; the detector's own is ~140 rad/s
MAX_ALTITUDE_M = 1e7             # beyond, Earth's field is not the experiment's (the paper: 40 km)
MIN_LATTICE_M = 1e-6             # finer, the O(N_lumps) centre sums dominate the fall (measured: 2x at 1e-7 m)


def validate_plausibility(cfg: Config, case_axes, sweep_case: bool) -> None:
    """The configuration-level plausibility checks (see the module docstring), after every field is valid:
    |η| < 1, the spin and every release rate well below the lowest
    elastic mode, the sampling and steps, the sensor's sizes and noise, altitude, drag, lattice, rigid band."""
    d, sim, sen = cfg.detector, cfg.simulation, cfg.sensor
    if not abs(sim.eta) < 1:
        raise ConfigError(f"simulation.eta: the EP violation is a fraction of g, |eta| < 1, got {sim.eta}")
    f, where = rest_elastic_modes(d)
    check_damping(d)
    f_s = cfg.release.spin_rate_hz
    check_spin_below_modes(f_s, f, where)
    w_max = 2 * math.pi * MAX_SPIN_FRACTION * float(np.min(f))
    w = np.asarray(cfg.release.rate_error_rad_s, float) + np.array([2 * math.pi * f_s, 0.0, 0.0])
    deg = math.pi / 180
    for field, rate in (("release.rate_error_rad_s", float(np.linalg.norm(w))),):
        if rate > w_max:
            raise ConfigError(f"{field}: the angular velocity at release ({rate:.4g} rad/s with the spin) is not well "
                              f"below the lowest elastic mode ({float(np.min(f)):.4g} Hz); at most {w_max:.4g} rad/s")
    if not sim.sample_rate_hz > 4 * f_s:
        raise ConfigError(f"simulation.sample_rate_hz: must exceed 4 x release.spin_rate_hz = {4 * f_s:g} Hz (the "
                          f"2 f_s line below the Nyquist frequency), got {sim.sample_rate_hz:g}")
    for name, T in (("simulation.duration_s", sim.duration_s),):
        if T * sim.sample_rate_hz < MIN_SAMPLES:
            raise ConfigError(f"{name}: {T:g} s at simulation.sample_rate_hz = {sim.sample_rate_hz:g} Hz records "
                              f"fewer than {MIN_SAMPLES} samples")
    sc = sim.simulator
    if not sc.use_error_control:
        check_step_resolves_modes("simulation.simulator.max_step_size", sc.integration_scheme,
                                  runner_step(sc.max_step_size, sim.sample_rate_hz), f, sim.duration_s, where)
    if sc.target_realtime_rate > 0 and sim.duration_s / sc.target_realtime_rate > 3600 * cfg.limits.max_cpu_hours:
        raise ConfigError(f"simulation.simulator.target_realtime_rate: a {sim.duration_s:g} s fall paced at "
                          f"{sc.target_realtime_rate:g} x real time lasts {sim.duration_s / sc.target_realtime_rate:.3g} s,"
                          f" beyond limits.max_cpu_hours = {cfg.limits.max_cpu_hours:g}")
    size = float(case_axes.max())
    if not sen.gap_m >= MIN_GAP_M:
        raise ConfigError(f"sensor.gap_m: at least {MIN_GAP_M:g} m (a capacitor gap, not atomic contact), got {sen.gap_m}")
    for field, v in (("sensor.gap_m", sen.gap_m), ("sensor.lever_arm_m", sen.lever_arm_m),
                     ("sensor.electrode_area_m2", math.sqrt(sen.electrode_area_m2))):
        if v >= size:
            raise ConfigError(f"{field}: {v:g} m does not fit in the case C (largest semi-axis {size:.4g} m)")
    sigma = sen.white_noise_m_per_rthz * math.sqrt(0.5 * sim.sample_rate_hz)
    if sigma >= sen.gap_m:
        raise ConfigError(f"sensor.white_noise_m_per_rthz: {sen.white_noise_m_per_rthz:g} m/sqrt(Hz) over the "
                          f"{0.5 * sim.sample_rate_hz:g} Hz band is {sigma:.3g} m rms, more than the gap sensor.gap_m")
    if sen.accel_omega0_rad_s > MAX_ACCEL_OMEGA0_RAD_S:
        raise ConfigError(f"sensor.accel_omega0_rad_s: at most {MAX_ACCEL_OMEGA0_RAD_S:g} rad/s, got "
                          f"{sen.accel_omega0_rad_s:g}")
    if sim.altitude_m > MAX_ALTITUDE_M:
        raise ConfigError(f"simulation.altitude_m: at most {MAX_ALTITUDE_M:g} m (the paper's release is at 40 km), "
                          f"got {sim.altitude_m:g}")
    a = float(np.linalg.norm(sim.capsule_accel_W_m_s2))
    if a > STANDARD_GRAVITY:
        raise ConfigError(f"simulation.capsule_accel_W_m_s2: the capsule's drag deceleration cannot exceed g "
                          f"({STANDARD_GRAVITY} m/s^2) in a fall, got {a:.4g} m/s^2")
    if sim.gravity_lattice_m < MIN_LATTICE_M:
        raise ConfigError(f"simulation.gravity_lattice_m: at least {MIN_LATTICE_M:g} m (finer, the capsule field is "
                          f"recomputed at every step), got {sim.gravity_lattice_m:g}")


def validate_sweep_against_detector(cfg: Config, case_axes) -> None:
    """The sweep section's grids against the detector, the release and the sampling they run on (checked by
    the commands that run the sweeps, ``sweep`` and ``report``; ``config`` reports a failure as a warning): the
    grid's and 6 σ of the Monte Carlo's CM offsets inside the case C, the largest swept and 6 σ of the drawn
    rate errors well below the lowest elastic mode, enough samples per case, the case's fixed step resolving
    the modes, the rigid-body band between 2 f_s and the lowest elastic mode."""
    d, sw, sim = cfg.detector, cfg.sweep, cfg.simulation
    case = "the case C's equivalent uniform ellipsoid"
    top = max(sw.cm_offset_m, default=0.0)
    for u in sw.cm_offset_directions:
        check_cm_inside_ellipsoid("sweep.cm_offset_m", top * np.asarray(u, float) / math.hypot(*u), case_axes,
                                  f"{case} (largest offset {top:g} m along {list(u)})")
    if 6 * sw.mc_cm_offset_sigma_m >= case_axes.min():
        raise ConfigError(f"sweep.mc_cm_offset_sigma_m: {sw.mc_cm_offset_sigma_m:g} m puts Monte Carlo CM offsets "
                          f"outside the case C (6 sigma must be below its smallest semi-axis, "
                          f"{case_axes.min():.4g} m)")
    f, where = rest_elastic_modes(d)
    f_s = cfg.release.spin_rate_hz
    w_max = 2 * math.pi * MAX_SPIN_FRACTION * float(np.min(f))
    deg = math.pi / 180
    for field, rate in (("sweep.rate_error_deg_s", math.hypot(2 * math.pi * f_s, max(sw.rate_error_deg_s, default=0)
                                                              * deg)),
                        ("sweep.mc_rate_error_sigma_deg_s", math.hypot(2 * math.pi * f_s,
                                                                       6 * sw.mc_rate_error_sigma_deg_s * deg))):
        if rate > w_max:
            raise ConfigError(f"{field}: the angular velocity at release ({rate:.4g} rad/s with the spin) is not well "
                              f"below the lowest elastic mode ({float(np.min(f)):.4g} Hz); at most {w_max:.4g} rad/s")
    T_sw = sw.duration_s if sw.duration_s > 0 else sim.duration_s
    if T_sw * sim.sample_rate_hz < MIN_SAMPLES:
        raise ConfigError(f"sweep.duration_s: {T_sw:g} s at simulation.sample_rate_hz = {sim.sample_rate_hz:g} Hz "
                          f"records fewer than {MIN_SAMPLES} samples")
    if sw.integrator:
        check_step_resolves_modes("sweep.step_s", sw.integrator, runner_step(sw.step_s, sim.sample_rate_hz), f, T_sw,
                                  where)
    if not 2 * f_s < sw.rigid_band_hz < float(np.min(f)):
        raise ConfigError(f"sweep.rigid_band_hz: the rigid-body band's corner must lie above 2 f_s "
                          f"({2 * f_s:g} Hz, the lines it holds) and below the lowest elastic mode "
                          f"({float(np.min(f)):.4g} Hz), got {sw.rigid_band_hz:g}")
