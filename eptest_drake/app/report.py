"""``eptest-drake report``: the main job.  Runs every analysis on the configuration and writes one page.

Outputs in ``out_dir``: a sub-directory per analysis (``gravity/``, ``similarity/``, ``modes/``, ``simulate/``,
``budget/``, ``sweeps/``) with its own figures and data, and ``report.html`` + ``report.md`` holding every
figure, the table of the paper's numbers against ours (the same rows as the golden file), the derived
requirements, the error budget and the effective configuration; ``animation.html`` is a static Meshcat
recording of the fall (self-contained, works offline).
"""

import html
import json
import time
from pathlib import Path

import numpy as np

from eptest_drake.analysis.linear_analysis import linear_analysis as analyse_modes
from eptest_drake.config import Config, dump_config

from .animation import write_animation
from .commands.budget import run as run_budget
from .commands.gravity import run as run_gravity
from .commands.modes import run as run_modes
from .commands.similarity import run as run_similarity
from .commands.simulate import run as run_simulate
from .commands.sweep import run as run_sweep
from .golden import headline_from_results
from .report_map import map_section

__all__ = ["run", "Page"]


class Page:
    """A document built once and rendered both as Markdown and as standalone HTML."""

    def __init__(self, title: str):
        self.title = title
        self.blocks = []

    def h(self, level: int, text: str):
        self.blocks.append(("h", level, text))

    def p(self, text: str):
        self.blocks.append(("p", text))

    def table(self, header: list, rows: list):
        self.blocks.append(("table", header, rows))

    def image(self, path: str, caption: str):
        self.blocks.append(("img", path, caption))

    def pre(self, text: str):
        self.blocks.append(("pre", text))

    def markdown(self) -> str:
        out = [f"# {self.title}", ""]
        for b in self.blocks:
            if b[0] == "h":
                out += ["#" * (b[1] + 1) + " " + b[2], ""]
            elif b[0] == "p":
                out += [b[1], ""]
            elif b[0] == "table":
                out.append("| " + " | ".join(map(str, b[1])) + " |")
                out.append("|" + "---|" * len(b[1]))
                out += ["| " + " | ".join(str(c).replace("|", "/") for c in r) + " |" for r in b[2]]
                out.append("")
            elif b[0] == "img":
                out += [f"![{b[2]}]({b[1]})", "", f"*{b[2]}*", ""]
            elif b[0] == "pre":
                out += ["```", b[1].rstrip(), "```", ""]
        return "\n".join(out)

    def html(self) -> str:
        e = html.escape
        out = ["<!DOCTYPE html><html><head><meta charset='utf-8'>", f"<title>{e(self.title)}</title>",
               "<style>body{font-family:sans-serif;max-width:1100px;margin:auto;padding:1em}"
               "table{border-collapse:collapse;font-size:90%}td,th{border:1px solid #bbb;padding:3px 6px}"
               "img{max-width:100%}pre{background:#f4f4f4;padding:.5em;overflow:auto;font-size:80%}</style>",
               "</head><body>", f"<h1>{e(self.title)}</h1>"]
        for b in self.blocks:
            if b[0] == "h":
                out.append(f"<h{b[1] + 1}>{e(b[2])}</h{b[1] + 1}>")
            elif b[0] == "p":
                out.append(f"<p>{e(b[1])}</p>")
            elif b[0] == "table":
                out.append("<table><tr>" + "".join(f"<th>{e(str(c))}</th>" for c in b[1]) + "</tr>")
                out += ["<tr>" + "".join(f"<td>{e(str(c))}</td>" for c in r) + "</tr>" for r in b[2]]
                out.append("</table>")
            elif b[0] == "img":
                out.append(f"<figure><img src='{e(b[1])}' alt='{e(b[2])}'><figcaption>{e(b[2])}</figcaption></figure>")
            elif b[0] == "pre":
                out.append(f"<pre>{e(b[1])}</pre>")
        out.append("</body></html>")
        return "\n".join(out)


def fmt(v, digits=4) -> str:
    """A number for a table: general format with ``digits`` significant digits; None as a dash."""
    if v is None:
        return "—"
    if isinstance(v, (int, float)):
        return f"{v:.{digits}g}"
    return str(v)


def _paper_table(page: Page, results: dict):

    rows = []
    for r in headline_from_results(results):
        check = {"rel": f"within {fmt(r['paper_tol'], 2)} relative", "below": "ours must be below",
                 "above": "ours must be above", None: "—"}[r["paper_check"]]
        rows.append([r["name"], r["unit"], fmt(r["paper"]), fmt(r["ours"], 6), check, r["source"]])
    page.table(["quantity", "unit", "paper", "ours", "comparison", "where it comes from"], rows)


def _requirements_table(page: Page, req: dict):
    ms = req["max_size"]["limiting"]
    page.table(["requirement", "ours", "paper", "note"], [
        ["largest proof-mass size (bounding diameter)", f"{fmt(ms['max_size_m'])} m (order {ms['order']})",
         "about 0.10 m", "hexadecapole ∝ L⁴ reaches the allocation"],
        ["ΔL/L (length, fixed density)", fmt(req["delta_L_over_L"]["tolerance"]), "< 1e-4",
         f"linear (exponent {fmt(req['delta_L_over_L']['exponent'])})"],
        ["ΔR/R", fmt(req["delta_R_over_R"]["tolerance"]), "—", ""],
        ["second-moment mismatch (the paper's ΔM/M)", fmt(req["second_moment_mismatch"]["tolerance"]), "< 1e-4",
         "paper: δI/I = ΔM/M + k ΔL/L"],
        ["linear density gradient ΔM/M (about the CM)", fmt(req["density_gradient"]["tolerance"]), "—",
         f"quadratic here (worst axis {req['density_gradient']['worst_axis']})"],
        ["A/B pair: common scale for the differential", fmt(req["pair"]["scale_to_allocation"]), "—",
         f"differential P1 now {fmt(req['pair']['differential_P1_g'])} g"],
    ])
    page.p(f"Allocation per term: {fmt(req['allocation_g'])} g at the location {req['location_m']} m.")


def _animation(cfg, out_dir: Path):
    """animation.html from the simulate step's recorded states, or None (with the reason) if Meshcat fails."""


    data = np.load(out_dir / "simulate" / "fall.npz")
    try:
        return write_animation(cfg, data["t"], data["plant_state"], out_dir / "animation.html").name
    except (RuntimeError, OSError) as e:  # Meshcat needs a free local port; the report stands without it
        return f"not written: {' '.join(str(e).split())}"


def _simulation_sections(page: Page, results: dict, animation, out_dir: Path):
    sim = results["simulate"]
    page.h(1, "The fall (Figures 10-12) and the EP estimate")
    page.p(f"Duration {fmt(sim['duration_s'])} s, wall time {fmt(sim['wall_time_s'])} s. Injected η = "
           f"{fmt(sim.get('eta_injected'))}; estimate {fmt(sim['eta_estimate'])} ± {fmt(sim['eta_uncertainty'])}.")
    page.table(["frequency [Hz]", "amplitude of y_A − y_B [m]", "line", "linear prediction [Hz]"],
               [[fmt(p["frequency_hz"], 7), fmt(p["amplitude_m"]), p["label"], fmt(p.get("linear_frequency_hz"), 7)]
                for p in sim["peaks"]])
    for fig, cap in (("fig10_dy_time.png", "Figure 10: y_A − y_B in the body frame against time"),
                     ("fig11_spectrum.png", "Figure 11: amplitude spectrum of y_A − y_B"),
                     ("fig12_zoom.png", "Figure 12: zoom around the spin frequency")):
        page.image(f"simulate/{fig}", cap)
    if animation and animation.endswith(".html"):
        page.p(f"Animation of the fall (static Meshcat page, works offline): {animation}")
    else:
        page.p(f"Animation: {animation}")

    b = results["budget"]
    page.h(1, "Error budget at the signal frequency")
    page.table(["term", "accel [g]", "equivalent η", "source"],
               [[t["term"], fmt(t["accel_g"]), fmt(t["eta_equiv"]), t["source"]] for t in b["terms"]])
    page.p(f"Total (linear sum of the systematic terms, the capsule counted once, plus 1 σ noise): "
           f"{fmt(b['total_linear_eta'])}; RSS {fmt(b['total_rss_eta'])}; goal {fmt(b['goal_eta'])}: "
           f"{'met' if b['ok'] else 'NOT met'}. Largest white readout noise that fits in what the goal leaves: "
           f"{fmt(b['max_sensor_noise_m_per_rthz'])} m/√Hz. Closed-form upper bound of the Earth-gradient term: "
           f"{fmt(b['earth_gradient_closed_form']['eta_equiv'])} (η).")
    page.p(f"What each line of the η = 0 fall would leak into a plain {b['leakage_window']}-windowed lock-in at f_s "
           f"over {fmt(b['record_length_s'])} s (the least-squares EP fit models these lines instead):")
    page.table(["line", "frequency [Hz]", "amplitude [m]", "bins from f_s", "leakage factor", "leaked η"],
               [[r["label"], fmt(r["frequency_hz"], 6), fmt(r["amplitude_m"]), fmt(r["bins_from_fs"]),
                 fmt(r["leakage_factor"]), fmt(r["leaked_eta_equiv"])] for r in b["leakage"]])
    page.image("budget/fig_budget.png", "Error budget: each term as an equivalent η against the goal")

    sw = results["sweeps"]
    page.h(1, "Release tolerances (sweeps)")
    rate, cm = sw["rate_error"], sw["cm_offset"]
    bound = "" if rate.get("bounded") else " or more (the top of the grid passes: not bounded)"
    sig = rate.get("signal_frequency") or {}
    eos = rate.get("end_of_scale_reproducing_paper") or {}
    page.p(f"End-of-scale criterion (peak "
           f"|y_A − y_B| against budget.end_of_scale_m): largest tolerable release angular-rate error "
           f"{fmt(rate.get('max_tolerable_deg_s'))} deg/s{bound} (paper: about {fmt(rate.get('paper_deg_s'))} "
           f"deg/s, which would be the limit for an end of scale of {fmt(eos.get('m'))} m).  Content at f_s "
           f"against the η goal: {fmt(sig.get('interpolated_deg_s'))} deg/s (interpolated).  Largest tolerable CM "
           f"offset: {fmt(cm.get('interpolated_m', cm.get('max_tolerable_m')))} m (interpolated; most sensitive "
           f"along {cm.get('most_sensitive_direction')}).  {sw.get('n_cases', '?')} simulated falls.")
    for fig in sorted((out_dir / "sweeps").glob("*.png")):
        page.image(f"sweeps/{fig.name}", fig.stem.replace("_", " "))


def run(cfg: Config, out_dir, workers=None, scheduler=None, progress=lambda m: None) -> dict:
    """Run the analyses into sub-directories of ``out_dir`` and write report.html / report.md."""


    out_dir = Path(out_dir)
    t0 = time.perf_counter()

    modes = analyse_modes(cfg)  # the linear analysis, once: modes, the simulation's line labels and the budget
    steps = [
        ("gravity", lambda c, d, r: run_gravity(c, d, progress=progress)),
        ("similarity", lambda c, d, r: run_similarity(c, d, progress=progress)),
        ("modes", lambda c, d, r: run_modes(c, d, analysis=modes)),
        ("simulate", lambda c, d, r: run_simulate(c, d, progress=progress, modes=modes)),
        ("budget", lambda c, d, r: run_budget(c, d, progress=progress, gravity_result=r["gravity"],
                                              modes=modes)),
        ("sweeps", lambda c, d, r: run_sweep(c, d, workers=workers, scheduler=scheduler, progress=progress)),
    ]
    results, timing = {}, {}
    for i, (name, fn) in enumerate(steps, 1):
        progress(f"report step {i}/{len(steps)}: {name}")
        sub = out_dir / name
        sub.mkdir(parents=True, exist_ok=True)
        t = time.perf_counter()
        results[name] = fn(cfg, sub, results)
        timing[name] = time.perf_counter() - t
    progress("report: Meshcat animation of the fall")
    animation = _animation(cfg, out_dir)

    page = Page("eptest-drake report: EP test in an Einstein elevator")
    page.p("Every number below is computed by this run on the configuration at the end of the page.  The "
           "methods behind them are tested against closed forms, brute-force computations, conservation laws and "
           "the paper's values (tests/ and docs/ say which); the headline numbers are also held in "
           "eptest_drake/data/golden_headline.json.")
    page.h(1, "The paper's numbers against ours")
    _paper_table(page, results)

    page.h(1, "Capsule gravity (paper Figures 4, 5)")
    g = results["gravity"]
    page.table(["order", "force amplitude [N]", "torque amplitude [N m]", "P1 accel on y [g]"],
               [[r["order"], fmt(r["force_amplitude_N"]), fmt(r["torque_amplitude_Nm"]), fmt(r["P1_accel_g"])]
                for r in g["orders"]])
    page.p(f"Differential A − B P1 acceleration ({g['pair']['A']} vs {g['pair']['B']}): "
           f"{fmt(g['differential_P1_accel_g'])} g.")
    page.image("gravity/fig4_forces.png", "Figure 4: ordered forces and their spin harmonics at the worst location")
    page.image("gravity/fig5_torques.png", "Figure 5: ordered torques and their spin harmonics")
    map_section(page, results)

    page.h(1, "Similarity and proof-mass requirements (Table 1, Figure 6, Conclusions a-c)")
    s = results["similarity"]
    page.table(["potential order n", "inertia order m", "inertia ∝ M^", "accel ∝ M^", "accel ∝ L^ (measured)"],
               [[r["potential_order_n"], r["inertia_order_m"], fmt(r["inertia_exponent_M"]),
                 fmt(r["accel_exponent_M"]), fmt(r["measured_accel_exponent_L"], 10)] for r in s["table1"]])
    page.image("similarity/fig6_similarity.png", "Figure 6: acceleration ratio against mass ratio, equal density")
    _requirements_table(page, s["requirements"])

    page.h(1, "Detector modes, precession, commensurability (Figure 9)")
    m = results["modes"]
    page.table(["frequency [Hz]", "label"], [[fmt(r["frequency_hz"], 6), r["label"]] for r in m["modes"]])
    pre = m["precession"]
    c = m["commensurability"]
    page.p(f"Package: {pre['spinner']} spinner, {pre['direction']} precession; body-frame precession "
           f"λ = {fmt(pre['body_frame_hz'], 6)} Hz, inertial nutation {fmt(pre['inertial_nutation_hz'], 6)} Hz.")
    page.p(f"The paper's condition (no elastic mode, no harmonic of λ and no f_s ± nλ within "
           f"{fmt(c['flag_within_bins'])} bins of {fmt(c['bin_hz'])} Hz from f_s or 2 f_s): "
           f"{'holds' if c['paper_condition'] else 'FAILS'}; closest such line {c['paper_closest_line']['name']} "
           f"at {fmt(c['paper_closest_bins'])} bins.  The strict check over all {c['num_lines']} lines up to "
           f"combination order {c['combination_order']} flags {len(c['flagged'])}: closest "
           f"{c['closest_line']['name']} at {fmt(c['closest_bins'])} bins — difference tones of gyroscopically "
           f"split elastic pairs, which reach y_A − y_B only through second-order mixing of the two modes.")
    page.image("modes/fig9_modes.png", "Figure 9: natural frequencies with labels, f_s marked")

    _simulation_sections(page, results, animation, out_dir)

    page.h(1, "Effective configuration")
    page.pre(dump_config(cfg))
    page.p("Wall time per step [s]: " + ", ".join(f"{k} {v:.1f}" for k, v in timing.items()))

    (out_dir / "report.md").write_text(page.markdown(), encoding="utf-8")
    (out_dir / "report.html").write_text(page.html(), encoding="utf-8")
    (out_dir / "config.yaml").write_text(dump_config(cfg), encoding="utf-8")
    summary = {"report_html": str(out_dir / "report.html"), "report_md": str(out_dir / "report.md"),
               "wall_time_s": time.perf_counter() - t0, "step_wall_time_s": timing, "animation": animation,
               "headline": headline_from_results(results)}
    (out_dir / "report.json").write_text(json.dumps(summary, indent=1))
    progress(f"wrote {out_dir / 'report.html'} in {summary['wall_time_s']:.1f} s")
    return summary
