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

from conftest import REDUCED_REPORT

from eptest_drake.app.report_resume import RESUME_DIR

FINISHED = ["gravity", "similarity", "modes", "simulate", "budget"]


def _cli(cfg, out):
    return [sys.executable, "-m", "eptest_drake.app.cli", "--config", str(cfg), "--out", str(out), "report",
            "--workers", "1"]


def _volatile(md: str) -> str:
    """The page without what differs between two runs: dates, wall times, the git commit."""
    md = re.sub(r"\d{4}-\d\d-\d\dT[\d:]+\+00:00", "DATE", md)
    md = re.sub(r"Wall time per step \[s\]:.*", "WALL", md)
    return re.sub(r"[0-9a-f]{40}", "COMMIT", md)


def test_an_interrupted_report_keeps_its_finished_steps_and_a_rerun_reuses_them(tmp_path, reduced_report):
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

    t0 = time.time()
    r = subprocess.run(_cli(cfg, out), capture_output=True, text=True, timeout=1800)
    rerun_s = time.time() - t0
    assert r.returncode == 0, r.stderr[-3000:]
    for i, name in enumerate(FINISHED, 1):
        assert f"report step {i}/9: {name}: kept from the interrupted run" in r.stderr
    assert f"({kept} from the store)" in r.stderr
    assert not (out / RESUME_DIR).exists()
    ref = json.loads((reduced_report / "report.json").read_text())
    new = json.loads((out / "report.json").read_text())
    assert new["headline"] == ref["headline"] and new["paper_comparison"] == ref["paper_comparison"]
    assert _volatile((out / "report.md").read_text()) == _volatile((reduced_report / "report.md").read_text())
    for name in FINISHED:
        assert (out / name).is_dir() and any((out / name).iterdir())
    print(f"rerun in {rerun_s:.0f} s")
