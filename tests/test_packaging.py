"""The built wheel holds every package of the source tree and the package data the tools read at run time (the
golden file, the shipped configurations), so a plain (non-editable) ``pip install .`` works like the checkout.

The full check — a fresh venv, ``pip install .``, ``eptest-drake golden`` passing — is the slow test below."""

import subprocess
import sys
import zipfile
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent


@pytest.fixture(scope="module")
def wheel(tmp_path_factory):
    out = tmp_path_factory.mktemp("wheel")
    r = subprocess.run([sys.executable, "-m", "pip", "wheel", "-q", str(ROOT), "--no-deps", "-w", str(out)],
                       capture_output=True, text=True, timeout=600)
    if r.returncode != 0:
        pytest.skip(f"pip could not build the wheel here: {r.stderr.strip()[-300:]}")
    (whl,) = out.glob("*.whl")
    return set(zipfile.ZipFile(whl).namelist())


def _installed_name(p: Path) -> str:
    rel = p.relative_to(ROOT).as_posix()
    return "eptest_drake/" + rel if rel.split("/")[0] in ("systems", "analysis") else rel


def test_the_wheel_holds_every_module(wheel):
    modules = [p for top in ("eptest_drake", "systems", "analysis") for p in (ROOT / top).rglob("*.py")
               if "__pycache__" not in p.parts]
    missing = [_installed_name(p) for p in modules if _installed_name(p) not in wheel]
    assert not missing, missing


def test_the_wheel_holds_the_package_data(wheel):
    data = [p for p in (ROOT / "eptest_drake" / "data").rglob("*") if p.is_file() and p.suffix in (".json", ".yaml")]
    assert any(p.name == "golden_headline.json" for p in data) and any(p.parent.name == "configs" for p in data)
    missing = [_installed_name(p) for p in data if _installed_name(p) not in wheel]
    assert not missing, missing
    assert not any(n.startswith(("systems/", "analysis/")) for n in wheel)   # no generic top-level import names


@pytest.mark.slow
def test_golden_passes_from_a_non_editable_install(tmp_path):
    venv = tmp_path / "venv"
    subprocess.run([sys.executable, "-m", "venv", str(venv)], check=True, timeout=300)
    pip = [str(venv / "bin" / "pip"), "install", "-q", "-c", str(ROOT / ".ci" / "constraints.txt"), str(ROOT)]
    subprocess.run(pip, check=True, timeout=1800)
    work = tmp_path / "elsewhere"
    work.mkdir()
    r = subprocess.run([str(venv / "bin" / "eptest-drake"), "golden", "-q"], cwd=work, capture_output=True,
                       text=True, timeout=1800, env={"MPLBACKEND": "Agg", "PATH": "/usr/bin:/bin"})
    assert r.returncode == 0, r.stderr[-2000:]
    assert list(work.iterdir()) == []                      # it wrote nothing where it was run
