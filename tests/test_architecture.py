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


# inside a layer: module prefix -> the prefixes of that layer it may import (the layers
# below are free); the longest matching prefix applies
INNER = {
    "graspq.service.routers": ("graspq.service.errors", "graspq.service.request_limits", "graspq.service.runtime",
                               "graspq.service.settings"),
    "graspq.service.middleware": ("graspq.service.middleware", "graspq.service.errors", "graspq.service.runtime",
                                  "graspq.service.settings"),
    "graspq.service.store": (),
    "graspq.service.settings": (),
    "graspq.service.errors": (),
    "graspq.api.schemas": ("graspq.api.schemas", "graspq.api.fields"),
    "graspq.api.pipeline": ("graspq.api.pipeline", "graspq.api.schemas", "graspq.api.mesh_source", "graspq.api.fields"),
    "graspq.api.fields": (),
    "graspq.api.mesh_source": (),
    "graspq.api.output": (),
}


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


@pytest.mark.parametrize("module", sorted(m for m in MODULES if any(m.startswith(k) for k in INNER)))
def test_inside_a_layer_routers_schemas_store_and_pipeline_depend_only_downwards(module):
    """Routers import no router, the store and settings nothing of the service, schemas no
    operation or pipeline, the pipeline no operation."""
    rule = max((k for k in INNER if module.startswith(k)), key=len)
    unit = unit_of(module)
    wrong = sorted(t for t in GRAPH[module] if unit_of(t) == unit and t != rule
                   and not any(t.startswith(a) for a in INNER[rule]))  # a prefix: schemas covers schemas_hand
    assert not wrong, f"{module} imports {wrong}; inside {unit} it may import only {INNER[rule]}"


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


def test_no_module_imports_another_packages_private_names():
    """No module reaches another package's private names (a leading underscore)."""
    bad = []
    for m, path in MODULES.items():
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.ImportFrom):
                src = _resolve(m, node)
                if src.startswith("graspq") and src != m and unit_of(src) != unit_of(m):
                    bad += [f"{m}: {src}.{a.name}" for a in node.names
                            if a.name.startswith("_") and not a.name.endswith("__")]
    assert not bad, bad


BARE = {Path(folder).name for folder in PACKAGE_DIRS.values()} - {"graspq"}
BARE_IMPORT = __import__("re").compile(
    r"^\s*(?:>>>\s*)?(?:from|import)\s+(" + "|".join(sorted(BARE)) + r")(?:\.|\s|$)", __import__("re").M)


def test_nothing_imports_a_folder_by_its_bare_name():
    """Code, doctests, examples, benchmarks and the docs' code all import ``graspq.solvers``,
    never ``solvers``: users have only ``graspq`` in site-packages. (Under pytest the
    repository root is on sys.path, so a bare import would quietly load a second copy.)"""
    files = [p for p in ROOT.rglob("*") if p.suffix in (".py", ".md") and ".venv" not in p.parts
             and "build" not in p.parts and ".git" not in p.parts and "node_modules" not in p.parts]
    bad = [f"{p.relative_to(ROOT)}:{text.count(chr(10), 0, m.start()) + 1}: {m.group(0).strip()}"
           for p in files for text in [p.read_text(errors="replace")] for m in BARE_IMPORT.finditer(text)]
    assert not bad, bad
