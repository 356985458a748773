"""Every ``tests/test_<file>.py::test_<name>`` a docstring or page names (after "Tested in:") exists.

The modules and pages are read as text, not imported; a reference counts if the named file defines a function
of that name (parametrised tests are named without their brackets).
"""

import ast
import re
from functools import cache
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
REF = re.compile(r"tests/(test_\w+)\.py::(test_\w+)")


def _sources():
    for top in ("eptest_drake", "systems", "analysis"):
        yield from sorted((ROOT / top).rglob("*.py"))
    yield from sorted((ROOT / "docs").glob("*.md"))
    yield ROOT / "README.md"


@cache
def _test_functions(module: str) -> frozenset:
    path = ROOT / "tests" / f"{module}.py"
    if not path.is_file():
        return frozenset()
    tree = ast.parse(path.read_text(encoding="utf-8"))
    return frozenset(n.name for n in ast.walk(tree) if isinstance(n, (ast.FunctionDef, ast.AsyncFunctionDef)))


def _missing(text: str) -> list:
    return [f"tests/{m}.py::{t}" for m, t in REF.findall(text) if t not in _test_functions(m)]


def test_the_checker_catches_a_reference_to_a_test_that_does_not_exist():
    assert _missing("Tested in: tests/test_shapes.py::test_solid_cylinder_textbook.") == []
    assert _missing("Tested in: tests/test_shapes.py::test_no_such_test") == ["tests/test_shapes.py::test_no_such_test"]
    assert _missing("Tested in: tests/test_nowhere.py::test_x") == ["tests/test_nowhere.py::test_x"]


def test_the_core_names_its_tests():
    """The gravity core cites the tests of its formulas (so the check below is not vacuous)."""
    core = [p for p in (ROOT / "eptest_drake").rglob("*.py") if "app" not in p.parts]
    n = sum(len(REF.findall(p.read_text(encoding="utf-8"))) for p in core)
    assert n >= 100, n


@pytest.mark.parametrize("path", list(_sources()), ids=lambda p: str(p.relative_to(ROOT)))
def test_every_named_test_exists(path):
    missing = _missing(path.read_text(encoding="utf-8"))
    assert not missing, f"{path.relative_to(ROOT)} names tests that do not exist: {', '.join(missing)}"
