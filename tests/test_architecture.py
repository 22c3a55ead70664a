"""The import graph: layers point one way and no module imports itself in a circle.

Every module of the graspq package is parsed (not imported), and each import it makes,
at the top or inside a function, becomes an edge. The layers, lowest first, are those
of docs/architecture.md: a module may import its own layer and the layers below it,
never one above it nor a sibling on the same level (service and batch are siblings).
"""

from __future__ import annotations

import ast
import sys
import tomllib
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PACKAGE_DIRS = tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["setuptools"]["package-dir"]

# unit -> the units it may import (besides itself); anything outside graspq is free
ALLOWED = {
    "graspq.errors": set(),
    "graspq.limits": set(),
    "graspq.solvers": {"graspq.errors", "graspq.limits"},
    "graspq.meshes": {"graspq.errors", "graspq.limits", "graspq.solvers"},
    "graspq.sim": {"graspq.errors", "graspq.limits", "graspq.solvers", "graspq.meshes"},
    "graspq.api": {"graspq.errors", "graspq.limits", "graspq.solvers", "graspq.meshes", "graspq.sim"},
    "graspq.service": {"graspq.errors", "graspq.limits", "graspq.solvers", "graspq.meshes", "graspq.sim",
                       "graspq.api"},
    "graspq.batch": {"graspq.errors", "graspq.limits", "graspq.solvers", "graspq.meshes", "graspq.sim",
                     "graspq.api"},
    "graspq.cli": {"graspq", "graspq.errors", "graspq.limits", "graspq.solvers", "graspq.meshes",
                   "graspq.sim", "graspq.api", "graspq.service", "graspq.batch"},
    "graspq.__main__": {"graspq.cli"},
    "graspq.client": set(),  # a REST client: installs and works without the rest of graspq
    "graspq": set(),  # the package root: version and docstring only
}


def _modules() -> dict[str, Path]:
    """graspq module name -> source file, for every .py file in the package folders."""
    found = {}
    for package, folder in PACKAGE_DIRS.items():
        base = ROOT / folder
        for path in base.rglob("*.py"):
            rel = path.relative_to(base).with_suffix("").parts
            if any(p.startswith(".") or p == "__pycache__" for p in rel):
                continue
            if rel[0] != "__init__" and (base / rel[0]).is_dir() is False and len(rel) > 1:
                continue
            # a folder mapped to another package of its own is listed under that one
            if package == "graspq" and len(rel) > 1:
                continue
            name = ".".join((package, *rel[:-1])) if rel[-1] == "__init__" else ".".join((package, *rel))
            found[name] = path
    return found


MODULES = _modules()
PACKAGES = {n for n, p in MODULES.items() if p.name == "__init__.py"}


def _resolve(module: str, node: ast.ImportFrom) -> str:
    if node.level == 0:
        return node.module or ""
    base = module.split(".") if module in PACKAGES else module.split(".")[:-1]
    base = base[: len(base) - (node.level - 1)]
    return ".".join(base + ([node.module] if node.module else []))


def imports_of(module: str) -> set[str]:
    """The graspq modules that ``module`` imports, resolved to module names."""
    tree = ast.parse(MODULES[module].read_text(), str(MODULES[module]))
    out = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            targets = [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            src = _resolve(module, node)
            targets = [f"{src}.{a.name}" if f"{src}.{a.name}" in MODULES else src for a in node.names]
        else:
            continue
        for t in targets:
            while t and t not in MODULES:  # `import graspq.solvers.x.y` -> the longest module
                t = t.rpartition(".")[0]
            if t and t.startswith("graspq") and t != module:
                out.add(t)
    return out


GRAPH = {m: imports_of(m) for m in MODULES}


def unit_of(module: str) -> str:
    return max((u for u in ALLOWED if module == u or module.startswith(u + ".")), key=len)


def test_every_package_folder_is_installed():
    """Each folder with an __init__.py is in pyproject's package list (else the wheel lacks it)."""
    listed = set(tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["setuptools"]["packages"])
    assert PACKAGES == listed, f"not listed: {sorted(PACKAGES - listed)}; listed, no folder: {sorted(listed - PACKAGES)}"


def test_every_module_belongs_to_a_layer():
    assert len(MODULES) > 50
    for m in MODULES:
        assert unit_of(m) in ALLOWED, m


@pytest.mark.parametrize("module", sorted(MODULES))
def test_imports_point_down(module):
    unit = unit_of(module)
    wrong = sorted(t for t in GRAPH[module] if unit_of(t) != unit and unit_of(t) not in ALLOWED[unit])
    assert not wrong, f"{module} ({unit}) imports {wrong}: only {sorted(ALLOWED[unit]) or 'nothing of graspq'}"


def test_no_import_circles():
    """Tarjan's strongly connected components: every one must be a single module."""
    index, low, stack, on, cycles = {}, {}, [], set(), []
    sys.setrecursionlimit(max(10_000, sys.getrecursionlimit()))

    def visit(v):
        index[v] = low[v] = len(index)
        stack.append(v)
        on.add(v)
        for w in GRAPH[v]:
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = []
            while True:
                w = stack.pop()
                on.discard(w)
                comp.append(w)
                if w == v:
                    break
            if len(comp) > 1:
                cycles.append(sorted(comp))

    for v in GRAPH:
        if v not in index:
            visit(v)
    assert not cycles, f"import circles: {cycles}"


def test_a_package_imports_its_own_modules_relatively_or_by_full_name():
    """No module reaches another package's private names (a leading underscore)."""
    bad = []
    for m, path in MODULES.items():
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.ImportFrom):
                src = _resolve(m, node)
                if src.startswith("graspq") and src != m and unit_of(src) != unit_of(m):
                    bad += [f"{m}: {src}.{a.name}" for a in node.names if a.name.startswith("_")]
    assert not bad, bad
