"""The notebooks in notebooks/ run top to bottom, in a kernel on this test's interpreter, without error.

Each notebook is executed with nbclient (cwd = notebooks/); a cell that raises fails the test with the
cell's traceback. The kernel is started from a temporary "python3" kernelspec pointing at
``sys.executable`` (found first through JUPYTER_PATH), so that a kernelspec installed elsewhere on the
machine cannot run the notebooks on another interpreter; the first cell the test adds checks it.
The notebooks are committed with their outputs stripped, which is checked too.

Needs nbformat, nbclient and ipykernel (the ``dev`` extra).
"""

from __future__ import annotations

import json
import pathlib
import sys
import time

import nbclient
import nbformat
import pytest

NOTEBOOK_DIR = pathlib.Path(__file__).resolve().parents[1] / "notebooks"
NOTEBOOKS = ["01_paper_reproduction.ipynb", "02_projection_vs_hqp.ipynb", "03_curved_vs_straight.ipynb"]
CELL_TIMEOUT = 600  # [s] per cell


@pytest.fixture
def kernel_on_this_interpreter(tmp_path: pathlib.Path, monkeypatch: pytest.MonkeyPatch) -> str:
    """A "python3" kernelspec in tmp_path running ``sys.executable``, first on JUPYTER_PATH; its name."""
    spec_dir = tmp_path / "jupyter" / "kernels" / "python3"
    spec_dir.mkdir(parents=True)
    spec = {
        "argv": [sys.executable, "-m", "ipykernel_launcher", "-f", "{connection_file}"],
        "display_name": "Python 3 (test interpreter)",
        "language": "python",
    }
    (spec_dir / "kernel.json").write_text(json.dumps(spec))
    monkeypatch.setenv("JUPYTER_PATH", str(tmp_path / "jupyter"))
    return "python3"


def _check_interpreter_cell() -> nbformat.NotebookNode:
    expected = {"executable": sys.executable, "prefix": sys.prefix}
    source = (
        "import sys\n"
        f"_expected = {expected!r}\n"
        "_found = {'executable': sys.executable, 'prefix': sys.prefix}\n"
        "assert _found == _expected, f'kernel runs on {_found}, the test on {_expected}'\n"
        "del _expected, _found"
    )
    return nbformat.v4.new_code_cell(source)


@pytest.mark.parametrize("name", NOTEBOOKS)
def test_notebook_runs(name: str, kernel_on_this_interpreter: str) -> None:
    path = NOTEBOOK_DIR / name
    nb = nbformat.read(path, as_version=4)
    nb.cells.insert(0, _check_interpreter_cell())
    client = nbclient.NotebookClient(
        nb,
        kernel_name=kernel_on_this_interpreter,
        timeout=CELL_TIMEOUT,
        resources={"metadata": {"path": str(NOTEBOOK_DIR)}},
    )
    start = time.perf_counter()
    client.execute()  # raises CellExecutionError (with the traceback) if a cell fails
    elapsed = time.perf_counter() - start
    errors = [o for c in nb.cells if c.cell_type == "code" for o in c.outputs if o.output_type == "error"]
    assert not errors, f"{name}: error outputs {[(e.ename, e.evalue) for e in errors]}"
    print(f"{name}: ran in {elapsed:.1f} s")


def test_notebooks_are_stripped() -> None:
    assert sorted(p.name for p in NOTEBOOK_DIR.glob("*.ipynb")) == sorted(NOTEBOOKS)
    for name in NOTEBOOKS:
        nb = nbformat.read(NOTEBOOK_DIR / name, as_version=4)
        nbformat.validate(nb)
        for cell in nb.cells:
            if cell.cell_type == "code":
                assert cell.outputs == [] and cell.execution_count is None, f"{name}: outputs not stripped"
