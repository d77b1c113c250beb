"""Every notebook in notebooks/ executes headless without error and shows its figures.

A figure cell is a code cell tagged "figure" or one whose code makes a figure (a call of a
``plot_*`` function, ``Figure(``, ``plt.``/``pyplot``); every such cell must be tagged (so
the tag list cannot drift from the code) and, executed, must have an image output.
"""

from __future__ import annotations

import re
from pathlib import Path

import pytest

NOTEBOOKS = sorted((Path(__file__).parent.parent / "notebooks").glob("*.ipynb"))
MAKES_FIGURE = re.compile(r"\bplot_\w+\s*\(|\bFigure\s*\(|\bplt\.|\bpyplot\b|\bsubplots\s*\(")
IMAGE_TYPES = ("image/png", "image/svg+xml", "image/jpeg")


def figure_cells(nb) -> list[int]:
    """Indices of the code cells that make a figure (by tag or by their code)."""
    return [
        i
        for i, c in enumerate(nb.cells)
        if c.cell_type == "code"
        and ("figure" in c.get("metadata", {}).get("tags", []) or MAKES_FIGURE.search(c.source))
    ]


def has_image(cell) -> bool:
    """Whether an executed cell has an image among its outputs."""
    return any(
        any(t in out.get("data", {}) for t in IMAGE_TYPES) for out in cell.get("outputs", [])
    )


def test_notebooks_exist():
    """The four notebooks of issues 4 and 6 are there."""
    names = {p.stem for p in NOTEBOOKS}
    for prefix in ("01_", "02_", "03_", "04_"):
        assert any(n.startswith(prefix) for n in names), prefix


@pytest.mark.parametrize("path", NOTEBOOKS, ids=lambda p: p.stem)
def test_figure_cells_are_tagged(path):
    """Each notebook has a figure cell, and each cell making a figure carries the tag."""
    nbformat = pytest.importorskip("nbformat")
    nb = nbformat.read(path, as_version=4)
    cells = figure_cells(nb)
    assert cells, f"{path.name} shows no figure"
    for i in cells:
        tags = nb.cells[i].get("metadata", {}).get("tags", [])
        assert "figure" in tags, f"{path.name} cell {i} makes a figure but is not tagged 'figure'"


def test_has_image_detects_missing_figure():
    """The check fails on a figure cell whose outputs hold only text (the old notebooks)."""
    nbformat = pytest.importorskip("nbformat")
    text_only = nbformat.v4.new_code_cell("fig = pegasus.viz.plot_result(run.result)")
    text_only.outputs = [nbformat.v4.new_output("execute_result", {"text/plain": "<Figure>"})]
    shown = nbformat.v4.new_code_cell("fig")
    shown.outputs = [nbformat.v4.new_output("display_data", {"image/png": "iVBORw0KGgo="})]
    assert not has_image(text_only) and has_image(shown)


@pytest.mark.slow
@pytest.mark.parametrize("path", NOTEBOOKS, ids=lambda p: p.stem)
def test_notebook_runs(path, tmp_path):
    """The notebook runs top to bottom in a fresh kernel and every figure cell shows an image.

    It is stored without outputs.
    """
    nbformat = pytest.importorskip("nbformat")
    from nbclient import NotebookClient

    nb = nbformat.read(path, as_version=4)
    assert all(not c.get("outputs") for c in nb.cells if c.cell_type == "code"), (
        f"{path.name} is stored with outputs; clear them before committing")
    client = NotebookClient(nb, timeout=600, kernel_name="python3",
                            resources={"metadata": {"path": str(tmp_path)}})
    client.execute()
    missing = [i for i in figure_cells(nb) if not has_image(nb.cells[i])]
    assert not missing, f"{path.name}: figure cells {missing} have no image output"
