"""The notebooks, executed, as static pages: notebooks/NAME.ipynb to docs/notebooks/NAME.html.

The notebooks are committed without outputs, so a reader of the repository
sees no figure in them.  ``make notebook-pages`` runs this module, which
executes each notebook with nbclient, in full (not the short runs of
tests/test_notebooks.py), in a kernel that runs this very Python (the venv's),
and renders it with nbconvert's HTMLExporter into one self-contained page:
figures are inline PNGs, the animation is Meshcat's page inline in an iframe,
and the scripts nbconvert would fetch from a CDN (require.js, MathJax, mermaid;
the notebooks use none of them) are left out, so the page opens offline.

Each page carries, in a ``<meta name="recovery-drake-notebook-digest">`` tag,
the SHA-256 of what it was rendered from (notebook_digest: the cells' types and
sources, and the package version).  tests/test_notebooks.py recomputes it from
the notebook as it is now, so a notebook edited without re-rendering fails the
suite with a message to run ``make notebook-pages``.  Run as
``python -m tools.render_notebooks [NOTEBOOK ...] [--output DIR] [--check]``.
"""

import argparse
import hashlib
import html
import json
import os
import re
import sys
import tempfile
import time
from pathlib import Path

REPOSITORY = Path(__file__).resolve().parent.parent
NOTEBOOK_DIRECTORY = REPOSITORY / "notebooks"
PAGE_DIRECTORY = REPOSITORY / "docs" / "notebooks"
MAKE_TARGET = "make notebook-pages"
DIGEST_META_NAME = "recovery-drake-notebook-digest"
KERNEL_NAME = "recovery-drake-pages"
CELL_TIMEOUT_S = 1800
# Bumped when what the digest covers changes, so every page is re-rendered.
_DIGEST_SCHEME = 1
_DIGEST_PATTERN = re.compile(
    rf'<meta name="{DIGEST_META_NAME}" content="sha256:([0-9a-f]{{64}})"\s*/?>'
)
# nbconvert's lab template, without the scripts it loads from a CDN.
_OFFLINE_TEMPLATE_NAME = "recovery_drake_offline.html.j2"
_OFFLINE_TEMPLATE = """{%- extends 'index.html.j2' -%}
{%- block html_head_js_requirejs -%}{%- endblock html_head_js_requirejs -%}
{%- block html_head_js_mathjax -%}{%- endblock html_head_js_mathjax -%}
{%- block html_head_js_mermaidjs -%}{%- endblock html_head_js_mermaidjs -%}
"""


def notebook_digest(path: Path) -> str:
    """The SHA-256 (hex) of what a page of this notebook depends on.

    That is the type and source of every cell, in order, and
    ``recovery_drake.__version__``; not the outputs (a committed notebook has
    none) nor the cells' metadata.

    Args:
        path: a .ipynb file.

    Returns:
        64 hex digits.
    """
    import nbformat

    from recovery_drake import __version__

    notebook = nbformat.read(path, as_version=4)
    content = {
        "scheme": _DIGEST_SCHEME,
        "package_version": __version__,
        "cells": [[cell.cell_type, cell.source] for cell in notebook.cells],
    }
    encoded = json.dumps(content, sort_keys=True, ensure_ascii=True).encode()
    return hashlib.sha256(encoded).hexdigest()


def page_digest(page_html: str) -> str:
    """The digest a rendered page carries, or None if it carries none."""
    match = _DIGEST_PATTERN.search(page_html)
    return match.group(1) if match else None


def page_path(notebook_path: Path, output_directory: Path = PAGE_DIRECTORY) -> Path:
    """Where the page of a notebook goes: ``output_directory/<name>.html``."""
    return Path(output_directory) / f"{Path(notebook_path).stem}.html"


def stale_pages(notebooks: list, output_directory: Path = PAGE_DIRECTORY) -> list:
    """The notebooks whose page is missing or was rendered from other sources.

    Returns:
        A list of (notebook path, reason) pairs; empty when every page is current.
    """
    stale = []
    for notebook in notebooks:
        page = page_path(notebook, output_directory)
        if not page.is_file():
            stale.append((notebook, f"{page} is missing"))
            continue
        carried = page_digest(page.read_text(encoding="utf-8"))
        if carried is None:
            stale.append((notebook, f"{page} carries no {DIGEST_META_NAME}"))
        elif carried != notebook_digest(notebook):
            stale.append((notebook, f"{page} was rendered from another version of it"))
    return stale


# matplotlib's backend in the kernel: each figure a cell draws is its output.
INLINE_BACKEND = "module://matplotlib_inline.backend_inline"


def write_kernelspec(root: Path, kernel_name: str = KERNEL_NAME, *, short_runs: bool = False):
    """A kernelspec under root that starts ipykernel with this interpreter.

    Args:
        root: a folder to put on JUPYTER_PATH.
        kernel_name: the kernel's name.
        short_runs: sets RECOVERY_DRAKE_NOTEBOOK_TEST=1 (the test suite's short
            runs) instead of 0 (the full runs of the pages).
    """
    spec = root / "kernels" / kernel_name
    spec.mkdir(parents=True)
    (spec / "kernel.json").write_text(
        json.dumps(
            {
                "argv": [sys.executable, "-m", "ipykernel_launcher", "-f", "{connection_file}"],
                "display_name": f"recovery_drake ({kernel_name})",
                "language": "python",
                # Figures as the cells' outputs (Jupyter's inline backend), never
                # a window, whatever MPLBACKEND the caller runs with.
                "env": {
                    "RECOVERY_DRAKE_NOTEBOOK_TEST": str(int(short_runs)),
                    "MPLBACKEND": INLINE_BACKEND,
                },
            }
        )
    )


def execute_notebook(path: Path, kernel_name: str = KERNEL_NAME):
    """Executes a notebook in notebooks/ as its cwd; returns the executed NotebookNode.

    Raises:
        nbclient.exceptions.CellExecutionError: a cell failed (naming it).
    """
    import nbclient
    import nbformat

    notebook = nbformat.read(path, as_version=4)
    client = nbclient.NotebookClient(
        notebook,
        timeout=CELL_TIMEOUT_S,
        kernel_name=kernel_name,
        resources={"metadata": {"path": str(Path(path).resolve().parent)}},
    )
    client.execute()
    return notebook


def render_html(notebook, name: str, digest: str) -> str:
    """An executed notebook as one self-contained HTML page that carries ``digest``."""
    import jinja2
    from nbconvert import HTMLExporter

    exporter = HTMLExporter(
        template_name="lab",
        extra_loaders=[jinja2.DictLoader({_OFFLINE_TEMPLATE_NAME: _OFFLINE_TEMPLATE})],
        template_file=_OFFLINE_TEMPLATE_NAME,
        embed_images=True,
    )
    body, _ = exporter.from_notebook_node(notebook, resources={"metadata": {"name": name}})
    stamp = (
        f'<meta name="{DIGEST_META_NAME}" content="sha256:{digest}">\n'
        f"<!-- Rendered from notebooks/{html.escape(name)}.ipynb by {MAKE_TARGET} "
        "(tools/render_notebooks.py); do not edit. -->\n"
    )
    # After the charset declaration, which must come first in <head>.
    anchor = re.search(r"<meta charset=[^>]*>\n?", body) or re.search(r"<head[^>]*>\n?", body)
    if anchor is None:
        raise RuntimeError(f"{name}: nbconvert's page has no <head>")
    return body[: anchor.end()] + stamp + body[anchor.end() :]


def write_atomically(path: Path, text: str) -> None:
    """Writes text to path through a temporary file beside it and os.replace."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    descriptor, temporary = tempfile.mkstemp(
        dir=path.parent, prefix=f".{path.name}.", suffix=".tmp"
    )
    try:
        with os.fdopen(descriptor, "w", encoding="utf-8") as file:
            file.write(text)
        os.chmod(temporary, 0o644)
        os.replace(temporary, path)
    except BaseException:
        Path(temporary).unlink(missing_ok=True)
        raise


def render_notebook(path: Path, output_directory: Path = PAGE_DIRECTORY) -> Path:
    """Executes one notebook and writes its page; returns the page's path.

    The kernel is this interpreter, declared in a temporary kernelspec (found
    through JUPYTER_PATH for the duration), so no kernel installed elsewhere
    on the machine is used.
    """
    path = Path(path).resolve()
    digest = notebook_digest(path)
    saved = os.environ.get("JUPYTER_PATH")
    with tempfile.TemporaryDirectory(prefix="notebook-kernel-") as root:
        write_kernelspec(Path(root))
        os.environ["JUPYTER_PATH"] = root
        try:
            executed = execute_notebook(path)
        finally:
            if saved is None:
                os.environ.pop("JUPYTER_PATH", None)
            else:
                os.environ["JUPYTER_PATH"] = saved
    page = page_path(path, output_directory)
    write_atomically(page, render_html(executed, path.stem, digest))
    return page


def main(argv=None) -> int:
    """``python -m tools.render_notebooks [NOTEBOOK ...] [--output DIR] [--check]``."""
    parser = argparse.ArgumentParser(
        prog="python -m tools.render_notebooks",
        description=(
            "Execute notebooks (default: notebooks/*.ipynb) and render each to a "
            "self-contained page DIR/<name>.html."
        ),
    )
    parser.add_argument("notebooks", nargs="*", type=Path, metavar="NOTEBOOK")
    parser.add_argument(
        "--output", type=Path, default=PAGE_DIRECTORY, metavar="DIR", help="default docs/notebooks"
    )
    parser.add_argument(
        "--check",
        action="store_true",
        help="execute nothing; exit 1 if a page is missing or older than its notebook",
    )
    args = parser.parse_args(argv)
    notebooks = args.notebooks or sorted(NOTEBOOK_DIRECTORY.glob("*.ipynb"))
    if args.check:
        stale = stale_pages(notebooks, args.output)
        for notebook, reason in stale:
            print(f"{notebook.name}: {reason}; run {MAKE_TARGET}", file=sys.stderr)
        return 1 if stale else 0
    for notebook in notebooks:
        start = time.monotonic()
        page = render_notebook(notebook, args.output)
        size_mb = page.stat().st_size / 1e6
        print(f"wrote {page} ({size_mb:.1f} MB, {time.monotonic() - start:.0f} s)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
