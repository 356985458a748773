"""The report, built on a reduced configuration; its tables are checked against the analyses' JSON."""

import json
import re

import pytest

from eptest_drake.app.cli import main

REDUCED = """
gravity:
  spin_angles: 32
  capsule: {n_nodes: 2000}
simulation:
  duration_s: 4.0
sweep:
  duration_s: 2.0
  rate_error_deg_s: [0.0, 1.0]
  rate_error_direction_deg: [0.0]
  cm_offset_m: [1e-6, 1e-4]
  cm_offset_directions: [[1.0, 0.0, 0.0]]
  inertia_scale_Cx: [1.0]
  mc_cases: 2
design: {maxiter: 2, popsize: 3, polish_evaluations: 0, map_points: [5, 6], map_nodes: [4, 4]}
"""


@pytest.fixture(scope="module")
def report(tmp_path_factory):
    out = tmp_path_factory.mktemp("report")
    cfg = out / "reduced.yaml"
    cfg.write_text(REDUCED)
    assert main(["--config", str(cfg), "--out", str(out), "report", "--workers", "1"]) == 0
    return out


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
        assert float(by_name[h["name"]][3]) == pytest.approx(h["ours"], rel=1e-5)


def test_budget_and_modes_tables_match_json(report):
    md = (report / "report.md").read_text()
    b = json.loads((report / "budget" / "budget.json").read_text())
    rows = _table_after(md, "## Error budget at the signal frequency")
    for row, t in zip(rows, b["terms"]):
        assert row[0] == t["term"] and float(row[2]) == pytest.approx(t["eta_equiv"], rel=1e-3, abs=1e-300)
    m = json.loads((report / "modes" / "modes.json").read_text())
    rows = _table_after(md, "## Detector modes")
    assert [r[1] for r in rows[:len(m["modes"])]] == [x["label"] for x in m["modes"]]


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
