"""The report, built on a reduced configuration (conftest.REDUCED_REPORT); its tables are checked against the
analyses' JSON, its links, marks and provenance against what they point at."""

import html as html_text
import json
import re

import pytest
import yaml
from conftest import REDUCED_REPORT

from eptest_drake.app import jsonio
from eptest_drake.app.golden import compare_to_golden, headline_from_results
from eptest_drake.app.page import FAIL, PASS, slug
from eptest_drake.app.report_sections import fmt
from eptest_drake.config import default_config


@pytest.fixture(scope="module")
def report(reduced_report):
    return reduced_report


def _table_after(md: str, heading: str) -> list[list[str]]:
    """The first table after ``heading``, without its header and rule."""
    block = []
    for ln in md.split(heading, 1)[1].splitlines():
        if ln.startswith("|"):
            block.append([c.strip() for c in ln.strip("|").split("|")])
        elif block:
            break
    return block[2:]


def test_files_exist(report):
    for name in ("report.html", "report.md", "report.json", "config.yaml", "gravity/fig4_forces.png",
                 "similarity/fig6_similarity.png", "modes/fig9_modes.png", "simulate/fig10_dy_time.png",
                 "simulate/fig11_spectrum.png", "simulate/fig12_zoom.png", "budget/fig_budget.png",
                 "design/fig_design_space.png", "design/fig_design_cuts.png"):
        assert (report / name).stat().st_size > 0, name
    html = (report / "report.html").read_text()
    for img in re.findall(r"<img src='([^']+)'", html):
        assert (report / img).exists(), img


def test_gravity_table_matches_json(report):
    md = (report / "report.md").read_text()
    g = json.loads((report / "gravity" / "gravity.json").read_text())
    rows = _table_after(md, "## Capsule gravity")
    assert len(rows) >= len(g["orders"])
    for row, o in zip(rows, g["orders"]):
        assert int(row[0]) == o["order"]
        assert float(row[3]) == pytest.approx(o["P1_accel_g"], rel=1e-3, abs=1e-300)


def test_paper_table_matches_headline_json(report):
    md = (report / "report.md").read_text()
    rep = json.loads((report / "report.json").read_text())
    rows = _table_after(md, "## The paper's numbers against ours")
    by_name = {r[0]: r for r in rows}
    for h in rep["headline"]:
        if by_name[h["name"]][3] == "unreachable":             # the falls-needed row's 0
            assert h["unit"] == "falls" and h["ours"] == 0
            continue
        assert float(by_name[h["name"]][3]) == pytest.approx(h["ours"], rel=1e-5)


def test_budget_and_modes_tables_match_json(report):
    md = (report / "report.md").read_text()
    b = json.loads((report / "budget" / "budget.json").read_text())
    rows = _table_after(md, "## Error budget at the signal frequency")
    for row, t in zip(rows, b["terms"]):
        assert row[0] == t["term"] and float(row[1]) == pytest.approx(t["eta_equiv"], rel=1e-3, abs=1e-300)
    cm = b["common_mode"]                  # the common-mode section: each mismatch's sensitivity and allowance
    rows = _table_after(md, "Common-mode rejection at f_s")
    assert [r[0] for r in rows] == [r["name"] for r in cm["requirements"]]
    for row, r in zip(rows, cm["requirements"]):
        assert float(row[2]) == pytest.approx(r["dT_ddelta"], rel=1e-3, abs=1e-300)
    m = json.loads((report / "modes" / "modes.json").read_text())
    rows = _table_after(md, "## Detector modes")
    assert [r[1] for r in rows[:len(m["modes"])]] == [x["label"] for x in m["modes"]]


def test_campaign_section_matches_json(report):
    """The campaign section quotes the campaign's JSON: its falls, combined estimate, η_95 and noise at f_s."""
    md = " ".join((report / "report.md").read_text().split())
    c = json.loads((report / "campaign" / "campaign.json").read_text())
    assert c["n_falls"] == 2 and c["noise_on"]
    assert f"The campaign reaches η = {fmt(c['eta_95'], 3)} at 95 %" in md
    assert f"combined η̂ = {fmt(c['combined']['eta_estimate'], 3)} ± {fmt(c['combined']['eta_uncertainty'], 3)}" in md
    assert f"{fmt(c['noise']['total_g_per_rthz_at_fs'], 3)} g/√Hz" in md


def test_design_table_matches_json(report):
    md = (report / "report.md").read_text()
    d = json.loads((report / "design" / "design.json").read_text())
    sim = json.loads((report / "simulate" / "peaks.json").read_text())
    rows = {r[0]: r[1:] for r in _table_after(md, "## Design: spin rate and package inertia")}
    assert float(rows["spin rate f_s [Hz]"][1]) == pytest.approx(d["spin_rate_hz"], rel=1e-5)
    assert float(rows["margin, whole line set [bins]"][0]) == pytest.approx(d["default_margin_bins"], rel=1e-3)
    assert float(rows["margin, whole line set [bins]"][1]) == pytest.approx(d["margin_bins"], rel=1e-3)
    assert float(rows["EP estimate η̂ (a full fall)"][0]) == pytest.approx(sim["eta_estimate"], rel=1e-3)
    assert float(rows["EP estimate η̂ (a full fall)"][1]) == pytest.approx(d["confirmed"]["eta_estimate"], rel=1e-3)


def test_contents_link_every_heading_and_figures_link_their_files(report):
    html = (report / "report.html").read_text()
    heads = re.findall(r"<h[23] id='([^']+)'>([^<]+)</h[23]>", html)
    assert len(heads) >= 10
    nav = html.split("<nav>", 1)[1].split("</nav>", 1)[0]
    for anchor, text in heads:
        assert anchor == slug(html_text.unescape(text)) and f"href='#{anchor}'" in nav
    figs = re.findall(r"<figure><a href='([^']+)'[^>]*><img src='([^']+)'", html)
    assert len(figs) >= 12       # Figures 4, 5, 6, 9, 10-12, the budget and the four sweeps
    for full, shown in figs:
        assert full == shown and (report / full).is_file()
    for stem in ("sweep_rate_error", "sweep_cm_offset", "sweep_inertia_ratio", "sweep_monte_carlo"):
        assert f"sweeps/{stem}.png" in [f for f, _ in figs]


def test_every_data_file_the_animation_and_the_docs_are_linked(report):
    html = (report / "report.html").read_text()
    hrefs = set(re.findall(r"<a href=['\"]([^'\"#]+)['\"]", html))
    data = {str(p.relative_to(report)) for p in report.rglob("*") if p.is_file()
            and p.suffix in (".json", ".csv", ".npz", ".yaml") and not {"sweep_store", "campaign_store"} & set(p.parts)}
    data.discard("reduced.yaml")         # the test's own input, not an output
    assert data <= hrefs, sorted(data - hrefs)
    assert "animation.html" in hrefs
    docs = {p.name for p in (report / "docs").glob("*.md")}
    assert docs and {f"docs/{d}" for d in docs} <= hrefs
    for h in hrefs:
        assert (report / h).is_file(), h


def test_pass_fail_marks_agree_with_the_golden_checks(report):
    rep = json.loads((report / "report.json").read_text())
    rows = {r["name"]: r for r in headline_from_results({k: json.loads((report / d / f).read_text())
                                                         for k, d, f in (("gravity", "gravity", "gravity.json"),
                                                                         ("similarity", "similarity",
                                                                          "similarity.json"),
                                                                         ("modes", "modes", "modes.json"),
                                                                         ("simulate", "simulate", "peaks.json"))})}
    marks = {r["name"]: r["mark"] for r in rep["paper_comparison"]}
    for name, r in rows.items():
        if r["paper_check"] is None:
            assert marks[name] in ("—", "≠ documented difference")
            continue
        failed = compare_to_golden([r], [dict(r, drift_rel=float("inf"))])     # only the paper check
        assert marks[name] == (FAIL if failed else PASS), name
    assert rep["failed"] == sum(m == FAIL for m in marks.values())
    md = (report / "report.md").read_text()
    assert md.count(PASS) == rep["passed"] and rep["passed"] >= 7


def test_provenance_in_the_page_and_every_json_file(report):
    html = (report / "report.html").read_text()
    cfg_text = (report / "config.yaml").read_text()
    prov = jsonio.provenance(cfg_text)
    assert prov["config_sha256"] in html and prov["versions"]["drake"] in html
    files = [p for p in report.rglob("*.json") if not {"sweep_store", "campaign_store"} & set(p.parts)]
    assert len(files) >= 8
    for p in files:
        d = json.loads(p.read_text(), parse_constant=lambda c: pytest.fail(f"{p}: {c} is not strict JSON"))
        assert d["provenance"]["config_sha256"] == prov["config_sha256"], p
        assert d["provenance"]["versions"] == prov["versions"], p


def _leaves(node, prefix=""):
    if isinstance(node, dict):
        return [kv for k, v in node.items() for kv in _leaves(v, f"{prefix}.{k}" if prefix else k)]
    return [(prefix, node)]


def test_the_configuration_section_marks_what_the_input_changed(report):
    """Every setting the reduced input sets to a value other than the default's (read off the default
    Config's attributes) is in the section's table and highlighted in the YAML; nothing else is."""
    md, page = (report / "report.md").read_text(), (report / "report.html").read_text()
    changed = []
    for key, value in _leaves(yaml.safe_load(REDUCED_REPORT)):
        d = default_config()
        for part in key.split("."):
            d = getattr(d, part)
        if (list(d) if isinstance(d, (list, tuple)) else d) != value:
            changed.append(key)
    rows = _table_after(md, "# Effective configuration")
    assert changed and sorted(r[0].strip("`") for r in rows) == sorted(changed)
    marked = [m for m in re.findall(r"<mark>([^<]*)</mark>", page) if not m.lstrip().startswith("- ")]
    assert len(marked) == len(changed)
    assert sorted(m.split(":")[0].strip() for m in marked) == sorted(k.rsplit(".", 1)[1] for k in changed)


def test_an_unreachable_goal_is_said_so_in_the_paper_table(report):
    """The falls-needed row: a number of falls, or "unreachable" where the golden rows carry 0 (no N reaches
    the goal within campaign.max_falls)."""
    rep = json.loads((report / "report.json").read_text())
    ours = next(r["ours"] for r in rep["paper_comparison"] if r["name"] == "campaign: falls the goal needs")
    row = next(r for r in _table_after((report / "report.md").read_text(), "# The paper's numbers against ours")
               if r[0] == "campaign: falls the goal needs")
    assert row[3] == ("unreachable" if ours == 0 else fmt(ours, 6))
