"""The sections of the report page (:mod:`eptest_drake.app.report`), each built from the analyses' JSON results.

Every figure is shown from its file in the analysis's sub-directory and links to it (click to enlarge; with
``--format pdf`` the page shows the PNG beside each PDF and links the PDF).  The paper-vs-ours table marks each
comparison the paper allows: pass, FAIL, or a documented difference.
"""

from pathlib import Path

from .commands.sweep import figure_captions
from .figures import figure_format, figure_name
from .golden import headline_from_results
from .page import FAIL, PASS, Page

__all__ = ["fmt", "paper_rows", "paper_table", "figure", "gravity_section", "similarity_section",
           "modes_section", "simulation_section", "budget_section", "sweeps_section", "files_section"]


def fmt(v, digits=4) -> str:
    """A number for a table: general format with ``digits`` significant digits; None as a dash."""
    if v is None:
        return "—"
    if isinstance(v, bool):
        return str(v)
    if isinstance(v, (int, float)):
        return f"{v:.{digits}g}"
    return str(v)


def figure(page: Page, sub: str, stem: str, caption: str) -> None:
    """Show figure ``stem`` of sub-directory ``sub`` (in the format the run wrote) and link its full file."""
    full = f"{sub}/{figure_name(stem)}"
    shown = f"{sub}/{figure_name(stem, 'png')}" if figure_format() == "pdf" else full
    page.image(shown, caption, full)


def _mark(check, paper, ours, tol) -> str:
    if check is None or paper is None or ours is None:
        return "—"
    ok = {"rel": lambda: abs(ours / paper - 1) <= tol, "below": lambda: ours < paper,
          "above": lambda: ours > paper}[check]()
    return PASS if ok else FAIL


def paper_rows(results: dict) -> list[dict]:
    """The rows of the paper-vs-ours table: the golden file's headline numbers, plus what the paper states about
    the precession, the commensurability and the release-rate tolerance (compared with the modes and sweeps)."""
    rows = [dict(r, kind="number") for r in headline_from_results(results)]
    pre = results["modes"]["precession"]
    c = results["modes"]["commensurability"]
    rows.append(dict(name="rigid-body character of the package", unit="", paper="minor-axis spinner, prograde",
                     ours=f"{pre['spinner']} spinner, {pre['direction']}", kind="text",
                     ok=(pre["spinner"], pre["direction"]) == ("minor-axis", "prograde"),
                     source="paper 'Numerical cases': 'a minor-inertia-axis spinner that exhibits a prograde "
                            "precession'"))
    rows.append(dict(name="no precession harmonic or elastic mode at the spin frequency", unit="",
                     paper="non-commensurate", ours="holds" if c["paper_condition"] else "fails", kind="text",
                     ok=bool(c["paper_condition"]),
                     source=f"paper Conclusions; ours: no line within {fmt(c['flag_within_bins'])} bins of f_s or "
                            "2 f_s (eptest-drake modes)"))
    rate = (results.get("sweeps") or {}).get("rate_error") or {}
    tol = rate.get("max_tolerable_deg_s")
    if rate:
        rows.append(dict(name="largest tolerable release angular-rate error (end-of-scale criterion)",
                         unit="deg/s", paper=rate.get("paper_deg_s"), ours=tol, kind="number",
                         paper_check="above", paper_tol=None,
                         source="paper 'Numerical cases': conditions met for rate errors 'smaller than about "
                                "0.1 deg/s'; ours: the largest grid value that passes (eptest-drake sweep)"
                                + ("" if rate.get("bounded") else "; the whole grid passes")))
    return rows


def paper_table(page: Page, results: dict) -> list[dict]:
    """The table, and its rows with their marks (for report.json)."""
    rows, out = [], []
    for r in paper_rows(results):
        if r["kind"] == "text":
            mark = PASS if r["ok"] else FAIL
            check = "same statement"
            paper, ours = r["paper"], r["ours"]
        else:
            mark = _mark(r["paper_check"], r["paper"], r["ours"], r["paper_tol"])
            if mark == "—" and r["paper"] is not None:
                mark = "≠ documented difference"
            check = {"rel": f"within {fmt(r['paper_tol'], 2)} relative", "below": "ours must be below",
                     "above": "ours must be above", None: "—"}[r["paper_check"]]
            paper, ours = fmt(r["paper"]), fmt(r["ours"], 6)
            if r["unit"] == "falls" and r["ours"] == 0:          # the golden rows' 0: no number of falls
                ours = "unreachable"
        rows.append([r["name"], r["unit"], paper, ours, check, mark, r["source"]])
        out.append({"name": r["name"], "unit": r["unit"], "paper": r["paper"], "ours": r["ours"], "mark": mark})
    page.table(["quantity", "unit", "paper", "ours", "comparison", "result", "where it comes from"], rows)
    n_pass = sum(r["mark"] == PASS for r in out)
    n_fail = sum(r["mark"] == FAIL for r in out)
    page.p(f"{n_pass} comparisons pass, {n_fail} fail; '—': the paper states no number for it (ours is tracked by "
           "the golden file); '≠ documented difference': the paper's value is an estimate ours differs from, "
           "explained in the docs.")
    return out


def gravity_section(page: Page, g: dict) -> None:
    page.h(1, "Capsule gravity (paper Figures 4, 5)")
    page.table(["order", "force amplitude [N]", "torque amplitude [N m]", "P1 accel on y [g]"],
               [[r["order"], fmt(r["force_amplitude_N"]), fmt(r["torque_amplitude_Nm"]), fmt(r["P1_accel_g"])]
                for r in g["orders"]])
    page.p(f"Differential A − B P1 acceleration ({g['pair']['A']} vs {g['pair']['B']}): "
           f"{fmt(g['differential_P1_accel_g'])} g.")
    figure(page, "gravity", "fig4_forces", "Figure 4: ordered gravity accelerations on the proof mass (perfect and "
           "imperfect body) against the spin angle, and the spin harmonics of a_y; nothing below the measured "
           "numerical floor is drawn as data")
    figure(page, "gravity", "fig5_torques", "Figure 5: ordered gravity torques and the spin harmonics of τ_x, the "
           "component gravity.json reports (torque_x_harmonics_Nm)")


def similarity_section(page: Page, s: dict) -> None:
    page.h(1, "Similarity and proof-mass requirements (Table 1, Figure 6, Conclusions a-c)")
    page.table(["potential order n", "inertia order m", "inertia ∝ M^", "accel ∝ M^", "accel ∝ L^ (measured)"],
               [[r["potential_order_n"], r["inertia_order_m"], fmt(r["inertia_exponent_M"]),
                 fmt(r["accel_exponent_M"]), fmt(r["measured_accel_exponent_L"], 10)] for r in s["table1"]])
    figure(page, "similarity", "fig6_similarity", "Figure 6: acceleration ratio of each order against the mass "
           "ratio at equal density (lines: Table 1's laws; dots: computed on rescaled bodies); top: length ratio")
    req = s["requirements"]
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


def modes_section(page: Page, m: dict) -> None:
    page.h(1, "Detector modes, precession, commensurability (Figure 9)")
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
    figure(page, "modes", "fig9_modes", "Figure 9: natural frequencies at rest and at steady spin, labelled from "
           "the mode shapes; f_s, 2 f_s and λ marked")


def simulation_section(page: Page, sim: dict, animation: str) -> None:
    page.h(1, "The fall (Figures 10-12) and the EP estimate")
    page.p(f"Duration {fmt(sim['duration_s'])} s, wall time {fmt(sim['wall_time_s'])} s. Injected η = "
           f"{fmt(sim.get('eta_injected'))}; estimate {fmt(sim['eta_estimate'])} ± {fmt(sim['eta_uncertainty'])}.")
    page.table(["frequency [Hz]", "amplitude of y_A − y_B [m]", "line", "linear prediction [Hz]"],
               [[fmt(p["frequency_hz"], 7), fmt(p["amplitude_m"]), p["label"], fmt(p.get("linear_frequency_hz"), 7)]
                for p in sim["peaks"]])
    for stem, cap in (("fig10_dy_time", "Figure 10: y_A − y_B in the case frame C against time, and the "
                                        "equivalent differential acceleration ω0² (y_A − y_B)"),
                      ("fig11_spectrum", "Figure 11: amplitude spectrum of y_A − y_B on a log-frequency axis; "
                                         "every identified line and elastic mode labelled"),
                      ("fig12_zoom", "Figure 12: zoom around the spin frequency with λ and its combinations, the "
                                     "η goal's level at f_s and the resolution 1/T"),
                      ("fig13_fit_residual", "The line fit's residual spectrum (LPSD) against the readout-noise "
                                             "model, with the fit's χ²")):
        figure(page, "simulate", stem, cap)
    q = sim.get("line_fit")
    if q:
        page.p(f"Line fit: {q['n_parameters']} parameters, residual RMS {fmt(q['residual_rms_m'])} m; " + (
            f"χ² = {fmt(q['chi2'])} for {q['dof']} degrees of freedom (χ²/dof = {fmt(q['chi2_reduced'])}, "
            f"p = {fmt(q['p_value'])}) against the readout-noise model." if q["chi2"] is not None else
            "no readout noise configured, so no χ² (the residual is the model's own error)."))
    if animation.endswith(".html"):
        page.p(f"{Page.link(animation, 'Animation of the fall')}: a static Meshcat page (works offline) drawing "
               "the capsule, the case C and the proof masses A and B from the recorded states; it opens with the "
               "camera on the detector.")
    else:
        page.p(f"Animation: {animation}")


def budget_section(page: Page, b: dict) -> None:
    page.h(1, "Error budget at the signal frequency")
    page.table(["term", "equivalent η, nominal release", "σ (η)", "95 % over the releases", "max over the releases",
                "source"],
               [[t["term"], fmt(t["eta_equiv"]), fmt(t["sigma_eta"]), fmt(t.get("eta_95_over_releases")),
                 fmt(t.get("eta_max_over_releases")), t["source"]] for t in b["terms"]])
    tc = b.get("earth_gradient_tilt_closed_form", {})
    if tc:
        page.p(f"Over {b['releases']['n_releases']} releases of the campaign's distributions (each term's dependence "
               f"on the spin phase from {b['releases']['n_falls']} falls at three phases): the systematic sum reaches "
               f"{fmt(b['total_95_over_releases_eta'])} at 95 % (binding term: {b['binding_term']}).  Release tilt: "
               f"{tc['note']}; closed form {tc['formula']}, its 95 % over the same releases "
               f"{fmt(tc['eta_95_over_releases'])}.")
    page.p(f"Total at the nominal release (signed sum of the systematic terms, the capsule counted once): "
           f"{fmt(b['total_eta'])} ± {fmt(b['total_sigma_eta'])} (noise included); upper bound over the releases "
           f"{fmt(b['total_upper_95_eta'])}; goal "
           f"{fmt(b['goal_eta'])}: {'met ' + PASS if b['ok'] else 'NOT met ' + FAIL}. Worst case (linear sum of "
           f"the magnitudes): {fmt(b['total_linear_eta'])}. Largest white readout noise that fits in what the goal "
           f"leaves: {fmt(b['max_sensor_noise_m_per_rthz'])} m/√Hz. Closed-form upper bound of the "
           f"Earth-gradient term: {fmt(b['earth_gradient_closed_form']['eta_equiv'])} (η).")
    cm = b.get("common_mode")
    if cm:
        page.p(f"Common-mode rejection at f_s: the differential output per unit common-mode output |T| = "
               f"{fmt(cm['cmrr_at_fs'])} (a rejection of {fmt(cm['rejection'])}; GiZero quotes "
               f"{fmt(cm['reference_cmrr'])}), measured in the Diagram with a force on the case "
               f"{fmt(cm['diagram_cmrr_at_fs'])}.  Common-mode accelerations: the capsule's pull on the case "
               f"relative to the proof masses {fmt(cm['case_pull_g'])} g (× m_C/M: {fmt(cm['case_pull_common_mode_g'])} "
               f"g) and the residual drag {fmt(cm['drag_g'])} g (an assumption); the term {fmt(cm['eta_equiv'])} (η) "
               f"for the configured detector, {fmt(cm['eta_95'])} at 95 % over the mismatch draws (allocation "
               f"{fmt(cm['allocation_eta'])}).")
        page.table(["B-vs-A mismatch", "unit", "|∂T/∂δ| at f_s", "95 % of the configured spread",
                    "allowed alone for the allocation"],
                   [[r["name"], r["unit"], fmt(r["dT_ddelta"]), fmt(r["spread_95"]), fmt(r["allowed"])]
                    for r in cm["requirements"]])
    for w in b.get("warnings", []):
        page.p(f"Warning: {w}")
    page.p(f"What each line of the η = 0 fall would leak into a plain {b['leakage_window']}-windowed lock-in at f_s "
           f"over {fmt(b['record_length_s'])} s (the least-squares EP fit models these lines instead):")
    page.table(["line", "frequency [Hz]", "amplitude [m]", "bins from f_s", "leakage factor", "leaked η"],
               [[r["label"], fmt(r["frequency_hz"], 6), fmt(r["amplitude_m"]), fmt(r["bins_from_fs"]),
                 fmt(r["leakage_factor"]), fmt(r["leaked_eta_equiv"])] for r in b["leakage"]])
    figure(page, "budget", "fig_budget", "Error budget: each term as the total counts it (the capsule once), as an "
           "equivalent η with its 1 σ error bar and 95 % upper bound, against the goal")
    figure(page, "budget", "fig_tilt_requirement", "The release-tilt term (Earth's gradient on the axial CM "
           "separation once the rate error tilts the spin axis): its joint requirement on the separation and the "
           "vertical rate error, against the one-at-a-time limits")


def sweeps_section(page: Page, sw: dict) -> None:
    page.h(1, "Release tolerances (sweeps)")
    rate, cm = sw["rate_error"], sw["cm_offset"]
    bound = {"bounded": "", "fails at every value": " (none on this grid: the smallest rate error already fails)"}.get(
        rate.get("verdict"), " or more (the top of the grid passes: not bounded)")
    sig = rate.get("signal_frequency") or {}
    eos = rate.get("end_of_scale_reproducing_paper") or {}
    page.p(f"End-of-scale criterion (peak "
           f"|y_A − y_B| against budget.end_of_scale_m): largest tolerable release angular-rate error "
           f"{fmt(rate.get('max_tolerable_deg_s'))} deg/s{bound} (paper: about {fmt(rate.get('paper_deg_s'))} "
           f"deg/s, which would be the limit for an end of scale of {fmt(eos.get('m'))} m).  Content at f_s "
           f"against the η goal: {fmt(sig.get('interpolated_deg_s'))} deg/s (interpolated).  Largest tolerable CM "
           f"offset: {fmt(cm.get('interpolated_m', cm.get('max_tolerable_m')))} m (interpolated; most sensitive "
           f"along {cm.get('most_sensitive_direction')}).  {sw.get('n_cases', '?')} simulated falls.")
    for stem, caption in figure_captions(sw).items():
        figure(page, "sweeps", stem, caption)


def _range(r) -> str:
    """``[low, high]`` of falls as text (None: not reachable within campaign.max_falls)."""
    return " to ".join("unreachable" if v is None else str(v) for v in r)


def campaign_section(page: Page, cp: dict) -> None:
    """The report's campaign section: the instrument's noise at f_s, the campaign's combined estimate, its
    systematic and statistical parts, η_95 and the falls the goal needs, and the three figures."""
    page.h(1, "A campaign of falls with the instrument's noise")
    nz, c, sy, st = cp["noise"], cp["combined"], cp["systematic"], cp["statistical"]
    need = cp["falls_needed_for_goal"]
    page.p(f"Instrument noise of the differential channel at f_s = {fmt(nz['f_s_hz'])} Hz (model, docs/noise.md): "
           f"{fmt(nz['total_g_per_rthz_at_fs'], 3)} g/√Hz ({fmt(nz['total_m_s2_per_rthz_at_fs'], 3)} m/s²/√Hz: "
           f"readout {fmt(nz['readout_m_s2_per_rthz_at_fs'], 3)}, Brownian force of A "
           f"{fmt(nz['thermal_A_m_s2_per_rthz_at_fs'], 3)} and of B {fmt(nz['thermal_B_m_s2_per_rthz_at_fs'], 3)}).  "
           f"{cp['n_falls']} full falls, each with its own release draws and noise, η injected = "
           f"{fmt(cp['eta_injected'])}: combined η̂ = {fmt(c['eta_estimate'], 3)} ± {fmt(c['eta_uncertainty'], 3)} "
           f"(random effects: between-fall σ τ = {fmt(c['tau_eta'], 3)}); systematic part common to all falls (the noise-free "
           f"reference fall at the distributions' centres, with the attitude-knowledge errors) "
           f"{fmt(sy['eta_bias'], 3)}, of which attitude {fmt(sy['attitude_bias_eta'], 3)}; statistical part per "
           f"fall {fmt(st['per_fall_sigma_eta'], 3)}.  The campaign reaches η = {fmt(cp['eta_95'], 3)} at 95 % "
           f"confidence ({cp['eta_95_method']}); the goal {fmt(cp['goal_eta'])} needs "
           + (f"{need} falls (95 % range {_range(cp['falls_needed_range'])})." if need else
              "more falls than campaign.max_falls, or cannot be reached past the systematic part."))
    for stem, caption in (("fig_campaign_eta", "Each fall's EP estimate with its 1σ error, the combined estimate "
                           "and the common bias."),
                          ("fig_campaign_sensitivity", "The η a campaign reaches at 95 % against its number of "
                           "falls, with the goal."),
                          ("fig_noise_asd", "The differential channel's noise model with its parts over one "
                           "noisy fall's measured spectrum (its lines).")):
        figure(page, "campaign", stem, caption)


_DATA_SUFFIXES = (".json", ".csv", ".npz", ".yaml")


def design_section(page: Page, design: dict, results: dict) -> None:
    """The report's design section: the design-space figure and cuts, and the chosen design against the
    default (the default's fall and budget from the report's own ``simulate`` and ``budget`` steps)."""
    c, dft, conf = design["chosen"], design["default"], design.get("confirmed") or {}
    sim, bud = results.get("simulate", {}), results.get("budget", {})
    cb = conf.get("budget") or {}

    def inertia(d):
        return ", ".join(fmt(v) for v in d["inertia_kg_m2"])

    page.h(1, "Design: spin rate and package inertia")
    page.p(f"The optimiser ({design['optimiser']['method']}, seed {design['optimiser']['seed']}, "
           f"{design['optimiser']['n_designs']} designs at {fmt(design['optimiser']['ms_per_design'], 3)} ms each) "
           f"maximises the distance, in bins of 1/T, of the closest line to f_s or 2 f_s over the whole line set, "
           f"within the configured bounds, for a minor-axis (prograde) package with its torsion modes above the "
           f"configured frequency.  Requirement: {fmt(design['flag_within_bins'])} bins at every listed record "
           f"length: {'met' if design['meets_requirement'] else 'NOT met'} by the chosen design.")
    rows = [["spin rate f_s [Hz]", fmt(dft["spin_rate_hz"], 6), fmt(c["spin_rate_hz"], 6)],
            ["C's principal moments [kg m²]", inertia(dft), inertia(c)],
            ["package I_x / I_t", fmt(dft["package"]["ratio"], 6), fmt(c["package"]["ratio"], 6)],
            ["λ / f_s", fmt(dft["lambda_over_fs"], 6), fmt(c["lambda_over_fs"], 6)],
            ["torsion modes at spin [Hz]", ", ".join(fmt(v, 5) for v in dft["torsion_hz"]),
             ", ".join(fmt(v, 5) for v in c["torsion_hz"])],
            ["margin, whole line set [bins]", fmt(dft["margin_bins"]), fmt(c["margin_bins"])],
            ["closest line", dft["closest_line"]["name"] if dft["closest_line"] else "—",
             c["closest_line"]["name"] if c["closest_line"] else "—"],
            ["margin, paper's lines [bins]", fmt(dft["paper_margin_bins"]), fmt(c["paper_margin_bins"])]]
    rows += [[f"margin at T = {fmt(a['record_length_s'])} s [bins]", fmt(a["margin_bins"]), fmt(b["margin_bins"])]
             for a, b in zip(dft["margin_bins_by_record_length"], c["margin_bins_by_record_length"])]
    rows += [["EP estimate η̂ (a full fall)", fmt(sim.get("eta_estimate")), fmt(conf.get("eta_estimate"))],
             ["its uncertainty", fmt(sim.get("eta_uncertainty")), fmt(conf.get("eta_uncertainty"))],
             ["budget total η, 95 % upper bound", fmt(bud.get("total_upper_95_eta")),
              fmt(cb.get("total_upper_95_eta")) if "refused" not in cb else "no budget: " + cb["refused"]]]
    page.table(["quantity", "default", "chosen"], rows)
    figure(page, "design", "fig_design_space", "Design space: margin over (spin rate, I_x/I_t), rational "
           "resonances λ/f_s = p/q as valleys, default and chosen designs marked")
    figure(page, "design", "fig_design_cuts", "Exact cuts through the chosen design")


def files_section(page: Page, out_dir: Path, animation: str, docs: list) -> None:
    """Links to every data file of every analysis, the animation and the documentation."""
    page.h(1, "Files")
    items = [(f"{d.name}/{f.name}", f"{d.name}/{f.name}", "")
             for d in sorted(p for p in out_dir.iterdir() if p.is_dir() and p.name != "docs")
             for f in sorted(d.iterdir()) if f.is_file() and f.suffix in _DATA_SUFFIXES]
    items += [("report.json", "report.json", "the headline table, provenance, wall times"),
              ("report.md", "report.md", "this page in Markdown"), ("config.yaml", "config.yaml",
                                                                   "the effective configuration")]
    if animation.endswith(".html"):
        items.append((animation, animation, "the animation of the fall"))
    page.links(items)
    page.h(2, "Documentation")
    if docs:
        page.p("Modelling assumptions with the paper's sections, and the numerical floors (copied from the "
               "source tree's docs/):")
        page.links([(f"docs/{name}", name, title) for name, title in docs])
    else:
        page.p("The documentation (docs/ of the source repository) is not installed with the package.")
