"""The design space as a map: the commensurability margin over (spin rate f_s, package inertia ratio I_x/I_t) at
fixed transverse moments of C, with the rational resonances λ/f_s = p/q of the precession family as valleys.

The map needs many more designs than the optimiser (``design.map_points``, 8181 by default), so it is built from
two pieces: λ from the torque-free top's closed form (:func:`~eptest_drake.analysis.precession.precession_formula`
with the package's principal moments, linear in C's I_x), exact at every grid point; the elastic modes at spin
from Drake linearisations (:func:`~eptest_drake.analysis.design.evaluate_design`) at ``design.map_nodes`` nodes,
each mode frequency interpolated between them by a cubic spline over the node grid (scipy's
``RegularGridInterpolator``; the modes vary smoothly with f_s and C's I_x, and the sorted frequencies stay
continuous where two modes cross).  The margins are then a matrix product per grid point
(:func:`~eptest_drake.analysis.margin.margin_many`).

Source: torque-free symmetric top for λ; cubic interpolation of the linearised elastic modes.
Tested in: tests/test_design.py::test_design_space_map_agrees_with_the_exact_evaluation
"""

from __future__ import annotations

import copy
from typing import Callable, Optional, Sequence

import numpy as np
from scipy.interpolate import RegularGridInterpolator

from eptest_drake.config import Config
from eptest_drake.model.package import package_mass_properties

from .design import DesignPoint, design_line_sets, evaluate_design, paper_condition_lines, resonance_violation
from .margin import margin_many, rational_resonances
from .precession import precession_formula

__all__ = ["inertia_for_ratio", "ratio_range", "design_space_map", "design_cuts"]

TWO_PI = 2.0 * np.pi


def _package_split(cfg: Config, transverse: Sequence[float]):
    """``(rest_x, I_t)``: the package's Cx–Cx moment without C's own I_x, and its mean transverse moment, for C's
    transverse moments ``transverse`` (I_y, I_z) [kg m²] (the package inertia is linear in C's moments)."""
    det = copy.deepcopy(cfg.detector)
    det.C.inertia_kg_m2 = [1.0, float(transverse[0]), float(transverse[1])]
    pk = package_mass_properties(det)
    return pk.I_x - 1.0, pk.I_t


def inertia_for_ratio(cfg: Config, ratio, transverse: Sequence[float]):
    """C's I_x [kg m²] that gives the package the inertia ratio I_x/I_t = ``ratio`` (scalar or array)."""
    rest, It = _package_split(cfg, transverse)
    return np.asarray(ratio, float) * It - rest


def ratio_range(cfg: Config, transverse: Sequence[float]) -> tuple:
    """The package ratios I_x/I_t that C's I_x bounds reach, at most 0.999 (a minor-axis package)."""
    rest, It = _package_split(cfg, transverse)
    lo, hi = cfg.design.inertia_C_min_kg_m2[0], cfg.design.inertia_C_max_kg_m2[0]
    return (lo + rest) / It, min((hi + rest) / It, 0.999)


def _precession_per_spin(cfg: Config, I_Cx: np.ndarray, transverse) -> np.ndarray:
    """λ/f_s from the closed form for each of C's I_x values (λ is proportional to the spin rate)."""
    det = copy.deepcopy(cfg.detector)
    out = []
    for I in np.asarray(I_Cx, float):
        det.C.inertia_kg_m2 = [float(I), float(transverse[0]), float(transverse[1])]
        pk = package_mass_properties(det)
        out.append(precession_formula(pk.I_spin, pk.I_transverse, 1.0).body_frame_rad_s)
    return np.array(out)


def design_space_map(cfg: Config, transverse: Sequence[float], *, spin_range: Optional[Sequence[float]] = None,
                     ratios: Optional[Sequence[float]] = None, points: Optional[Sequence[int]] = None,
                     nodes: Optional[Sequence[int]] = None,
                     progress: Optional[Callable[[str], None]] = None) -> dict:
    """The margin map over (f_s, I_x/I_t) for C's transverse moments ``transverse`` (I_y, I_z).

    Defaults: ``spin_range`` = ``design.spin_rate_hz_range``, ``ratios`` = :func:`ratio_range`, ``points`` =
    ``design.map_points``, ``nodes`` = ``design.map_nodes``.  Returns plain arrays: ``spin_rate_hz`` (n_s,),
    ``ratio`` (n_r,), ``inertia_C_x_kg_m2`` (n_r,), ``lambda_over_fs`` (n_r,), ``margin_bins`` and ``paper_margin_bins`` (n_s, n_r) in
    bins of ``modes.record_length_s``, ``feasible`` (n_s, n_r) (minor-axis package, C's triangle inequality,
    interpolated torsion modes above ``design.min_torsion_hz``, no resonance of
    :func:`~eptest_drake.analysis.design.resonance_violation` (``resonant``), the modes' paper condition
    (``paper_condition_ok``): what :func:`~eptest_drake.analysis.design.evaluate_design` excludes), ``torsion_hz`` (n_s, n_r) the lowest
    interpolated torsion mode, ``resonances`` [(p, q)] with λ/f_s = p/q inside the map, ``record_length_s``,
    ``node_spin_rate_hz`` and ``node_ratio``.
    """
    d = cfg.design
    transverse = [float(v) for v in transverse]
    s_lo, s_hi = spin_range if spin_range is not None else d.spin_rate_hz_range
    r_lo, r_hi = ratios if ratios is not None else ratio_range(cfg, transverse)
    n_s, n_r = points if points is not None else d.map_points
    k_s, k_r = nodes if nodes is not None else d.map_nodes
    spins, rs = np.linspace(s_lo, s_hi, int(n_s)), np.linspace(r_lo, r_hi, int(n_r))
    node_s, node_r = np.linspace(s_lo, s_hi, int(k_s)), np.linspace(r_lo, r_hi, int(k_r))
    if progress:
        progress(f"design: design-space map, {k_s * k_r} Drake linearisations for the elastic modes")
    elastic, torsion = [], []
    for f in node_s:
        for I in inertia_for_ratio(cfg, node_r, transverse):
            ev = evaluate_design(cfg, DesignPoint(float(f), (float(I), *transverse)))
            if not ev.elastic:
                raise RuntimeError(f"design space: no elastic modes at the node f_s = {f:g} Hz, I_x = {I:g} kg m^2 "
                                   f"({ev.violations}); narrow design.spin_rate_hz_range or the I_x bounds")
            elastic.append([fe for _, fe in ev.elastic])
            torsion.append(min(ev.torsion_hz))
    n_el = len(elastic[0])
    if any(len(e) != n_el for e in elastic):
        raise RuntimeError("design space: the number of elastic modes changes across the map's nodes")
    E = np.array(elastic).reshape(int(k_s), int(k_r), n_el)
    Tq = np.array(torsion).reshape(int(k_s), int(k_r))
    S, R = np.meshgrid(spins, rs, indexing="ij")
    pts = np.column_stack([S.ravel(), R.ravel()])
    method = "cubic" if min(k_s, k_r) >= 4 else "linear"
    fe = np.stack([RegularGridInterpolator((node_s, node_r), E[..., k], method=method)(pts) for k in range(n_el)])
    tors = RegularGridInterpolator((node_s, node_r), Tq, method=method)(pts).reshape(S.shape)
    I_Cx = inertia_for_ratio(cfg, rs, transverse)
    lam_per_fs = _precession_per_spin(cfg, I_Cx, transverse)
    lam = S * lam_per_fs[None, :]
    bases = np.vstack([S.ravel(), lam.ravel(), fe])
    lines, paper = design_line_sets(cfg, n_el)
    T = float(cfg.modes.record_length_s)
    tri = np.broadcast_to(I_Cx <= transverse[0] + transverse[1], S.shape)
    # what the exact evaluation excludes besides: a precession harmonic m λ near a multiple of f_s, and the modes'
    # paper condition (no elastic mode or harmonic of λ within modes.flag_within_bins of f_s or 2 f_s)
    resonant = resonance_violation(cfg, S, lam) > 0
    pm = margin_many(paper_condition_lines(cfg, n_el), bases).reshape(S.shape)
    paper_ok = pm * T > float(cfg.modes.flag_within_bins)
    feasible = (R < 1.0) & tri & (tors >= d.min_torsion_hz) & ~resonant & paper_ok
    return {"spin_rate_hz": spins, "ratio": rs, "inertia_C_x_kg_m2": I_Cx,
            "margin_bins": margin_many(lines, bases).reshape(S.shape) * T,
            "paper_margin_bins": margin_many(paper, bases).reshape(S.shape) * T,
            "feasible": feasible, "resonant": resonant, "paper_condition_ok": paper_ok, "torsion_hz": tors,
            "record_length_s": T,
            "lambda_over_fs": lam_per_fs,
            "resonances": rational_resonances(int(d.precession_order), float(lam_per_fs.min()),
                                              float(lam_per_fs.max())),
            "node_spin_rate_hz": node_s, "node_ratio": node_r, "transverse_kg_m2": transverse}


def design_cuts(cfg: Config, point: DesignPoint, n: int = 41) -> dict:
    """Exact 1-D cuts of the design space through ``point`` (each design by :func:`evaluate_design`): the margin
    against the spin rate over ``design.spin_rate_hz_range`` at the point's inertia, and against the package
    ratio I_x/I_t over :func:`ratio_range` (C's I_x varied) at the point's spin rate.  Returns
    ``{"spin": {"x", "margin_bins", "paper_margin_bins", "feasible"}, "ratio": {…}}`` (lists)."""
    transverse = point.inertia_C_kg_m2[1:]
    out = {}
    spins = np.linspace(*cfg.design.spin_rate_hz_range, int(n))
    rs = np.linspace(*ratio_range(cfg, transverse), int(n))
    cuts = {"spin": [(DesignPoint(float(f), point.inertia_C_kg_m2), float(f)) for f in spins],
            "ratio": [(DesignPoint(point.spin_rate_hz, (float(I), *transverse)), float(r))
                      for I, r in zip(inertia_for_ratio(cfg, rs, transverse), rs)]}
    for name, pts in cuts.items():
        evs = [evaluate_design(cfg, p) for p, _ in pts]
        out[name] = {"x": [x for _, x in pts], "margin_bins": [e.margin_bins for e in evs],
                     "paper_margin_bins": [e.paper_margin_bins for e in evs], "feasible": [e.feasible for e in evs]}
    return out
