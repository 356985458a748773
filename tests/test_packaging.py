"""The built wheel holds every package of the source tree and the package data the tools read at run time (the
golden file, the shipped configurations), so a plain (non-editable) ``pip install .`` works like the checkout.

The full check — a fresh venv, ``pip install .``, ``eptest-drake golden`` passing — is the slow test below."""

import contextlib
import os
import shutil
import subprocess
import sys
import tempfile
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


# ------------------------------------------------------------------ any user, any install
_UNPRIVILEGED = (["setpriv", "--reuid=65534", "--regid=65534", "--clear-groups"],
                 "uid 65534 (nobody)")
#: the superuser without a single capability: file permissions bind it like any user (no CAP_DAC_OVERRIDE)
_NO_CAPABILITIES = (["setpriv", "--inh-caps=-all", "--bounding-set=-all"], "uid 0 with every capability dropped")


def _read_only_install(root: Path) -> Path:
    """The package laid out as ``pip install .`` installs it (eptest_drake/, eptest_drake/systems,
    eptest_drake/analysis), without any cache, every file and directory read-only."""
    site = root / "site"
    shutil.copytree(ROOT / "eptest_drake", site / "eptest_drake", ignore=shutil.ignore_patterns("__pycache__"))
    for sub in ("systems", "analysis"):
        shutil.copytree(ROOT / sub, site / "eptest_drake" / sub, ignore=shutil.ignore_patterns("__pycache__"))
    (site / "tinykernel.py").write_text("from eptest_drake.systems.wrench_kernel import compile_kernel\n\n\n"
                                        "def _plus_one(x):\n    return x + 1\n\n\nplus_one = compile_kernel(_plus_one)\n")
    for p in sorted(site.rglob("*"), reverse=True):
        p.chmod(0o555 if p.is_dir() else 0o444)
    site.chmod(0o555)
    return site


def _unprivileged_runner(root: Path):
    """(command prefix, who) of the first way this machine allows to run the venv's Python as a user who can
    write neither the installed package nor a home: uid 65534, else the superuser stripped of every
    capability; None where neither works (no setpriv, not root, or the interpreter unreadable to both)."""
    if shutil.which("setpriv") is None or not hasattr(os, "geteuid") or os.geteuid() != 0:
        return None
    for prefix, who in (_UNPRIVILEGED, _NO_CAPABILITIES):
        r = subprocess.run(prefix + [sys.executable, "-c", "import numba"], capture_output=True,
                           cwd=root, timeout=300)
        if r.returncode == 0:
            return prefix, who
    return None


def _as_user(prefix, site, home, tmp, code, *args):
    env = {"HOME": str(home), "TMPDIR": str(tmp), "PYTHONPATH": str(site), "PATH": "/usr/bin:/bin",
           "MPLBACKEND": "Agg"}
    return subprocess.run(prefix + [sys.executable, "-c", code, *args], capture_output=True, text=True, cwd=tmp,
                          env=env, timeout=1200)


@pytest.fixture
def unprivileged(tmp_path):
    """A read-only install, an unwritable home and a private temporary directory, readable by uid 65534
    (under a 0755 directory of /tmp, not pytest's 0700 one); skipped with a note where no unprivileged run
    is possible."""
    root = Path(tempfile.mkdtemp(prefix="eptest-unprivileged-"))
    os.chmod(root, 0o755)
    try:
        site = _read_only_install(root)
        home = root / "home"
        home.mkdir(mode=0o555)
        tmp = root / "tmp"
        tmp.mkdir()
        runner = _unprivileged_runner(root)
        if runner is None:
            pytest.skip("this machine allows no unprivileged run of this interpreter (needs setpriv as root, and "
                        "the interpreter readable by uid 65534 or a kernel that lets root drop its capabilities)")
        prefix, who = runner
        if who.startswith("uid 65534"):
            os.chown(tmp, 65534, 65534)
        yield prefix, who, site, home, tmp
    finally:
        for p in [root, *root.rglob("*")]:
            if p.is_dir() and not p.is_symlink():
                with contextlib.suppress(OSError):
                    p.chmod(0o755)
        shutil.rmtree(root, ignore_errors=True)


_RUN_CLI = "import sys\nfrom eptest_drake.app.cli import main\nsys.exit(main(sys.argv[1:]))"


def test_an_unprivileged_user_runs_a_read_only_install(unprivileged):
    """A user who can write neither the installed package nor a home (``setpriv --reuid=65534`` where the
    interpreter is readable by it, else the superuser without capabilities) on a read-only copy of the
    package: ``--version`` runs without a traceback or a warning, every compiled kernel keeps
    its cache in the private ``$TMPDIR/eptest-drake-numba-<uid>`` (mode 0700), a kernel compiled there is
    cached there, and with that directory planted open to every account the kernels compile without a cache."""
    prefix, who, site, home, tmp = unprivileged
    r = _as_user(prefix, site, home, tmp, _RUN_CLI, "--version")
    assert r.returncode == 0 and r.stdout.startswith("eptest-drake ") and r.stderr == "", (who, r.stderr[-2000:])
    probe = ("import os, tinykernel\nfrom eptest_drake.systems import forces_kernel, wrench_kernel\n"
             "assert tinykernel.plus_one(41) == 42\n"
             "print(repr(wrench_kernel.KERNEL_CACHE))\n")
    r = _as_user(prefix, site, home, tmp, probe)
    assert r.returncode == 0, (who, r.stderr[-2000:])
    kernels = eval(r.stdout.strip().splitlines()[-1])
    (private,) = set(kernels.values())
    assert Path(private).parent == tmp and Path(private).name.startswith("eptest-drake-numba-")
    assert os.stat(private).st_mode & 0o777 == 0o700
    assert set(kernels) == {"_tensor_contraction", "_spring", "_generalized_forces", "_plus_one"}
    assert any(p.name.startswith("tinykernel._plus_one") and p.suffix == ".nbi" for p in Path(private).rglob("*"))
    assert not any(p.name == "__pycache__" for p in site.rglob("*"))        # nothing written in the install
    shutil.rmtree(private)
    os.mkdir(private)
    os.chmod(private, 0o777)            # planted, open to every account: never used for compiled code
    r = _as_user(prefix, site, home, tmp, probe)
    assert r.returncode == 0, (who, r.stderr[-2000:])
    assert set(eval(r.stdout.strip().splitlines()[-1]).values()) == {"none"}


@pytest.mark.slow
def test_an_unprivileged_user_simulates_a_fall_from_a_read_only_install(unprivileged):
    """The same user runs a short fall (the compiled force kernels on the Diagram's path) into an --out of
    its own: exit 0, the fall's files written, nothing written in the install or the home."""
    prefix, who, site, home, tmp = unprivileged
    r = _as_user(prefix, site, home, tmp, _RUN_CLI, "simulate", "--duration", "3", "-q", "--out", str(tmp / "out"))
    assert r.returncode == 0 and (tmp / "out" / "peaks.json").is_file(), (who, r.stderr[-2000:])
    assert not list(home.iterdir()) and not any(p.name == "__pycache__" for p in site.rglob("*"))
