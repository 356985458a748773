"""Design exploration: the spin rate and the case's principal moments that keep every line of the spinning
detector furthest from the signal frequency f_s and from 2 f_s (the paper's design rule: "choose the moments of
inertia of the instrument package so that the precession frequency is non-commensurate with the spin frequency",
with a prograde, minor-axis spinner).

A design (:class:`DesignPoint`) is the spin rate f_s and C's principal moments (I_x, I_y, I_z); everything else
is the configuration's.  :func:`evaluate_design` (about 10 ms) takes the package's mass properties from the
core's closed form (a minor-axis package is required: its precession is prograde), then builds the detector
plant and linearises it with Drake at steady spin, exactly as ``eptest-drake modes`` does (the modes at spin
depend on the spin through the gyroscopic and centrifugal terms, and the common modes on C's inertia, so they are
recomputed per design); λ is the precession mode's frequency, the elastic modes and λ are the bases of the lines.
Constraints: a minor-axis package, C's moments obeying the triangle inequality, torsion modes at spin above
``design.min_torsion_hz``, no growing mode.  The margin (:mod:`~eptest_drake.analysis.margin`) is taken over the
modes' combination set (``modes.combination_order``) joined with the precession family of
``design.precession_order``; the *paper's lines* (the precession family and the elastic modes alone) give a
second margin, used only to choose among designs whose margins tie.

:func:`optimise_design` maximises the margin in bins of ``modes.record_length_s`` (for a given design the bins
scale with the record length, so the optimum is the same at every record length; the margin is reported at
each of ``design.record_lengths_s``) with scipy's seeded differential evolution over the free variables (a
bound with lo = hi fixes one), the default design as one member of the first population, then a bounded
Nelder–Mead refinement; the design returned is the best one evaluated, never worse than the default when the
default lies within the bounds.
"""

from __future__ import annotations

import copy
import dataclasses
import math
import time
from dataclasses import dataclass, field
from typing import Callable, Dict, List, Optional, Sequence, Tuple

import numpy as np
import scipy.optimize as so

from eptest_drake.config import Config, validate
from eptest_drake.model.package import package_mass_properties
from eptest_drake.systems.plant import build_detector_plant, release_state

from .accelerometer import template_response
from .budget_terms import g_local
from .line_leakage import base_amplitudes, leaked_eta
from .linearize import linearize_detector
from .margin import LineSet, line_set, margin
from .modes import modes_at_spin

__all__ = ["DesignPoint", "DesignEvaluation", "SearchResult", "default_point", "design_config",
           "validate_design_config", "design_line_sets", "evaluate_design", "search", "optimise_design"]

TWO_PI = 2.0 * math.pi
#: The search compares log10(leaked η) on this grid: a 1e-12 relative change of the linearisation moves a design's
#: value by ~1e-6 relative (measured: 1.4e-6 at the default), far below it, so the search's comparisons hold.
OBJECTIVE_QUANTUM = 1e-4
#: Growth rate [1/s] above which a mode at spin counts as unstable (the conservative linear model gives ~1e-14).
GROWTH_TOLERANCE = 1e-6


@dataclass(frozen=True)
class DesignPoint:
    """A design: ``spin_rate_hz`` [Hz] and C's principal moments ``inertia_C_kg_m2`` (I_x, I_y, I_z) [kg m²]."""
    spin_rate_hz: float
    inertia_C_kg_m2: Tuple[float, float, float]

    def to_dict(self) -> dict:
        return {"spin_rate_hz": float(self.spin_rate_hz), "inertia_kg_m2": [float(v) for v in self.inertia_C_kg_m2]}


def default_point(cfg: Config) -> DesignPoint:
    """The configured design: ``release.spin_rate_hz`` and ``detector.C.inertia_kg_m2``."""
    return DesignPoint(float(cfg.release.spin_rate_hz), tuple(float(v) for v in cfg.detector.C.inertia_kg_m2))


def design_config(cfg: Config, point: DesignPoint) -> Config:
    """A copy of ``cfg`` with the design's spin rate and C's principal moments (not validated)."""
    out = copy.deepcopy(cfg)
    out.release.spin_rate_hz = float(point.spin_rate_hz)
    out.detector.C.inertia_kg_m2 = [float(v) for v in point.inertia_C_kg_m2]
    return out


def validate_design_config(cfg: Config) -> None:
    """:func:`~eptest_drake.config.validate` for a design's configuration: the sweep's grid of factors on I_x
    belongs to the configured case, not to the design, so it is checked at 1 only."""
    validate(dataclasses.replace(cfg, sweep=dataclasses.replace(cfg.sweep, inertia_scale_Cx=[1.0])))


def design_line_sets(cfg: Config, n_elastic: int) -> Tuple[LineSet, LineSet]:
    """``(lines, paper_lines)``: the modes' combination set joined with the precession family, and the
    precession family with the elastic modes alone."""
    co, po = int(cfg.modes.combination_order), int(cfg.design.precession_order)
    return (line_set(n_elastic, co, po),
            line_set(n_elastic, co, po, combinations=False, precession=True, elastic=True))


def paper_condition_lines(cfg: Config, n_elastic: int) -> LineSet:
    """The lines of the modes' paper condition: the elastic modes and the harmonics of λ and f_s ± nλ to
    ``modes.combination_order``, none of which may lie within ``modes.flag_within_bins`` of f_s or 2 f_s."""
    return line_set(n_elastic, 0, int(cfg.modes.combination_order), combinations=False, precession=True,
                    elastic=True)


@dataclass
class DesignEvaluation:
    """What :func:`evaluate_design` found.  ``violations``: constraint name → amount (empty when feasible);
    ``package``: the package's ``I_x``, ``I_t`` [kg m²], ``ratio`` I_x/I_t and ``spinner``; ``precession_hz``
    λ; ``elastic``: ``[(label, f_hz)]`` at spin; ``torsion_hz``; ``margin_hz`` and ``paper_margin_hz`` with
    their closest lines ``{"name", "frequency_hz", "target"}``; ``record_length_s``: the bins' record."""
    point: DesignPoint
    violations: Dict[str, float]
    package: dict
    record_length_s: float
    precession_hz: float = float("nan")
    elastic: List[Tuple[str, float]] = field(default_factory=list)
    torsion_hz: List[float] = field(default_factory=list)
    margin_hz: float = 0.0
    closest_line: Optional[dict] = None
    paper_margin_hz: float = 0.0
    paper_closest_line: Optional[dict] = None
    leaked_eta: float = math.inf
    leak_line: Optional[dict] = None
    base_amplitudes_m: Optional[dict] = None

    @property
    def feasible(self) -> bool:
        return not self.violations

    @property
    def margin_bins(self) -> float:
        """The margin in bins of ``record_length_s`` (0 for an infeasible design)."""
        return float(self.margin_hz * self.record_length_s) if self.feasible else 0.0

    @property
    def paper_margin_bins(self) -> float:
        return float(self.paper_margin_hz * self.record_length_s) if self.feasible else 0.0

    def objective(self) -> float:
        """What the search minimises: log10 of the leaked η rounded to :data:`OBJECTIVE_QUANTUM` when feasible
        (so rounding-level differences between machines do not change the search's comparisons), else 1e3 +
        the summed violations (> any feasible value)."""
        if not self.feasible:
            return 1e3 + float(sum(self.violations.values()))
        return round(math.log10(max(self.leaked_eta, 1e-300)) / OBJECTIVE_QUANTUM) * OBJECTIVE_QUANTUM

    def to_dict(self, record_lengths_s: Sequence[float] = (), flag_within_bins: float = 0.0) -> dict:
        """JSON-able summary; the margin in bins at each of ``record_lengths_s`` and whether every one of them
        (and ``record_length_s``) reaches ``flag_within_bins``."""
        Ts = sorted({float(self.record_length_s), *map(float, record_lengths_s)})
        by_T = [{"record_length_s": T, "margin_bins": self.margin_hz * T if self.feasible else 0.0} for T in Ts]
        return {**self.point.to_dict(), "feasible": self.feasible, "violations": dict(self.violations),
                "package": dict(self.package), "precession_hz": self.precession_hz,
                "lambda_over_fs": self.precession_hz / self.point.spin_rate_hz,
                "torsion_hz": list(self.torsion_hz), "elastic_hz": [f for _, f in self.elastic],
                "record_length_s": self.record_length_s, "margin_bins": self.margin_bins,
                "margin_hz": self.margin_hz, "closest_line": self.closest_line,
                "paper_margin_bins": self.paper_margin_bins, "paper_closest_line": self.paper_closest_line,
                "margin_bins_by_record_length": by_T, "leaked_eta": self.leaked_eta, "leak_line": self.leak_line,
                "base_amplitudes_m": self.base_amplitudes_m,
                "meets_requirement": self.feasible and all(r["margin_bins"] >= flag_within_bins for r in by_T)}


def _package_checks(cfg: Config, point: DesignPoint) -> Tuple[dict, Dict[str, float]]:
    """The package's mass properties and the constraints that need no linearisation."""
    I = [float(v) for v in point.inertia_C_kg_m2]
    viol = {}
    tri = max(max(0.0, I[i] - I[(i + 1) % 3] - I[(i + 2) % 3]) / I[i] for i in range(3))
    if tri > 1e-12:
        viol["C_triangle_inequality"] = tri
    det = copy.deepcopy(cfg.detector)
    det.C.inertia_kg_m2 = I
    pk = package_mass_properties(det)
    package = {"I_x_kg_m2": pk.I_x, "I_t_kg_m2": pk.I_t, "ratio": pk.I_x / pk.I_t, "spinner": pk.spinner}
    if pk.spinner != "minor-axis":
        viol["minor_axis"] = (pk.I_spin - min(pk.I_transverse)) / min(pk.I_transverse) + 1e-3
    return package, viol


def resonance_violation(cfg: Config, f_s: float, lam: float) -> float:
    """How far inside the exclusion a design lies: max over m ≤ ``design.resonance_order`` and integers j ≥ 1 of
    (``design.resonance_exclusion_bins`` − T |m λ − j f_s|) / exclusion, 0 when none is closer (a line of the
    precession family |n f_s + m λ| lands on f_s or 2 f_s exactly when m λ is a multiple of f_s).  ``f_s`` and
    ``lam`` [Hz] may be arrays of one shape (the design-space map's grid): the result has that shape.

    Tested in: tests/test_design.py::test_design_space_map_agrees_with_the_exact_evaluation
    """
    d, T = cfg.design, float(cfg.modes.record_length_s)
    ex = float(d.resonance_exclusion_bins)
    f_s, lam = np.broadcast_arrays(np.asarray(f_s, dtype=float), np.asarray(lam, dtype=float))
    worst = np.zeros(f_s.shape)
    if ex > 0:
        for m in range(1, int(d.resonance_order) + 1):
            j = np.maximum(1.0, np.round(m * lam / f_s))
            worst = np.maximum(worst, (ex - T * np.abs(m * lam - j * f_s)) / ex)
    return float(worst) if worst.ndim == 0 else worst


def evaluate_design(cfg: Config, point: DesignPoint, *, lines: Optional[LineSet] = None,
                    paper_lines: Optional[LineSet] = None, perturb: float = 0.0) -> DesignEvaluation:
    """Evaluate one design (see the module docstring).  ``lines``/``paper_lines``: the line sets (default
    :func:`design_line_sets`); a reduced set restricts the margin and the leaked η to those lines.  ``perturb``:
    multiply every entry of the linearisation by 1 + perturb·r (r = ±1, seeded), a rounding-level test."""
    package, viol = _package_checks(cfg, point)
    T = float(cfg.modes.record_length_s)
    ev = DesignEvaluation(point=point, violations=viol, package=package, record_length_s=T)
    if viol:
        return ev
    c = design_config(cfg, point)
    dp = build_detector_plant(c.detector)
    lin = linearize_detector(dp, release_state(dp, c.release, steady=True))
    if perturb:
        r = np.where(np.random.default_rng(12345).random(lin.A_body.shape) < 0.5, -1.0, 1.0)
        lin = dataclasses.replace(lin, A_body=lin.A_body * (1.0 + perturb * r))
    spin = modes_at_spin(lin, "body")
    prec = [m for m in spin if m.label == "rigid-body precession"]
    if not prec:
        viol["precession_mode"] = 1.0
        return ev
    ev.precession_hz = float(prec[0].eigenvalue.imag) / TWO_PI
    ev.elastic = [(m.label, float(m.frequency_hz)) for m in spin if m.kind == "elastic"]
    tors = [f for lab, f in ev.elastic if "torsion" in lab] or [f for _, f in ev.elastic[:1]]
    ev.torsion_hz = tors
    d = cfg.design
    if tors and min(tors) < d.min_torsion_hz:
        viol["torsion_above_min"] = (d.min_torsion_hz - min(tors)) / max(d.min_torsion_hz, 1e-300)
    growth = max(float(m.eigenvalue.real) for m in spin)
    if growth > GROWTH_TOLERANCE:
        viol["stable"] = growth
    res = resonance_violation(cfg, point.spin_rate_hz, ev.precession_hz)
    if res > 0:
        viol["resonance"] = res
    if viol:
        return ev
    if lines is None or paper_lines is None:
        all_lines, paper = design_line_sets(cfg, len(ev.elastic))
        lines = all_lines if lines is None else lines
        paper_lines = paper if paper_lines is None else paper_lines
    bases = np.array([point.spin_rate_hz, ev.precession_hz] + [f for _, f in ev.elastic])
    labels = [lab for lab, _ in ev.elastic]
    for attr, ls in (("", lines), ("paper_", paper_lines)):
        m = margin(ls, bases)
        setattr(ev, f"{attr}margin_hz", m.hz)
        setattr(ev, f"{attr}closest_line", {"name": ls.line(m.index, bases, labels).name,
                                            "frequency_hz": m.frequency_hz, "target": m.target})
    # the modes' paper condition: no elastic mode, harmonic of λ or f_s ± nλ (to modes.combination_order)
    # within modes.flag_within_bins of f_s or 2 f_s
    pm = margin(paper_condition_lines(cfg, len(ev.elastic)), bases)
    flag = float(cfg.modes.flag_within_bins)
    if pm.hz * ev.record_length_s <= flag:
        viol["paper_condition"] = (flag - pm.hz * ev.record_length_s) / max(flag, 1e-300) + 1e-3
        return ev
    amp = base_amplitudes(c, dp, lin, spin)
    resp = abs(template_response(c, point.spin_rate_hz, ev.precession_hz)["y"])
    a_s = c.budget.eta_goal * g_local(c.simulation.altitude_m) * resp        # the EP signal at the goal [m]
    ell = float(d.nonlinearity_length_m)
    base_m = np.array([a_s, amp["precession_m"]] + amp["elastic_m"])
    depth = np.array([a_s / ell, amp["nutation_rate_ratio"] * package["I_t_kg_m2"] / package["I_x_kg_m2"]]
                     + [a / ell for a in amp["elastic_m"]])
    lk = leaked_eta(c, lines, bases, base_m, depth, resp)
    ev.leaked_eta = lk["eta"]
    i = int(np.argmax(lk["per_line_eta"]))
    ev.leak_line = {"name": lines.line(i, bases, labels).name, "frequency_hz": float(lk["frequency_hz"][i]),
                    "amplitude_m": float(lk["amplitude_m"][i]), "leaked_eta": float(lk["per_line_eta"][i])}
    ev.base_amplitudes_m = {"precession": amp["precession_m"], "elastic": amp["elastic_m"], "f_s": a_s}
    return ev


# ---------------------------------------------------------------------------------------------- search
@dataclass
class SearchResult:
    """``x`` the best point found, ``fun`` its value, ``nfev`` evaluations, ``history`` the best value after
    each generation, ``polished`` whether the Nelder–Mead refinement improved it."""
    x: np.ndarray
    fun: float
    nfev: int
    history: List[float]
    polished: bool


def search(fun: Callable[[np.ndarray], float], bounds: Sequence[Tuple[float, float]], *, seed: int, maxiter: int,
           popsize: int, x0: Optional[Sequence[float]] = None, polish_evaluations: int = 0,
           progress: Optional[Callable[[int, float], None]] = None) -> SearchResult:
    """Minimise ``fun`` over the box ``bounds`` with scipy's ``differential_evolution`` (seeded, Latin-hypercube
    start, ``x0`` as a member of the first population), then ``scipy.optimize.minimize(method="Nelder-Mead")``
    within the bounds for at most ``polish_evaluations`` evaluations.  ``progress(generation, best)``."""
    history: List[float] = []
    best = {"x": None, "f": math.inf, "n": 0}

    def f(x):
        v = float(fun(np.asarray(x, float)))
        best["n"] += 1
        if v < best["f"]:
            best["x"], best["f"] = np.array(x, float), v
        return v

    def cb(xk, convergence=None):
        history.append(best["f"])
        if progress:
            progress(len(history), best["f"])

    x0c = None if x0 is None else np.clip(np.asarray(x0, float), [b[0] for b in bounds], [b[1] for b in bounds])
    so.differential_evolution(f, bounds, seed=int(seed), maxiter=int(maxiter), popsize=int(popsize), tol=1e-3,
                              polish=False, init="latinhypercube", x0=x0c, callback=cb)
    de_best = best["f"]
    if polish_evaluations > 0 and best["x"] is not None:
        so.minimize(f, best["x"], method="Nelder-Mead", bounds=bounds,
                    options={"maxfev": int(polish_evaluations), "xatol": 1e-9, "fatol": 1e-9})
    return SearchResult(x=best["x"], fun=best["f"], nfev=best["n"], history=history, polished=best["f"] < de_best)


def _variables(cfg: Config) -> List[Tuple[str, float, float]]:
    """(name, lo, hi) of the design variables: spin rate, C's I_x and either one transverse moment
    (axisymmetric) or I_y and I_z."""
    d = cfg.design
    lo, hi = d.inertia_C_min_kg_m2, d.inertia_C_max_kg_m2
    v = [("spin_rate_hz", *d.spin_rate_hz_range), ("I_x", lo[0], hi[0])]
    v += [("I_t", lo[1], hi[1])] if d.axisymmetric else [("I_y", lo[1], hi[1]), ("I_z", lo[2], hi[2])]
    return [(n, float(a), float(b)) for n, a, b in v]


def _point(cfg: Config, values: Dict[str, float]) -> DesignPoint:
    if cfg.design.axisymmetric:
        return DesignPoint(values["spin_rate_hz"], (values["I_x"], values["I_t"], values["I_t"]))
    return DesignPoint(values["spin_rate_hz"], (values["I_x"], values["I_y"], values["I_z"]))


def _values(cfg: Config, p: DesignPoint) -> Dict[str, float]:
    I = p.inertia_C_kg_m2
    out = {"spin_rate_hz": p.spin_rate_hz, "I_x": I[0]}
    out.update({"I_t": 0.5 * (I[1] + I[2])} if cfg.design.axisymmetric else {"I_y": I[1], "I_z": I[2]})
    return out


def _key(e: DesignEvaluation) -> tuple:
    return (float(e.point.spin_rate_hz),) + tuple(float(v) for v in e.point.inertia_C_kg_m2)


def _distinct(evals: Sequence[DesignEvaluation], rel: float) -> List[DesignEvaluation]:
    """The designs of ``evals`` (in their order) that differ from every earlier kept one by more than ``rel``
    (relative) in some variable."""
    kept: List[DesignEvaluation] = []
    for e in evals:
        k = np.array(_key(e))
        if all(np.any(np.abs(k - np.array(_key(o))) > rel * np.abs(np.array(_key(o)))) for o in kept):
            kept.append(e)
    return kept


def tie_break(e: DesignEvaluation) -> tuple:
    """The rule among tied designs, largest first: the largest lowest torsion frequency at spin (the
    suspension's stiffest design, furthest from ``design.min_torsion_hz``), then the smaller leaked η, then
    the larger margin, then the design's variables (a total order: the choice never depends on the order the
    designs were found in)."""
    return (min(e.torsion_hz) if e.torsion_hz else -math.inf, -e.leaked_eta, e.margin_bins, _key(e))


def optimise_design(cfg: Config, *, lines: Optional[LineSet] = None, paper_lines: Optional[LineSet] = None,
                    progress: Optional[Callable[[str], None]] = None, objective: str = "leakage",
                    perturb: float = 0.0) -> dict:
    """Search the design space of ``cfg.design`` (see the module docstring).

    ``objective``: ``"leakage"`` (minimise the leaked η, :meth:`DesignEvaluation.objective`) or ``"margin"``
    (maximise the margin in bins, on the same quantised grid); ``perturb``: passed to :func:`evaluate_design`.
    Returns ``{"chosen": DesignEvaluation, "alternatives": [DesignEvaluation, …] (the distinct designs tied with
    the chosen one, by :func:`tie_break`, the chosen first), "default": DesignEvaluation, "default_within_bounds",
    "evaluations": [DesignEvaluation, …] (every distinct design evaluated, in order), "variables": [(name, lo,
    hi)], "free": [names], "history": best objective per generation, "nfev", "wall_s", "ms_per_design"}``.
    """
    d = cfg.design
    t0 = time.perf_counter()
    var = _variables(cfg)
    free = [(n, lo, hi) for n, lo, hi in var if hi > lo]
    fixed = {n: lo for n, lo, hi in var if hi <= lo}
    cache: Dict[tuple, DesignEvaluation] = {}

    def evaluate(p: DesignPoint) -> DesignEvaluation:
        key = (float(p.spin_rate_hz),) + tuple(float(v) for v in p.inertia_C_kg_m2)
        if key not in cache:
            cache[key] = evaluate_design(cfg, p, lines=lines, paper_lines=paper_lines, perturb=perturb)
        return cache[key]

    def score(e: DesignEvaluation) -> float:
        if objective == "margin" and e.feasible:
            return -round(e.margin_bins / OBJECTIVE_QUANTUM) * OBJECTIVE_QUANTUM
        return e.objective()

    def point_of(x) -> DesignPoint:
        return _point(cfg, {**fixed, **{n: float(v) for (n, _, _), v in zip(free, x)}})

    default = evaluate(default_point(cfg))
    dv = _values(cfg, default.point)
    inside = all(lo - 1e-12 <= dv[n] <= hi + 1e-12 for n, lo, hi in var) and (
        d.axisymmetric is False or default.point.inertia_C_kg_m2[1] == default.point.inertia_C_kg_m2[2])
    history: List[float] = []
    if free:
        def report(gen, best):
            history.append(best)
            if progress:
                progress(f"design: generation {gen}: best objective {best:.6g} ({len(cache)} designs)")

        search(lambda x: score(evaluate(point_of(x))), [(lo, hi) for _, lo, hi in free], seed=d.seed,
               maxiter=d.maxiter, popsize=d.popsize, x0=[dv[n] for n, _, _ in free] if inside else None,
               polish_evaluations=d.polish_evaluations, progress=report)
    else:
        evaluate(point_of([]))
    evals = list(cache.values())
    pool = [e for e in evals if e.feasible and (inside or e is not default)]
    if not pool:
        chosen, alternatives = default, [default]
    else:
        if objective == "margin":
            best = max(e.margin_bins for e in pool)
            ties = [e for e in pool if e.margin_bins >= best * (1.0 - d.tie_tolerance_rel)]
        else:
            best = min(e.leaked_eta for e in pool)
            ties = [e for e in pool if e.leaked_eta <= best * (1.0 + d.tie_tolerance_rel)]
        alternatives = _distinct(sorted(ties, key=tie_break, reverse=True), d.distinct_rel)
        chosen = alternatives[0]
    wall = time.perf_counter() - t0
    return {"chosen": chosen, "alternatives": alternatives, "default": default, "default_within_bounds": inside,
            "evaluations": evals, "variables": var, "free": [n for n, _, _ in free], "history": history,
            "nfev": len(evals), "wall_s": wall, "ms_per_design": 1e3 * wall / max(len(evals), 1)}
