"""Benchmarks (``eptest-drake bench …``): each prints ratios against baselines measured in the same run.

``bench map``: the interior map's kernel (:func:`eptest_drake.model.p1_field.p1_at`) on 1e4 mapped points of the
default capsule (2e4 lumps, orders 0…4), against the point-by-point engine (one O(N) sum per point) timed on a
subset and against brute-force quadrature (body nodes × lumps) on a smaller one, both scaled to the full count.

``bench gravity``: for N ≈ 2e4 capsule lumps, 360 spin angles and orders 0…4, the time of the tensor method
(capsule coefficients once, then O(1) per orientation), of the paper's per-element method (every lump
re-expanded in the body frame at every angle) and of brute-force body quadrature (≥ 1000 body nodes × every
lump, no expansion).  The brute force is timed on a subset of the angles and scaled linearly to 360
(its cost is exactly proportional to the number of angles); the subset size is reported.

``bench campaign``: falls per minute of a campaign with every source on (noise, capsule gravity, Earth's
gradient) and the efficiency of N workers against 1 (:func:`bench_campaign`).
"""

import copy
import dataclasses
import os
import subprocess
import sys
import tempfile
import time
from typing import Callable, Optional

import numpy as np
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder

from eptest_drake.analysis import sweeps
from eptest_drake.analysis.campaign import (FALL_KEYS, REFERENCE, campaign_base, fall_cases, fall_task,
                                            linear_analysis_of_detector)
from eptest_drake.analysis.sweeps.cases import effective_config
from eptest_drake.analysis.linearize import linearize_detector
from eptest_drake.analysis.modes import modes_at_rest, modes_at_spin
from eptest_drake.analysis.simulate import configure_integrator, fall_simulator_config, print_to_stderr, run_fall
from eptest_drake.capsule import capsule_lumps
from eptest_drake.config import Config, dump_config
from eptest_drake.model.constants import STANDARD_GRAVITY
from eptest_drake.engines.gravity import capsule_field
from eptest_drake.model.harmonics import spin_angles
from eptest_drake.capsule.interior_map import map_bodies, pair_p1, reachable, slice_grids
from eptest_drake.model.multipole import (
    potential_derivatives,
    rotations_about_x,
    wrench_brute_force,
    wrench_per_element,
    wrench_tensor_method,
)
from eptest_drake.model.p1_field import p1_at, p1_from_coefficients
from eptest_drake.schema.sections import pair_proof_masses
from eptest_drake.shapes import body_from_config, quadrature_from_config
from eptest_drake.systems import forces_kernel
from eptest_drake.systems.diagram import build_fall_diagram
from eptest_drake.systems.plant import build_detector_plant, steady_spin_state

__all__ = ["bench_gravity", "bench_modes", "bench_simulate", "bench_sweep", "bench_map"]

TWO_PI = 2.0 * np.pi


def _time(fn, repeat=1):
    best = float("inf")
    out = None
    for _ in range(repeat):
        t0 = time.perf_counter()
        out = fn()
        best = min(best, time.perf_counter() - t0)
    return best, out


def bench_gravity(cfg: Config, progress=lambda m: None, n_lumps: int = 20000, n_angles: int = 360,
                  max_order: int = 4, brute_angles: int = 4, body_nodes_per_axis: int = 10) -> dict:
    """Time the three gravity methods; return timings, ratios and the agreement between them."""
    g = cfg.gravity
    caps = dataclasses.replace(g.capsule, n_nodes=n_lumps)
    lumps = capsule_lumps(caps)
    gg = dataclasses.replace(g, capsule=caps, max_order=max_order)
    J = body_from_config(g.proof_mass, max_order)
    R = rotations_about_x(spin_angles(n_angles))

    def tensor():
        T = capsule_field(gg, lumps)
        return wrench_tensor_method(T, J, R, max_order)

    progress(f"tensor method: {lumps.mass_kg.size} lumps, {n_angles} angles, orders 0..{max_order}")
    t_tensor, (f_t, _) = _time(tensor, repeat=3)
    progress("per-element method")
    t_elem, (f_e, _) = _time(lambda: wrench_per_element(lumps.p_KL_K, lumps.mass_kg, g.p_KB_K_m, J, R, max_order))
    pts, w = quadrature_from_config(g.proof_mass, body_nodes_per_axis)
    progress(f"brute force: {pts.shape[0]} body nodes x {lumps.mass_kg.size} lumps on {brute_angles} angles")
    sub = R[:: n_angles // brute_angles][:brute_angles]
    t_brute_sub, (f_b, _) = _time(lambda: wrench_brute_force(lumps.p_KL_K, lumps.mass_kg, g.p_KB_K_m, pts, w, sub))
    t_brute = t_brute_sub * n_angles / sub.shape[0]
    f_t_sub = f_t[:: n_angles // brute_angles][:brute_angles].sum(axis=1)
    return {
        "n_lumps": int(lumps.mass_kg.size), "n_angles": n_angles, "max_order": max_order,
        "body_nodes": int(pts.shape[0]), "brute_force_angles_timed": int(sub.shape[0]),
        "tensor_s": t_tensor, "per_element_s": t_elem, "brute_force_s": t_brute,
        "ratio_vs_per_element": t_elem / t_tensor, "ratio_vs_brute_force": t_brute / t_tensor,
        "max_rel_diff_tensor_vs_per_element": float(np.abs(f_t - f_e).max() / np.abs(f_e).max()),
        "max_rel_diff_tensor_vs_brute_force": float(np.abs(f_t_sub - f_b).max() / np.abs(f_b).max()),
        "targets": {"ratio_vs_per_element": 100, "ratio_vs_brute_force": 1e4, "tensor_s": 1.0},
    }


def _time_once(cfg, copies: int) -> dict:

    t0 = time.perf_counter()
    dp = build_detector_plant(cfg.detector, copies=copies)
    t1 = time.perf_counter()
    lin0 = linearize_detector(dp, steady_spin_state(dp, 0.0))
    lin = linearize_detector(dp, steady_spin_state(dp, TWO_PI * cfg.release.spin_rate_hz))
    t2 = time.perf_counter()
    c2 = time.process_time()
    rest = modes_at_rest(lin0)
    spin = modes_at_spin(lin, "body")
    t3, c3 = time.perf_counter(), time.process_time()
    A = np.array(lin.frame("body"), float)
    c4 = time.process_time()
    np.linalg.eig(A)                                   # the baseline: one dense eig of the matrix at spin
    c5 = time.process_time()
    return {"build_s": t1 - t0, "linearize_s": t2 - t1, "eigen_s": t3 - t2, "total_s": t3 - t1,
            "eigen_cpu_s": c3 - c2, "dense_eig_cpu_s": c5 - c4,
            "eigen_vs_dense_eig_cpu": (c3 - c2) / max(c5 - c4, 1e-9),
            "num_states": int(dp.plant.num_multibody_states()), "num_modes": len(rest) + len(spin)}


def bench_modes(cfg, repeats: int = 3) -> dict:
    """Time linearisation (at rest and at spin) plus eigen-analysis of the default plant and of a plant holding
    10 detectors (30 bodies), best of ``repeats``; plant building is timed separately.  Returns
    ``{"default_s", "ten_detectors_s", "ratio_ten_vs_default", "target_default_s": 1.0, "default": {...},
    "ten_detectors": {...}}`` (seconds)."""
    _time_once(cfg, 1)                                     # warm-up: imports, first AutoDiff conversion
    best = {}
    for name, copies in (("default", 1), ("ten_detectors", 10)):
        runs = [_time_once(cfg, copies) for _ in range(repeats)]
        best[name] = min(runs, key=lambda r: r["total_s"])
    d, t = best["default"]["total_s"], best["ten_detectors"]["total_s"]
    return {"default_s": d, "ten_detectors_s": t, "ratio_ten_vs_default": t / d, "target_default_s": 1.0,
            "default_ok": d < 1.0, "ten_detectors_eigen_vs_dense_eig_cpu": best["ten_detectors"]["eigen_vs_dense_eig_cpu"],
            "target_eigen_vs_dense_eig": 3.0, "default": best["default"], "ten_detectors": best["ten_detectors"]}


def _cold_compile_s() -> dict:
    """CPU seconds of a fresh interpreter that compiles the force kernels with an empty numba cache (a
    temporary ``NUMBA_CACHE_DIR``), and of one that loads them from that cache: ``cold_compile_s`` is their
    difference (what the first fall after an install, or a fresh Dask worker without a cache, pays)."""
    probe = [sys.executable, "-c", "from eptest_drake.systems import forces_kernel; forces_kernel.warm_up()"]
    with tempfile.TemporaryDirectory() as d:
        env = {**os.environ, "NUMBA_CACHE_DIR": d}
        cold = _child_cpu_s(probe, env)
        warm = _child_cpu_s(probe, env)
    return {"cold_compile_s": max(0.0, cold - warm), "cold_start_cpu_s": cold, "warm_start_cpu_s": warm}


def _child_cpu_s(argv, env) -> float:
    p = subprocess.Popen(argv, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    _, status, ru = os.wait4(p.pid, 0)
    if os.waitstatus_to_exitcode(status) != 0:
        raise RuntimeError(f"{' '.join(argv)} failed")
    return ru.ru_utime + ru.ru_stime


def _timed_fall(cfg, **kw) -> tuple:
    """(record, wall s, CPU s) of one fall of a freshly built Diagram, its one-time set-up (the capsule field
    about the release point, the force tables) done before the clock starts."""
    fd = build_fall_diagram(cfg)
    ctx = fd.release_context()
    fd.diagram.EvalTimeDerivatives(ctx)
    t0, c0 = time.perf_counter(), time.process_time()
    rec = run_fall(cfg, fd=fd, context=ctx, progress=None, **kw)
    return rec, time.perf_counter() - t0, time.process_time() - c0, fd


def bench_simulate(cfg, progress: Callable[[str], None] = print_to_stderr, *, cold: bool = True) -> dict:
    """The default fall (``simulation.duration_s``) of the full Diagram against the bare plant (Drake's
    bushings, no force sources, no sensor; same integrator, step, release state and output sampling), in the same
    run, in CPU time (``cpu_ratio``, less sensitive to other load) and in wall time: the campaign and sweep path
    (no recorded states or diagnostics, as a campaign fall runs) and a ``simulate`` fall with its diagnostics
    (states and the per-order gravity, computed after the fall).  ``cold``: also the kernels' compile time in a
    fresh interpreter with an empty cache (``cold_compile_s``).

    Returns ``{"cpu_ratio" (the campaign path's, target 1.5), "wall_ratio", "simulate_cpu_ratio",
    "simulate_wall_ratio", "full_diagram_s", "simulate_diagram_s", "bare_plant_s", their ``_cpu_s``,
    "target_cpu_ratio", "force_path", "load_average", "real_time_factor", "duration_s",
    "num_derivative_evaluations", "integrator", "cold_compile_s"}``.
    """
    T = float(cfg.simulation.duration_s)
    progress("bench simulate: full Diagram, the campaign path")
    rec, full, full_cpu, fd = _timed_fall(cfg, record_states=False)
    progress("bench simulate: full Diagram, a simulate fall with its diagnostics")
    _, sim_wall, sim_cpu, _ = _timed_fall(cfg, record_states=True, record_gravity=True)

    progress("bench simulate: bare plant")
    b = DiagramBuilder()
    dp = build_detector_plant(cfg.detector, b)
    d = b.Build()
    dctx = d.CreateDefaultContext()
    pctx = dp.plant.GetMyMutableContextFromRoot(dctx)
    dp.plant.SetPositionsAndVelocities(pctx, fd.state(fd.release_context()))
    simulator = Simulator(d, dctx)
    integ = configure_integrator(simulator, fall_simulator_config(cfg))
    simulator.Initialize()
    n = rec.t.size
    port = dp.plant.get_state_output_port()
    t0, c0 = time.perf_counter(), time.process_time()
    for i in range(1, n):
        simulator.AdvanceTo(rec.t[i])
        port.Eval(pctx)
    bare = time.perf_counter() - t0
    bare_cpu = time.process_time() - c0
    out = {"cpu_ratio": full_cpu / bare_cpu, "wall_ratio": full / bare,
           "simulate_cpu_ratio": sim_cpu / bare_cpu, "simulate_wall_ratio": sim_wall / bare,
           "full_diagram_s": full, "full_diagram_cpu_s": full_cpu, "simulate_diagram_s": sim_wall,
           "simulate_diagram_cpu_s": sim_cpu, "bare_plant_s": bare, "bare_plant_cpu_s": bare_cpu,
           "target_cpu_ratio": 1.5, "force_path": fd.force_path,
           "load_average": os.getloadavg()[0] if hasattr(os, "getloadavg") else None,
           "real_time_factor": T / full, "duration_s": T,
           "num_derivative_evaluations": {"full": rec.integrator["num_derivative_evaluations"],
                                          "bare": int(integ.get_num_derivative_evaluations())},
           "integrator": rec.integrator}
    if cold:
        progress("bench simulate: the kernels' cold compile")
        out.update(_cold_compile_s())
    return out


def bench_sweep(cfg: Config, progress: Optional[Callable[[str], None]] = sweeps.stderr_progress, *,
                workers: Optional[int] = None, n_cases: Optional[int] = None, duration_s: float = 4.0) -> dict:
    """Parallel efficiency of the sweep engine on this machine: the same small sweep (``n_cases`` rate-error
    cases of ``duration_s`` falls, no store) on a 1-worker and on an N-worker local cluster (N = ``workers`` or
    the number of cores), in this run.  Cluster start-up is timed separately (and a warm-up task imports
    pydrake on every worker before the clock starts).  ``parallel_efficiency`` = t₁ / (N · t_N); the 1-minute
    load average before each run is reported beside it (other processes compete for the same cores).

    Returns the timings [s] (``one_worker_s``, ``n_workers_s``, start-ups), ``speedup``,
    ``parallel_efficiency``, the cases (``case_overrides``) with their results and worker wall times from
    both runs (``case_results``, ``case_wall_s``: {"one_worker": [...], "n_workers": [...]}) and
    ``identical_results`` (the two result lists are equal)."""
    workers = sweeps.check_workers(workers) or (os.cpu_count() or 1)
    n_cases = n_cases or 4 * workers
    progress = progress or (lambda m: None)
    text = dump_config(cfg)
    base = {"sweep.duration_s": float(duration_s)}
    sw = sweeps.grid_sweep("bench", {"rate_error_deg_s": list(np.linspace(0.05, 0.5, n_cases))}, seed=cfg.sweep.seed,
                      base=base)
    times, results, walls, load = _on_one_and_n_workers(text, sw.cases, workers, progress)
    t_one, t_n = times[1][1], times[workers][1]
    return {"one_worker_s": t_one, "n_workers_s": t_n, "workers": workers, "cases": n_cases,
            "case_duration_s": float(duration_s), "cores": os.cpu_count(),
            "startup_one_worker_s": times[1][0], "startup_n_workers_s": times[workers][0],
            "speedup": t_one / t_n, "parallel_efficiency": t_one / (workers * t_n),
            "identical_results": results[1] == results[workers],
            "case_overrides": [dict(c.overrides) for c in sw.cases],
            "case_results": {"one_worker": results[1], "n_workers": results[workers]},
            "case_wall_s": {"one_worker": walls[1], "n_workers": walls[workers]},
            "load_average_before": {"one_worker": load[1], "n_workers": load[workers]},
            "note": "other processes on the machine share the cores: read the efficiency with the load average"}


def _on_one_and_n_workers(text: str, cases, workers: int, progress, **run_kw):
    """The same ``cases`` on a 1-worker and on a ``workers``-worker local cluster, each after a warm-up task:
    ``(times {n: (start-up s, run s)}, results {n: [result, ...]}, walls {n: [case wall s, ...]},
    load {n: 1-minute load average before})``; ``run_kw`` go to :func:`~eptest_drake.analysis.sweeps.run_cases`."""
    times, results, walls, load = {}, {}, {}, {}
    for n in (1, workers):
        load[n] = os.getloadavg()[0] if hasattr(os, "getloadavg") else None
        t0 = time.perf_counter()
        with sweeps.Cluster(n, None) as cl:
            cl.client.run(sweeps.warm_up)
            t1 = time.perf_counter()
            recs = sweeps.run_cases(text, cases, client=cl.client, progress=progress, label=f"bench {n} worker(s)",
                               **run_kw)
            t2 = time.perf_counter()
        times[n] = (t1 - t0, t2 - t1)
        results[n] = [r["result"] for r in recs]
        walls[n] = [r["wall_s"] for r in recs]
    return times, results, walls, load


def bench_campaign(cfg: Config, progress: Optional[Callable[[str], None]] = sweeps.stderr_progress, *,
                   workers: Optional[int] = None, n_falls: Optional[int] = None, duration_s: float = 28.0) -> dict:
    """Throughput and parallel efficiency of a campaign with every source on (the instrument's noise, capsule
    gravity, Earth's gradient): the same ``n_falls`` falls of ``duration_s`` [s] (default 2 × workers; no
    store) on a 1-worker and on an N-worker local cluster, in this run (warm-up task first, start-up timed
    apart).  Returns ``falls_per_minute`` (on N workers) and ``falls_per_minute_one_worker``, the timings,
    ``speedup``, ``parallel_efficiency`` = t₁/(N t_N), ``identical_results``, each fall's wall time on its
    worker (``fall_wall_s``) and the load averages; the campaign's cost split into ``fixed_s`` (what it pays
    whatever its size: the cluster's start with its kernels compiled, the driver's linear analysis and case
    preparation, the noise-free reference fall; ``fixed_parts_s``) and ``per_fall_cpu_s`` (one fall's CPU time
    in this process, its kernels compiled) with ``per_fall_wall_s`` (the 1-worker run per fall)."""
    workers = sweeps.check_workers(workers) or (os.cpu_count() or 1)
    n_falls = n_falls or 2 * workers
    progress = progress or (lambda m: None)
    c = copy.deepcopy(cfg)
    c.simulation.include_capsule_gravity = c.simulation.include_earth_gradient = True
    c.campaign.falls, c.campaign.duration_s = int(n_falls), float(duration_s)
    base = campaign_base(c, noise=True)
    cases = [k for k in fall_cases(base) if k.sweep != REFERENCE]
    text = dump_config(base)
    t0 = time.perf_counter()
    linear_analysis_of_detector(base)                  # the driver's fixed work: the linear analysis, the cases
    prep = [effective_config(text, k.overrides, k.seed) for k in cases]
    driver_s = time.perf_counter() - t0
    times, results, walls, load = _on_one_and_n_workers(text, cases, workers, progress, task=fall_task,
                                                        result_keys=FALL_KEYS)
    t_one, t_n = times[1][1], times[workers][1]
    # one fall's CPU time in this process (its kernels compiled first), the campaign's per-fall cost
    forces_kernel.warm_up()
    c0 = time.process_time()
    fall_task({"config_yaml": text, "overrides": cases[0].overrides, "seed": cases[0].seed})
    per_fall_cpu = time.process_time() - c0
    fixed = {"cluster_start_s": times[1][0], "driver_s": driver_s, "reference_fall_s": float(np.median(walls[1]))}
    return {"fixed_s": sum(fixed.values()), "fixed_parts_s": fixed, "per_fall_cpu_s": per_fall_cpu,
            "per_fall_wall_s": t_one / n_falls, "cases_prepared": len(prep), "falls": n_falls, "fall_duration_s": float(duration_s), "workers": workers, "cores": os.cpu_count(),
            "one_worker_s": t_one, "n_workers_s": t_n, "falls_per_minute": 60.0 * n_falls / t_n,
            "falls_per_minute_one_worker": 60.0 * n_falls / t_one,
            "startup_one_worker_s": times[1][0], "startup_n_workers_s": times[workers][0],
            "speedup": t_one / t_n, "parallel_efficiency": t_one / (workers * t_n),
            "identical_results": results[1] == results[workers],
            "fall_wall_s": {"one_worker": walls[1], "n_workers": walls[workers]},
            "load_average_before": {"one_worker": load[1], "n_workers": load[workers]},
            "note": "other processes on the machine share the cores: read the efficiency with the load average"}


def _map_points(cfg, lumps, r_max, n_points):
    """n_points mapped grid points of the configured slices (the spacing halved until there are enough)."""
    c = cfg
    while True:
        P = np.concatenate([sl["points_K"].reshape(-1, 3) for sl in slice_grids(c)])
        ok, _ = reachable(c, P, r_max, lumps, c.gravity.map.max_series_ratio)
        P = P[ok]
        if P.shape[0] >= n_points:
            return P[np.linspace(0, P.shape[0] - 1, n_points).astype(int)]
        m = dataclasses.replace(c.gravity.map, spacing_m=0.5 * c.gravity.map.spacing_m)
        c = dataclasses.replace(c, gravity=dataclasses.replace(c.gravity, map=m))


def bench_map(cfg: Config, progress=lambda m: None, n_points: int = 10000, loop_points: int = 20,
              brute_points: int = 2, body_nodes_per_axis: int = 10) -> dict:
    """Time the interior map's kernel on ``n_points`` points against the per-point engine and brute force
    (module docstring).  Returns ``{"n_points", "n_lumps", "map_s", "map_cpu_s", "weights_s",
    "per_point_loop_s", "ratio_vs_per_point_loop", "brute_force_s", "ratio_vs_brute_force",
    "max_rel_diff_vs_per_point_loop", "max_rel_diff_vs_brute_force", "target_map_s", "ok", "load_average"}``
    (seconds; the loop and brute-force times are extrapolated from the timed subsets, whose sizes are given)."""
    g = cfg.gravity
    K = g.max_order
    lumps = capsule_lumps(g.capsule)
    t0 = time.perf_counter()
    bodies = map_bodies(cfg)
    t_w = time.perf_counter() - t0
    W = {k: v[0] for k, v in bodies.items()}
    P = _map_points(cfg, lumps, max(v[1] for v in bodies.values()), n_points)
    load = os.getloadavg()[0] if hasattr(os, "getloadavg") else None
    progress(f"bench map: {P.shape[0]} points x {lumps.mass_kg.size} lumps, orders 0..{K}")
    t0, c0 = time.perf_counter(), time.process_time()
    C = pair_p1(p1_at(lumps.p_KL_K, lumps.mass_kg, P, W, K))
    t_map, c_map = time.perf_counter() - t0, time.process_time() - c0
    progress(f"bench map: point-by-point engine on {loop_points} points")
    sub = np.linspace(0, P.shape[0] - 1, loop_points).astype(int)
    t0 = time.perf_counter()
    loop = np.array([pair_p1(p1_from_coefficients(potential_derivatives(lumps.p_KL_K, lumps.mass_kg, P[j],
                                                                        K + 1).A[None], W, K))[0] for j in sub])
    t_loop = (time.perf_counter() - t0) * P.shape[0] / sub.size
    progress(f"bench map: brute force on {brute_points} points")
    pair = pair_proof_masses(cfg.detector)
    quad = {n: quadrature_from_config(pair[n], body_nodes_per_axis) for n in ("A", "B")}
    bsub = sub[np.argsort(-np.abs(C[sub]))[:brute_points]]
    t0 = time.perf_counter()
    brute = []
    for j in bsub:
        acc = {}
        for n, (pts, w) in quad.items():
            F, _ = wrench_brute_force(lumps.p_KL_K, lumps.mass_kg, P[j], pts, w, rotations_about_x([0.0]))
            acc[n] = F[0] / w.sum()
        d = acc["A"] - acc["B"]
        brute.append(np.hypot(d[1], d[2]) / STANDARD_GRAVITY)
    t_brute = (time.perf_counter() - t0) * P.shape[0] / bsub.size
    scale = np.abs(C[sub]).max()
    return {"n_points": int(P.shape[0]), "n_lumps": int(lumps.mass_kg.size), "max_order": K,
            "map_s": t_map, "map_cpu_s": c_map, "weights_s": t_w,
            "per_point_loop_points_timed": int(sub.size), "per_point_loop_s": t_loop,
            "ratio_vs_per_point_loop": t_loop / t_map,
            "brute_force_points_timed": int(bsub.size), "body_nodes": int(sum(q[0].shape[0] for q in quad.values())),
            "brute_force_s": t_brute, "ratio_vs_brute_force": t_brute / t_map,
            "max_rel_diff_vs_per_point_loop": float(np.abs(C[sub] - loop).max() / scale),
            "max_rel_diff_vs_brute_force": float(np.max(np.abs(np.abs(C[bsub]) - brute) / np.array(brute))),
            "target_map_s": 10.0, "ok": t_map <= 10.0, "load_average": load,
            "note": "the brute force includes every order; the map stops at max_order (its truncation shows in "
                    "max_rel_diff_vs_brute_force)"}
