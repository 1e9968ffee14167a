"""Writing a run's results: all files or none.

Every file is first written into a staging folder beside the output folder;
only when all of them are complete are they moved into place, each with an
atomic ``os.replace``.  An error part-way leaves the output folder as it was.
"""

import contextlib
import json
import os
import shutil
import subprocess
import tempfile
from pathlib import Path

import numpy as np

from recovery_drake.simulation import TRAJECTORY_COLUMNS, RunResult, summarize


class OutputError(RuntimeError):
    """The output folder cannot be written."""


@contextlib.contextmanager
def staged_output(output_dir: Path):
    """Yields a staging folder; on success moves its files into output_dir."""
    output_dir = Path(output_dir)
    try:
        output_dir.mkdir(parents=True, exist_ok=True)
        staging = Path(tempfile.mkdtemp(prefix=".staging-", dir=output_dir))
    except OSError as error:
        raise OutputError(f"{output_dir}: cannot create output folder: {error.strerror}") from None
    try:
        yield staging
        for path in sorted(staging.iterdir()):
            os.replace(path, output_dir / path.name)
    finally:
        shutil.rmtree(staging, ignore_errors=True)


def write_trajectory_csv(result: RunResult, path: Path) -> None:
    """trajectory.csv: TRAJECTORY_COLUMNS, one row per log sample."""
    np.savetxt(
        path,
        result.trajectory_table(),
        delimiter=",",
        header=",".join(TRAJECTORY_COLUMNS),
        comments="",
        fmt="%.9g",
    )


def write_summary_json(summary: dict, path: Path) -> None:
    path.write_text(json.dumps(summary, indent=2) + "\n")


def write_diagram_files(diagram, folder: Path, stem: str = "diagram", keep_dot=True) -> list:
    """Writes stem.dot, and stem.svg where Graphviz's dot is on the PATH.

    Args:
        diagram: the Diagram to draw (its GetGraphvizString, one level deep).
        folder: where to write.
        stem: file name without extension.
        keep_dot: False writes the SVG only (the .dot is then a temporary).

    Returns:
        The paths written.
    """
    dot_path = folder / f"{stem}.dot"
    dot_path.write_text(diagram.GetGraphvizString(max_depth=1))
    written = [dot_path] if keep_dot else []
    dot = shutil.which("dot")
    if dot:
        svg_path = folder / f"{stem}.svg"
        subprocess.run(
            [dot, "-Tsvg", str(dot_path), "-o", str(svg_path)], check=True, capture_output=True
        )
        written.append(svg_path)
    if not keep_dot:
        dot_path.unlink()
    return written


def write_run(result: RunResult, output_dir: Path) -> dict:
    """Writes trajectory.csv, summary.json, both figures and the diagram.

    Returns:
        The summary dictionary.
    """
    import matplotlib.pyplot as plt

    from recovery_drake.plotting import figure4_positions, figure5_angles

    summary = summarize(result)
    with staged_output(output_dir) as staging:
        write_trajectory_csv(result, staging / "trajectory.csv")
        write_summary_json(summary, staging / "summary.json")
        for name, make in (
            ("fig4_positions.png", figure4_positions),
            ("fig5_angles.png", figure5_angles),
        ):
            figure = make(result)
            figure.savefig(staging / name, dpi=120)
            plt.close(figure)
        write_diagram_files(result.diagram.GetSubsystemByName("recovery_system"), staging)
    return summary
