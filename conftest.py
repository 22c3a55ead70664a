"""Doctests of every module in the graspq package, imported by its installed name.

The repository keeps one folder per layer (solvers/, meshes/, ...) that the build maps
into ``graspq`` (pyproject.toml, ``[tool.setuptools.package-dir]``). pytest's own
``--doctest-modules`` would import ``solvers/closure.py`` as a second, top-level module
``solvers.closure``; this collector imports it as ``graspq.solvers.closure`` instead, so
each doctest runs against the module users import.
"""

from __future__ import annotations

import importlib
import tomllib
from pathlib import Path

from _pytest.doctest import DoctestModule

ROOT = Path(__file__).resolve().parent
FOLDERS = {ROOT / folder: name for name, folder in
           tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["setuptools"]["package-dir"].items()}


def module_name(path: Path) -> str | None:
    """The graspq module name of a source file, or None outside the package folders."""
    for folder, package in FOLDERS.items():
        if path.is_relative_to(folder):
            parts = path.relative_to(folder).with_suffix("").parts
            if parts[-1] == "__init__":
                parts = parts[:-1]
            return ".".join((package, *parts))
    return None


class PackageDoctests(DoctestModule):
    def _getobj(self):
        return importlib.import_module(module_name(self.path))


def pytest_collect_file(file_path: Path, parent):
    if file_path.suffix == ".py" and file_path.name != "__main__.py" and module_name(file_path):
        return PackageDoctests.from_parent(parent, path=file_path)
    return None
