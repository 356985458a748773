"""Every script in docs/examples runs as written, and what it prints agrees with an independent value."""

import re
import runpy
from pathlib import Path

import pytest

EXAMPLES = Path(__file__).resolve().parent.parent / "docs" / "examples"


def _run(name: str, capsys) -> str:
    runpy.run_path(str(EXAMPLES / name), run_name="__main__")
    return capsys.readouterr().out


def _numbers(pattern: str, text: str) -> list:
    return [float(v) for v in re.findall(pattern, text)]


def test_every_example_is_tested():
    tested = {n[len("test_"):] for n in globals() if n.startswith("test_")}
    scripts = {p.stem for p in EXAMPLES.glob("*.py")}
    assert scripts and scripts <= tested, sorted(scripts - tested)


def test_capsule_gravity_orders(capsys):
    out = _run("capsule_gravity_orders.py", capsys)
    p1 = _numbers(r"P1 on y = ([-+0-9.e]+) g", out)
    unequal, equal = p1[:5], p1[5:]
    assert unequal[0] == equal[0] > 0                       # the monopole does not see the shape
    assert equal[2] < 1e-10 * unequal[2]                    # equal second moments kill the quadrupole


def test_modes_and_precession(capsys):
    out = _run("modes_and_precession.py", capsys)
    f = {lab: v for v, lab in re.findall(r"([0-9.]+) Hz  (.+)", out)}
    assert float(f["differential torsion"]) == pytest.approx(2.999, rel=1e-3)     # the paper's Figure 9
    assert float(f["common torsion"]) == pytest.approx(3.486, rel=1e-3)
    assert "minor-axis spinner, prograde" in out and "holds" in out


def test_fall_and_eta_linearity(capsys):
    out = _run("fall_and_eta_linearity.py", capsys)
    (diff,) = _numbers(r"difference of the estimates: ([-+0-9.e]+)", out)
    assert diff == pytest.approx(1.0e-8, rel=1e-4)


def test_own_plant_capsule_gravity(capsys):
    out = _run("own_plant_capsule_gravity.py", capsys)
    (rel,) = _numbers(r"relative difference: ([-+0-9.e]+)", out)
    assert rel < 1e-12


def test_small_sweep(capsys):
    out = _run("small_sweep.py", capsys)
    peaks = dict(zip(_numbers(r"rate error +([0-9.]+) deg/s", out), _numbers(r"= ([0-9.e+-]+) m", out)))
    assert set(peaks) == {0.0, 0.1, 1.0, 10.0}
    assert peaks[1.0] / peaks[0.1] == pytest.approx(10.0, rel=0.01)   # precession-driven: linear in the rate
    assert "Dask dashboard at http://127.0.0.1:" in out
