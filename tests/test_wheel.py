"""jetgen as a user installs it: a wheel from ``pip wheel .`` in a fresh virtual environment,
run from a directory outside the repository, on a system file and on a system that an
installed package adds through the entry-point group ``jetgen.systems``.

The fresh environment gets the wheel alone; jetgen's dependencies (casadi, numpy, ...) are
made importable from the development environment by a path file, so that nothing is
downloaded, and the test checks that ``jetgen`` itself is imported from the wheel.
"""

import shutil
import site
import subprocess
import sys
import sysconfig
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


def _run(command, cwd, env=None):
    done = subprocess.run([str(c) for c in command], cwd=cwd, capture_output=True, text=True,
                          env=env)  # fmt: skip
    assert done.returncode == 0, f"{' '.join(map(str, command))}: {done.stderr[-2000:]}"
    return done.stdout


@pytest.fixture(scope="module")
def fresh(tmp_path_factory):
    """A fresh venv holding the jetgen wheel (and a small package with an entry point)."""
    base = tmp_path_factory.mktemp("wheel")
    dist = base / "dist"
    pip = [sys.executable, "-m", "pip", "--disable-pip-version-check", "-q"]
    _run([*pip, "wheel", "--no-deps", "--no-build-isolation", "-w", dist, ROOT], base)
    venv = base / "venv"
    _run([sys.executable, "-m", "venv", venv], base)
    python = venv / "bin" / "python"
    purelib = Path(_run([python, "-c", "import sysconfig; print(sysconfig.get_paths()['purelib'])"],
                        base).strip())  # fmt: skip
    dependencies = [sysconfig.get_paths()["purelib"], *site.getsitepackages()]
    (purelib / "jetgen_dependencies.pth").write_text("\n".join(dict.fromkeys(dependencies)) + "\n")
    wheel = next(dist.glob("jetgen-*.whl"))
    _run([python, "-m", "pip", "install", "-q", "--no-deps", "--no-index", wheel], base)
    # A package of the user's that adds the car through the entry point.
    package = base / "carpkg"
    (package / "carpkg").mkdir(parents=True)
    shutil.copy(ROOT / "examples" / "car.py", package / "carpkg" / "car.py")
    (package / "carpkg" / "__init__.py").write_text("")
    (package / "pyproject.toml").write_text(
        '[build-system]\nrequires = ["setuptools"]\nbuild-backend = "setuptools.build_meta"\n'
        '[project]\nname = "carpkg"\nversion = "1.0"\n'
        '[project.entry-points."jetgen.systems"]\ncar = "carpkg.car:Car"\n'
    )
    _run([*pip, "wheel", "--no-deps", "--no-build-isolation", "-w", dist, package], base)
    _run([python, "-m", "pip", "install", "-q", "--no-deps", "--no-index",
          next(dist.glob("carpkg-*.whl"))], base)  # fmt: skip
    return venv


def test_the_installed_wheel_takes_a_system_file_to_the_cortex_m0(fresh, tmp_path):
    python, jetgen = fresh / "bin" / "python", fresh / "bin" / "jetgen"
    where = _run([python, "-c", "import jetgen; print(jetgen.__file__)"], tmp_path)
    assert where.startswith(str(fresh)), f"jetgen imported from {where}, not from the wheel"
    shutil.copy(ROOT / "examples" / "car.py", tmp_path / "car.py")
    _run([jetgen, "simulate", "./car.py"], tmp_path)
    _run([jetgen, "generate", "./car.py", "--variant", "fixed"], tmp_path)
    out = _run([jetgen, "compare", "./car.py", "--variant", "fixed"], tmp_path)
    assert "OUTSIDE" not in out
    out = _run([jetgen, "count", "./car.py", "--variant", "fixed"], tmp_path)
    assert "worst" in out


def test_an_installed_package_adds_its_system_through_the_entry_point(fresh, tmp_path):
    jetgen = fresh / "bin" / "jetgen"
    listed = _run([jetgen, "list"], tmp_path)
    assert "car: kinematic car" in listed and "from: entry point car (carpkg)" in listed
    _run([jetgen, "generate", "car", "--variant", "fixed"], tmp_path)
    out = _run([jetgen, "compare", "car", "--scenario", "circle", "--variant", "fixed"], tmp_path)
    assert "OUTSIDE" not in out
