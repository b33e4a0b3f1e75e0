"""The wheel installs and works without the source tree.

The project's wheel is built from a copy of the packaging files (pyproject.toml, README.md)
and the four packages, installed with pip into a fresh virtual environment that borrows
only the third-party libraries of the test environment (a path line in a .pth file: the
editable install's finder in that site-packages is not loaded). From a folder outside the
source tree it must then import every module it ships, solve one steady state and answer
`bifurc --help`. A non-editable install of the old pyproject.toml had no channel.effects
(no __init__.py in channel/, packages listed by hand): the model could not be built.
"""
from __future__ import annotations

import os
import shutil
import subprocess
import sys
import sysconfig
import zipfile
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
PACKAGES = ("bifurc", "channel", "continuation", "solvers")


def run(cmd, cwd, env=None):
    done = subprocess.run(cmd, cwd=cwd, env=env, capture_output=True, text=True, timeout=600)
    assert done.returncode == 0, f"{' '.join(map(str, cmd))}\n{done.stdout[-3000:]}\n{done.stderr[-3000:]}"
    return done.stdout


@pytest.fixture(scope="module")
def installed(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("wheel")
    src = tmp / "src"
    src.mkdir()
    for name in ("pyproject.toml", "README.md"):
        shutil.copy(ROOT / name, src / name)
    for pkg in PACKAGES:
        shutil.copytree(ROOT / pkg, src / pkg, ignore=shutil.ignore_patterns("__pycache__", "*.pyc"))
    dist = tmp / "dist"
    run([sys.executable, "-m", "pip", "wheel", "--no-deps", "--no-build-isolation", "-q",
         "-w", str(dist), str(src)], cwd=tmp)
    wheel = next(dist.glob("bifurc-*.whl"))
    venv = tmp / "venv"
    run([sys.executable, "-m", "venv", str(venv)], cwd=tmp)
    py = venv / "bin" / "python"
    site = Path(run([str(py), "-c", "import sysconfig; print(sysconfig.get_paths()['purelib'])"], cwd=tmp).strip())
    (site / "borrowed_libraries.pth").write_text(sysconfig.get_paths()["purelib"] + "\n")
    run([str(py), "-m", "pip", "install", "--no-deps", "--no-index", "-q", str(wheel)], cwd=tmp)
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "PYTHONHOME")}
    elsewhere = tmp / "elsewhere"
    elsewhere.mkdir()
    return {"wheel": wheel, "venv": venv, "python": py, "env": env, "cwd": elsewhere}


def test_the_wheel_holds_every_module_of_the_packages(installed):
    with zipfile.ZipFile(installed["wheel"]) as z:
        shipped = {n for n in z.namelist() if n.endswith(".py")}
    source = {str(p.relative_to(ROOT)) for pkg in PACKAGES for p in (ROOT / pkg).rglob("*.py")
              if "__pycache__" not in p.parts}
    assert source - shipped == set()
    assert "channel/effects/convection.py" in shipped and "bifurc/cli/__init__.py" in shipped


def test_the_installed_wheel_solves_a_steady_state_outside_the_source_tree(installed):
    code = (
        "import importlib, pkgutil, sys\n"
        "import bifurc, channel, continuation, solvers\n"
        f"assert not any(m.__file__.startswith({str(ROOT)!r}) for m in (bifurc, channel, continuation, solvers))\n"
        "for pkg in (bifurc, channel, continuation, solvers):\n"
        "    for info in pkgutil.walk_packages(pkg.__path__, pkg.__name__ + '.'):\n"
        "        if info.name != 'bifurc.__main__':\n"
        "            importlib.import_module(info.name)\n"
        "from bifurc import Channel\n"
        "st = Channel('coarse', c_lambda=1600.0).steady(re=50.0)\n"
        "print(bifurc.__file__, st.observables['y_min'], st.newton['residual'])\n")
    out = run([str(installed["python"]), "-c", code], cwd=installed["cwd"], env=installed["env"])
    path, y_min, residual = out.split()
    assert path.startswith(str(installed["venv"]))
    from bifurc import Channel
    here = Channel("coarse", c_lambda=1600.0).steady(re=50.0)
    assert float(y_min) == pytest.approx(here.observables["y_min"], abs=1e-12) and float(residual) < 1e-9


def test_the_installed_command_answers(installed):
    bifurc = installed["venv"] / "bin" / "bifurc"
    out = run([str(bifurc), "--help"], cwd=installed["cwd"], env=installed["env"])
    assert "steady" in out and "neutral" in out and "orbit" in out
    done = subprocess.run([str(bifurc), "paper", "--out", "p"], cwd=installed["cwd"], env=installed["env"],
                          capture_output=True, text=True, timeout=120)
    assert done.returncode == 2 and "--scenes DIR" in done.stderr, done.stderr
