"""The notebooks: committed with their outputs, and they run from top to bottom.

Each notebook is executed afresh with nbclient (kernel ``python3``) in a temporary working
directory; any cell error fails the test.  The committed copy must hold the outputs of a run
(every code cell executed, with outputs, no errors, at least one rendered figure).
"""

from __future__ import annotations

from pathlib import Path

import nbformat
import pytest
from nbclient import NotebookClient

NOTEBOOK_DIR = Path(__file__).resolve().parents[1] / "notebooks"
EXPECTED = [
    "01_quickstart",
    "02_paper_reproduction",
    "03_bayesian_uncertainty",
    "04_bayesian_selection",
    "05_any_environment",
    "06_minigrid",
    "07_pooled_prior",
]
NOTEBOOKS = [NOTEBOOK_DIR / f"{name}.ipynb" for name in EXPECTED]
CELL_TIMEOUT = 300  # seconds per cell


def _code_cells(nb: nbformat.NotebookNode) -> list[nbformat.NotebookNode]:
    return [cell for cell in nb.cells if cell.cell_type == "code"]


def test_every_notebook_is_listed():
    assert sorted(p.stem for p in NOTEBOOK_DIR.glob("*.ipynb")) == EXPECTED


@pytest.mark.parametrize("path", NOTEBOOKS, ids=lambda p: p.stem)
def test_committed_with_outputs(path):
    nb = nbformat.read(path, as_version=4)
    nbformat.validate(nb)
    cells = _code_cells(nb)
    assert cells, f"{path.name} has no code cells"
    not_run = [c.id for c in cells if c.execution_count is None]
    assert not not_run, f"{path.name}: cells never executed: {not_run}"
    counts = [c.execution_count for c in cells]
    assert counts == list(range(1, len(cells) + 1)), f"{path.name}: not run top to bottom"
    empty = [c.id for c in cells if not c.outputs]
    assert not empty, f"{path.name}: code cells without outputs: {empty}"
    outputs = [o for c in cells for o in c.outputs]
    errors = [o for o in outputs if o.output_type == "error"]
    assert not errors, f"{path.name}: committed with errors: {[e.ename for e in errors]}"
    stderr = [o.text for o in outputs if o.output_type == "stream" and o.name == "stderr"]
    assert not stderr, f"{path.name}: committed with warnings or stderr: {stderr}"
    figures = [o for o in outputs if "image/png" in o.get("data", {})]
    assert figures, f"{path.name}: no rendered figure in the committed outputs"


@pytest.mark.parametrize("path", NOTEBOOKS, ids=lambda p: p.stem)
def test_notebook_executes(path, tmp_path, monkeypatch):
    if path.stem == "06_minigrid":
        pytest.importorskip(
            "minigrid", reason="the optional extra bayes_featsel[minigrid] is not installed"
        )
    # the kernel's IPython profile and connection file: in tmp_path, not ~/.ipython or ~/.local
    monkeypatch.setenv("IPYTHONDIR", str(tmp_path / ".ipython"))
    monkeypatch.setenv("JUPYTER_RUNTIME_DIR", str(tmp_path / ".jupyter-runtime"))
    nb = nbformat.read(path, as_version=4)
    client = NotebookClient(
        nb,
        timeout=CELL_TIMEOUT,
        kernel_name="python3",
        record_timing=False,
        resources={"metadata": {"path": str(tmp_path)}},
    )
    client.execute()  # raises CellExecutionError on the first failing cell
    cells = _code_cells(nb)
    assert all(c.execution_count is not None for c in cells)
    # the same cells produce outputs now as in the committed copy
    committed = _code_cells(nbformat.read(path, as_version=4))
    assert [bool(c.outputs) for c in cells] == [bool(c.outputs) for c in committed]
