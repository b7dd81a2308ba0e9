"""The notebooks run: each is executed top to bottom in a fresh Python kernel at small sizes.

Each notebook asserts its own numbers against an independent reference (the paper's printed
tables, numpy's eigenvalue solver, a dense trapezoid integral, ...), so a notebook that drifts
from the library fails here. The notebooks are stored without outputs.
"""

from __future__ import annotations

import os
from pathlib import Path

import pytest

nbformat = pytest.importorskip("nbformat")
nbclient = pytest.importorskip("nbclient")

NOTEBOOKS = sorted((Path(__file__).resolve().parent.parent / "notebooks").glob("*.ipynb"))
EXPECTED = (
    "01_paper_reproduction.ipynb",
    "02_explore.ipynb",
    "03_tuning.ipynb",
    "04_nonlinear.ipynb",
    "05_roads.ipynb",
    "06_test_drive.ipynb",
)


def test_the_notebooks_exist():
    assert [p.name for p in NOTEBOOKS] == list(EXPECTED)


@pytest.mark.parametrize("path", NOTEBOOKS, ids=lambda p: p.stem)
def test_notebook_is_stored_without_outputs(path):
    nb = nbformat.read(path, as_version=4)
    for cell in nb.cells:
        if cell.cell_type == "code":
            assert cell.outputs == [] and cell.execution_count is None, (
                f"{path.name}: clear the outputs before committing "
                "(jupyter nbconvert --clear-output --inplace notebooks/*.ipynb)"
            )


# Each notebook runs in its own kernel: any pytest-xdist worker may take it (tests/conftest.py).
@pytest.mark.parametrize(
    "path",
    [pytest.param(p, marks=pytest.mark.xdist_group(f"notebook-{p.stem}")) for p in NOTEBOOKS],
    ids=lambda p: p.stem,
)
def test_notebook_executes(path, monkeypatch):
    # The kernel inherits this environment: small sizes, and the inline backend (not a forced Agg)
    monkeypatch.setenv("RIDE_JAX_NOTEBOOK_SMALL", "1")
    monkeypatch.delenv("MPLBACKEND", raising=False)
    monkeypatch.setenv("JAX_PLATFORMS", os.environ.get("JAX_PLATFORMS", "cpu"))
    nb = nbformat.read(path, as_version=4)
    client = nbclient.NotebookClient(
        nb,
        kernel_name="python3",
        timeout=1800,  # per cell; generous because CI machines may be shared
        resources={"metadata": {"path": str(path.parent)}},
    )
    client.execute()  # raises CellExecutionError, with the cell and traceback, on any error
    errors = [
        out
        for cell in nb.cells
        if cell.cell_type == "code"
        for out in cell.outputs
        if out.output_type == "error"
    ]
    assert not errors
    images = sum(
        "image/png" in out.get("data", {})
        for cell in nb.cells
        if cell.cell_type == "code"
        for out in cell.outputs
    )
    assert images >= 1, f"{path.name} showed no figure"
