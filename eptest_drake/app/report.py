"""``eptest-drake report``: the main job.  Runs every analysis on the configuration and writes one page.

Outputs in ``out_dir``: a sub-directory per analysis (``gravity/``, ``similarity/``, ``modes/``, ``simulate/``,
``budget/``, ``sweeps/``, ``design/``, ``campaign/``) with its own figures and data; ``report.html`` + ``report.md`` with a table of contents,
every figure (click to enlarge), the paper's numbers against ours with pass/fail marks, the requirements, the
error budget, links to every data file, the animation and the documentation (copied to ``docs/``), the
provenance and the effective configuration; ``report.json`` (the headline table with its marks, provenance,
wall times); ``animation.html``, a static Meshcat recording of the fall (self-contained, works offline, no server).

:func:`run` = :func:`compute` (the analyses) + :func:`write` (the page from their results), so a page can be
rebuilt from results already computed.
"""

import contextlib
import os
import time
from pathlib import Path

import numpy as np

from eptest_drake.analysis.linear_analysis import linear_analysis as analyse_modes
from eptest_drake.config import Config, dump_config
from eptest_drake.progress import advance
from eptest_drake.validation.resources import estimate as resource_estimate

from . import jsonio
from .animation import write_animation
from .commands.budget import run as run_budget
from .commands.campaign import run as run_campaign
from .commands.design import run as run_design
from .commands.gravity import run as run_gravity
from .commands.modes import run as run_modes
from .commands.similarity import run as run_similarity
from .commands.simulate import run as run_simulate
from .commands.sweep import run as run_sweep
from .golden import headline_from_results
from .config_section import config_section
from .outputs import write_bytes, write_text
from .page import FAIL, PASS, Page
from .report_map import map_section
from .report_resume import StepStore
from .report_sections import (
    fmt,
    budget_section,
    campaign_section,
    design_section,
    files_section,
    gravity_section,
    modes_section,
    paper_table,
    similarity_section,
    simulation_section,
    sweeps_section,
)
from .verdict import verdict, verdict_section

__all__ = ["run", "compute", "write", "Page", "STEPS", "DOCS_DIR", "step_costs"]

#: The analyses the report runs, in order (each writes into its own sub-directory).
STEPS = ("gravity", "similarity", "modes", "simulate", "budget", "sweeps", "design", "campaign")
#: The documentation of a source checkout (absent from an installed wheel).
DOCS_DIR = Path(__file__).resolve().parents[2] / "docs"


def _animation(cfg, out_dir: Path) -> str:
    """animation.html from the simulate step's recorded states: its name, or why it was not written."""
    data = np.load(out_dir / "simulate" / "fall.npz")
    try:
        return write_animation(cfg, data["t"], data["plant_state"], out_dir / "animation.html").name
    except (RuntimeError, OSError) as e:  # the report stands without it
        return f"not written: {' '.join(str(e).split())}"


def compute(cfg: Config, out_dir, workers=None, scheduler=None, progress=lambda m: None, noise: bool = True,
            resume=None) -> tuple:
    """Run the analyses of :data:`STEPS` into sub-directories of ``out_dir`` and the animation; return
    ``(results, step_wall_time_s, animation)`` (results: step name → its JSON result).  ``noise``: the campaign's
    falls carry the instrument's noise (the other steps run the configuration as it is).  ``resume``: a
    :class:`~eptest_drake.app.report_resume.StepStore` whose kept steps are reused and which records the
    steps that finish."""
    out_dir = Path(out_dir)
    modes = analyse_modes(cfg)  # the linear analysis, once: modes, the simulation's line labels and the budget
    runners = {
        "gravity": lambda c, d, r: run_gravity(c, d, progress=progress),
        "similarity": lambda c, d, r: run_similarity(c, d, progress=progress),
        "modes": lambda c, d, r: run_modes(c, d, analysis=modes),
        "simulate": lambda c, d, r: run_simulate(c, d, progress=progress, modes=modes),
        "budget": lambda c, d, r: run_budget(c, d, progress=progress, gravity_result=r["gravity"], modes=modes),
        "sweeps": lambda c, d, r: run_sweep(c, d, workers=workers, scheduler=scheduler, progress=progress),
        "design": lambda c, d, r: run_design(c, d, progress=progress, gravity_result=r["gravity"]),
        "campaign": lambda c, d, r: run_campaign(c, d, noise=noise, workers=workers, scheduler=scheduler,
                                                 progress=progress),
    }
    n = len(STEPS) + 1
    cost = step_costs(cfg, workers)
    total, done = sum(cost.values()), 0.0
    results, timing = {}, {}
    for i, name in enumerate(STEPS, 1):
        progress(f"report step {i}/{n}: {name}")
        advance(progress, "report", done, total, "est. s")
        sub = out_dir / name
        kept = resume.take(name, sub) if resume is not None else None
        if kept is not None:
            progress(f"report step {i}/{n}: {name}: kept from the interrupted run")
            results[name], timing[name] = kept
            continue
        sub.mkdir(parents=True, exist_ok=True)
        t = time.perf_counter()
        results[name] = runners[name](cfg, sub, results)
        timing[name] = time.perf_counter() - t
        if resume is not None:
            resume.done(name, results[name], timing[name])
        done += cost[name]
    progress(f"report step {n}/{n}: the animation of the fall (static Meshcat page)")
    advance(progress, "report", done, total, "est. s")
    t = time.perf_counter()
    animation = _animation(cfg, out_dir)
    timing["animation"] = time.perf_counter() - t
    advance(progress, "report", total, total, "est. s")
    return results, timing, animation


def step_costs(cfg: Config, workers=None) -> dict:
    """The estimated cost [s] of each report step (and of the animation), which the report's progress and ETA
    are weighted by: the resource estimate's CPU time of one fall, of the sweep and of the campaign (the last two
    over the workers), a fall for simulate, six for the budget (three falls at two steps), two and a search for
    the design, and fixed estimates for the short steps."""
    est = {e.part: e.cpu_s for e in resource_estimate(cfg)}
    w = max(1, int(workers or os.cpu_count() or 1))
    fall = est.get("one fall", 10.0)
    return {"gravity": est.get("the gravity analysis", 20.0), "similarity": 5.0, "modes": 5.0, "simulate": fall,
            "budget": 6.0 * fall, "sweeps": est.get("the sweep", 60 * fall) / w, "design": 30.0 + 2.0 * fall,
            "campaign": est.get("the campaign", 9 * fall) / w, "animation": 5.0}


def _copy_docs(out_dir: Path) -> list:
    """Copy the source tree's docs/*.md beside the page; [(file name, its first heading)]."""
    if not DOCS_DIR.is_dir():
        return []
    dest = out_dir / "docs"
    dest.mkdir(exist_ok=True)
    out = []
    for f in sorted(DOCS_DIR.glob("*.md")):
        write_bytes(dest / f.name, f.read_bytes())        # the one atomic writer, never through a link
        first = next((ln.lstrip("# ").strip() for ln in f.read_text(encoding="utf-8").splitlines()
                      if ln.startswith("#")), f.stem)
        out.append((f.name, first))
    return out


def _provenance_section(page: Page, prov: dict) -> None:
    page.h(1, "Provenance")
    v = prov["versions"]
    page.table(["what", "value"], [
        ["eptest-drake", v.get("eptest-drake")], ["git commit of the source", prov["git_commit"] or "— (not a git "
                                                                                                   "checkout)"],
        ["Drake", v.get("drake")], ["numpy", v.get("numpy")], ["scipy", v.get("scipy")],
        ["matplotlib", v.get("matplotlib")], ["dask", v.get("dask")],
        ["SHA-256 of the effective configuration (config.yaml)", prov["config_sha256"]],
        ["date (UTC)", prov["date_utc"]]])


def write(cfg: Config, out_dir, results: dict, timing: dict, animation: str, wall_time_s: float | None = None) -> dict:
    """Write report.html, report.md, report.json and config.yaml in ``out_dir`` from computed ``results``
    (every step of :data:`STEPS`); return the JSON-able summary (also in report.json)."""
    out_dir = Path(out_dir)
    text = dump_config(cfg)
    prov = jsonio.provenance(text)
    docs = _copy_docs(out_dir)
    page = Page("eptest-drake report: EP test in an Einstein elevator")
    page.p("Every number below is computed by this run on the configuration at the end of the page.  The "
           "methods behind them are tested against closed forms, brute-force computations, conservation laws and "
           "the paper's values (tests/ and docs/ say which); the headline numbers are also held in the golden "
           "file shipped with the package.  The paper: Lorenzini et al., \"Testing the Equivalence Principle in "
           "an Einstein Elevator: detector dynamics and gravity perturbations\".")
    page.p(f"Made by eptest-drake {prov['versions'].get('eptest-drake')} (commit {prov['git_commit'] or '—'}) "
           f"with Drake {prov['versions'].get('drake')} on {prov['date_utc']}; see Provenance.")
    v = verdict(results)
    verdict_section(page, v, fmt, PASS, FAIL)
    page.h(1, "The paper's numbers against ours")
    marks = paper_table(page, results)
    gravity_section(page, results["gravity"])
    map_section(page, results)
    similarity_section(page, results["similarity"])
    modes_section(page, results["modes"])
    simulation_section(page, results["simulate"], animation)
    budget_section(page, results["budget"])
    sweeps_section(page, results["sweeps"])
    design_section(page, results["design"], results)
    if "campaign" in results:
        campaign_section(page, results["campaign"])
    files_section(page, out_dir, animation, docs)
    _provenance_section(page, prov)
    config_section(page, text)
    page.p("Wall time per step [s]: " + ", ".join(f"{k} {v:.1f}" for k, v in timing.items()))
    write_text(out_dir / "report.md", page.markdown())
    write_text(out_dir / "report.html", page.html())
    write_text(out_dir / "config.yaml", text)
    summary = {"report_html": str(out_dir / "report.html"), "report_md": str(out_dir / "report.md"),
               "wall_time_s": wall_time_s, "step_wall_time_s": timing, "animation": animation,
               "verdict": v, "headline": headline_from_results(results), "paper_comparison": marks,
               "passed": sum(m["mark"].startswith("✓") for m in marks),
               "failed": sum(m["mark"].startswith("✗") for m in marks)}
    jsonio.write(out_dir / "report.json", summary, text)
    return summary


def run(cfg: Config, out_dir, workers=None, scheduler=None, progress=lambda m: None, noise: bool = True) -> dict:
    """Run the analyses into sub-directories of ``out_dir`` and write the page (:func:`compute`, :func:`write`);
    resumable: the steps an interrupted or failed run finished are kept and reused (:mod:`.report_resume`)."""
    out_dir = Path(out_dir)
    t0 = time.perf_counter()
    resume = StepStore(out_dir, cfg, noise)       # an interrupted run's finished steps are kept and reused
    resume.prepare()
    try:
        results, timing, animation = compute(cfg, out_dir, workers, scheduler, progress, noise=noise,
                                             resume=resume)
        summary = write(cfg, out_dir, results, timing, animation, wall_time_s=time.perf_counter() - t0)
    except BaseException as e:
        kept = resume.keep()
        with contextlib.suppress(AttributeError, TypeError):
            e.steps_kept = (kept, str(resume.root))          # named by the CLI's interrupt line
        raise
    resume.clear()
    progress(f"wrote {out_dir / 'report.html'} in {summary['wall_time_s']:.1f} s")
    return summary
