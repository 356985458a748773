"""Late or silent refusals made early and loud: unbounded inputs (``--config /dev/zero``, a config of 600 000
values, a sweep grid of 1001 values), empty options (``--config ''``, ``golden --write ''``), what one command
needs of a configuration checked before its work (a record too short for ``golden``'s campaign, the default
sweep grid against a major-axis package: ``modes`` runs, ``config`` warns, ``sweep`` refuses), a ``design``
whose constraints no design meets, and every output written past a planted symbolic link."""

import json
import os
import time
from pathlib import Path

import pytest

from eptest_drake import atomic
from eptest_drake.analysis.sweeps import store as store_mod
from eptest_drake.app import golden, jsonio, outputs, preflight
from eptest_drake.app.cli import main
from eptest_drake.config import MAX_CONFIG_VALUES, MAX_GRID_VALUES, ConfigError, load_config

ROOT = Path(__file__).resolve().parent.parent
MAJOR_AXIS = "detector: {C: {inertia_kg_m2: [1.46, 0.95, 0.95]}}"


def _run(capsys, argv):
    rc = main(argv)
    err = [ln for ln in capsys.readouterr().err.splitlines() if not ln.startswith("[eptest-drake]")]
    return rc, err


def test_config_from_dev_zero_is_refused_at_once(capsys, tmp_path):
    t0 = time.perf_counter()
    rc, err = _run(capsys, ["gravity", "--config", "/dev/zero", "--out", str(tmp_path / "o")])
    assert rc == 2 and len(err) == 1 and err[0].startswith("error: --config: /dev/zero is larger than 4 MB"), err
    assert time.perf_counter() - t0 < 5.0 and not (tmp_path / "o").exists()


def test_the_size_cap_is_set_by_the_environment(capsys, tmp_path, monkeypatch):
    f = tmp_path / "c.yaml"
    f.write_text("# " + "x" * 3000 + "\nrelease: {spin_rate_hz: 0.3}\n")
    monkeypatch.setenv("EPTEST_DRAKE_MAX_CONFIG_MB", "0.001")
    rc, err = _run(capsys, ["config", "--config", str(f)])
    assert rc == 2 and err == [f"error: --config: {f} is larger than 0.001 MB, the cap on a configuration "
                               f"(EPTEST_DRAKE_MAX_CONFIG_MB sets another; a configuration is a few kB)"]


def test_a_config_of_600000_values_is_refused_before_any_yaml_loader(capsys, tmp_path):
    """3 MB of short values in one sweep grid: refused by the event count, naming the list, in seconds (the
    pure-Python loaders would take about 400 s)."""
    f = tmp_path / "big.yaml"
    f.write_text("sweep: {rate_error_deg_s: [" + ", ".join(["0.1"] * 600_000) + "]}\n")
    assert 2e6 < f.stat().st_size < 4e6
    t0 = time.perf_counter()
    rc, err = _run(capsys, ["config", "--config", str(f)])
    wall = time.perf_counter() - t0
    assert rc == 2 and err == [f"error: sweep.rate_error_deg_s: the configuration holds more than {MAX_CONFIG_VALUES} "
                               f"keys and values (the cap on a configuration; the whole default has about 530)"], err
    assert wall < 5.0, wall


def test_yaml_aliases_count_as_what_they_stand_for():
    bomb = "a: &a [" + ", ".join(["1"] * 30) + "]\n" + "".join(
        f"{k}: &{k} [{', '.join(['*' + prev] * 30)}]\n" for prev, k in (("a", "b"), ("b", "c"), ("c", "d")))
    with pytest.raises(ConfigError, match=r"^(c|d): the configuration holds more than"):
        load_config(text=bomb)


def test_a_sweep_grid_longer_than_the_cap_is_refused_before_any_case(monkeypatch):
    from eptest_drake.analysis import sweeps as S

    monkeypatch.setattr(S, "build_default_sweeps", lambda cfg: pytest.fail("cases built"))
    text = "sweep: {cm_offset_m: [" + ", ".join(["1.0e-6"] * (MAX_GRID_VALUES + 1)) + "]}"
    t0 = time.perf_counter()
    with pytest.raises(ConfigError, match=rf"^sweep.cm_offset_m: {MAX_GRID_VALUES + 1} values; a sweep grid holds at "
                                          rf"most {MAX_GRID_VALUES}"):
        load_config(text=text)
    assert time.perf_counter() - t0 < 5.0


@pytest.mark.parametrize("argv, line", [
    (["config", "--config", ""], "error: --config: must name a file or a shipped configuration, got an empty string"),
    (["golden", "--write", ""], "error: --write: must name a file, got an empty path"),
])
def test_empty_options_are_refused_not_ignored(capsys, monkeypatch, argv, line):
    monkeypatch.setattr(golden, "headline_numbers", lambda cfg=None: pytest.fail("computed"))
    rc, err = _run(capsys, argv)
    assert rc == 2 and err == [line]


def test_golden_refuses_a_record_too_short_for_its_campaign_before_computing(capsys, tmp_path, monkeypatch):
    monkeypatch.setattr(golden, "compute_results", lambda cfg, d: pytest.fail("computed"))
    monkeypatch.setattr(golden, "headline_numbers", lambda cfg=None: pytest.fail("computed"))
    f = tmp_path / "short.yaml"
    f.write_text("simulation: {duration_s: 5.0}\n")
    t0 = time.perf_counter()
    rc, err = _run(capsys, ["golden", "--config", str(f)])
    assert rc == 2 and len(err) == 1 and err[0].startswith("error: simulation.duration_s: a 5 s record cannot tell "
                                                           "the precession line"), err
    assert time.perf_counter() - t0 < 30.0


def test_the_default_sweep_grid_refuses_only_the_commands_that_run_it(capsys, tmp_path):
    """A major-axis package (which ``modes`` handles): the configuration loads and ``modes``'s pre-flight passes;
    ``config`` prints it with one warning and exit 0; ``sweep`` and ``report`` refuse it in one line."""
    cfg = load_config(text=MAJOR_AXIS)
    preflight.check("modes", cfg)
    f = tmp_path / "major.yaml"
    f.write_text(MAJOR_AXIS)
    rc, err = _run(capsys, ["config", "--config", str(f)])
    assert rc == 0 and err == ["warning: sweep.inertia_scale_Cx: 1.5 makes C's I_x = 2.19 exceed I_y + I_z = 1.9 "
                               "(triangle inequality) (sweep and report refuse this grid)"], err
    for cmd in ("sweep", "report"):
        rc, err = _run(capsys, [cmd, "--config", str(f), "--out", str(tmp_path / cmd)])
        assert rc == 2 and err == ["error: sweep.inertia_scale_Cx: 1.5 makes C's I_x = 2.19 exceed I_y + I_z = 1.9 "
                                   "(triangle inequality)"], (cmd, err)
        assert not (tmp_path / cmd).exists()


def test_design_with_an_unreachable_torsion_floor_is_one_line_and_exit_2(capsys, tmp_path):
    """The search finds no feasible design: one ``error: design.min_torsion_hz`` line, exit 2, no numpy warning,
    and the --out this run made is gone again."""
    f = tmp_path / "d.yaml"
    f.write_text("design: {min_torsion_hz: 1000, maxiter: 1, popsize: 2, polish_evaluations: 0, "
                 "map_points: [5, 6], map_nodes: [4, 4]}\n")
    rc, err = _run(capsys, ["design", "--no-confirm", "-q", "--config", str(f), "--out", str(tmp_path / "o")])
    assert rc == 2 and len(err) == 1 and err[0].startswith(
        "error: design.min_torsion_hz: no design within the bounds reaches 1000 Hz: the highest lowest-torsion mode "
        "of the "), err
    assert not (tmp_path / "o").exists()


# ------------------------------------------------------------------ one writer, never through a link
def _victim(tmp_path):
    v = tmp_path / "victim.txt"
    v.write_text("VICTIM")
    return v


def _planted(d: Path, name: str, victim: Path, dangling: Path):
    """Links at ``name`` (to the victim) and at the temporary names a writer could pick (``.<name>.tmp`` to the
    victim, ``.<name>.tmp.x`` dangling)."""
    os.symlink(victim, d / name)
    os.symlink(victim, d / f".{name}.tmp")
    os.symlink(dangling, d / f".{name}.tmp.x")


def _unharmed(victim: Path, dangling: Path):
    assert victim.read_text() == "VICTIM" and not dangling.exists() and not dangling.is_symlink()


@pytest.mark.parametrize("writer", ["atomic.write_text", "jsonio.write", "outputs.save_npz", "outputs.write_bytes",
                                    "store.write_record"])
def test_every_output_is_written_past_a_planted_link(tmp_path, writer):
    """Each writer of the package, with links planted at the destination and at ``.<name>.tmp`` (the issue's
    ``ln -s ../victim.txt out/.modes.json.tmp``): the victim outside is untouched, no file appears where a
    dangling link points, and the destination becomes a regular file."""
    out = tmp_path / "out"
    out.mkdir()
    victim, dangling = _victim(tmp_path), tmp_path / "created-outside.txt"
    name = {"store.write_record": "abc.json"}.get(writer, "modes.json")
    _planted(out, name, victim, dangling)
    dest = out / name
    if writer == "atomic.write_text":
        atomic.write_text(dest, "NEW")
    elif writer == "jsonio.write":
        jsonio.write(dest, {"x": 1}, "a: 1\n")
    elif writer == "outputs.save_npz":
        outputs.save_npz(dest, x=[1.0])
    elif writer == "outputs.write_bytes":
        outputs.write_bytes(dest, b"NEW")
    else:
        store_mod.write_record(dest, {"hash": "abc", "result": {"peak_m": 1.0}, "wall_s": 1.0})
    _unharmed(victim, dangling)
    assert dest.is_file() and not dest.is_symlink()
    if writer in ("jsonio.write", "store.write_record"):
        json.loads(dest.read_text())


def test_lock_files_are_never_followed(tmp_path):
    """``out/.eptest-lock`` and a store's ``.locks/<hash>.lock`` as links (one to a victim, one dangling): the
    locks work, the victim is untouched and nothing is created outside."""
    out = tmp_path / "out"
    out.mkdir()
    victim, dangling = _victim(tmp_path), tmp_path / "created-outside.lock"
    os.symlink(dangling, out / ".eptest-lock")
    lock = outputs.lock_out(out)
    lock.release()
    (out / "store" / ".locks").mkdir(parents=True)
    os.symlink(victim, out / "store" / ".locks" / "abc.lock")
    cl = store_mod.CaseLock(out / "store", "abc")
    assert cl.acquire(blocking=False)
    cl.release()
    _unharmed(victim, dangling)
    assert not (out / ".eptest-lock").is_symlink() and not (out / "store" / ".locks" / "abc.lock").is_symlink()


def test_no_module_writes_a_file_but_through_the_one_writer():
    """Every write of the package goes through ``eptest_drake/atomic.py``: no other module opens a file for
    writing, writes a path's text or bytes, copies a file or saves a figure or an array to a path."""
    import re

    bad = [re.compile(r"""\bopen\([^)]*,\s*["'][^"']*[wax]"""), re.compile(r"(?<!atomic)(?<!outputs)\.write_(text|bytes)\("),
           re.compile(r"shutil\.copy|\.tofile\(|\.to_csv\("), re.compile(r"\bnp\.save\w*\(\s*(?!f\b|fh\b)"),
           re.compile(r"\.savefig\(\s*(?!f\b|fh\b)")]
    hits = []
    for top in ("eptest_drake", "systems", "analysis"):
        for p in (ROOT / top).rglob("*.py"):
            if p.name == "atomic.py":
                continue
            for i, ln in enumerate(p.read_text(encoding="utf-8").splitlines(), 1):
                code = ln.split("#", 1)[0]
                if any(b.search(code) for b in bad):
                    hits.append(f"{p.relative_to(ROOT)}:{i}: {ln.strip()}")
    assert not hits, "\n".join(hits)
