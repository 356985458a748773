"""The sweep store trusts nothing it reads: every kind of damaged record is recomputed with a warning and the
resumed sweep returns what an undamaged run returns; two runs on one store compute each case once; Ctrl-C
during a sweep ends with one line and exit 130 and the rerun resumes from the cases kept."""

import json
import math
import os
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import pytest

from eptest_drake.analysis import sweeps
from eptest_drake.config import dump_config, load_config

TEXT = dump_config(load_config(text="sweep: {duration_s: 0.3}\n"))


def _sealed(d):
    """The record ``d`` re-sealed with a matching checksum (so that only the other checks can catch it)."""
    d["checksum"] = sweeps.result_checksum(d["hash"], d["result"], d["wall_s"])
    return d


def _edit(f: Path, fn):
    d = json.loads(f.read_text())
    fn(d)
    f.write_text(json.dumps(d))


#: fault → (how the record is damaged, what the warning says)
FAULTS = {
    "a number changed": (lambda f: _edit(f, lambda d: d["result"].update(peak_m=d["result"]["peak_m"] * 2)),
                         "checksum does not match"),
    "a number set to NaN": (lambda f: _edit(f, lambda d: _sealed(d) if d["result"].update(amplitude_fs_m=math.nan)
                                            is None else None), "non-finite number at amplitude_fs_m"),
    "the result emptied": (lambda f: _edit(f, lambda d: _sealed(d) if d.update(result={}) is None else None),
                           "its result lacks peak_m"),
    "the result removed": (lambda f: _edit(f, lambda d: d.pop("result")), "no result"),
    "a torn write": (lambda f: f.write_text(f.read_text()[:50]), "not whole JSON"),
    "replaced by a directory": (lambda f: (f.unlink(), f.mkdir(), (f / "x").write_text("keep")),
                                "a directory stood in its place"),
    "another key": (lambda f: _edit(f, lambda d: d.update(hash="0" * 24)), "another key"),
    "an older format": (lambda f: _edit(f, lambda d: d.pop("format")), "another format"),
    "other library versions": (lambda f: _edit(f, lambda d: d["versions"].update(numpy="0.0.1")),
                               "computed with numpy 0.0.1"),
}


def test_every_damaged_record_is_recomputed_with_a_warning(tmp_path, capsys):
    sw = sweeps.grid_sweep("rate", {"rate_error_deg_s": [0.1 * (k + 1) for k in range(len(FAULTS))]}, seed=3)
    ref = sweeps.run_cases(TEXT, sw.cases, workers=1, store=tmp_path, progress=None)
    for r, (damage, _) in zip(ref, FAULTS.values()):
        damage(tmp_path / f"{r['hash']}.json")
    capsys.readouterr()
    msgs = []
    again = sweeps.run_cases(TEXT, sw.cases, workers=1, store=tmp_path, progress=msgs.append)
    assert msgs[len(FAULTS)].startswith(f"sweep: 0/{len(FAULTS)} cases done (0 from the store)")
    for r, (name, (_, why)), m in zip(ref, FAULTS.items(), msgs):
        assert m.startswith(f"sweep: warning: stored case rate[{r['index']}]") and why in m, (name, m)
    assert [r["result"] for r in again] == [r["result"] for r in ref]       # what an undamaged run returns
    assert not any("Traceback" in ln for ln in capsys.readouterr().err.splitlines())
    # every record is sound again; the directory was moved aside, not deleted
    for r in again:
        assert sweeps.check_record(tmp_path / f"{r['hash']}.json", r["hash"])[1] is None
    (moved,) = tmp_path.glob("*.json.damaged-0")
    assert (moved / "x").read_text() == "keep"
    # with progress silenced the warning still reaches stderr, on one line
    FAULTS["a torn write"][0](tmp_path / f"{ref[0]['hash']}.json")
    sweeps.run_cases(TEXT, sw.cases, workers=1, store=tmp_path, progress=None)
    err = capsys.readouterr().err.splitlines()
    assert [ln for ln in err if "warning:" in ln] == [
        f"[sweep] warning: stored case rate[0] ({ref[0]['hash']}) is recomputed: not whole JSON (a torn write?)"]


_TWO_RUNS = textwrap.dedent("""
    import sys, time
    from pathlib import Path
    from eptest_drake.analysis import sweeps
    if __name__ == "__main__":
        text, store, log = open(sys.argv[1]).read(), sys.argv[2], sys.argv[3]
        def task(payload):                         # pickled by value: logs every case it computes
            with open(log, "a") as f:
                f.write(f"{payload['seed']}\\n")
            return sweeps.run_case_task(payload)
        sw = sweeps.grid_sweep("rate", {"rate_error_deg_s": [0.1, 0.3, 0.5, 0.7, 0.9, 1.1]}, seed=5)
        recs = sweeps.run_cases(text, sw.cases, workers=1, store=store, progress=None, task=task)
        print(repr([r["result"]["peak_m"] for r in recs]))
    """)


def test_two_runs_on_one_store_compute_each_case_once(tmp_path):
    (tmp_path / "cfg.yaml").write_text(TEXT)
    (tmp_path / "run.py").write_text(_TWO_RUNS)
    store, log = tmp_path / "store", tmp_path / "computed.log"
    procs = [subprocess.Popen([sys.executable, str(tmp_path / "run.py"), str(tmp_path / "cfg.yaml"), str(store),
                               str(log)], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
             for _ in range(2)]
    outs = [p.communicate(timeout=600) for p in procs]
    assert all(p.returncode == 0 for p in procs), [o[1][-2000:] for o in outs]
    seeds = log.read_text().split()
    assert len(seeds) == len(set(seeds)) == 6                      # every case once, by one run or the other
    assert outs[0][0] == outs[1][0]                                 # both runs return the same results
    assert len(list(store.glob("*.json"))) == 6


SHORT_SWEEP = textwrap.dedent("""
    sweep:
      duration_s: 1.0
      rate_error_deg_s: [0.0, 0.5, 1.0, 2.0]
      rate_error_direction_deg: [0.0]
      cm_offset_m: [1.0e-4, 1.0e-3]
      cm_offset_directions: [[0.0, 1.0, 0.0]]
      inertia_scale_Cx: [1.0]
      mc_cases: 2
    """)


def test_ctrl_c_during_a_sweep_is_one_line_exit_130_and_the_rerun_resumes(tmp_path):
    """SIGINT to the whole process group (what Ctrl-C at a terminal does) once two cases are stored."""
    (tmp_path / "c.yaml").write_text(SHORT_SWEEP)
    out = tmp_path / "out"
    cli = [sys.executable, "-m", "eptest_drake.app.cli", "--config", str(tmp_path / "c.yaml"), "--out", str(out),
           "sweep", "--workers", "2"]
    # the child starts with SIGINT at its default, as under a terminal (not whatever this test process inherited)
    p = subprocess.Popen(cli, start_new_session=True, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                         preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    t0 = time.time()
    while time.time() - t0 < 300 and len(list(out.glob("sweep_store/*.json"))) < 2 and p.poll() is None:
        time.sleep(0.05)
    assert p.poll() is None, p.communicate()[1][-2000:]
    os.killpg(p.pid, signal.SIGINT)                        # the process group this test started
    _, err = p.communicate(timeout=300)
    kept = len(list(out.glob("sweep_store/*.json")))
    lines = [ln for ln in err.splitlines() if not ln.startswith("[eptest-drake]")]
    # a case that finishes while the interrupt is handled is written after the message counted the store
    assert p.returncode == 130 and lines in ([f"interrupted: {k} cases kept in the store; rerun to resume"]
                                             for k in (kept, kept - 1)), err
    assert not (out / "sweeps.json").exists() and not (out / "config.yaml").exists()   # --out as it was
    r = subprocess.run(cli, capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, r.stderr[-2000:]
    assert f"sweep: {kept}/9 cases done ({kept} from the store)" in r.stderr
    assert (out / "sweeps.json").exists() and (out / "config.yaml").exists()


@pytest.mark.parametrize("address, what", [("not an address", "is not an address"),
                                           ("tcp://127.0.0.1:9", "nothing answers at"),
                                           ("tcp://localhost", "no host:port")])
def test_a_bad_scheduler_address_names_the_option(tmp_path, capsys, address, what):
    from eptest_drake.app.cli import main

    rc = main(["sweep", "--scheduler", address, "--out", str(tmp_path / "o")])
    err = [ln for ln in capsys.readouterr().err.splitlines() if not ln.startswith("[eptest-drake]")]
    assert rc == 2 and len(err) == 1 and err[0].startswith("error: --scheduler:") and what in err[0], err
    assert not (tmp_path / "o").exists()
