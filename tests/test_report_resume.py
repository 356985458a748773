"""A resumable ``report``: Ctrl-C (SIGINT to the process group) during its sweep step keeps the steps that
finished, leaves no empty step directory, no lock file and no page in the fresh ``--out``, and a rerun reuses the
kept steps (and the sweep store's cases) and writes the same page as an uninterrupted run."""

import json
import os
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from conftest import REDUCED_REPORT

from eptest_drake.app import outputs
from eptest_drake.app.golden import compare_to_golden
from eptest_drake.app.report_resume import RESUME_DIR

FINISHED = ["gravity", "similarity", "modes", "simulate", "budget"]


def _cli(cfg, out):
    return [sys.executable, "-m", "eptest_drake.app.cli", "--config", str(cfg), "--out", str(out), "report",
            "--workers", "1"]


def _headings(md: str) -> list:
    """The page's headings and the files it links."""
    return [ln for ln in md.splitlines() if ln.startswith("#")] + sorted(set(re.findall(r"\]\(([^)#]+)\)", md)))


@pytest.mark.slow
def test_an_interrupted_report_keeps_its_finished_steps_and_a_rerun_reuses_them(tmp_path, reduced_report):
    """The real thing on the reduced report (slow: a report's worth of computing, about 5 min on 2 idle cores,
    22 min at a load average of 16)."""
    cfg = tmp_path / "reduced.yaml"
    cfg.write_text(REDUCED_REPORT)
    out = tmp_path / "out"
    store = out / "sweeps" / "sweep_store"
    # the child starts with SIGINT at its default, as under a terminal
    p = subprocess.Popen(_cli(cfg, out), start_new_session=True, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                         text=True, preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    t0 = time.time()
    while time.time() - t0 < 900 and len(list(store.glob("*.json"))) < 1 and p.poll() is None:
        time.sleep(0.05)
    assert p.poll() is None, p.communicate()[1][-2000:]
    os.killpg(p.pid, signal.SIGINT)                        # the process group this test started
    _, err = p.communicate(timeout=300)
    kept = len(list(store.glob("*.json")))
    lines = [ln for ln in err.splitlines() if ln.startswith(("interrupted", "error", "Traceback"))]
    assert p.returncode == 130 and lines == [
        f"interrupted: report steps {', '.join(FINISHED)} kept in {out / RESUME_DIR} and {kept} cases in the "
        f"store; rerun to resume"], err[-3000:]
    left = sorted(str(q.relative_to(out)) for q in out.iterdir())
    assert left == [RESUME_DIR, "sweeps"], left                     # no page, no lock, no empty step directory
    assert [q.name for q in (out / "sweeps").iterdir()] == ["sweep_store"]
    assert sorted(q.name for q in (out / RESUME_DIR).iterdir()) == sorted(FINISHED + [f + ".json" for f in FINISHED])

    # links planted at the page's files, the sweep step's and the temporary names a writer could pick
    victim = tmp_path / "victim.txt"
    victim.write_text("VICTIM")
    for name in ("report.html", "report.md", "report.json", "animation.html", "config.yaml",
                 "sweeps/sweeps.json", "sweeps/sweeps.csv", "sweeps/sweep_rate_error.png"):
        os.symlink(victim, out / name)
        os.symlink(tmp_path / "nowhere", (out / name).with_name(f".{Path(name).name}.tmp"))
    t0 = time.time()
    r = subprocess.run(_cli(cfg, out), capture_output=True, text=True, timeout=1800)
    rerun_s = time.time() - t0
    assert r.returncode == 0, r.stderr[-3000:]
    for i, name in enumerate(FINISHED, 1):
        assert f"report step {i}/9: {name}: kept from the interrupted run" in r.stderr
    assert f"({kept} from the store)" in r.stderr
    assert not (out / RESUME_DIR).exists()
    assert victim.read_text() == "VICTIM" and not (tmp_path / "nowhere").exists()
    assert not (out / "report.json").is_symlink() and not (out / "sweeps" / "sweeps.json").is_symlink()
    ref = json.loads((reduced_report / "report.json").read_text())
    new = json.loads((out / "report.json").read_text())
    # the same numbers within the golden file's drifts (the map's SLSQP refinement differs by ~1e-7 relative
    # between two processes), the same marks, the same page structure
    assert compare_to_golden(new["headline"], ref["headline"]) == []
    assert [(m["name"], m["mark"][0]) for m in new["paper_comparison"]] == \
        [(m["name"], m["mark"][0]) for m in ref["paper_comparison"]]
    assert _headings((out / "report.md").read_text()) == _headings((reduced_report / "report.md").read_text())
    for name in FINISHED:
        assert (out / name).is_dir() and any((out / name).iterdir())
    print(f"rerun in {rerun_s:.0f} s")


def _fake_steps(monkeypatch, calls, stop_at=None):
    """The report's steps replaced by fast ones that write one of their files (and record their calls); the one
    named ``stop_at`` raises KeyboardInterrupt (Ctrl-C during it); the page writer writes report.html."""
    from eptest_drake.app import report

    def step(name, filename):
        def run(cfg, out, *a, **kw):
            calls.append(name)
            if name == stop_at:
                raise KeyboardInterrupt
            outputs.write_text(Path(out) / filename, name)
            return {"step": name, "nan": float("nan")}
        return run

    for fn, name, filename in (("run_gravity", "gravity", "gravity.json"), ("run_similarity", "similarity",
                               "similarity.json"), ("run_modes", "modes", "modes.json"), ("run_simulate", "simulate",
                               "peaks.json"), ("run_budget", "budget", "budget.json"), ("run_sweep", "sweeps",
                               "sweeps.json"), ("run_design", "design", "design.json"), ("run_campaign", "campaign",
                               "campaign.json")):
        monkeypatch.setattr(report, fn, step(name, filename))
    monkeypatch.setattr(report, "analyse_modes", lambda cfg: {})
    monkeypatch.setattr(report, "_animation", lambda cfg, out: "animation.html")

    def write(cfg, out, results, timing, animation, wall_time_s=None):
        assert [r["step"] for r in results.values()] == list(report.STEPS)
        outputs.write_text(Path(out) / "report.html", "PAGE")
        return {"wall_time_s": 0.0}

    monkeypatch.setattr(report, "write", write)


def test_the_kept_steps_are_reused_by_a_rerun_and_dropped_under_another_configuration(tmp_path, monkeypatch,
                                                                                      capsys):
    """The resume logic with fast fake steps: Ctrl-C during the sweep step keeps the five finished steps (one
    line, exit 130, no page or lock in the fresh --out); the rerun runs only the other three and removes the
    kept ones; a rerun on another configuration computes every step."""
    from eptest_drake.app.cli import main

    out = tmp_path / "out"
    calls = []
    _fake_steps(monkeypatch, calls, stop_at="sweeps")
    assert main(["-q", "--out", str(out), "report"]) == 130
    err = capsys.readouterr().err.strip().splitlines()
    assert err == [f"interrupted: report steps {', '.join(FINISHED)} kept in {out / RESUME_DIR}; rerun to resume"]
    assert sorted(q.name for q in out.iterdir()) == [RESUME_DIR] and calls == FINISHED + ["sweeps"]
    calls.clear()
    _fake_steps(monkeypatch, calls)
    assert main(["-q", "--out", str(out), "report"]) == 0
    assert calls == ["sweeps", "design", "campaign"] and not (out / RESUME_DIR).exists()
    for name in FINISHED:
        assert any((out / name).iterdir()), name
    assert (out / "report.html").read_text() == "PAGE"
    # another configuration: what an interrupted run kept under the first is not reused
    calls.clear()
    _fake_steps(monkeypatch, calls, stop_at="design")
    assert main(["-q", "--out", str(out), "report"]) == 130
    capsys.readouterr()
    calls.clear()
    _fake_steps(monkeypatch, calls)
    f = tmp_path / "other.yaml"
    f.write_text("release: {spin_phase_deg: 10.0}\n")
    assert main(["-q", "--config", str(f), "--out", str(out), "report"]) == 0
    assert calls == list(__import__("eptest_drake.app.report", fromlist=["STEPS"]).STEPS)
