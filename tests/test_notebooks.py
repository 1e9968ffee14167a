"""Every notebook in notebooks/ runs, none is committed with outputs, and its page is current.

Each notebook is executed with nbclient in a kernel that runs this very Python
(``sys.executable``, the venv's, which has ipykernel installed), declared in a
temporary kernelspec so that no kernel installed elsewhere on the machine is
used.  ``RECOVERY_DRAKE_NOTEBOOK_TEST=1`` tells the notebooks to make their runs
short.

The executed notebooks are committed as static pages, docs/notebooks/NAME.html
(``make notebook-pages``, tools/render_notebooks.py).  Each page carries the
SHA-256 of its notebook's cells and of the package version; the test recomputes
it, so a notebook edited without re-rendering fails here, and says to run the
make target.
"""

import re
import shutil
import sys
from pathlib import Path

import nbclient
import nbformat
import pytest

import recovery_drake
from tools.render_notebooks import (
    DIGEST_META_NAME,
    MAKE_TARGET,
    notebook_digest,
    page_digest,
    page_path,
    stale_pages,
    write_atomically,
    write_kernelspec,
)

NOTEBOOK_DIRECTORY = Path(__file__).resolve().parent.parent / "notebooks"
NOTEBOOKS = sorted(NOTEBOOK_DIRECTORY.glob("*.ipynb"))
KERNEL_NAME = "recovery-drake-test"
CELL_TIMEOUT_S = 600
# A page above this is too big to commit: render the notebook with a shorter run.
PAGE_SIZE_LIMIT_BYTES = 5_000_000
# Appended to each notebook under test: which interpreter and mode the kernel has.
_PROBE = (
    "import os, sys; print(sys.executable); print(os.environ.get('RECOVERY_DRAKE_NOTEBOOK_TEST'))"
)


@pytest.fixture(scope="module")
def kernel_name(tmp_path_factory, monkeypatch_module):
    """A kernelspec that starts ipykernel with this interpreter."""
    root = tmp_path_factory.mktemp("jupyter")
    write_kernelspec(root, KERNEL_NAME, short_runs=True)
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
    # Each cell that draws shows its figure (the library leaves Jupyter's backend alone).
    for index in _drawing_cells(notebook):
        outputs = notebook.cells[index].outputs
        assert any(_shows_figure(output) for output in outputs), (
            f"{path.name}: cell {index} draws a figure but shows none"
        )


# A cell that makes a figure: pyplot's, or one of the report's figure functions.
_DRAWS = re.compile(r"\bplt\.(subplots|figure)\(|(\b|_)figures?\w*\(")


def _shows_figure(output) -> bool:
    """A PNG output, or HTML with one inline (a figure beside the paper's words)."""
    data = output.get("data", {})
    return "image/png" in data or "data:image/png;base64," in data.get("text/html", "")


def _drawing_cells(notebook) -> list:
    return [
        index
        for index, cell in enumerate(notebook.cells)
        if cell.cell_type == "code" and _DRAWS.search(cell.source)
    ]


# ---- the static pages (docs/notebooks/) ---------------------------------------


@pytest.mark.parametrize("path", NOTEBOOKS, ids=[p.name for p in NOTEBOOKS])
def test_notebook_page_is_current(path):
    page = page_path(path)
    assert page.is_file(), f"{page} is missing: run {MAKE_TARGET}"
    carried = page_digest(page.read_text(encoding="utf-8"))
    assert carried is not None, f"{page} carries no {DIGEST_META_NAME}: run {MAKE_TARGET}"
    assert carried == notebook_digest(path), (
        f"{page.name} was rendered from another version of {path.name} (or of "
        f"recovery_drake {recovery_drake.__version__}): run {MAKE_TARGET}"
    )


@pytest.mark.parametrize("path", NOTEBOOKS, ids=[p.name for p in NOTEBOOKS])
def test_notebook_page_is_self_contained_and_small(path):
    page = page_path(path)
    assert page.is_file(), f"{page} is missing: run {MAKE_TARGET}"
    html = page.read_text(encoding="utf-8")
    size = page.stat().st_size
    assert size < PAGE_SIZE_LIMIT_BYTES, f"{page.name} is {size / 1e6:.1f} MB"
    # The executed outputs are there, a figure inline for each cell that draws.
    images = len(re.findall(r'<img[^>]+src="data:image/png;base64,', html))
    drawing = len(_drawing_cells(nbformat.read(path, as_version=4)))
    assert images >= max(1, drawing), f"{page.name}: {images} figures for {drawing} cells"
    assert '<div class="jp-RenderedText jp-OutputArea-output' in html
    # Nothing is fetched: no script, stylesheet or image from elsewhere.  (The
    # animation's own page is escaped inside its iframe's srcdoc attribute.)
    assert not re.search(r"<script[^>]+src=", html)
    assert not re.search(r"<link[^>]+href=\"https?:", html)
    assert not re.search(r"<img[^>]+src=\"(?!data:)", html)


def test_digest_follows_cell_sources_and_package_version(tmp_path, monkeypatch):
    copy = tmp_path / NOTEBOOKS[0].name
    shutil.copy(NOTEBOOKS[0], copy)
    original = notebook_digest(copy)
    assert re.fullmatch(r"[0-9a-f]{64}", original)
    notebook = nbformat.read(copy, as_version=4)
    # Outputs and execution counts do not count (a committed notebook has none).
    code = next(cell for cell in notebook.cells if cell.cell_type == "code")
    code.outputs = [nbformat.v4.new_output("stream", name="stdout", text="x")]
    code.execution_count = 3
    nbformat.write(notebook, copy)
    assert notebook_digest(copy) == original
    # A changed source does.
    code.source += "\n# edited"
    nbformat.write(notebook, copy)
    edited = notebook_digest(copy)
    assert edited != original
    # And so does another package version.
    monkeypatch.setattr(recovery_drake, "__version__", "99.0")
    assert notebook_digest(copy) != edited


def test_a_stale_or_missing_page_is_reported(tmp_path):
    notebook = tmp_path / "example.ipynb"
    nbformat.write(nbformat.v4.new_notebook(cells=[nbformat.v4.new_code_cell("1 + 1")]), notebook)
    pages = tmp_path / "pages"
    (reason,) = [reason for _, reason in stale_pages([notebook], pages)]
    assert "missing" in reason

    def page(digest):
        meta = f'<meta name="{DIGEST_META_NAME}" content="sha256:{digest}">'
        return f"<!DOCTYPE html><html><head>{meta}</head><body></body></html>"

    write_atomically(page_path(notebook, pages), page(notebook_digest(notebook)))
    assert stale_pages([notebook], pages) == []
    assert sorted(p.name for p in pages.iterdir()) == ["example.html"]  # no temporary left
    write_atomically(page_path(notebook, pages), page("0" * 64))
    (reason,) = [reason for _, reason in stale_pages([notebook], pages)]
    assert "another version" in reason
