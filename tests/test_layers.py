"""The package's layers import only downwards: core (``eptest_drake/``) ← ``systems/`` ← ``analysis/`` ←
app (``eptest_drake/app/``), and every import stands at module top unless a comment says why it is deferred.

Each module is parsed (not imported), so a test failure names the file, the line and the import.
"""

import ast
import re
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
RANK = {"core": 0, "systems": 1, "analysis": 2, "app": 3}
#: third-party packages the core may import at module top (numpy, scipy, PyYAML), and the one Drake schema type:
#: the simulator settings are Drake's SimulatorConfig, declared by the configuration schema only.
CORE_ALLOWED_THIRD_PARTY = {"numpy", "scipy", "yaml"}
CORE_DRAKE_SCHEMA = ("eptest_drake/schema/sections.py", "pydrake.systems.analysis")


def _modules():
    for top in ("eptest_drake", "systems", "analysis"):
        for p in sorted((ROOT / top).rglob("*.py")):
            yield p


def _layer_of_file(p: Path) -> str:
    rel = p.relative_to(ROOT).parts
    if rel[0] in ("systems", "analysis"):
        return rel[0]
    return "app" if len(rel) > 2 and rel[1] == "app" else "core"


def _package_of_file(p: Path) -> list:
    """The dotted package a file belongs to once installed (systems/ → eptest_drake.systems, …)."""
    rel = list(p.relative_to(ROOT).parts)
    if rel[0] in ("systems", "analysis"):
        rel = ["eptest_drake"] + rel
    return rel[:-1]


def _layer_of_module(name: str):
    parts = name.split(".")
    if parts[0] != "eptest_drake":
        return None
    if len(parts) > 1 and parts[1] in ("app", "analysis", "systems"):
        return parts[1]
    return "core"


def _imports(p: Path):
    """(line, absolute module name, is_top_level, node) for every import in the file."""
    tree = ast.parse(p.read_text(encoding="utf-8"))
    top = {id(n) for n in tree.body}
    pkg = _package_of_file(p)
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            for a in node.names:
                yield node.lineno, a.name, id(node) in top, node
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = pkg[: len(pkg) - (node.level - 1)]
                mod = ".".join(base + ([node.module] if node.module else []))
            else:
                mod = node.module or ""
            names = [mod] if node.module else [f"{mod}.{a.name}" for a in node.names]
            for m in names:
                yield node.lineno, m, id(node) in top, node


def test_the_layer_rule_recognises_an_upward_import():
    """The checker itself: a systems module importing the app is caught; a downward import is not."""
    assert RANK[_layer_of_module("eptest_drake.app.cli")] > RANK[_layer_of_file(ROOT / "systems" / "plant.py")]
    assert _layer_of_module("eptest_drake.analysis.simulate") == "analysis"
    assert _layer_of_module("eptest_drake.model.inertia") == "core"
    assert _layer_of_module("numpy") is None
    assert _layer_of_file(ROOT / "eptest_drake" / "app" / "commands" / "modes.py") == "app"
    # relative imports resolve to the installed names
    assert _package_of_file(ROOT / "systems" / "diagram.py") == ["eptest_drake", "systems"]


#: The one upward import allowed: the package's front door, ``eptest_drake.<call>``, loads the app's API
#: inside the package's module-level ``__getattr__`` (deferred, never at module top).
FRONT_DOOR = ("eptest_drake/__init__.py", "eptest_drake.app.api")


def _front_door_ok(path: Path, m: str, is_top: bool) -> bool:
    return (str(path.relative_to(ROOT)), m) == FRONT_DOOR and not is_top


def test_no_module_imports_a_layer_above_its_own():
    up = []
    for path in _modules():
        mine = RANK[_layer_of_file(path)]
        up += [f"{path.relative_to(ROOT)}:{ln} imports {m}" for ln, m, top, _ in _imports(path)
               if _layer_of_module(m) and RANK[_layer_of_module(m)] > mine and not _front_door_ok(path, m, top)]
    assert not up, "\n".join(up)


def test_the_front_door_is_deferred_and_importing_the_package_loads_no_layer_above_the_core():
    """``import eptest_drake`` loads neither the app nor Drake; ``eptest_drake.simulate`` is the app's call."""
    import subprocess
    code = ("import sys, eptest_drake; assert 'eptest_drake.app' not in sys.modules and 'pydrake' not in "
            "sys.modules; import eptest_drake.app.api as a; assert eptest_drake.simulate is a.simulate")
    subprocess.run([sys.executable, "-c", code], check=True)
    assert not _front_door_ok(ROOT / FRONT_DOOR[0], FRONT_DOOR[1], True)      # at module top it is caught


def test_imports_stand_at_module_top_unless_a_comment_says_why():
    bad = []
    for path, ln, m, is_top in ((p, ln, m, top) for p in _modules() for ln, m, top, _ in _imports(p)):
        lines = path.read_text(encoding="utf-8").splitlines()
        if is_top:
            continue
        k, comment = ln - 2, [lines[ln - 1]]           # the import line and the comment block right above it
        while k >= 0 and lines[k].strip().startswith("#"):
            comment.append(lines[k])
            k -= 1
        if not any("Deferred" in c for c in comment):
            bad.append(f"{path.relative_to(ROOT)}:{ln} imports {m} inside a function with no comment saying why")
    assert not bad, "\n".join(bad)


def test_the_core_needs_only_numpy_and_scipy_at_import():
    """Top-level imports of the core: the standard library, numpy, scipy, PyYAML and the core itself."""
    bad = []
    for path, ln, m, is_top in ((p, ln, m, top) for p in _modules() if _layer_of_file(p) == "core"
                                for ln, m, top, _ in _imports(p)):
        root = m.split(".")[0]
        if not is_top or root in ("eptest_drake", "__future__") or root in sys.stdlib_module_names:
            continue
        if (str(path.relative_to(ROOT)), m) == CORE_DRAKE_SCHEMA:
            continue
        if root not in CORE_ALLOWED_THIRD_PARTY:
            bad.append(f"{path.relative_to(ROOT)}:{ln} imports {m}")
    assert not bad, "\n".join(bad)


#: The core's folders from the bottom floor up: a module imports only from its own folder's floor or below.
CORE_FLOORS = (("progress", "schema", "atomic"), ("model",), ("shapes",), ("capsule",), ("engines",), ("validation",),
               ("config",))


def _core_floor(name: str):
    """Floor of a core module given by its dotted name (``eptest_drake.model.inertia`` → 1), None outside."""
    parts = name.split(".")
    if parts[0] != "eptest_drake" or len(parts) < 2 or _layer_of_module(name) != "core":
        return None
    for i, folder in enumerate(CORE_FLOORS):
        if parts[1] in folder:
            return i
    return None


def test_the_core_floor_rule_recognises_an_upward_import():
    assert _core_floor("eptest_drake.validation.common") > _core_floor("eptest_drake.model.suspension")
    assert _core_floor("eptest_drake.config") == len(CORE_FLOORS) - 1
    assert _core_floor("eptest_drake.systems.plant") is None


def test_every_core_module_sits_in_a_folder_of_the_floor_order():
    """Each core module is in one of :data:`CORE_FLOORS`' folders (``app/`` aside): no file-name prefixes
    standing in for folders at the core's top."""
    stray = []
    for p in (ROOT / "eptest_drake").rglob("*.py"):
        parts = p.relative_to(ROOT).with_suffix("").parts
        if "app" in parts or parts == ("eptest_drake", "__init__"):
            continue
        if _core_floor(".".join(parts)) is None:
            stray.append(str(p.relative_to(ROOT)))
    assert not stray, "\n".join(stray)


def test_the_core_imports_only_its_own_floor_or_below():
    """Inside the core, folder floors import downwards only (:data:`CORE_FLOORS`)."""
    up = []
    for path in _modules():
        if _layer_of_file(path) != "core":
            continue
        mod = "eptest_drake." + ".".join(path.relative_to(ROOT).with_suffix("").parts[1:])
        mine = _core_floor(mod.removesuffix(".__init__"))
        if mine is None:
            continue
        for ln, m, _, _ in _imports(path):
            f = _core_floor(m)
            if f is not None and f > mine:
                up.append(f"{path.relative_to(ROOT)}:{ln} imports {m}")
    assert not up, "\n".join(up)


def test_no_module_is_over_about_450_lines():
    long = [f"{p.relative_to(ROOT)}: {n} lines" for p in _modules()
            if (n := len(p.read_text(encoding="utf-8").splitlines())) > 460]
    assert not long, "\n".join(long)


def _text_files():
    for top in ("eptest_drake", "systems", "analysis", "docs"):
        for p in sorted((ROOT / top).rglob("*")):
            if p.suffix in (".py", ".md") and "__pycache__" not in p.parts:
                yield p
    yield ROOT / "README.md"


def test_no_issue_numbers_design_sections_or_outside_paths_in_code_and_docs():
    bad = re.compile(r"\bissues? \d+\b|DESIGN\.md|§|\bshared/|\.\./")
    hits = [f"{p.relative_to(ROOT)}:{i}: {ln.strip()[:80]}" for p in _text_files()
            for i, ln in enumerate(p.read_text(encoding="utf-8").splitlines(), 1) if bad.search(ln)]
    assert not hits, "\n".join(hits)
