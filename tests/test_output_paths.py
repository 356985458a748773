"""Output paths: bad ``--out`` / ``golden --write`` refused before any work in one line (exit 2); every output
written through a temporary file and a rename, never through a symbolic link; a run's outputs and its
config.yaml replaced together (a failed, interrupted or killed run leaves the previous ones as they were)."""

import os
import subprocess
import sys

import pytest
from filelock import FileLock

from eptest_drake.app import bench, cli, golden, outputs
from eptest_drake.app.cli import main

ROOT_USER = hasattr(os, "geteuid") and os.geteuid() == 0


def _run(capsys, argv):
    rc = main(argv)
    err = [ln for ln in capsys.readouterr().err.splitlines() if not ln.startswith("[eptest-drake]")]
    return rc, err


@pytest.fixture
def fake_modes(monkeypatch):
    """``modes`` replaced by a fast command that writes two of its files through the outputs module (the CLI's
    handling of --out is what is tested); ``calls`` counts its runs, ``fail`` makes it raise after writing."""
    state = {"calls": 0, "fail": None}

    def run(cfg, out, args):
        state["calls"] += 1
        outputs.write_text(out / "modes.json", "NEW")
        outputs.write_text(out / "lines.csv", "NEW")
        if state["fail"] is not None:
            raise state["fail"]
        return {"ok": True}

    monkeypatch.setitem(cli._COMMANDS, "modes", run)
    return state


def _previous_run(out):
    out.mkdir(exist_ok=True)
    for f in ("modes.json", "lines.csv", "config.yaml", "modes.csv"):
        (out / f).write_text("OLD")


@pytest.mark.parametrize("case", ["a file", "empty", "under a file", "/proc", "/proc/x", "unwritable"])
def test_bad_out_is_refused_before_any_work(capsys, tmp_path, fake_modes, case):
    f = tmp_path / "a_file"
    f.write_text("x")
    d = tmp_path / "ro"
    d.mkdir()
    if case == "unwritable":
        if ROOT_USER:
            pytest.skip("the superuser writes anywhere")
        d.chmod(0o500)
    arg, what = {"a file": (str(f), "is not a directory"), "empty": ("", "empty path"),
                 "under a file": (str(f / "sub"), "cannot create"), "/proc": ("/proc", "not writable"),
                 "/proc/x": ("/proc/eptest-nowhere", "cannot create"), "unwritable": (str(d), "not writable")}[case]
    rc, err = _run(capsys, ["modes", "--out", arg])
    assert rc == 2 and len(err) == 1 and err[0].startswith("error: --out:") and what in err[0], err
    assert fake_modes["calls"] == 0


@pytest.mark.parametrize("case", ["a directory", "a missing directory", "/proc"])
def test_bad_golden_write_is_refused_before_any_work(capsys, tmp_path, monkeypatch, case):
    monkeypatch.setattr(golden, "headline_numbers", lambda cfg=None: pytest.fail("computed"))
    arg, what = {"a directory": (str(tmp_path), "is a directory"),
                 "a missing directory": (str(tmp_path / "no" / "g.json"), "does not exist"),
                 "/proc": ("/proc/g.json", "not writable")}[case]
    rc, err = _run(capsys, ["golden", "--write", arg])
    assert rc == 2 and len(err) == 1 and err[0].startswith("error: --write:") and what in err[0], err


def test_a_directory_where_an_output_file_goes_is_refused_before_work(capsys, tmp_path, fake_modes):
    out = tmp_path / "out"
    _previous_run(out)
    (out / "modes.json").unlink()
    (out / "modes.json").mkdir()
    rc, err = _run(capsys, ["modes", "--out", str(out)])
    assert rc == 2 and err == [f"error: --out: {out / 'modes.json'} is a directory where a file is wanted"]
    assert fake_modes["calls"] == 0 and (out / "config.yaml").read_text() == "OLD"


def test_a_file_where_the_report_puts_a_sub_directory_is_refused(capsys, tmp_path, monkeypatch):
    monkeypatch.setitem(cli._COMMANDS, "report", lambda *a: pytest.fail("ran"))
    (tmp_path / "gravity").write_text("x")
    rc, err = _run(capsys, ["report", "--out", str(tmp_path)])
    assert rc == 2 and "is a file where a directory of outputs is wanted" in err[0]


@pytest.mark.parametrize("linked", ["config.yaml", "modes.json"])
def test_a_linked_output_is_replaced_and_its_target_untouched(capsys, tmp_path, fake_modes, linked):
    outside = tmp_path / "precious.txt"
    outside.write_text("keep me")
    out = tmp_path / "out"
    _previous_run(out)
    (out / linked).unlink()
    os.symlink(outside, out / linked)
    rc, _ = _run(capsys, ["modes", "--out", str(out)])
    assert rc == 0 and outside.read_text() == "keep me"
    assert not (out / linked).is_symlink() and (out / linked).is_file()


def test_a_real_command_writes_nothing_through_a_link(capsys, tmp_path):
    """``modes`` itself: its JSON and figure go through the outputs module."""
    out = tmp_path / "out"
    out.mkdir()
    outside = tmp_path / "outside"
    outside.mkdir()
    for f in ("modes.json", "fig9_modes.png", "config.yaml"):
        (outside / f).write_text("keep me")
        os.symlink(outside / f, out / f)
    rc, _ = _run(capsys, ["modes", "--out", str(out)])
    assert rc == 0 and all((outside / f).read_text() == "keep me" for f in ("modes.json", "fig9_modes.png",
                                                                            "config.yaml"))
    assert (out / "fig9_modes.png").read_bytes()[:4] == b"\x89PNG" and not (out / "modes.json").is_symlink()
    assert not list(out.glob(".eptest-previous-*")) and not list(out.glob(".*.tmp"))


def test_a_linked_report_sub_directory_is_replaced(capsys, tmp_path, monkeypatch):
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    (elsewhere / "gravity.json").write_text("keep me")
    out = tmp_path / "out"
    out.mkdir()
    os.symlink(elsewhere, out / "gravity")

    def report(cfg, o, args):
        (o / "gravity").mkdir(exist_ok=True)
        outputs.write_text(o / "gravity" / "gravity.json", "NEW")
        return {}

    monkeypatch.setitem(cli._COMMANDS, "report", report)
    rc, _ = _run(capsys, ["report", "--out", str(out)])
    assert rc == 0 and (elsewhere / "gravity.json").read_text() == "keep me"
    assert not (out / "gravity").is_symlink() and (out / "gravity" / "gravity.json").read_text() == "NEW"


@pytest.mark.parametrize("failure", ["internal error", "Ctrl-C"])
def test_a_failed_or_interrupted_run_leaves_the_previous_outputs(capsys, tmp_path, fake_modes, failure):
    out = tmp_path / "out"
    _previous_run(out)
    fake_modes["fail"] = RuntimeError("bug") if failure == "internal error" else KeyboardInterrupt()
    if failure == "internal error":
        with pytest.raises(RuntimeError):                  # an internal bug stays a traceback
            main(["modes", "--out", str(out)])
    else:
        rc, err = _run(capsys, ["modes", "--out", str(out)])
        assert rc == 130 and err == ["interrupted: --out is as it was before this run"]
    assert {f.name: f.read_text() for f in out.iterdir() if not f.name.startswith(".")} == \
        {f: "OLD" for f in ("modes.json", "lines.csv", "config.yaml", "modes.csv")}
    assert not list(out.glob(".eptest-previous-*"))


def test_a_successful_run_leaves_no_stale_output_beside_the_new_config(capsys, tmp_path, fake_modes):
    out = tmp_path / "out"
    _previous_run(out)
    rc, _ = _run(capsys, ["modes", "--out", str(out)])
    assert rc == 0 and (out / "modes.json").read_text() == "NEW" and (out / "config.yaml").read_text() != "OLD"
    assert not (out / "modes.csv").exists()                # the old run's file this run did not write


def test_a_killed_run_is_undone_by_the_next(capsys, tmp_path, fake_modes):
    out = tmp_path / "out"
    out.mkdir()
    p = subprocess.Popen([sys.executable, "-c", "pass"])
    p.wait()                                               # a pid that no longer runs
    left = out / f".eptest-previous-{p.pid}"
    left.mkdir()
    for f in ("modes.json", "config.yaml"):
        (left / f).write_text("OLD")
    (out / "modes.json").write_text("PARTIAL")           # what the killed run had written
    fake_modes["fail"] = RuntimeError("bug")
    with pytest.raises(RuntimeError):
        main(["modes", "--out", str(out)])
    assert (out / "modes.json").read_text() == "OLD" and (out / "config.yaml").read_text() == "OLD"
    assert not list(out.glob(".eptest-previous-*"))


def test_a_second_run_in_the_same_out_is_refused(capsys, tmp_path, fake_modes):
    out = tmp_path / "out"
    out.mkdir()
    with FileLock(str(out / ".eptest-lock")):
        rc, err = _run(capsys, ["modes", "--out", str(out)])
    assert rc == 2 and err == [f"error: --out: another eptest-drake run is writing in {out}"]
    assert fake_modes["calls"] == 0


def test_bench_writes_nothing(capsys, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    monkeypatch.setattr(bench, "bench_modes", lambda cfg: {"ok": True})
    rc, _ = _run(capsys, ["bench", "modes"])
    assert rc == 0 and list(tmp_path.iterdir()) == []


def test_help_names_exactly_the_files_each_command_writes():
    """Every command that writes has its files registered (so they are replaced together): the files its
    --help lists (directories aside) are those of outputs.OUTPUTS."""
    for cmd in cli._WRITES:
        if cmd == "report":
            continue
        listed = {w.strip() for w in cli._COMMAND_HELP[cmd][1].split(",") if not w.strip().endswith("/")}
        assert listed == set(outputs.OUTPUTS[cmd]), cmd
