"""The README's "Python API" examples run as written, and their results agree with independent values: the
injected EP violation, and Newton's closed form for a uniform ball and a point mass."""

import re
from pathlib import Path

import pytest

from eptest_drake.model.constants import G

README = Path(__file__).resolve().parent.parent / "README.md"


def _api_blocks():
    """The ```python blocks of the README section "## Python API", in order."""
    text = README.read_text(encoding="utf-8")
    m = re.search(r"^## Python API\n(.*?)(?=^## )", text, flags=re.S | re.M)
    assert m, "README has no '## Python API' section"
    return re.findall(r"^```python\n(.*?)^```", m.group(1), flags=re.S | re.M)


def _run(code: str) -> dict:
    ns = {"__name__": "readme_example"}
    exec(compile(code, str(README), "exec"), ns)
    return ns


def test_readme_has_the_two_examples():
    blocks = _api_blocks()
    assert len(blocks) == 2
    assert "build_fall_diagram" in blocks[0] and "add_capsule_gravity" in blocks[1]


def test_readme_fall_example_recovers_the_injected_eta(capsys):
    ns = _run(_api_blocks()[0])
    eta = ns["cfg"].simulation.eta
    assert eta == 1e-8 and ns["record"].t[-1] == pytest.approx(2.0)
    est = ns["estimate"]
    assert 0 < est.sigma < 0.1 * eta                     # a 2 s fall resolves it...
    assert abs(est.eta - eta) < 5 * est.sigma           # ...and finds the injected value
    assert capsys.readouterr().out.startswith("eta = ")


def test_readme_own_plant_example_is_newtons_point_mass():
    ns = _run(_api_blocks()[1])
    m, M, r = 2.0, 500.0, 1.0
    a = G * M / r ** 2
    # the force on the ball at rest: toward the lump (+z), G M m / r², every higher order zero for a ball
    assert ns["F_W"] == pytest.approx([0.0, 0.0, G * M * m / r ** 2], rel=1e-12, abs=1e-12 * G * M * m)
    # after 1 s of free fall towards it: ½ a t² (the change of r over 1.7e-8 m is negligible)
    assert ns["z_ball"] == pytest.approx(0.5 * a * 1.0 ** 2, rel=1e-6)
