"""Pre-flight estimate of the memory and CPU time a configuration needs, checked at load time against the
machine or ``limits`` (:class:`~eptest_drake.schema.sections.LimitsConfig`), before any computation.

Four parts are estimated separately, each from the arrays and loops that dominate it:

- ``gravity``: the ordered gravity of the proof masses (the rotated inertia tensors, 3^n components per spin
  angle for the order-n term, and the Taylor coefficients of the potential summed over the capsule's lumps);
- ``fall``: one free fall of the Diagram (integrator steps × derivative evaluations per step, the capsule-gravity
  system's expansion tables, the recorded samples);
- ``sweep``: every case of the default sweeps (a fall each) and their records;
- ``campaign``: every fall of a campaign (``campaign.falls`` and the noise-free reference fall);
- ``design``: the design search (differential evolution: ``design.maxiter`` + 1 generations of
  ``design.popsize`` × the free variables designs, then ``design.polish_evaluations``, each a Drake
  linearisation kept in memory, and the design-space map's ``design.map_nodes`` linearisations).

The cost constants were measured on this project's 2-core reference machine (docs/robustness.md); the
estimate is meant to be right to a factor of a few, which is all that refusing a run that cannot finish needs.
A refusal is one line naming the fields and what would be needed.
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass
from typing import List

from eptest_drake.schema.sections import Config, ConfigError
from eptest_drake.validation.common import MAX_DESIGN_MAP_NODES

__all__ = ["Estimate", "estimate", "check_resources", "available_memory_bytes", "sweep_case_count",
           "fall_steps", "runner_step", "rotation_work", "STAGES"]

#: derivative evaluations per step of each of Drake's schemes (implicit ones: a Jacobian's worth, assumed)
STAGES = {"explicit_euler": 1, "semi_explicit_euler": 1, "runge_kutta2": 2, "runge_kutta3": 3,
          "bogacki_shampine3": 3, "runge_kutta5": 6, "implicit_euler": 30, "radau1": 30, "radau3": 60,
          "velocity_implicit_euler": 30, "cenic": 30}

# measured costs (CPU seconds, bytes); see the module docstring
_EVAL_S = 25e-6                 # one derivative evaluation of the Diagram without capsule gravity
_EVAL_GRAVITY_S = 250e-6        # the capsule-gravity system's share at gravity_order 4 (220 x 35 table)
_SAMPLE_S = {"command": 2e-3, "case": 3e-4}   # analysis and output per recorded sample (spectra, fits, figures)
_FIXED_S = {"command": 5.0, "case": 1.0}      # set-up, equilibrium, linear analysis and figures of one fall
_SAMPLE_BYTES = 4096            # recorded outputs, states, spectra and fit columns per sample
_LUMP_CHUNK = 4096              # lumps summed at once by the potential's Taylor coefficients
_LUMP_COEFF_S = 1.5e-8          # per lump and coefficient of that sum
_ROT_S = 1.5e-8                 # per component of a rotated inertia tensor (order k: k einsum passes)
_ROT_COPIES = 3.0               # live copies of the largest rotated tensor
_CASE_BYTES = 8192              # one sweep record and its summary rows on the driver
_DESIGN_EVAL_S = 0.03           # one design's Drake linearisation and margin (measured 10-30 ms)
_DESIGN_EVAL_BYTES = 25e3       # one evaluated design kept for the design-space figures (traced: 23 kB)
_DE_COPIES = 8.0                # population-sized arrays of the differential evolution (population, trials, LHS)


@dataclass(frozen=True)
class Estimate:
    """One part of a run: ``fields`` it depends on (dotted names), ``memory_bytes`` (peak), ``cpu_s`` (total
    CPU seconds, summed over workers) and ``what`` (the dominant sizes, in words)."""
    part: str
    fields: str
    memory_bytes: float
    cpu_s: float
    what: str


def rotation_work(n: int) -> float:
    """Σ_{k=1}^{n} k 3^k: the tensor components times index passes of rotating the inertia integrals of orders
    1 … n (order k: 3^k components, k passes), in closed form 3 ((2n − 1) 3^n + 1) / 4.
    Source: closed form (differentiated geometric series).
    Tested in: tests/test_bad_input.py::test_rotation_work_closed_form_equals_the_sum"""
    return 3.0 * ((2.0 * n - 1.0) * 3.0 ** n + 1.0) / 4.0


def _tetra(n: int) -> int:
    """Number of monomials of degree ≤ n in three variables, C(n + 3, 3)."""
    return math.comb(n + 3, 3)


def runner_step(step_s: float, sample_rate_hz: float) -> float:
    """The fixed step a fall takes for a configured step [s]: the largest that divides the sample period and is
    no longer than ``step_s`` (:func:`eptest_drake.analysis.simulate.fall_simulator_config`)."""
    dt = 1.0 / float(sample_rate_hz)
    return dt / max(1, math.ceil(min(dt / float(step_s), 1e300) - 1e-9))


def fall_steps(duration_s: float, step_s: float, sample_rate_hz: float, fixed: bool) -> float:
    """Integrator steps of one fall: with fixed steps :func:`runner_step`; with error control ``max_step_size``
    bounds the step, so this is a lower bound."""
    h = runner_step(step_s, sample_rate_hz) if fixed else float(step_s)
    return float(duration_s) / h


def _gravity_system(order: int, extra: int):
    """(bytes, CPU factor) of the capsule-gravity system at ``simulation.gravity_order`` = ``order``: the Taylor
    sum over a lump chunk at expansion order N = order + 1 + extra, its per-centre table H (n_δ × 6 nm) and
    torque map (3 nm)²; the per-evaluation cost scales as the square root of the table size (measured at
    orders 4 and 6)."""
    N = order + 1 + extra
    nm, nd = _tetra(order), _tetra(N - 1)
    mem = 2.0 * _LUMP_CHUNK * (N + 1) ** 3 * 8 + nd * 6.0 * nm * 8 + (3.0 * nm) ** 2 * 8
    return mem, math.sqrt(max(1.0, nd * nm / (220 * 35)))


def _fall(cfg: Config, duration_s: float, scheme: str, step_s: float, fixed: bool, gravity: bool, kind: str):
    """(bytes, CPU s, steps, samples) of one fall, analysed as by the ``simulate`` command or a sweep case."""
    sim = cfg.simulation
    steps = fall_steps(duration_s, step_s, sim.sample_rate_hz, fixed)
    samples = duration_s * sim.sample_rate_hz + 1
    g_mem, g_cost = _gravity_system(sim.gravity_order, sim.gravity_extra_orders) if gravity else (0.0, 0.0)
    per_eval = _EVAL_S + (_EVAL_GRAVITY_S * g_cost if gravity else 0.0)
    cpu = _FIXED_S[kind] + steps * STAGES.get(scheme, 30) * per_eval + samples * _SAMPLE_S[kind]
    return g_mem + samples * _SAMPLE_BYTES, cpu, steps, samples


def sweep_case_count(cfg: Config) -> int:
    """Cases of the default sweeps (:func:`eptest_drake.analysis.sweeps.build_default_sweeps`): the rate grid
    (a zero magnitude kept once), magnitudes × directions of the CM offset, the inertia factors, the draws."""
    sw = cfg.sweep
    n_zero = sum(1 for v in sw.rate_error_deg_s if v == 0)
    n_rate = (len(sw.rate_error_deg_s) - n_zero) * len(sw.rate_error_direction_deg) + min(n_zero, 1) * (
        1 if sw.rate_error_direction_deg else 0)
    return int(n_rate + len(sw.cm_offset_m) * len(sw.cm_offset_directions) + len(sw.inertia_scale_Cx)
               + sw.mc_cases)


def estimate(cfg: Config) -> List[Estimate]:
    """The four parts' estimates (see the module docstring)."""
    g, sim, sw = cfg.gravity, cfg.simulation, cfg.sweep
    n = g.max_order
    p3 = 3.0 ** min(n, 600)                          # beyond that every estimate is infinite anyway
    rot = float(g.spin_angles) * p3 * 8 * _ROT_COPIES
    rot_cpu = 4 * _ROT_S * g.spin_angles * rotation_work(min(n, 600))      # four bodies
    lumps = g.capsule.n_nodes + 21250 * 2            # the field and the discretisation convergence table
    N = n + 1
    taylor = 2.0 * min(g.capsule.n_nodes, _LUMP_CHUNK) * (N + 1) ** 3 * 8
    out = [Estimate("the gravity analysis", "gravity.max_order, gravity.spin_angles, gravity.capsule.n_nodes",
                    rot + taylor + g.capsule.n_nodes * 64.0, _FIXED_S["command"] + rot_cpu + lumps * (N + 1) ** 3 * _LUMP_COEFF_S,
                    f"{g.spin_angles} spin angles x 3^{n} tensor components, {g.capsule.n_nodes} lumps")]

    sc = sim.simulator
    fixed = not sc.use_error_control
    mem, cpu, steps, samples = _fall(cfg, sim.duration_s, sc.integration_scheme, sc.max_step_size, fixed,
                                     sim.include_capsule_gravity, "command")
    out.append(Estimate("one fall", "simulation.duration_s, simulation.sample_rate_hz, "
                        "simulation.simulator.max_step_size, simulation.gravity_order, simulation.gravity_extra_orders",
                        mem, cpu, f"{steps:.3g} steps of {sc.integration_scheme}, {samples:.3g} samples"))

    T = sw.duration_s if sw.duration_s > 0 else sim.duration_s
    scheme, h, fixed_sw = (sw.integrator, sw.step_s, True) if sw.integrator else (sc.integration_scheme,
                                                                                  sc.max_step_size, fixed)
    c_mem, c_cpu, c_steps, _ = _fall(cfg, T, scheme, h, fixed_sw, sw.include_capsule_gravity, "case")
    n_cases = sweep_case_count(cfg)
    out.append(Estimate("the sweep", "sweep.mc_cases, sweep.step_s, sweep.duration_s and the sweep grids",
                        c_mem + n_cases * float(_CASE_BYTES), n_cases * c_cpu,
                        f"{n_cases} cases of {c_steps:.3g} steps each"))
    cp = cfg.campaign
    T = cp.duration_s if cp.duration_s > 0 else sim.duration_s
    f_mem, f_cpu, f_steps, _ = _fall(cfg, T, sc.integration_scheme, sc.max_step_size, fixed, sim.include_capsule_gravity,
                                     "case")
    n_falls = int(cp.falls) + 1                      # and the noise-free reference fall
    out.append(Estimate("the campaign", "campaign.falls, campaign.duration_s and the simulation settings",
                        f_mem + n_falls * float(_CASE_BYTES), n_falls * f_cpu,
                        f"{n_falls} falls of {f_steps:.3g} steps each"))
    out.append(_design_estimate(cfg))
    return out


def _design_free_variables(d) -> int:
    """The design search's free variables (a bound with lo < hi): the spin rate, C's I_x and one transverse
    moment (axisymmetric) or two; 4 when the bounds cannot be read yet (they are checked later)."""
    try:
        pairs = [tuple(d.spin_rate_hz_range)] + [(d.inertia_C_min_kg_m2[i], d.inertia_C_max_kg_m2[i])
                                                 for i in ((0, 1) if d.axisymmetric else (0, 1, 2))]
        return max(1, sum(1 for lo, hi in pairs if float(hi) > float(lo)))
    except (TypeError, ValueError, IndexError):
        return 4


def _design_estimate(cfg: Config) -> Estimate:
    """The design search: its evaluations (each a linearisation, kept for the figures) and population."""
    d = cfg.design
    n = _design_free_variables(d)
    pop = float(max(d.popsize, 0)) * n
    evals = (float(max(d.maxiter, 0)) + 1.0) * pop + float(max(d.polish_evaluations, 0))
    try:      # (more nodes than the map allows are refused by the design section's own check, naming the field)
        nodes = min(float(d.map_nodes[0]) * float(d.map_nodes[1]), float(MAX_DESIGN_MAP_NODES))
    except (TypeError, ValueError, IndexError):
        nodes = 0.0
    return Estimate("the design search", "design.maxiter, design.popsize, design.polish_evaluations",
                    evals * _DESIGN_EVAL_BYTES + pop * n * 8.0 * _DE_COPIES, (evals + nodes) * _DESIGN_EVAL_S,
                    f"{evals:.3g} designs of {n} free variables, each a Drake linearisation")


def available_memory_bytes() -> float:
    """Memory available to a new computation on this machine [bytes]: ``MemAvailable`` of /proc/meminfo, else
    the free physical pages; ``inf`` if neither can be read."""
    try:
        with open("/proc/meminfo", encoding="ascii") as f:
            for line in f:
                if line.startswith("MemAvailable:"):
                    return float(line.split()[1]) * 1024.0
    except (OSError, ValueError, IndexError):
        pass
    try:
        return float(os.sysconf("SC_AVPHYS_PAGES") * os.sysconf("SC_PAGE_SIZE"))
    except (ValueError, OSError, AttributeError):
        return math.inf


def _bytes(v: float) -> str:
    for unit, s in (("TB", 1e12), ("GB", 1e9), ("MB", 1e6)):
        if v >= s:
            return f"{v / s:.3g} {unit}"
    return f"{v / 1e3:.3g} kB"


def check_resources(cfg: Config) -> None:
    """Refuse (one line naming the fields) a part whose estimate exceeds ``limits.max_memory_gb`` (0: the
    machine's available memory) or ``limits.max_cpu_hours``."""
    lim = cfg.limits
    mem_limit = lim.max_memory_gb * 1e9 if lim.max_memory_gb > 0 else available_memory_bytes()
    where = f"limits.max_memory_gb = {lim.max_memory_gb:g}" if lim.max_memory_gb > 0 else \
        "the memory available on this machine (limits.max_memory_gb: 0)"
    for e in estimate(cfg):
        if e.memory_bytes > mem_limit:
            raise ConfigError(f"{e.fields}: {e.part} would need about {_bytes(e.memory_bytes)} of memory "
                              f"({e.what}); the limit is {_bytes(mem_limit)}, {where}")
        if e.cpu_s > lim.max_cpu_hours * 3600.0:
            raise ConfigError(f"{e.fields}: {e.part} would need about {e.cpu_s / 3600:.3g} CPU hours ({e.what}); "
                              f"the limit is limits.max_cpu_hours = {lim.max_cpu_hours:g}")
