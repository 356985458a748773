"""Shared test helpers."""

import pytest


@pytest.fixture
def cli_errors(capsys, tmp_path):
    """Run ``eptest-drake --config <yaml_text> <command>`` in-process; assert exit status 2 and return the
    stderr lines that are not progress lines (a good error is exactly one line)."""
    from eptest_drake.app.cli import main

    def run(yaml_text: str, command: str) -> list:
        f = tmp_path / "bad.yaml"
        f.write_text(yaml_text)
        assert main(["--config", str(f), "--out", str(tmp_path), command]) == 2
        return [ln for ln in capsys.readouterr().err.strip().splitlines() if not ln.startswith("[eptest-drake]")]

    return run
