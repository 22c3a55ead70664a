"""The built wheel installs one import package, graspq, and nothing generic.

The wheel is built from this checkout and installed without dependencies into a new,
empty virtual environment; the dependencies come from the test environment's
site-packages on PYTHONPATH (a plain path entry: its .pth files, among them the editable
install's finder, are not run, so only the wheel can provide graspq). It is imported from
a directory holding a ``service.py`` and a ``solvers.py`` that would shadow generic
top-level modules, and its console script runs.
"""

from __future__ import annotations

import os
import subprocess
import sys
import sysconfig
import venv
import zipfile
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def wheel(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("wheel")
    r = subprocess.run([sys.executable, "-m", "pip", "wheel", "-q", "--no-deps", "-w", str(out), str(ROOT)],
                       capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, r.stderr[-3000:]
    (path,) = out.glob("graspq-*.whl")
    return path


def test_the_wheel_holds_only_the_graspq_package(wheel):
    tops = {name.split("/")[0] for name in zipfile.ZipFile(wheel).namelist()}
    assert tops == {"graspq", wheel.name.split("-py3")[0] + ".dist-info"}, tops
    names = set(zipfile.ZipFile(wheel).namelist())
    for module in ("graspq/solvers/grasp_map.py", "graspq/meshes/loading.py", "graspq/api/schemas.py",
                   "graspq/service/app.py", "graspq/batch/pipeline.py", "graspq/client/rest.py",
                   "graspq/service/static/viewer/index.html"):
        assert module in names, module


def test_a_clean_venv_imports_graspq_next_to_shadowing_modules(wheel, tmp_path):
    env_dir = tmp_path / "venv"
    venv.create(env_dir, with_pip=True)
    py = env_dir / "bin" / "python"
    r = subprocess.run([str(py), "-m", "pip", "install", "-q", "--no-deps", "--no-index", str(wheel)],
                       capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr[-3000:]
    work = tmp_path / "planner"
    work.mkdir()
    for name in ("service.py", "solvers.py", "meshes.py"):
        (work / name).write_text("raise ImportError('a user module was imported instead of graspq')\n")
    deps = sysconfig.get_paths()["purelib"]
    env = {**os.environ, "PYTHONPATH": deps}
    probe = (
        "import graspq, graspq.solvers, graspq.meshes, graspq.api.schemas, graspq.service.app, "
        "graspq.batch.pipeline, graspq.client, graspq.cli\n"
        "print('graspq imported', flush=True)\n"
        "import service\n"  # the user's own module is the one `service` names
    )
    r = subprocess.run([str(py), "-c", probe], cwd=work, env=env, capture_output=True, text=True, timeout=120)
    assert r.stdout == "graspq imported\n", r.stderr[-3000:]  # no graspq module reached the user's files
    assert "a user module was imported instead of graspq" in r.stderr  # and theirs still import
    check = (
        "import graspq.solvers as s, graspq.service.app as a, sys\n"
        "assert s.__file__.startswith(sys.prefix), s.__file__\n"
        "assert a.__file__.startswith(sys.prefix), a.__file__\n"
        "import importlib, pkgutil, graspq\n"
        "mods = [m.name for m in pkgutil.walk_packages(graspq.__path__, 'graspq.') if m.name != 'graspq.__main__']\n"
        "for name in mods: importlib.import_module(name)\n"
        "assert len(mods) > 80 and 'graspq.sim.run' in mods and 'graspq.solvers.reference' in mods, len(mods)\n"
        "from graspq.service.app import create_app\n"
        "from graspq.service.settings import Settings\n"
        "import tempfile\n"
        "app = create_app(Settings(data_dir=tempfile.mkdtemp()))\n"
        "assert '/v1/quality' in app.openapi()['paths']\n"
        "print('ok', graspq_version := __import__('graspq').__version__)\n"
    )
    r = subprocess.run([str(py), "-c", check], cwd=work, env=env, capture_output=True, text=True, timeout=120)
    assert r.returncode == 0 and r.stdout.startswith("ok"), r.stderr[-3000:]
    r = subprocess.run([str(env_dir / "bin" / "graspq"), "--version"], cwd=work, env=env,
                       capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr[-3000:]


def test_the_dockerfile_copies_every_package_folder():
    """No Docker engine runs here, so the image build is checked by reading it: the build
    stage must copy each folder pyproject maps into graspq before `pip install .`."""
    import tomllib

    folders = set(tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["setuptools"]["package-dir"].values())
    text = (ROOT / "Dockerfile").read_text()
    copied = {line.split()[1] for line in text.splitlines() if line.startswith("COPY ") and "--from" not in line}
    assert folders <= copied, f"the Dockerfile does not copy {sorted(folders - copied)}"
    assert text.index("COPY graspq") < text.index("pip install .")
