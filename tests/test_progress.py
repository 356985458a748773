"""Progress: a bar with an ETA on a terminal, plain periodic lines otherwise, silence with -q; the Dask dashboard
printed and serving."""

import io
import re
import urllib.request

import pytest

from eptest_drake.analysis.simulate import run_fall
from eptest_drake.analysis.sweeps.cases import grid_sweep
from eptest_drake.analysis.sweeps.engine import Cluster, run_cases
from eptest_drake.app.cli import main
from eptest_drake.app.progress import Progress
from eptest_drake.config import dump_config, load_config
from eptest_drake.progress import advance


class _Tty(io.StringIO):
    def isatty(self):
        return True


def test_plain_lines_every_tenth_with_an_eta():
    s = io.StringIO()
    p = Progress(stream=s)
    for i in range(1, 101):
        p.advance("sweep", i, 100, "cases")
    lines = s.getvalue().splitlines()
    assert len(lines) == 10                                 # not one per case
    assert all(re.search(r"ETA \d+\.\d s$", ln) for ln in lines)
    assert lines[0].startswith("[eptest-drake] sweep: 10/100 cases (10 %)") and "(100 %)" in lines[-1]


def test_a_long_silent_task_prints_a_heartbeat_in_a_log():
    """In a log, a task that runs without reaching its next tenth prints a heartbeat (done of total, elapsed)
    after ``heartbeat_s`` of silence, and none once it has ended."""
    import time

    s = io.StringIO()
    p = Progress(stream=s, tty=False, heartbeat_s=0.3)
    p.advance("sweep", 1, 63, "cases")                      # below its first tenth: no line of its own
    time.sleep(1.2)
    beats = [ln for ln in s.getvalue().splitlines() if "still running" in ln]
    assert beats and all(re.search(r"sweep: still running, 1/63 cases done, elapsed \d+\.\d s$", b) for b in beats)
    assert len(beats) <= 4                                  # one per silence of 0.3 s, not a flood
    p.advance("sweep", 63, 63, "cases")
    n = s.getvalue().count("still running")
    time.sleep(0.8)
    assert s.getvalue().count("still running") == n        # the task ended: no more heartbeats
    p.close()


def test_the_report_eta_weights_its_steps_by_their_estimated_cost():
    """The report's progress units are the steps' estimated costs: the sweep and the budget, which run many
    falls, weigh more than the short steps, and the sweep's weight falls with the workers."""
    from eptest_drake.app.report import STEPS, step_costs

    cfg = load_config()
    c1, c2 = step_costs(cfg, 1), step_costs(cfg, 2)
    assert set(c1) == set(STEPS) | {"animation"} and all(v > 0 for v in c1.values())
    assert c1["sweeps"] > 10 * c1["modes"] and c1["budget"] > c1["simulate"]
    assert c2["sweeps"] == pytest.approx(c1["sweeps"] / 2) and c2["campaign"] == pytest.approx(c1["campaign"] / 2)


def test_a_resumed_task_starts_at_what_is_done():
    s = io.StringIO()
    p = Progress(stream=s)
    p.advance("sweep", 40, 100, "cases")                     # 40 from the store
    p.advance("sweep", 45, 100, "cases")
    p.advance("sweep", 50, 100, "cases")
    assert [ln.split(": ")[1].split(" (")[0] for ln in s.getvalue().splitlines()] == ["50/100 cases"]


def test_one_updating_bar_on_a_terminal_and_messages_above_it():
    s = _Tty()
    p = Progress(stream=s)
    p.advance("fall", 0.0, 28.0, "s simulated")
    p("a message")
    for k in range(1, 281):
        p.advance("fall", k / 10, 28.0, "s simulated")
    text = s.getvalue()
    assert "\r" in text                                     # redrawn in place
    assert re.search(r"fall: 100%\|.*\| 28/28 s simulated \[\d\d:\d\d<\d\d:\d\d\]", text)
    assert "[eptest-drake] a message" in text
    assert text.count("\n") <= 3                           # the bar updates in place: no line per step


def test_quiet_prints_nothing(capsys):
    p = Progress(quiet=True)
    p("x")
    p.advance("t", 1, 1)
    assert capsys.readouterr().err == ""
    assert main(["-q", "config", "--list"]) == 0 and capsys.readouterr().err == ""


def test_advance_gives_numbers_to_a_bar_and_lines_to_a_plain_callable():
    got = []
    advance(got.append, "t", 1, 2, line="one of two")
    advance(got.append, "t", 2, 2)                          # no line: a plain callable hears nothing
    advance(None, "t", 1, 2, line="ignored")

    class Bar:
        def __init__(self):
            self.calls = []

        def __call__(self, msg):
            self.calls.append(msg)

        def advance(self, *a):
            self.calls.append(a)

    b = Bar()
    advance(b, "t", 1, 2, "cases", line="one of two")
    assert got == ["one of two"] and b.calls == [("t", 1, 2, "cases")]


def test_the_fall_moves_a_bar_and_keeps_its_plain_lines():
    cfg = load_config(text="simulation: {duration_s: 1.0, include_capsule_gravity: false}")
    lines = []
    run_fall(cfg, progress=lines.append)
    assert 9 <= sum(ln.startswith("simulate: t = ") for ln in lines) <= 10    # about every 10 %
    s = io.StringIO()
    run_fall(cfg, progress=Progress(stream=s))
    out = [ln for ln in s.getvalue().splitlines() if ln.startswith("[eptest-drake] fall:")]
    assert len(out) == 10 and out[-1].startswith("[eptest-drake] fall: 1/1 s simulated (100 %)")


def test_the_local_cluster_dashboard_is_printed_and_serves(tmp_path):
    with Cluster(1, None) as c:
        link = c.client.dashboard_link
        assert link.startswith("http://127.0.0.1:")
        with urllib.request.urlopen(link, timeout=30) as r:        # loopback only
            assert r.status == 200 and b"Dask" in r.read()
    # and the engine prints it when it starts a cluster
    lines = []
    cfg = load_config(text="sweep: {duration_s: 0.2}")
    sweep = grid_sweep("rate_error", {"rate_error_deg_s": [0.0]}, seed=1)
    run_cases(dump_config(cfg), sweep.cases, workers=1, progress=lines.append)
    assert any(re.match(r"sweep: Dask dashboard at http://127\.0\.0\.1:\d+/status$", ln) for ln in lines)


@pytest.mark.parametrize("argv", [["config"], ["-q", "config"]])
def test_config_writes_no_progress(capsys, argv):
    assert main(argv) == 0
    assert capsys.readouterr().err == ""


def test_a_bar_ticks_its_elapsed_time_while_its_task_does_not_advance():
    """A terminal's bar frozen at 0/5 is redrawn at least once a second: its elapsed time reaches 00:02 while
    nothing advances, and the redrawing stops once the task ends."""
    import time

    from eptest_drake.app import progress as P
    s = _Tty()
    p = Progress(stream=s)
    p.advance("campaign", 0, 5, "falls")
    time.sleep(2.3)
    frozen = s.getvalue()
    assert "00:02" in frozen and frozen.count("\r") >= 4 and " 0/5 falls" in frozen
    p.advance("campaign", 5, 5, "falls")
    time.sleep(2 * P.TICK_S)
    n = len(s.getvalue())
    time.sleep(2 * P.TICK_S)
    assert len(s.getvalue()) == n and p._ticker is None
