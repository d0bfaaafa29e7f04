"""The package's layout holds: no import cycle, no private name used across modules, the analysis side free of
numba, modules of a readable size, and ruff clean.

These read the source (``ast``), not the running package, so a function-level import counts as much as one at the
top of a module: ``ensemble`` importing ``digest`` inside a method while ``digest`` imports ``ensemble`` is a
cycle all the same (it decides which module must be read first, and breaks when one of them moves).
"""

from __future__ import annotations

import ast
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

SRC = Path(__file__).resolve().parents[1] / "src"
PACKAGE = SRC / "quadrons"

#: Modules allowed past :data:`MAX_LINES`: the numba kernels of the engine, whose loops are long by nature.
KERNELS = {"quadrons.dem.hard_discs"}
#: Modules still to be split (issue 20, moves 2, 3 and 5); each must still exceed the limit, so the list shrinks.
STILL_TO_SPLIT: set[str] = set()
MAX_LINES = 900


def _modules() -> dict[str, Path]:
    out = {}
    for path in sorted(PACKAGE.rglob("*.py")):
        parts = path.relative_to(SRC).with_suffix("").parts
        name = ".".join(parts[:-1] if parts[-1] == "__init__" else parts)
        out[name] = path
    return out


MODULES = _modules()


def _absolute(module: str, path: Path, level: int, target: str | None) -> str:
    if level == 0:
        return target or ""
    base = module.split(".") if path.name == "__init__.py" else module.split(".")[:-1]
    base = base[: len(base) - (level - 1)]
    return ".".join(base + ([target] if target else []))


def _imports(module: str, path: Path):
    """(imported module, imported name or None, line) for every import of a package module, anywhere in ``module``."""
    for node in ast.walk(ast.parse(path.read_text(), str(path))):
        if isinstance(node, ast.ImportFrom):
            source = _absolute(module, path, node.level, node.module)
            if source.split(".")[0] != "quadrons":
                continue
            for alias in node.names:
                sub = f"{source}.{alias.name}"
                if sub in MODULES:
                    yield sub, None, node.lineno, alias.asname or alias.name
                else:
                    yield source, alias.name, node.lineno, alias.asname or alias.name
        elif isinstance(node, ast.Import):
            for alias in node.names:
                if alias.name.split(".")[0] == "quadrons":
                    yield alias.name, None, node.lineno, alias.asname


def _graph() -> dict[str, set[str]]:
    edges: dict[str, set[str]] = {m: set() for m in MODULES}
    for module, path in MODULES.items():
        for target, _, _, _ in _imports(module, path):
            if target in MODULES and target != module:
                edges[module].add(target)
    return edges


def _cycles(edges: dict[str, set[str]]) -> list[list[str]]:
    """Strongly connected components of more than one module (Tarjan)."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    found: list[list[str]] = []

    def visit(v: str) -> None:
        index[v] = low[v] = len(index)
        stack.append(v)
        on_stack.add(v)
        for w in sorted(edges[v]):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on_stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            component = []
            while True:
                w = stack.pop()
                on_stack.discard(w)
                component.append(w)
                if w == v:
                    break
            if len(component) > 1:
                found.append(sorted(component))

    for v in sorted(edges):
        if v not in index:
            visit(v)
    return found


def _is_private(name: str) -> bool:
    return name.startswith("_") and not (name.startswith("__") and name.endswith("__"))


def _package_of(module: str) -> str:
    path = MODULES[module]
    return module if path.name == "__init__.py" else module.rsplit(".", 1)[0]


def test_the_graph_sees_the_imports_it_must_see():
    """The checks below are only as good as the graph: it must hold known edges, top-level and in functions."""
    edges = _graph()
    assert "quadrons.dem.forces" in edges["quadrons.dem.integrate"]  # from .forces import (...)
    assert "quadrons.ensemble" in edges["quadrons.structure"]  # `from . import ensemble`, inside a function
    assert "quadrons.assemblies" in edges["quadrons.digest"]
    assert _cycles({"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}) == [["a", "b", "c"]]


def test_no_import_cycle():
    assert _cycles(_graph()) == []


def test_assemblies_is_the_ground_floor():
    """The names of the assemblies and the paper's numbers import nothing of the package."""
    assert _graph()["quadrons.assemblies"] == set()


def test_no_private_name_crosses_a_module():
    """No module imports, or reads through a module alias, another module's ``_name``; a private module
    (``dem/_jit.py``) is imported only from its own package."""
    problems = []
    for module, path in MODULES.items():
        aliases = {}
        for target, name, line, bound in _imports(module, path):
            where = f"{path.relative_to(SRC)}:{line}"
            if name is not None and _is_private(name) and target != module:
                problems.append(f"{where} imports {target}.{name}")
            if name is None and target in MODULES:
                last = target.rsplit(".", 1)[-1]
                if _is_private(last) and _package_of(module) != target.rsplit(".", 1)[0]:
                    problems.append(f"{where} imports the private module {target}")
                if bound:
                    aliases[bound] = target
        for node in ast.walk(ast.parse(path.read_text())):
            if (isinstance(node, ast.Attribute) and isinstance(node.value, ast.Name) and node.value.id in aliases
                    and _is_private(node.attr) and aliases[node.value.id] != module):
                problems.append(f"{path.relative_to(SRC)}:{node.lineno} reads {aliases[node.value.id]}.{node.attr}")
    assert problems == []


@pytest.mark.parametrize("module", ["quadrons.assemblies", "quadrons.cache", "quadrons.figures", "quadrons.digest",
                                    "quadrons.evidence", "quadrons.verdicts", "quadrons.presets",
                                    "quadrons.dem.params"])
def test_the_analysis_side_does_not_import_numba(module):
    """Reading digests, drawing figures and naming runs need no JIT compiler (a figure-only reader starts fast)."""
    code = f"import sys, {module}; print('numba' in sys.modules)"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "False"


def test_modules_keep_a_readable_size():
    sizes = {m: len(p.read_text().splitlines()) for m, p in MODULES.items()}
    too_long = {m for m, n in sizes.items() if n > MAX_LINES} - KERNELS - STILL_TO_SPLIT
    assert too_long == set(), {m: sizes[m] for m in too_long}
    done = {m for m in STILL_TO_SPLIT if sizes.get(m, 0) <= MAX_LINES}
    assert done == set(), f"{sorted(done)} are split now: take them off STILL_TO_SPLIT"


def test_ruff_is_clean():
    """pyflakes (unused or undefined names), syntax errors and import order (``[tool.ruff]`` in pyproject.toml)."""
    ruff = shutil.which("ruff", path=str(Path(sys.executable).parent)) or shutil.which("ruff")
    assert ruff is not None, "ruff is not installed: it is in environment.lock (make venv)"
    root = SRC.parent
    out = subprocess.run([ruff, "check", "--no-cache", "--output-format", "concise", "src", "tests", "benchmarks"],
                         cwd=root, capture_output=True, text=True)
    assert out.returncode == 0, out.stdout + out.stderr


def test_test_modules_do_not_import_each_other():
    """A test module imports shared set-up from its homes (``naive.py``: brute-force references; ``lattices.py``:
    lattice builders; ``fakes.py``: the fake DEM; ``conftest.py``: fixtures), never from another test module, whose
    tests would then run (or be collected) twice and whose helpers nobody would look for there."""
    tests = SRC.parent / "tests"
    problems = []
    for path in sorted(tests.glob("*.py")):
        for node in ast.walk(ast.parse(path.read_text(), str(path))):
            names = ([node.module or ""] if isinstance(node, ast.ImportFrom)
                     else [a.name for a in node.names] if isinstance(node, ast.Import) else [])
            problems += [f"{path.name}:{node.lineno} imports {n}" for n in names if n.split(".")[0].startswith("test_")]
    assert problems == []
