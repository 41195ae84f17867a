"""Every tutorial of the documentation site (``docs/tutorials/*.py``, jupytext percent format)
runs top to bottom as a notebook in a Jupyter kernel, and draws its figures.

The site's build executes them too (``make docs``); running them here makes a change that
breaks one fail ``make test``. They are small (run counts said in each), about 2 minutes
together on two cores with numba's cache warm, and write only into temporary folders.
"""

from __future__ import annotations

from pathlib import Path

import pytest

jupytext = pytest.importorskip("jupytext")
nbclient = pytest.importorskip("nbclient")

TUTORIALS = sorted((Path(__file__).resolve().parents[1] / "docs" / "tutorials").glob("*.py"))


@pytest.mark.parametrize("path", TUTORIALS, ids=[p.stem for p in TUTORIALS])
def test_tutorial_runs_and_draws(path, tmp_path):
    notebook = jupytext.read(path)
    assert not any(cell.get("outputs") for cell in notebook.cells), "stored with outputs"
    client = nbclient.NotebookClient(
        notebook, timeout=300, kernel_name="python3", resources={"metadata": {"path": tmp_path}}
    )
    client.execute()  # a failing cell raises CellExecutionError with its traceback
    figures = [
        output
        for cell in notebook.cells
        if cell.cell_type == "code"
        for output in cell.get("outputs", [])
        if "image/png" in output.get("data", {})
    ]
    assert figures, f"{path.name} drew no figure"
    assert list(tmp_path.iterdir()) == [], "a tutorial wrote into its working folder"
