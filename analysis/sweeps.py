"""Release-tolerance sweeps on Dask: every case a full free fall of the detector (issue 5).

What is swept (each a *sweep parameter*, see :data:`SWEEP_PARAMETERS`): the release angular-rate error
perpendicular to the spin axis (magnitude ``rate_error_deg_s`` and direction ``rate_error_direction_deg`` in
the Cy–Cz plane, from Cy towards Cz), the CM offsets of the proof masses A and B (magnitude along a direction,
or per component), and the package inertia ratio (``inertia_scale_Cx``, a factor on the case's I_x).  Any
scalar configuration field can also be overridden by its dotted path (``"budget.end_of_scale_m"``).

Per case (:func:`evaluate_case`), from the differential displacement ``y_A − y_B`` [m] logged by the project's
free-fall runner (:func:`eptest_drake.analysis.simulate.run_fall`: the sensor's noise-free gap changes, i.e. the
displacement along Cy, relative to the case C, of each proof mass's sensed point): ``peak_m`` = max |y_A − y_B|
over the fall (the static centrifugal deflection included: it uses up the range as well);
``peak_rigid_band_m`` = the same after a zero-phase low-pass at ``sweep.rigid_band_hz`` (the
precession-related part, below the elastic modes); ``amplitude_fs_m`` = the amplitude at the spin frequency
f_s from the project's windowed least-squares line fit (f_s + quadratic drift + the predicted precession
lines λ, 2λ and the strongest detected lines below the rigid-band corner as nuisance lines, except those
within ``modes.flag_within_bins`` bins of f_s) and ``eta_equivalent_fs`` = ω0² A / g; ``passed`` =
``peak_m <= budget.end_of_scale_m``.  The release follows ``simulation.release_springs`` (``equilibrium``:
proof masses released in their spinning equilibrium; ``relaxed``: springs unstretched, the paper's
conservative case with undamped transients).

Engine (:func:`run_cases`): tasks carry the base YAML text, the case's overrides dict and its seed, never
pydrake objects; each finished case is written as ``<store>/<hash>.json`` where the hash is that of the case's
effective configuration (plus this module's metric version), so an interrupted sweep resumes by running only
the missing cases; results come back ordered by case index and do not depend on the number of workers (each
case is a deterministic single-threaded computation; per-case seeds come from the sweep seed, the sweep name
and the case index, :func:`case_seed`).  A local ``LocalCluster`` (processes, one thread each) is started for
``workers=N``; ``scheduler="tcp://host:port"`` uses an existing cluster (its workers must have this package
installed; the store is written by the client, so workers need no shared file system).
"""

from __future__ import annotations

import copy
import dataclasses
import hashlib
import importlib.util
import itertools
import json
import logging
import math
import os
import sys
import time
import zlib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable, Dict, List, Optional, Sequence

import numpy as np
import pydrake.systems.analysis  # noqa: F401
from distributed import Client, LocalCluster, as_completed
from pydrake.math import RollPitchYaw
from pydrake.systems.analysis import ApplySimulatorConfig, Simulator, SimulatorConfig
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import VectorLogSink
from scipy.signal import butter, sosfiltfilt

import eptest_drake.systems.plant  # noqa: F401
from eptest_drake.analysis.simulate import run_fall
from eptest_drake.analysis.spectra import amplitude_spectrum, find_peaks, fit_lines
from eptest_drake.config import Config, ConfigError, SweepConfig, dump_config, load_config, validate
from eptest_drake.systems.plant import build_detector_plant, release_state

__all__ = [
    "SweepError", "SWEEP_PARAMETERS", "METRIC_VERSION", "Case", "Sweep", "grid_sweep", "monte_carlo_sweep",
    "cm_offset_sweep", "case_seed", "apply_overrides", "effective_config", "config_hash", "code_fingerprint",
    "package_mass_properties",
    "differential_displacement", "plant_differential_displacement", "lockin_fit", "detected_lines",
    "rigid_band_peak", "evaluate_case", "run_case", "run_case_task",
    "run_cases", "run_sweeps", "tolerance_from_grid", "power_law_fit", "bisect_tolerance", "bench_sweep",
    "check_workers",
]

METRIC_VERSION = "sweeps-metric-4"
DEG = math.pi / 180.0


class SweepError(ConfigError):
    """Bad sweep input (unknown parameter, bad worker count, bad value); the message names the field."""


#: sweep parameter → meaning (units in the name).  Values are floats.
SWEEP_PARAMETERS: Dict[str, str] = {
    "rate_error_deg_s": "magnitude of the release angular-rate error perpendicular to Cx [deg/s] "
                        "(keeps the base direction, or Cy if the base error is zero)",
    "rate_error_direction_deg": "direction of that error in the Cy-Cz plane, from Cy towards Cz [deg]",
    "cm_offset_A_x_m": "A's CM offset, x component in A [m]",
    "cm_offset_A_y_m": "A's CM offset, y component in A [m]",
    "cm_offset_A_z_m": "A's CM offset, z component in A [m]",
    "cm_offset_B_x_m": "B's CM offset, x component in B [m]",
    "cm_offset_B_y_m": "B's CM offset, y component in B [m]",
    "cm_offset_B_z_m": "B's CM offset, z component in B [m]",
    "inertia_scale_Cx": "factor on the case C's I_x (changes the package inertia ratio I_x/I_t)",
}


# ---------------------------------------------------------------------------------------------- cases
@dataclass(frozen=True)
class Case:
    """One free fall: ``sweep`` (its sweep's name), ``index`` (within the sweep), ``overrides`` (sweep
    parameter or dotted config path → value), ``seed`` (from :func:`case_seed`)."""
    sweep: str
    index: int
    overrides: dict
    seed: int


@dataclass
class Sweep:
    """A named list of cases (``kind``: ``"grid"`` or ``"monte_carlo"``; ``axes``: the grid's parameter →
    values, in product order)."""
    name: str
    kind: str
    cases: List[Case]
    axes: Dict[str, list] = field(default_factory=dict)


def case_seed(sweep_seed: int, sweep_name: str, index: int) -> int:
    """Deterministic per-case seed (a 32-bit integer) from the sweep seed, the sweep's name and the case index."""
    ss = np.random.SeedSequence([int(sweep_seed) & 0xFFFFFFFF, zlib.crc32(sweep_name.encode()), int(index)])
    return int(ss.generate_state(1, dtype=np.uint32)[0])


def _check_parameter(name: str) -> None:
    if name in SWEEP_PARAMETERS:
        return
    if "." in name:
        _config_field_path(Config(), name)    # raises naming the path
        return
    raise SweepError(f"sweep parameter {name!r}: unknown (known: {', '.join(SWEEP_PARAMETERS)}, "
                     f"or a dotted config field such as budget.end_of_scale_m)")


def _check_value(name, v) -> float:
    try:
        f = float(v)
    except (TypeError, ValueError):
        raise SweepError(f"sweep parameter {name!r}: value must be a number, got {v!r}") from None
    if not math.isfinite(f):
        raise SweepError(f"sweep parameter {name!r}: value must be finite, got {v!r}")
    return f


def grid_sweep(name: str, axes: Dict[str, Sequence[float]], *, seed: int, base: Optional[dict] = None,
               dedupe_zero_rate: bool = True) -> Sweep:
    """The Cartesian product of ``axes`` (parameter → values; the last axis varies fastest), each case with
    ``base`` overrides added.  With ``dedupe_zero_rate``, a zero ``rate_error_deg_s`` is kept once whatever
    the direction (the direction of a zero vector is meaningless).  Raises :class:`SweepError` for unknown
    parameters or non-numeric values."""
    base = dict(base or {})
    for k in list(axes) + list(base):
        _check_parameter(k)
    axes = {k: [_check_value(k, v) for v in vals] for k, vals in axes.items()}
    for k, vals in axes.items():
        if not vals:
            raise SweepError(f"sweep parameter {k!r}: empty list of values")
    combos, seen = [], set()
    for values in itertools.product(*axes.values()):
        ov = dict(base)
        ov.update(zip(axes.keys(), values))
        if dedupe_zero_rate and ov.get("rate_error_deg_s", None) == 0.0 and "rate_error_direction_deg" in ov:
            key = tuple(sorted((k, v) for k, v in ov.items() if k != "rate_error_direction_deg"))
            if key in seen:
                continue
            seen.add(key)
            ov["rate_error_direction_deg"] = 0.0
        combos.append(ov)
    cases = [Case(name, i, ov, case_seed(seed, name, i)) for i, ov in enumerate(combos)]
    return Sweep(name=name, kind="grid", cases=cases, axes=axes)


def cm_offset_sweep(name: str, body: str, magnitudes: Sequence[float], directions: Sequence[Sequence[float]], *,
                    seed: int, base: Optional[dict] = None) -> Sweep:
    """CM offset of proof mass ``body`` (``"A"`` or ``"B"``) = magnitude × unit direction (in the body's
    frame), for every direction (outer loop) and magnitude (inner loop); the three components are set, so the
    body's configured offset is replaced; the other body keeps its own."""
    if body not in ("A", "B"):
        raise SweepError(f"sweep.cm_offset_body: must be A or B, got {body!r}")
    mags = [_check_value("cm_offset_m", m) for m in magnitudes]
    if any(m < 0 for m in mags):
        raise SweepError(f"sweep.cm_offset_m: every value must be >= 0, got {list(magnitudes)}")
    combos = []
    for i, d in enumerate(directions):
        u = np.asarray([_check_value(f"cm_offset_directions[{i}]", c) for c in d], float)
        if u.shape != (3,) or not np.linalg.norm(u) > 0:
            raise SweepError(f"sweep.cm_offset_directions[{i}]: must be a non-zero 3-vector, got {list(d)}")
        u = u / np.linalg.norm(u)
        for m in mags:
            ov = dict(base or {})
            ov.update({f"cm_offset_{body}_{c}_m": float(m * u[j]) for j, c in enumerate("xyz")})
            combos.append(ov)
    cases = [Case(name, i, ov, case_seed(seed, name, i)) for i, ov in enumerate(combos)]
    return Sweep(name=name, kind="grid", cases=cases,
                 axes={"cm_offset_direction": [list(map(float, d)) for d in directions], "cm_offset_m": mags})


def monte_carlo_sweep(name: str, n: int, *, seed: int, rate_sigma_deg_s: float, cm_sigma_m: float,
                      inertia_halfwidth: float, base: Optional[dict] = None) -> Sweep:
    """``n`` seeded draws; case i uses only its own generator (seeded by :func:`case_seed`), so a draw does not
    depend on ``n`` or on the order of evaluation.  Per case: rate-error components about Cy and Cz each
    N(0, σ_rate²) [deg/s] (so the magnitude is Rayleigh-distributed); each CM-offset component of A and B
    N(0, σ_cm²) [m]; C's I_x factor uniform in 1 ± ``inertia_halfwidth``."""
    if int(n) != n or n < 0:
        raise SweepError(f"sweep.mc_cases: must be an integer >= 0, got {n}")
    base = dict(base or {})
    for k in base:
        _check_parameter(k)
    cases = []
    for i in range(int(n)):
        s = case_seed(seed, name, i)
        rng = np.random.default_rng(s)
        wy, wz = rng.normal(0.0, rate_sigma_deg_s, 2)
        cm = rng.normal(0.0, cm_sigma_m, 6)
        scale = 1.0 + rng.uniform(-inertia_halfwidth, inertia_halfwidth)
        ov = dict(base)
        ov.update({"rate_error_deg_s": float(math.hypot(wy, wz)),
                   "rate_error_direction_deg": float(math.degrees(math.atan2(wz, wy))),
                   "inertia_scale_Cx": float(scale)})
        for j, (b, c) in enumerate(itertools.product("AB", "xyz")):
            ov[f"cm_offset_{b}_{c}_m"] = float(cm[j])
        cases.append(Case(name, i, ov, s))
    return Sweep(name=name, kind="monte_carlo", cases=cases)


# ---------------------------------------------------------------------------------------------- configs
def _config_field_path(cfg, path: str):
    """(parent object, attribute) of a dotted config path; raises naming the path if it does not exist."""
    obj = cfg
    parts = path.split(".")
    for i, p in enumerate(parts):
        if not (dataclasses.is_dataclass(obj) and p in {f.name for f in dataclasses.fields(obj)}):
            raise SweepError(f"sweep parameter {path!r}: unknown config field "
                             f"({'.'.join(parts[:i + 1])} does not exist)")
        if i == len(parts) - 1:
            return obj, p
        obj = getattr(obj, p)


def apply_overrides(cfg: Config, overrides: dict) -> Config:
    """A new :class:`Config` with the sweep parameters and dotted-path overrides applied (``cfg`` untouched);
    validated.  Raises :class:`SweepError` (one line, naming the parameter) for unknown names or bad values."""

    cfg = copy.deepcopy(cfg)
    for k in overrides:
        _check_parameter(k)
    ov = {k: v for k, v in overrides.items()}
    for k, v in list(ov.items()):
        if not isinstance(v, (list, tuple, str, bool)):
            ov[k] = _check_value(k, v)
    # dotted paths first, so named parameters act on the overridden base
    for k, v in ov.items():
        if "." in k:
            obj, attr = _config_field_path(cfg, k)
            cur = getattr(obj, attr)
            if isinstance(cur, bool) or isinstance(v, bool):
                v = bool(v)
            elif isinstance(cur, int) and not isinstance(cur, bool):
                if float(v) != int(v):
                    raise SweepError(f"sweep parameter {k!r}: must be an integer, got {v!r}")
                v = int(v)
            elif isinstance(cur, float):
                v = float(v)
            setattr(obj, attr, v)
    rel = cfg.release
    if "rate_error_deg_s" in ov or "rate_error_direction_deg" in ov:
        wx, wy, wz = (float(c) for c in rel.rate_error_rad_s)
        mag = math.hypot(wy, wz)
        ang = math.atan2(wz, wy) if mag > 0 else 0.0
        if "rate_error_deg_s" in ov:
            mag = ov["rate_error_deg_s"] * DEG
            if mag < 0:
                raise SweepError(f"sweep parameter 'rate_error_deg_s': must be >= 0, got {ov['rate_error_deg_s']}")
        if "rate_error_direction_deg" in ov:
            ang = ov["rate_error_direction_deg"] * DEG
        rel.rate_error_rad_s = [wx, mag * math.cos(ang), mag * math.sin(ang)]
    for b in ("A", "B"):
        body = getattr(cfg.detector, b)
        comp_keys = [f"cm_offset_{b}_{c}_m" for c in "xyz"]
        for j, ck in enumerate(comp_keys):
            if ck in ov:
                p = list(body.p_BoBcm_B_m)
                p[j] = float(ov[ck])
                body.p_BoBcm_B_m = p
    if "inertia_scale_Cx" in ov:
        s = ov["inertia_scale_Cx"]
        if s <= 0:
            raise SweepError(f"sweep parameter 'inertia_scale_Cx': must be > 0, got {s}")
        I = list(cfg.detector.C.inertia_kg_m2)
        I[0] = I[0] * s
        cfg.detector.C.inertia_kg_m2 = I
    try:
        _validate_case(cfg)
    except SweepError:
        raise
    except ConfigError as e:
        raise SweepError(f"overrides {json.dumps(overrides, sort_keys=True)} give a bad config: {e}") from None
    return cfg


def effective_config(config_yaml: str, overrides: dict, seed: int) -> Config:
    """The configuration a case runs: the base YAML, its overrides, then the sweep's simulation settings
    (``sweep.duration_s`` when > 0, ``sweep.integrator``/``step_s`` when set, the two gravity flags) and the
    case seed as the sensor-noise seed."""
    cfg = apply_overrides(load_config(text=config_yaml), overrides)
    sw, sim = cfg.sweep, cfg.simulation
    if sw.duration_s > 0:
        sim.duration_s = float(sw.duration_s)
    if sw.integrator:      # a known scheme: checked with the configuration
        sim.simulator = SimulatorConfig(integration_scheme=sw.integrator, max_step_size=float(sw.step_s),
                                        accuracy=sim.simulator.accuracy, use_error_control=False)
    sim.include_capsule_gravity = bool(sw.include_capsule_gravity)
    sim.include_earth_gradient = bool(sw.include_earth_gradient)
    cfg.sensor.noise_seed = int(seed)
    _validate_case(cfg)
    return cfg


def _validate_case(cfg: Config) -> None:
    """:func:`validate` for a case's config: the sweep's grid of inertia factors is checked against the base
    case's inertia (in the driver), not against a case whose I_x has already been scaled."""
    validate(dataclasses.replace(cfg, sweep=dataclasses.replace(cfg.sweep, inertia_scale_Cx=[1.0])))


def config_hash(cfg: Config) -> str:
    """Hex SHA-256 (first 24 digits) of what determines a case's result: the effective configuration without
    the sweep section (grid sizes do not change a case) and, without readout noise, without the case's noise
    seed; the metric settings it uses, :data:`METRIC_VERSION` and :func:`code_fingerprint`."""

    core = dataclasses.replace(cfg, sweep=SweepConfig())
    if cfg.sensor.white_noise_m_per_rthz == 0:
        # without readout noise the case seed cannot change the result: leave it out, so the same physical
        # case is reused whatever its position in a grid
        core = dataclasses.replace(core, sensor=dataclasses.replace(cfg.sensor, noise_seed=0))
    text = dump_config(core) + "\n# " + METRIC_VERSION + f" rigid_band_hz={cfg.sweep.rigid_band_hz!r}" \
        + f" runner={_runner_name()} code={code_fingerprint()}\n"
    return hashlib.sha256(text.encode()).hexdigest()[:24]


_CODE_FINGERPRINT: List[str] = []


def code_fingerprint() -> str:
    """SHA-256 (16 hex digits) of the source of the code a case runs (every module of ``eptest_drake``, its
    ``systems`` and ``analysis``), so a stored case computed by other code is not reused."""
    if not _CODE_FINGERPRINT:
        here = Path(__file__).resolve().parent
        files = sorted(here.glob("*.py"))  # every analysis module (the runner, spectra, this one)
        for pkg in ("eptest_drake", "eptest_drake.systems"):  # the core (config, gravity engine) and systems
            spec = importlib.util.find_spec(pkg)
            if spec is not None and spec.submodule_search_locations:
                for loc in spec.submodule_search_locations:
                    files += sorted(Path(loc).glob("*.py"))
        h = hashlib.sha256()
        for f in files:
            h.update(f.name.encode())
            h.update(f.read_bytes() if f.exists() else b"")
        _CODE_FINGERPRINT.append(h.hexdigest()[:16])
    return _CODE_FINGERPRINT[0]


# ---------------------------------------------------------------------------------------------- physics
def package_mass_properties(cfg: Config) -> dict:
    """Mass, CM (from Co, in C) and inertia about the CM (in C) of the rest package (A, B, C with their
    origins at Co, axes aligned) from the config alone (numpy, no Drake); with the precession of a spin
    about Cx: ``I_x``, ``I_t`` (mean transverse moment), ``ratio`` = I_x/I_t, ``lambda_rad_s`` (body-frame
    precession ω_s (I_t − I_x)/I_t, negative = retrograde) and ``lambda_over_spin``."""
    d = cfg.detector
    bodies = [d.A, d.B, d.C]
    m = np.array([b.mass_kg for b in bodies], float)
    p = np.array([b.p_BoBcm_B_m for b in bodies], float)
    M = m.sum()
    cm = (m[:, None] * p).sum(0) / M
    I = np.zeros((3, 3))
    for b, mi, pi in zip(bodies, m, p):
        r = pi - cm
        I += np.diag(b.inertia_kg_m2) + mi * (r @ r * np.eye(3) - np.outer(r, r))
    ws = 2 * math.pi * cfg.release.spin_rate_hz
    Ix, It = float(I[0, 0]), float(0.5 * (I[1, 1] + I[2, 2]))
    lam = ws * (It - Ix) / It
    return {"mass_kg": float(M), "p_CoScm_C_m": cm.tolist(), "I_C": I.tolist(), "I_x": Ix, "I_t": It,
            "ratio": Ix / It, "lambda_rad_s": float(lam), "lambda_over_spin": float(lam / ws)}


def _runner_name() -> str:
    return "analysis.simulate.run_fall/gap_changes"


def differential_displacement(cfg: Config):
    """Simulate the free fall of ``cfg`` with the project's runner
    (:func:`eptest_drake.analysis.simulate.run_fall`: the full free-fall Diagram, the sensor's noise-free
    ``gap_changes``) and return ``(t [s], y_A − y_B [m])`` sampled at ``simulation.sample_rate_hz``:
    y_P is the displacement along Cy, relative to C, of proof mass P's sensed point (the electrode point at
    ``sensor.lever_arm_m`` from its pivot line, see :mod:`eptest_drake.systems.capacitive_sensor`)."""

    rec = run_fall(cfg, progress=None, record_states=False)
    _LAST_RECORD_INFO.update(omega0_sq=float(rec.omega0_sq), g_local=float(rec.g_local), springs=str(rec.springs))
    return np.asarray(rec.t, float).copy(), np.asarray(rec.dy, float).copy()


#: ω0², local g and the release mode of the last :func:`differential_displacement` in this process
_LAST_RECORD_INFO: Dict[str, object] = {}


def plant_differential_displacement(cfg: Config, point: str = "electrode"):
    """Independent reference for :func:`differential_displacement`: the bare detector plant of
    :mod:`eptest_drake.systems.plant` (no gravity, no sensor system) in a Drake :class:`Simulator` with
    ``simulation.integrator`` and ``max_step_s`` (fixed steps if ``simulation.fixed_step``, else error control
    at ``accuracy``), returning ``(t, y_A − y_B)`` of each proof mass's ``point``: ``"origin"`` (Po) or
    ``"electrode"`` (the point at ``sensor.lever_arm_m`` from the pivot line towards Po, computed here from
    the attachment points), from the logged joint states with R_CP from roll-pitch-yaw.  Relaxed release only
    (the proof masses at rest in C, springs unstretched).
    """


    sim_cfg = cfg.simulation
    if sim_cfg.release_springs != "relaxed":
        raise ValueError("plant_differential_displacement: only the relaxed release (springs unstretched, "
                         f"systems.plant.release_state) is modelled, got simulation.release_springs="
                         f"{sim_cfg.release_springs!r}")
    b = DiagramBuilder()
    dp = build_detector_plant(cfg.detector, b)
    plant = dp.plant
    period = 1.0 / sim_cfg.sample_rate_hz
    log = b.AddSystem(VectorLogSink(plant.num_multibody_states(), publish_period=period))
    b.Connect(plant.get_state_output_port(), log.get_input_port())
    diagram = b.Build()
    sim = Simulator(diagram)
    ctx = sim.get_mutable_context()
    plant.SetPositionsAndVelocities(plant.GetMyMutableContextFromRoot(ctx), release_state(dp, cfg.release))
    ApplySimulatorConfig(sim_cfg.simulator, sim)
    sim.Initialize()
    sim.AdvanceTo(sim_cfg.duration_s)
    L = log.FindLog(diagram.GetMyContextFromRoot(ctx))
    X, t = L.data(), L.sample_times()

    y = {}
    for blk in dp.joint_blocks():
        if blk.detector != 0 or blk.body not in ("A", "B"):
            continue
        if blk.kind != "rpy":
            raise ValueError("plant_differential_displacement: needs roll-pitch-yaw proof-mass joints")
        pts = np.asarray(getattr(cfg.detector, f"suspension_{blk.body}").attachment_points_m, float)
        piv = pts.mean(axis=0)
        u = -piv / np.linalg.norm(piv) if np.linalg.norm(piv) > 1e-12 else np.array([0.0, 0.0, -1.0])
        p_E = piv + cfg.sensor.lever_arm_m * u if point == "electrode" else np.zeros(3)
        q = X[blk.q_start:blk.q_start + 6]
        rot = np.array([RollPitchYaw(q[:3, i]).ToRotationMatrix().matrix()[1] @ p_E - p_E[1]
                        for i in range(q.shape[1])])
        y[blk.body] = q[4] + rot
    dy = y["A"] - y["B"]
    return np.asarray(t, float).copy(), np.asarray(dy, float).copy()


def lockin_fit(t, y, f_hz: float, nuisance_hz: Sequence[float] = (), *, poly_order: int = 2,
               exclude_bins: float = 2.0, win: str = "hann2") -> dict:
    """Amplitude of the line at ``f_hz`` by the project's weighted least-squares line fit
    (:func:`eptest_drake.analysis.spectra.fit_lines`, window ``win``): a sinusoid at f, a Legendre drift of
    degree ``poly_order`` and sinusoids at the ``nuisance_hz`` lines, except those within ``exclude_bins``
    resolution bins (1/T) of f (commensurate: they cannot be told apart from f in the record), at ≤ 0 Hz or
    within one bin of a line already kept.  Returns ``amplitude`` (units of y), ``amplitude_sigma`` (formal),
    ``phase_rad`` (y ≈ A cos(2πft + φ)), ``nuisance_used_hz`` and ``residual_rms``."""

    t = np.asarray(t, float)
    y = np.asarray(y, float)
    T = float(t[-1] - t[0]) if t.size > 1 else 1.0
    used = []
    for g in nuisance_hz:
        g = abs(float(g))
        if g <= 0 or abs(g - f_hz) * T < exclude_bins or any(abs(g - u) * T < 1.0 for u in used):
            continue
        used.append(g)
    fit = fit_lines(t, y, [float(f_hz)] + used, poly=poly_order, win=win)
    return {"amplitude": float(fit.amplitudes[0]), "amplitude_sigma": float(fit.amplitude_sigma[0]),
            "phase_rad": float(fit.phases_rad[0]), "nuisance_used_hz": [float(u) for u in used],
            "residual_rms": float(np.sqrt(np.mean(fit.residual ** 2)))}


def detected_lines(t, y, max_hz: float, *, max_lines: int = 6, min_rel: float = 1e-4) -> List[float]:
    """Frequencies [Hz] of the strongest spectral lines of ``y`` below ``max_hz`` (the project's
    :func:`~eptest_drake.analysis.spectra.find_peaks` on a hann2 spectrum, interpolated between bins),
    strongest first: the nuisance lines of the f_s fit beside the predicted precession lines."""

    t = np.asarray(t, float)
    fs = (t.size - 1) / float(t[-1] - t[0])
    f, A = amplitude_spectrum(np.asarray(y, float), fs, win="hann2", pad=8)
    sel = f <= max_hz
    peaks = find_peaks(f[sel], A[sel], min_rel=min_rel, max_peaks=max_lines)
    return [float(p.frequency_hz) for p in peaks]


def rigid_band_peak(t, y, corner_hz: float) -> float:
    """max |y| after a zero-phase 8th-order Butterworth low-pass at ``corner_hz`` (forward and backward, so
    the gain is 1/(1 + (f/f_c)^16)): the rigid-body band below the elastic modes, with their release transient
    removed (default corner 1 Hz: the 3 Hz torsion modes are attenuated ~4e7 times, f_s = 0.3 Hz and
    2 f_s pass unchanged to 1e-3).

    The record is padded by 3/f_c seconds on each side before filtering: with its value at release before it
    (the proof masses are held there until release, so this is the physical past) and with the mirror image
    of the end after it (no jump).  What remains at the start is the genuine low-frequency content of oscillations
    switched on at release (≈ 3e-14 m for the paper's case; the precession response is 100× larger from
    about 0.5 deg/s on)."""

    t = np.asarray(t, float)
    y = np.asarray(y, float)
    fs = 1.0 / float(np.median(np.diff(t)))
    if corner_hz >= 0.5 * fs:
        return float(np.max(np.abs(y)))
    sos = butter(8, corner_hz, fs=fs, output="sos")
    n = int(min(math.ceil(3.0 * fs / corner_hz), y.size - 1))
    x = np.concatenate([np.full(n, y[0]), y, y[-2:-n - 2:-1]])
    lp = sosfiltfilt(sos, x, padlen=0)[n:n + y.size]
    return float(np.max(np.abs(lp)))


def evaluate_case(cfg: Config) -> dict:
    """Run one free fall of the effective configuration ``cfg`` and reduce it (see the module docstring).

    Returns plain floats/bools: ``peak_m``, ``peak_time_s``, ``peak_rigid_band_m``, ``amplitude_fs_m`` (and
    its formal σ, phase), ``eta_equivalent_fs`` (that amplitude as an EP-like differential acceleration in
    units of the local g: ω0² A / g, beside ``eta_goal``), ``passed``, ``release_springs``, ``end_of_scale_m``,
    the case's physical parameters (``rate_error_deg_s``, ``rate_error_direction_deg``, ``rate_error_rad_s`` (in C), ``cm_offset_A_m``/``cm_offset_B_m`` (vectors),
    ``cm_offset_diff_m`` = |p_A − p_B|, ``inertia_C_x``, ``package`` (ratio, λ)), ``duration_s``,
    ``n_samples`` and ``runner`` (which simulation produced it).  Nothing in it depends on timing or on the
    process, so equal configurations give bit-identical dicts.
    """
    t, dy = differential_displacement(cfg)
    info = dict(_LAST_RECORD_INFO)
    pk = package_mass_properties(cfg)
    f_s = cfg.release.spin_rate_hz
    lam_hz = abs(pk["lambda_rad_s"]) / (2 * math.pi)
    lines = [lam_hz, 2 * lam_hz] + detected_lines(t, dy, cfg.sweep.rigid_band_hz)
    fit = lockin_fit(t, dy, f_s, nuisance_hz=lines, exclude_bins=cfg.modes.flag_within_bins)
    eta_fs = fit["amplitude"] * info["omega0_sq"] / info["g_local"]
    i = int(np.argmax(np.abs(dy)))
    peak = float(abs(dy[i]))
    w = [float(v) for v in cfg.release.rate_error_rad_s]
    pa = [float(v) for v in cfg.detector.A.p_BoBcm_B_m]
    pb = [float(v) for v in cfg.detector.B.p_BoBcm_B_m]
    eos = float(cfg.budget.end_of_scale_m)
    return {
        "peak_m": peak, "peak_time_s": float(t[i]),
        "peak_rigid_band_m": rigid_band_peak(t, dy, cfg.sweep.rigid_band_hz),
        "amplitude_fs_m": fit["amplitude"], "amplitude_fs_sigma_m": fit["amplitude_sigma"],
        "phase_fs_rad": fit["phase_rad"], "eta_equivalent_fs": eta_fs, "eta_goal": float(cfg.budget.eta_goal),
        "fit_nuisance_hz": fit["nuisance_used_hz"], "fit_residual_rms_m": fit["residual_rms"],
        "release_springs": info["springs"], "omega0_sq": info["omega0_sq"], "g_local_m_s2": info["g_local"],
        "end_of_scale_m": eos, "passed": bool(peak <= eos),
        "rate_error_rad_s": w,
        "rate_error_deg_s": math.hypot(w[1], w[2]) / DEG,
        "rate_error_direction_deg": math.degrees(math.atan2(w[2], w[1])) if math.hypot(w[1], w[2]) > 0 else 0.0,
        "cm_offset_A_m": pa, "cm_offset_B_m": pb,
        "cm_offset_diff_m": float(np.linalg.norm(np.subtract(pa, pb))),
        "inertia_C_x": float(cfg.detector.C.inertia_kg_m2[0]),
        "package": {k: pk[k] for k in ("I_x", "I_t", "ratio", "lambda_rad_s", "lambda_over_spin")},
        "duration_s": float(cfg.simulation.duration_s), "n_samples": int(t.size), "runner": _runner_name(),
    }


def run_case(config_yaml: str, overrides: Optional[dict] = None, seed: int = 0) -> dict:
    """One case in this process (no Dask): :func:`effective_config` then :func:`evaluate_case`."""
    return evaluate_case(effective_config(config_yaml, dict(overrides or {}), seed))


def run_case_task(payload: dict) -> dict:
    """The Dask task: ``payload`` = {"config_yaml", "overrides", "seed"} (plain data only); returns
    {"result": :func:`run_case`'s dict, "wall_s": its wall time on the worker}."""
    t0 = time.perf_counter()
    res = run_case(payload["config_yaml"], payload["overrides"], payload["seed"])
    return {"result": res, "wall_s": time.perf_counter() - t0}


# ---------------------------------------------------------------------------------------------- engine
def check_workers(workers) -> Optional[int]:
    """``None`` (→ this machine's cores) or an integer ≥ 1; anything else a one-line :class:`SweepError`."""
    if workers is None:
        return None
    if isinstance(workers, bool) or not isinstance(workers, (int, np.integer)):
        raise SweepError(f"workers: must be an integer >= 1, got {workers!r}")
    if workers < 1:
        raise SweepError(f"workers: must be >= 1, got {workers}")
    return int(workers)


def _stderr_progress(msg: str) -> None:
    print(f"[sweep] {msg}", file=sys.stderr, flush=True)


def _read_store(path: Path, h: str) -> Optional[dict]:
    try:
        rec = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return None                       # missing or half-written: run again
    if not isinstance(rec, dict) or rec.get("hash") != h or not isinstance(rec.get("result"), dict):
        return None
    return rec


def _write_store(path: Path, rec: dict) -> None:
    tmp = path.with_name(path.name + f".tmp{os.getpid()}")
    tmp.write_text(json.dumps(rec, sort_keys=True, indent=1), encoding="utf-8")
    os.replace(tmp, path)


class _Cluster:
    """A Dask client on a local cluster (``workers`` processes, one thread each) or on ``scheduler``."""

    def __init__(self, workers: Optional[int], scheduler: Optional[str]):


        self.cluster = None
        if scheduler:
            try:
                self.client = Client(scheduler, timeout="20s")
            except (OSError, TimeoutError) as e:
                raise SweepError(f"scheduler: cannot connect to {scheduler!r} ({' '.join(str(e).split())})") from None
        else:
            n = workers or os.cpu_count() or 1
            self.cluster = LocalCluster(n_workers=n, processes=True, threads_per_worker=1,
                                        silence_logs=logging.ERROR, dashboard_address=":0")
            self.client = Client(self.cluster)

    def close(self):
        try:
            self.client.close()
        finally:
            if self.cluster is not None:
                self.cluster.close()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()


def run_cases(config_yaml: str, cases: Sequence[Case], *, workers: Optional[int] = None,
              scheduler: Optional[str] = None, store: Optional[os.PathLike] = None,
              progress: Optional[Callable[[str], None]] = _stderr_progress, client=None,
              label: str = "sweep", task: Callable[[dict], dict] = None) -> List[dict]:
    """Evaluate ``cases`` (with the base configuration ``config_yaml``) on Dask; return one record per case in
    the order given: {"sweep", "index", "seed", "hash", "overrides", "result", "wall_s"} (``wall_s``: the
    case's wall time on its worker when it ran, kept in the store; ``result`` is :func:`evaluate_case`'s dict).

    ``store``: directory of finished cases (``<hash>.json``); cases found there are not run again, and each
    case is written there as soon as it finishes, so an interrupted call resumes.  ``workers``: local cluster
    size (default: cores); ``scheduler``: address of an existing scheduler; ``client``: an existing
    ``distributed.Client`` (neither is started nor closed here).  If a case raises, the other cases still
    finish and are stored, then the first error is raised.  Progress (cases done / total) goes to
    ``progress``.  ``task``: the function run per case (default :func:`run_case_task`; tests wrap it).
    """
    task = task or run_case_task
    workers = check_workers(workers)
    if scheduler is not None and not isinstance(scheduler, str):
        raise SweepError(f"scheduler: must be an address string such as tcp://host:8786, got {scheduler!r}")
    progress = progress or (lambda m: None)
    store = Path(store) if store is not None else None
    if store is not None:
        store.mkdir(parents=True, exist_ok=True)
    recs = []
    for c in cases:
        cfg = effective_config(config_yaml, c.overrides, c.seed)
        recs.append({"sweep": c.sweep, "index": c.index, "seed": c.seed, "hash": config_hash(cfg),
                     "overrides": dict(c.overrides), "result": None, "wall_s": None})
    total = len(recs)
    todo = []
    for i, r in enumerate(recs):
        if store is not None:
            old = _read_store(store / f"{r['hash']}.json", r["hash"])
            if old is not None:
                r["result"] = old["result"]
                r["wall_s"] = old.get("wall_s")
                continue
        todo.append(i)
    done = total - len(todo)
    progress(f"{label}: {done}/{total} cases done ({done} from the store), {len(todo)} to run")
    if not todo:
        return recs
    owner = None
    if client is None:
        owner = _Cluster(workers, scheduler)
        client = owner.client
    errors = []
    try:
        futs = {}
        for i in todo:
            r = recs[i]
            payload = {"config_yaml": config_yaml, "overrides": r["overrides"], "seed": r["seed"]}
            f = client.submit(task, payload, key=f"eptest-case-{r['hash']}-{i}", pure=False)
            futs[f] = i
        for f in as_completed(futs):
            i = futs[f]
            r = recs[i]
            try:
                out = f.result()
            except Exception as e:                               # noqa: BLE001 - reported after the others
                errors.append((r, e))
                progress(f"{label}: case {r['sweep']}[{r['index']}] failed: {type(e).__name__}: {e}")
                continue
            r["result"] = json.loads(json.dumps(out["result"], sort_keys=True))  # as a stored record reads
            r["wall_s"] = float(out["wall_s"])
            if store is not None:
                _write_store(store / f"{r['hash']}.json", r)
            done += 1
            progress(f"{label}: {done}/{total} cases done")
    finally:
        if owner is not None:
            owner.close()
    if errors:
        r, e = errors[0]
        raise RuntimeError(f"{len(errors)} of {total} sweep cases failed; first: {r['sweep']}[{r['index']}] "
                           f"overrides {r['overrides']}: {type(e).__name__}: {e}") from e
    return recs


def run_sweeps(config_yaml: str, sweeps: Sequence[Sweep], **kw) -> Dict[str, List[dict]]:
    """Run several sweeps in one Dask session (one cluster); returns sweep name → its records in case order.
    Keyword arguments as for :func:`run_cases`."""
    cases = [c for s in sweeps for c in s.cases]
    recs = run_cases(config_yaml, cases, **kw)
    out, k = {}, 0
    for s in sweeps:
        out[s.name] = recs[k:k + len(s.cases)]
        k += len(s.cases)
    return out


# ---------------------------------------------------------------------------------------------- tolerances
def power_law_fit(x, y) -> dict:
    """Fit y = c·x^p by least squares in log-log over the points with x > 0 and y > 0; returns
    {"exponent", "coefficient", "n"} (NaN if fewer than two points)."""
    x = np.asarray(x, float)
    y = np.asarray(y, float)
    ok = (x > 0) & (y > 0)
    if ok.sum() < 2:
        return {"exponent": float("nan"), "coefficient": float("nan"), "n": int(ok.sum())}
    p, lc = np.polyfit(np.log(x[ok]), np.log(y[ok]), 1)
    return {"exponent": float(p), "coefficient": float(math.exp(lc)), "n": int(ok.sum())}


def tolerance_from_grid(values, peaks, end_of_scale: float) -> dict:
    """The pass/fail boundary along one swept magnitude.

    ``values``/``peaks``: per case (several cases may share a value, e.g. different directions; the worst
    one counts).  ``max_tolerable``: the largest grid value v such that every case with value ≤ v passes
    (``None`` if the smallest already fails); ``first_failing``: the next grid value (``None`` if every case
    passes: then ``bounded`` is False and ``max_tolerable`` is only a lower bound); ``interpolated``: where
    the worst-case peak crosses the end-of-scale, by log-log interpolation between those two grid values;
    ``extrapolated``: if unbounded, where ``floor + c·v^p`` reaches the end-of-scale, with ``floor`` the
    worst peak at v = 0 (if the grid has 0, else 0) and the power law fitted to the excess over the upper half
    of the positive grid (``extrapolation_fit``; an indication only, outside the simulated range)."""
    v = np.asarray(values, float)
    pk = np.asarray(peaks, float)
    grid = np.unique(v)
    worst = np.array([pk[v == g].max() for g in grid])
    ok = worst <= end_of_scale
    n_ok = int(np.argmin(ok)) if not ok.all() else len(grid)
    out = {"grid": grid.tolist(), "worst_peak_m": worst.tolist(), "end_of_scale_m": float(end_of_scale),
           "max_tolerable": float(grid[n_ok - 1]) if n_ok > 0 else None,
           "first_failing": float(grid[n_ok]) if n_ok < len(grid) else None,
           "bounded": bool(n_ok < len(grid)), "interpolated": None, "extrapolated": None}
    if 0 < n_ok < len(grid):
        x0, x1, y0, y1 = grid[n_ok - 1], grid[n_ok], worst[n_ok - 1], worst[n_ok]
        if x0 > 0 and y0 > 0:
            f = math.log(end_of_scale / y0) / math.log(y1 / y0)
            out["interpolated"] = float(math.exp(math.log(x0) + f * (math.log(x1) - math.log(x0))))
        else:
            out["interpolated"] = float(x0 + (end_of_scale - y0) / (y1 - y0) * (x1 - x0))
    elif n_ok == len(grid):
        # fit the part that grows with the value: the excess over the value-0 case if the grid has one
        floor = float(worst[0]) if grid[0] == 0 else 0.0
        pos = grid > 0
        upper = grid[pos][len(grid[pos]) // 2:]
        fit = power_law_fit(upper, [worst[grid == g][0] - floor for g in upper])
        fit["floor_m"] = floor
        if math.isfinite(fit["exponent"]) and fit["exponent"] > 0 and end_of_scale > floor:
            out["extrapolated"] = float(((end_of_scale - floor) / fit["coefficient"]) ** (1.0 / fit["exponent"]))
        out["extrapolation_fit"] = fit
    return out


def bisect_tolerance(config_yaml: str, parameter: str, lo: float, hi: float, *, tol: float,
                     base: Optional[dict] = None, seed: int = 0, max_iter: int = 40) -> dict:
    """Bisection on single in-process simulations for the value of ``parameter`` where the case stops
    passing (``lo`` must pass, ``hi`` must fail); stops when ``hi − lo <= tol``.  Independent of the grid and
    of Dask: it is the reference the sweep's boundary is tested against."""
    _check_parameter(parameter)
    base = dict(base or {})

    def passes(x):
        return run_case(config_yaml, {**base, parameter: x}, seed)["passed"]

    if not passes(lo):
        raise SweepError(f"bisect: {parameter}={lo} does not pass")
    if passes(hi):
        raise SweepError(f"bisect: {parameter}={hi} passes")
    n = 0
    while hi - lo > tol and n < max_iter:
        mid = 0.5 * (lo + hi)
        if passes(mid):
            lo = mid
        else:
            hi = mid
        n += 1
    return {"last_pass": lo, "first_fail": hi, "iterations": n}


# ---------------------------------------------------------------------------------------------- benchmark
def bench_sweep(cfg: Config, *, workers: Optional[int] = None, n_cases: Optional[int] = None,
                duration_s: float = 4.0, progress: Optional[Callable[[str], None]] = _stderr_progress) -> dict:
    """Parallel efficiency of the engine on this machine: the same small sweep (``n_cases`` rate-error cases
    of ``duration_s`` falls, no store) on a 1-worker and on an N-worker local cluster (N = ``workers`` or the
    number of cores), in this run.  Cluster start-up is timed separately (and a warm-up task imports pydrake
    on every worker before the clock starts).  ``parallel_efficiency`` = t₁ / (N · t_N); the 1-minute load
    average before each run is reported beside it (other processes compete for the same cores)."""
    workers = check_workers(workers) or (os.cpu_count() or 1)
    n_cases = n_cases or 4 * workers
    progress = progress or (lambda m: None)
    text = dump_config(cfg)
    base = {"sweep.duration_s": float(duration_s)}
    sw = grid_sweep("bench", {"rate_error_deg_s": list(np.linspace(0.05, 0.5, n_cases))}, seed=cfg.sweep.seed,
                    base=base)
    times, results, load = {}, {}, {}
    for n in (1, workers):
        load[n] = os.getloadavg()[0] if hasattr(os, "getloadavg") else None
        t0 = time.perf_counter()
        with _Cluster(n, None) as cl:
            cl.client.run(_warm_up)
            t1 = time.perf_counter()
            recs = run_cases(text, sw.cases, client=cl.client, progress=progress, label=f"bench {n} worker(s)")
            t2 = time.perf_counter()
        times[n] = (t1 - t0, t2 - t1)
        results[n] = [r["result"] for r in recs]
    t_one, t_n = times[1][1], times[workers][1]
    return {"one_worker_s": t_one, "n_workers_s": t_n, "workers": workers, "cases": n_cases,
            "case_duration_s": float(duration_s), "cores": os.cpu_count(),
            "startup_one_worker_s": times[1][0], "startup_n_workers_s": times[workers][0],
            "speedup": t_one / t_n, "parallel_efficiency": t_one / (workers * t_n),
            "identical_results": results[1] == results[workers],
            "load_average_before": {"one_worker": load[1], "n_workers": load[workers]},
            "note": "other processes on the machine share the cores: read the efficiency with the load average"}


def _warm_up():

    return True
