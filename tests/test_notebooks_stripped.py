"""The committed notebooks are sources, not results: no outputs, no execution counts, and a cell tagged
``parameters`` that sets ``preset`` (papermill injects the chosen preset after it; see the README)."""

from __future__ import annotations

import ast
from pathlib import Path

import nbformat
import pytest

REPO = Path(__file__).resolve().parents[1]
NOTEBOOKS = sorted((REPO / "notebooks").glob("*.ipynb"))


def test_there_are_notebooks():
    assert NOTEBOOKS, "notebooks/ holds no .ipynb"


def _assigned_names(source: str) -> dict[str, ast.expr]:
    names = {}
    for node in ast.parse(source).body:
        targets = node.targets if isinstance(node, ast.Assign) else [node.target] if isinstance(node, ast.AnnAssign) else []
        for target in targets:
            if isinstance(target, ast.Name):
                names[target.id] = node.value
    return names


@pytest.mark.parametrize("path", NOTEBOOKS, ids=[p.name for p in NOTEBOOKS])
def test_notebook_is_stored_without_outputs(path):
    nb = nbformat.read(path, as_version=4)
    nbformat.validate(nb)
    dirty = [
        i
        for i, cell in enumerate(nb.cells)
        if cell.cell_type == "code" and (cell.get("outputs") or cell.get("execution_count") is not None)
    ]
    assert not dirty, f"{path.name}: cells {dirty} carry outputs or execution counts (run nbstripout on it)"
    injected = [i for i, cell in enumerate(nb.cells) if "injected-parameters" in cell.metadata.get("tags", [])]
    assert not injected, f"{path.name}: cells {injected} were injected by papermill; commit the source notebook"


@pytest.mark.parametrize("path", NOTEBOOKS, ids=[p.name for p in NOTEBOOKS])
def test_notebook_has_a_parameters_cell_with_a_preset(path):
    nb = nbformat.read(path, as_version=4)
    tagged = [cell for cell in nb.cells if "parameters" in cell.metadata.get("tags", [])]
    assert len(tagged) == 1, f"{path.name}: {len(tagged)} cells tagged 'parameters'; papermill needs exactly one"
    cell = tagged[0]
    assert cell.cell_type == "code", f"{path.name}: the 'parameters' cell is not a code cell"
    names = _assigned_names(cell.source)
    assert "preset" in names, f"{path.name}: the 'parameters' cell does not set `preset`"
    value = names["preset"]
    assert isinstance(value, ast.Constant) and isinstance(value.value, str), (
        f"{path.name}: `preset` in the 'parameters' cell must be a string literal, e.g. preset = \"default\""
    )
