"""The notebooks run top to bottom in a real Jupyter kernel and show what they draw.

Each notebook is executed with nbclient (an ipykernel process, as Jupyter would).
A code cell that draws carries the tag ``figure`` (a matplotlib figure: its
outputs must hold an ``image/png``) or ``scene`` (a 3D view: ``text/html``).
The check runs both ways: a tagged cell without its output fails (e.g. a backend
switched to Agg, which shows nothing), and so does an untagged cell that makes
an image (the tags are the list of figures, kept true).

Each notebook runs in its own folder, ``notebooks/``, as ``jupyter lab notebooks``
runs it, and must leave the checkout as it was (files it writes go to a temporary
or git-ignored folder), and no cell may print a warning.
"""

from __future__ import annotations

import subprocess
from pathlib import Path

import nbformat
import pytest
from nbclient import NotebookClient

# every notebook runs in a real Jupyter kernel
pytestmark = pytest.mark.integration

ROOT = Path(__file__).resolve().parents[1]
NOTEBOOKS = sorted((ROOT / "notebooks").glob("*.ipynb"))


def _untracked_or_changed(folder: Path) -> list[str]:
    """``git status --porcelain`` of ``folder``: files added, changed or deleted there."""
    out = subprocess.run(
        ["git", "status", "--porcelain", "--untracked-files=all", "--", str(folder)],
        cwd=ROOT,
        capture_output=True,
        text=True,
        check=True,
    ).stdout
    return sorted(out.splitlines())


def test_there_are_notebooks() -> None:
    assert len(NOTEBOOKS) >= 3


@pytest.mark.parametrize("path", NOTEBOOKS, ids=[p.stem for p in NOTEBOOKS])
def test_notebook_runs_and_shows_its_figures(path: Path) -> None:
    nb = nbformat.read(path, as_version=4)
    assert all(not c.get("outputs") for c in nb.cells if c.cell_type == "code"), (
        f"{path.name} is stored with outputs; clear them"
    )
    before = _untracked_or_changed(path.parent)
    NotebookClient(
        nb, timeout=600, kernel_name="python3", resources={"metadata": {"path": str(path.parent)}}
    ).execute()
    after = _untracked_or_changed(path.parent)
    assert after == before, (
        f"{path.name} left files in the checkout: {sorted(set(after) - set(before))}"
    )
    drawn = 0
    for k, cell in enumerate(nb.cells):
        if cell.cell_type != "code":
            continue
        tags = set(cell.get("metadata", {}).get("tags", []))
        kinds = {key for out in cell.outputs for key in out.get("data", {})}
        where = f"{path.name}, cell {k}"
        printed = "".join(o.get("text", "") for o in cell.outputs if o.get("name") == "stderr")
        assert "Warning" not in printed, f"{where} prints a warning:\n{printed}"
        if "figure" in tags:
            assert "image/png" in kinds, f"{where} draws but shows no image ({kinds})"
            drawn += 1
        elif "scene" in tags:
            assert "text/html" in kinds, f"{where} shows no 3D scene ({kinds})"
            drawn += 1
        else:
            assert "image/png" not in kinds, f"{where} shows an image: tag it 'figure'"
    assert drawn >= 1, f"{path.name} draws nothing"
