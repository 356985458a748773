"""The README's promises about running things: CI runs exactly its test command, and it says how long each command
takes."""

import re
from pathlib import Path

from eptest_drake.app import cli

ROOT = Path(__file__).resolve().parent.parent
README = (ROOT / "README.md").read_text(encoding="utf-8")


def _quick_start_commands() -> list:
    quick = README.split("## Quick start", 1)[1].split("\n## ", 1)[0]
    return [b.strip() for b in re.findall(r"^```bash\n(.*?)^```", quick, flags=re.S | re.M)]


def test_ci_runs_exactly_the_readme_test_command():
    cmds = _quick_start_commands()
    assert len(cmds) == 2 and "pytest" in cmds[1] and cmds[0].startswith("python3 -m venv")
    ci = (ROOT / ".ci" / "run").read_text(encoding="utf-8").splitlines()
    assert cmds[1] in ci, "CI must run the README's test command as written"
    assert "-c .ci/constraints.txt" in cmds[1] and (ROOT / ".ci" / "constraints.txt").is_file()


def test_readme_states_how_long_every_command_takes():
    table = README.split("## How long each command takes", 1)[1].split("\n## ", 1)[0]
    rows = {r[0].strip().strip("`"): r[1] for r in
            (ln.strip("|").split("|") for ln in table.splitlines() if ln.startswith("| `"))}
    wanted = [c for c in cli._COMMAND_HELP if c != "bench"] + [f"bench {w}" for w in
                                                                ("gravity", "modes", "simulate", "sweep")]
    for c in wanted:
        assert c in rows, f"no duration for {c}"
        assert re.search(r"\d+(\.\d+)? (s|min)\b", rows[c]), rows[c]


def test_ci_builds_the_docs_with_warnings_as_errors_and_the_readme_names_the_build():
    """The docs extra holds Sphinx and myst-parser, pinned in the constraints; CI installs it and builds docs/
    with -W; the README names the build command; the gallery includes every example script and the API
    reference every module of the package."""
    ci = (ROOT / ".ci" / "run").read_text(encoding="utf-8")
    assert "'.[test,docs]'" in _quick_start_commands()[1]
    assert re.search(r"python -m sphinx -W .*-b html docs ", ci)
    assert "python -m sphinx -W -b html docs " in README
    pins = (ROOT / ".ci" / "constraints.txt").read_text(encoding="utf-8")
    assert re.search(r"^Sphinx==", pins, flags=re.M | re.I) and re.search(r"^myst-parser==", pins, flags=re.M)
    py = (ROOT / "pyproject.toml").read_text(encoding="utf-8")
    assert re.search(r'^docs = \[.*"sphinx.*"myst-parser', py, flags=re.M)
    gallery = (ROOT / "docs" / "examples.md").read_text(encoding="utf-8")
    assert {p.name for p in (ROOT / "docs" / "examples").glob("*.py")} == set(
        re.findall(r"literalinclude\} examples/(\S+\.py)", gallery))
    ref = (ROOT / "docs" / "api" / "reference.md").read_text(encoding="utf-8")
    documented = set(re.findall(r"^\.\. automodule:: (\S+)", ref, flags=re.M))
    for top, pkg in (("eptest_drake", "eptest_drake"), ("systems", "eptest_drake.systems"),
                     ("analysis", "eptest_drake.analysis")):
        for p in (ROOT / top).rglob("*.py"):
            parts = list(p.relative_to(ROOT / top).with_suffix("").parts)
            parts = parts[:-1] if parts[-1] == "__init__" else parts
            if top == "eptest_drake" and parts[:1] in (["systems"], ["analysis"]):
                continue
            assert ".".join([pkg] + parts) in documented, p


def test_the_durations_table_is_the_scripts():
    """The README's durations block is in the form docs/command_durations.py writes (rewriting it with no new
    row leaves it unchanged), and the script's rows cover every command the table must list."""
    import importlib.util

    spec = importlib.util.spec_from_file_location("command_durations", ROOT / "docs" / "command_durations.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    assert mod.rewrite(README, {}) == README
    assert set(cli._COMMAND_HELP) - {"bench"} <= set(mod.COMMANDS)
    assert mod.fmt_seconds(4.26) == "4.3 s" and mod.fmt_seconds(61.0) == "61 s" and mod.fmt_seconds(259.0) == "4.3 min"
    m = {"wall_s": 12.0, "cpu_s": 30.0, "load": 3.14}
    assert mod.rewrite(README, {"config": mod.row("config", m, "2026-01-01")}).count("(load 3.1, 2026-01-01)") == 1
