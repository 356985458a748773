"""Benchmarks (``eptest-drake bench …``): each prints ratios against baselines measured in the same run.

``bench gravity``: for N ≈ 2e4 capsule lumps, 360 spin angles and orders 0…4, the time of the tensor method
(capsule coefficients once, then O(1) per orientation), of the paper's per-element method (every lump
re-expanded in the body frame at every angle) and of brute-force body quadrature (≥ 1000 body nodes × every
lump, no expansion).  The brute force is timed on a subset of the angles and scaled linearly to 360
(its cost is exactly proportional to the number of angles); the subset size is reported.
"""

import dataclasses
import time

import numpy as np

from .capsule import capsule_lumps
from .config import Config
from .gravity import capsule_field
from .harmonics import spin_angles
from .multipole import rotations_about_x, wrench_brute_force, wrench_per_element, wrench_tensor_method
from .shapes import body_from_config, quadrature_from_config

__all__ = ["bench_gravity"]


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
