"""Shared test helpers."""

import fcntl
import shutil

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


#: A short configuration for an end-to-end report in the default suite (about a minute on 2 cores): a coarse
#: capsule, a 12 s fall, a 7-case sweep of 2 s falls, a two-generation design search on a coarse map.
REDUCED_REPORT = """
gravity:
  spin_angles: 32
  capsule: {n_nodes: 2000}
simulation:
  duration_s: 12.0   # the budget refuses records shorter than 2/(f_s − λ): 9.3 s, 11.5 s for the chosen design
sweep:
  duration_s: 2.0
  rate_error_deg_s: [0.0, 1.0]
  rate_error_direction_deg: [0.0]
  cm_offset_m: [1e-6, 1e-4]
  cm_offset_directions: [[1.0, 0.0, 0.0]]
  inertia_scale_Cx: [1.0]
  mc_cases: 2
design: {maxiter: 2, popsize: 3, polish_evaluations: 0, map_points: [5, 6], map_nodes: [4, 4]}
campaign: {falls: 2}
"""


@pytest.fixture(scope="session")
def reduced_report(tmp_path_factory, request):
    """The output directory of ``eptest-drake report`` on :data:`REDUCED_REPORT`, built once per run: under
    pytest-xdist the first worker that needs it builds it under a file lock in the run's shared temporary
    directory, and the others read it there."""
    from eptest_drake.app.cli import main

    def build(out):
        cfg = out / "reduced.yaml"
        cfg.write_text(REDUCED_REPORT)
        assert main(["-q", "--config", str(cfg), "--out", str(out), "report", "--workers", "1"]) == 0
        (out / ".built").write_text("ok")
        return out

    if not hasattr(request.config, "workerinput"):            # one process: a directory of this session
        return build(tmp_path_factory.mktemp("report"))
    shared = tmp_path_factory.getbasetemp().parent / "reduced_report"
    with open(tmp_path_factory.getbasetemp().parent / "reduced_report.lock", "w") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)
        if (shared / ".built").is_file():
            return shared
        shutil.rmtree(shared, ignore_errors=True)             # a build that failed half-way
        shared.mkdir()
        return build(shared)
