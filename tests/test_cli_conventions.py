"""Command-line conventions: options before or after the command, --version, one-line argparse errors, shipped
configurations by name, strict JSON with provenance, exit statuses, and output paths checked before any work."""

import json
import math
import os

import re

import pytest

from eptest_drake.app import cli, golden, jsonio
from eptest_drake.app.cli import main
from eptest_drake.config import config_text, load_config


def _run(capsys, argv):
    rc = main(argv)
    out = capsys.readouterr()
    return rc, out.out, [ln for ln in out.err.splitlines() if not ln.startswith("[eptest-drake]")]


@pytest.mark.parametrize("argv", [["--json", "config"], ["config", "--json"], ["config", "--config", "paper", "--json"],
                                  ["--config", "paper", "config", "--json"]])
def test_options_before_or_after_the_command(capsys, argv):
    rc, out, err = _run(capsys, argv)
    assert rc == 0 and not err
    d = json.loads(out)
    springs = d["simulation"]["release_springs"]
    assert springs == ("relaxed" if "paper" in argv else "equilibrium")
    assert d["provenance"]["versions"]["drake"] and len(d["provenance"]["config_sha256"]) == 64


def test_version_names_the_package_and_drake(capsys):
    with pytest.raises(SystemExit) as e:
        main(["--version"])
    assert e.value.code == 0
    line = capsys.readouterr().out.strip()
    v = jsonio.versions()
    assert "\n" not in line and line.startswith(f"eptest-drake {v['eptest-drake']} (Drake {v['drake']}")
    assert f"numpy {v['numpy']}" in line and f"scipy {v['scipy']}" in line


@pytest.mark.parametrize("argv", [["config", "--bogus"], ["nosuchcommand"], ["bench"], ["bench", "warp"],
                                  ["simulate", "--eta", "abc"]])
def test_argparse_errors_are_one_line_with_exit_2(capsys, argv):
    with pytest.raises(SystemExit) as e:
        main(argv)
    assert e.value.code == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and re.match(r"error: [^ :]+: \S", err[0])


def test_per_command_help_says_what_it_writes(capsys):
    with pytest.raises(SystemExit):
        main(["gravity", "--help"])
    text = " ".join(capsys.readouterr().out.split())
    assert "fig4_forces.png" in text and "--out" in text and "--json" in text
    with pytest.raises(SystemExit):
        main(["bench", "gravity", "--help"])
    assert "bench gravity" in capsys.readouterr().out


def test_shipped_configs_are_listed_and_loaded_by_name(capsys):
    rc, out, _ = _run(capsys, ["config", "--list"])
    names = [ln.split(":")[0] for ln in out.splitlines()]
    assert rc == 0 and names[:1] == ["default"] and "paper" in names
    paper = load_config(text=config_text("paper"))
    assert paper.simulation.release_springs == "relaxed"
    assert paper.simulation.simulator.integration_scheme == "runge_kutta5"


@pytest.mark.parametrize("value, field", [("nan", "--eta"), ("inf", "--eta"), ("-inf", "--duration")])
def test_non_finite_options_are_refused(capsys, tmp_path, value, field):
    opt = field.lstrip("-")
    rc, _, err = _run(capsys, ["simulate", f"--{opt}={value}", "--out", str(tmp_path / "o")])
    assert rc == 2 and len(err) == 1 and err[0].startswith(f"error: {field}:")
    assert not (tmp_path / "o").exists()                       # refused before anything was written


def test_bad_output_paths_are_refused_before_any_work(capsys, tmp_path):
    f = tmp_path / "a_file"
    f.write_text("x")
    for out, what in ((str(f), "is not a directory"), ("", "empty path"), (str(f / "sub"), "cannot create")):
        rc, _, err = _run(capsys, ["gravity", "--out", out])
        assert rc == 2 and len(err) == 1 and err[0].startswith("error: --out:") and what in err[0], err
    rc, _, err = _run(capsys, ["golden", "--write", str(tmp_path)])
    assert rc == 2 and err[0].startswith("error: --write:") and "directory" in err[0]
    rc, _, err = _run(capsys, ["golden", "--write", str(tmp_path / "missing" / "g.json")])
    assert rc == 2 and err[0].startswith("error: --write:")


def test_config_yaml_is_never_written_through_a_symlink(capsys, tmp_path):
    """A ``config.yaml`` in --out that links outside it is replaced, and the file it pointed to is untouched."""
    outside = tmp_path / "precious.txt"
    outside.write_text("keep me")
    out = tmp_path / "out"
    out.mkdir()
    os.symlink(outside, out / "config.yaml")
    cli._write_config(out, "gravity: {}\n")
    assert outside.read_text() == "keep me"
    assert not (out / "config.yaml").is_symlink() and (out / "config.yaml").read_text() == "gravity: {}\n"


def test_golden_exits_1_on_drift(capsys, monkeypatch):
    stored = golden.load_golden()
    drifted = [dict(r, ours=r["ours"] * (1 + 10 * r["drift_rel"]) if r["ours"] else 1.0) for r in stored]
    monkeypatch.setattr(golden, "headline_numbers", lambda cfg=None: drifted)
    rc, out, err = _run(capsys, ["golden", "--json"])
    assert rc == 1 and json.loads(out)["ok"] is False
    assert sum(ln.startswith("drift:") for ln in err) >= len(stored) // 2
    monkeypatch.setattr(golden, "headline_numbers", lambda cfg=None: stored)
    rc, out, _ = _run(capsys, ["golden", "--json"])
    assert rc == 0 and json.loads(out)["ok"] is True


def test_strict_json_has_no_nan_and_says_why():
    text = jsonio.dumps({"a": float("nan"), "b": [1.0, float("inf")], "c": {"d": -math.inf}, "e": 2.5})
    d = json.loads(text, parse_constant=lambda c: pytest.fail(f"non-strict constant {c}"))
    assert d["a"] is None and d["a_null_reason"] == "not a number (NaN)"
    assert d["b"] == [1.0, None] and d["c"]["d"] is None and d["c"]["d_null_reason"] == "-infinity"
    assert d["e"] == 2.5


def test_a_duplicate_key_is_refused(capsys, tmp_path):
    f = tmp_path / "dup.yaml"
    f.write_text("release: {spin_rate_hz: 0.3}\nrelease: {spin_rate_hz: 0.4}\n")
    rc, _, err = _run(capsys, ["config", "--config", str(f)])
    assert rc == 2 and len(err) == 1 and "duplicate key 'release'" in err[0]


def test_a_binary_config_is_refused_in_one_line(capsys, tmp_path):
    f = tmp_path / "bin.yaml"
    f.write_bytes(bytes(range(256)))
    rc, _, err = _run(capsys, ["config", "--config", str(f)])
    assert rc == 2 and len(err) == 1 and err[0].startswith("error: --config:") and "UTF-8" in err[0]


def test_version_and_help_import_no_command():
    """The CLI imports a command's module only after parsing: ``--version`` (in a fresh interpreter) loads
    neither Drake, Dask, matplotlib, numba nor any command module, and ``config`` no Drake system, Dask or
    matplotlib."""
    import subprocess
    import sys

    probe = ("import sys\nfrom eptest_drake.app.cli import main\ntry:\n    main({argv})\nexcept SystemExit:\n    pass\n"
             "heavy = ('pydrake', 'dask', 'distributed', 'matplotlib', 'numba', 'eptest_drake.app.commands', "
             "'eptest_drake.systems', 'eptest_drake.analysis')\n"
             "print(sorted({{m.split('.')[0] if not m.startswith('eptest_drake') else '.'.join(m.split('.')[:3]) "
             "for m in sys.modules if m.startswith(heavy)}}))\n")
    for argv, allowed in ((["--version"], set()), (["config"], {"pydrake"})):
        r = subprocess.run([sys.executable, "-c", probe.format(argv=argv)], capture_output=True, text=True, timeout=300)
        loaded = set(eval(r.stdout.strip().splitlines()[-1]))
        assert loaded <= allowed, (argv, loaded)


def test_bench_startup_measures_child_cpu_time():
    """``bench startup``'s measure is the children's CPU time: a child that burns 0.3 s of CPU is measured at
    ≥ 0.3 s; a failing child is an error; the ratios are the measured times' quotients."""
    import sys

    from eptest_drake.app.bench_startup import bench_startup, child_cpu_s

    burn = "import time\nt = time.process_time()\nwhile time.process_time() - t < 0.3:\n    pass\n"
    cpu, wall = child_cpu_s([sys.executable, "-c", burn])
    assert cpu >= 0.3 and wall >= 0.3
    with pytest.raises(RuntimeError):
        child_cpu_s([sys.executable, "-c", "raise SystemExit(3)"])
    b = bench_startup(repeats=1)
    assert b["version_ratio"] == b["version_cpu_s"] / b["numpy_cpu_s"]
    assert b["config_ratio"] == b["config_cpu_s"] / b["numpy_cpu_s"] and b["targets"]["config_ratio"] == 6.0


def _every_help_argv():
    """``--help`` at every level: the top, every command, every bench sub-command."""
    yield ["--help"]
    for name in cli._COMMAND_HELP:
        yield [name, "--help"]
    bench = next(a for a in cli._parser()._actions if isinstance(a, __import__("argparse")._SubParsersAction))
    for what in bench.choices["bench"]._subparsers._group_actions[0].choices:
        yield ["bench", what, "--help"]


@pytest.mark.parametrize("argv", list(_every_help_argv()), ids=" ".join)
def test_every_help_text_renders_as_plain_text(capsys, argv):
    """Each help text renders (argparse formats '%'), with no Python object, no reST markup and no format
    leftovers in it, and says what the command writes."""
    with pytest.raises(SystemExit) as e:
        main(argv)
    assert e.value.code == 0
    text = capsys.readouterr().out
    assert text.startswith("usage: eptest-drake")
    for bad in ("{'", "``", "%(", ":mod:", ":func:", "Namespace("):
        assert bad not in text, (argv, bad)
    if argv != ["--help"]:
        assert "Writes" in text
    else:
        assert all(name in text for name in cli._COMMAND_HELP) and "95 %" in " ".join(text.split())
