"""Every notebook in notebooks/ runs, and none is committed with outputs.

Each notebook is executed with nbclient in a kernel that runs this very Python
(``sys.executable``, the venv's, which has ipykernel installed), declared in a
temporary kernelspec so that no kernel installed elsewhere on the machine is
used.  ``RECOVERY_DRAKE_NOTEBOOK_TEST=1`` tells the notebooks to make their runs
short.
"""

import json
import sys
from pathlib import Path

import nbclient
import nbformat
import pytest

NOTEBOOK_DIRECTORY = Path(__file__).resolve().parent.parent / "notebooks"
NOTEBOOKS = sorted(NOTEBOOK_DIRECTORY.glob("*.ipynb"))
KERNEL_NAME = "recovery-drake-test"
CELL_TIMEOUT_S = 600
# Appended to each notebook under test: which interpreter and mode the kernel has.
_PROBE = (
    "import os, sys; print(sys.executable); print(os.environ.get('RECOVERY_DRAKE_NOTEBOOK_TEST'))"
)


@pytest.fixture(scope="module")
def kernel_name(tmp_path_factory, monkeypatch_module):
    """A kernelspec that starts ipykernel with this interpreter."""
    root = tmp_path_factory.mktemp("jupyter")
    spec = root / "kernels" / KERNEL_NAME
    spec.mkdir(parents=True)
    (spec / "kernel.json").write_text(
        json.dumps(
            {
                "argv": [sys.executable, "-m", "ipykernel_launcher", "-f", "{connection_file}"],
                "display_name": "recovery_drake (test)",
                "language": "python",
                "env": {"RECOVERY_DRAKE_NOTEBOOK_TEST": "1", "MPLBACKEND": "Agg"},
            }
        )
    )
    monkeypatch_module.setenv("JUPYTER_PATH", str(root))
    monkeypatch_module.setenv("RECOVERY_DRAKE_NOTEBOOK_TEST", "1")
    return KERNEL_NAME


@pytest.fixture(scope="module")
def monkeypatch_module():
    with pytest.MonkeyPatch.context() as patch:
        yield patch


def test_there_are_notebooks():
    assert NOTEBOOKS, f"no notebooks in {NOTEBOOK_DIRECTORY}"


@pytest.mark.parametrize("path", NOTEBOOKS, ids=[p.name for p in NOTEBOOKS])
def test_notebook_has_no_stored_outputs(path):
    notebook = nbformat.read(path, as_version=4)
    for index, cell in enumerate(notebook.cells):
        if cell.cell_type == "code":
            assert cell.outputs == [], f"{path.name}: cell {index} has stored outputs"
            assert cell.execution_count is None, f"{path.name}: cell {index} was executed"


@pytest.mark.parametrize("path", NOTEBOOKS, ids=[p.name for p in NOTEBOOKS])
def test_notebook_runs(path, kernel_name):
    notebook = nbformat.read(path, as_version=4)
    notebook.cells.append(nbformat.v4.new_code_cell(_PROBE))
    client = nbclient.NotebookClient(
        notebook,
        timeout=CELL_TIMEOUT_S,
        kernel_name=kernel_name,
        resources={"metadata": {"path": str(NOTEBOOK_DIRECTORY)}},
    )
    client.execute()  # raises CellExecutionError, naming the cell, if one fails
    for index, cell in enumerate(notebook.cells):
        if cell.cell_type != "code":
            continue
        errors = [output for output in cell.outputs if output.output_type == "error"]
        assert not errors, f"{path.name}: cell {index}: {errors[0].ename}: {errors[0].evalue}"
    probe = "".join(output.get("text", "") for output in notebook.cells[-1].outputs).split()
    assert probe == [sys.executable, "1"], probe
