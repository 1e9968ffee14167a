"""Writing a run's results: the files of the set, and the animation page.

The set is written through report/output_set.py: into a staging folder that
replaces the output folder in one step once every file is complete, so the
folder holds one run's whole set or the previous one, never a mix.
"""

import dataclasses
import json
import os
import re
import shutil
import subprocess
import tempfile
from pathlib import Path

import numpy as np

from recovery_drake.report.output_set import (  # noqa: F401 (OutputError re-exported)
    OutputError,
    check_only_outputs,
    output_set,
    replaced_whole,
    resolve_output_folder,
)
from recovery_drake.report.summary import summarize
from recovery_drake.systems.diagrams import MakeRecoveryDiagram
from recovery_drake.systems.fused import is_fused
from recovery_drake.systems.names import RECOVERY_DIAGRAM
from recovery_drake.systems.simulation import COLUMN_UNITS, TRAJECTORY_COLUMNS, RunResult

ANIMATION_SUFFIX = ".html"


@dataclasses.dataclass(frozen=True)
class WrittenRun:
    """What write_run wrote.

    Attributes:
        summary: the summary dictionary (also in summary.json).
        notes: one line each for an output that was left out and why (no
            Graphviz, say); not errors: every other file was written.
    """

    summary: dict
    notes: tuple[str, ...] = ()


def missing_dot_note(stem: str = "diagram") -> str:
    """The one-line note for a stem.svg that could not be drawn without dot."""
    return f"Graphviz's dot is not installed; {stem}.svg not drawn ({stem}.dot written)"


# Every file write_run may write: what one run's output set consists of.
RUN_FILE_NAMES = (
    "trajectory.csv",
    "trajectory.units.json",
    "summary.json",
    "fig4_positions.png",
    "fig5_angles.png",
    "fig6_disturbances.png",
    "fig7_estimate.png",
    "fig8_grasp.png",
    "diagram.dot",
    "diagram.svg",
)
# Other files a run may have put into its folder: an animation page (--animation).
RUN_FILE_PATTERNS = ("*.html",)


def drawn_figures(scenario, limits: dict = None) -> tuple:
    """The figures write_run draws for a run: those it has content for.

    Fig. 4 and 5 always; Fig. 6 with a model of the air, a wind force, a
    carrier manoeuvre or an actuator limit beyond the plant's effort limit
    (rotors ``limited``, joints ``torque_speed``), or when any limit was
    active (``limits``: summary.json's, e.g. eq 13b's tilt guard); Fig. 7 with
    estimated sensing; Fig. 8 with a gripper.  Without them those figures hold
    zeros and the truth (the paper scenario), so they are not drawn.
    """
    names = ["fig4_positions.png", "fig5_angles.png"]
    limited = any((entry or {}).get("active_s") for entry in (limits or {}).values())
    disturbed = (
        limited
        or scenario.air.has_drag()
        or any(value != 0.0 for value in scenario.wind_force_N)
        or bool(scenario.carrier_manoeuvres)
        or scenario.rotors.is_limited()
        or scenario.arm_motor_model != "effort_limit"
    )
    if disturbed:
        names.append("fig6_disturbances.png")
    if scenario.sensing.model != "exact":
        names.append("fig7_estimate.png")
    if scenario.grasp.is_on():
        names.append("fig8_grasp.png")
    return tuple(names)


def run_file_names(scenario, limits: dict = None) -> tuple:
    """The files write_run writes for a run (diagram.svg where dot is installed)."""
    return (
        "trajectory.csv",
        "trajectory.units.json",
        "summary.json",
        *drawn_figures(scenario, limits),
        "diagram.dot",
        "diagram.svg",
    )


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


def write_trajectory_units(path: Path) -> None:
    """trajectory.units.json: each trajectory.csv column's unit, frame and meaning."""
    units = {name: COLUMN_UNITS[name] for name in TRAJECTORY_COLUMNS}
    path.write_text(json.dumps(units, indent=2) + "\n")


def write_summary_json(summary: dict, path: Path) -> None:
    path.write_text(json.dumps(summary, indent=2) + "\n")


# Graphviz node and cluster ids that Drake derives from system ids ("s12",
# "_12", "cluster12diagram", "clusters12in"); see graphviz_string.
_GRAPHVIZ_ID = re.compile(r"(?<![A-Za-z0-9])(clusters|cluster|s|_)(\d+)")


_GRAPHVIZ_EDGE = re.compile(r"^s\d+:\S+ -> s\d+:\S+")


def graphviz_string(diagram, max_depth: int = 1) -> str:
    """The diagram's GetGraphvizString in a canonical form.

    Drake names Graphviz nodes after system ids, which count every system the
    process has built, and lists edges in the order of a map keyed by system
    addresses; so the same diagram built in another process, or twice in one,
    gives another text and possibly another layout.  Here the ids are
    renumbered from 1 in order of appearance and each run of edge lines is
    sorted, so the text, and the SVG drawn from it, depend on the diagram
    alone.
    """
    numbers = {}

    def renumber(match):
        number = numbers.setdefault(match.group(2), str(len(numbers) + 1))
        return match.group(1) + number

    def edge_key(line):
        return [int(part) if part.isdigit() else part for part in re.split(r"(\d+)", line)]

    text = _GRAPHVIZ_ID.sub(renumber, diagram.GetGraphvizString(max_depth=max_depth))
    lines, edges = [], []
    for line in text.splitlines():
        if _GRAPHVIZ_EDGE.match(line):
            edges.append(line)
            continue
        lines.extend(sorted(edges, key=edge_key))
        edges = []
        lines.append(line)
    lines.extend(sorted(edges, key=edge_key))
    return "\n".join(lines) + "\n"


def block_diagram(result: RunResult):
    """The recovery diagram drawn for a run (diagram.svg): its named systems.

    A fused run (systems/fused.py) simulates the same equations in a few
    large systems; its picture is MakeRecoveryDiagram's, the named parts it
    fuses (the compiled ones), with the same ports.
    """
    recovery = result.diagram.GetSubsystemByName(RECOVERY_DIAGRAM)
    if is_fused(recovery):
        return MakeRecoveryDiagram(result.scenario)
    return recovery


def write_diagram_files(
    diagram, folder: Path, stem: str = "diagram", keep_dot: bool = True
) -> list:
    """Writes stem.dot, and stem.svg where Graphviz's dot is on the PATH.

    Args:
        diagram: the Diagram to draw (graphviz_string, one level deep).
        folder: where to write.
        stem: file name without extension.
        keep_dot: False writes the SVG only (the .dot is then a temporary).

    Returns:
        The paths written: without stem.svg when dot is not on the PATH (the
        caller says so, with missing_dot_note).
    """
    dot_path = folder / f"{stem}.dot"
    dot_path.write_text(graphviz_string(diagram))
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


def _check_writable_folder(folder: Path, what: str) -> None:
    """The nearest existing folder on the way to ``folder`` must take a new file.

    Probed by creating and removing a file in it (``os.access`` says yes to
    root even on a read-only file system).
    """
    ancestor = folder
    while not ancestor.exists() and ancestor != ancestor.parent:
        ancestor = ancestor.parent
    if not ancestor.is_dir():
        raise OutputError(f"{what}: {ancestor} is not a folder")
    try:
        with tempfile.NamedTemporaryFile(dir=ancestor, prefix=".probe-"):
            pass
    except OSError as error:
        raise OutputError(f"{what}: {error.strerror}") from None


def animation_in_folder(animation: Path | None, output_dir: Path) -> str | None:
    """The animation's file name when it is to be written inside ``output_dir``."""
    if animation is None:
        return None
    if os.path.realpath(Path(animation).absolute().parent) == os.path.realpath(output_dir):
        return Path(animation).name
    return None


def check_output_folder(output_dir, names=RUN_FILE_NAMES, patterns=None) -> Path:
    """Checks, before a run, that write_run can write into ``output_dir``.

    Args:
        output_dir: the folder.
        names: the file names of the set (RUN_FILE_NAMES, and the animation
            when it is written into the folder).
        patterns: glob patterns of other names an older set may hold
            (default RUN_FILE_PATTERNS).

    Raises:
        OutputError: naming the folder and the reason.
    """
    if str(output_dir) == "":
        raise OutputError("--output must name a folder, got ''")
    # The folder the set is swapped into: a symbolic link's target (a dangling
    # link is refused), whose parent takes the staging.
    folder = resolve_output_folder(output_dir)
    output_dir = Path(output_dir)
    patterns = RUN_FILE_PATTERNS if patterns is None else patterns
    check_only_outputs(folder, names, patterns)
    _check_writable_folder(folder.parent, f"{output_dir}: cannot write the results")
    for name in names:
        target = output_dir / name
        if target.exists() and not target.is_file():
            raise OutputError(f"{target}: exists and is not a file; nothing was written")
    return output_dir


def check_animation_path(path: Path, output_dir: Path = None) -> Path:
    """Checks, before a run, that an animation can be written at ``path``.

    The folders on the way may be missing (write_animation_html creates
    them); the nearest one that exists must be a writable folder.  With
    ``output_dir``, the path must not lie in a subfolder of it: the run's set
    replaces that folder's contents, and a subfolder is no part of the set.

    Returns:
        The path.

    Raises:
        OutputError: naming the path and the reason.
    """
    path = Path(path)
    if path.is_symlink():
        # Followed, as --output is: the page goes where the link points.
        if not path.exists():
            raise OutputError(
                f"{path}: is a symbolic link to {os.readlink(path)}, which does not exist"
            )
        path = path.resolve()
    if output_dir is not None:
        folder = os.path.realpath(output_dir)
        parent = os.path.realpath(path.absolute().parent)
        if parent != folder and parent.startswith(folder.rstrip(os.sep) + os.sep):
            raise OutputError(
                f"{path}: the animation would be in a subfolder of the output folder "
                f"{output_dir}, whose contents each run replaces: write it directly in "
                f"{output_dir}/ or outside it"
            )
    if path.suffix.lower() != ANIMATION_SUFFIX:
        raise OutputError(f"{path}: the animation file name must end in {ANIMATION_SUFFIX}")
    if path.is_dir():
        raise OutputError(f"{path}: cannot write the animation: it is a folder")
    _check_writable_folder(path.parent, f"{path}: cannot write the animation")
    return path


def write_animation_html(html: str, path: Path) -> Path:
    """Writes a Meshcat page (Meshcat.StaticHtml) to ``path``, atomically.

    The page is written beside its destination and moved into place, so a
    failure leaves no half-written file.

    Raises:
        OutputError: the file or its folder cannot be written.
    """
    path = check_animation_path(path)
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        with replaced_whole(path) as staging:
            staging.write_text(html, encoding="utf-8")
    except OSError as error:
        raise OutputError(f"{path}: cannot write the animation: {error.strerror}") from None
    return path


def write_run(result: RunResult, output_dir: Path, *, animation: tuple | None = None) -> WrittenRun:
    """Writes trajectory.csv, summary.json, the figures (drawn_figures) and the diagram.

    As one set (report/output_set.py): the folder then holds this run's files
    and nothing of an older one.

    Args:
        result: the run (run_scenario).
        output_dir: the folder (created if missing).
        animation: ``(file name, html)`` of an animation page to write into
            the folder as part of the set.

    Returns:
        The summary dictionary and a note for each file left out (diagram.svg
        without Graphviz's dot).
    """
    import matplotlib.pyplot as plt

    from recovery_drake.report.figures import (
        figure4_positions,
        figure5_angles,
        figure6_disturbances,
        figure7_estimate,
        figure8_grasp,
    )

    summary = summarize(result)
    names = RUN_FILE_NAMES + ((animation[0],) if animation else ())
    with output_set(output_dir, names, RUN_FILE_PATTERNS) as staging:
        if animation:
            (staging / animation[0]).write_text(animation[1], encoding="utf-8")
        write_trajectory_csv(result, staging / "trajectory.csv")
        write_trajectory_units(staging / "trajectory.units.json")
        write_summary_json(summary, staging / "summary.json")
        makers = {
            "fig4_positions.png": figure4_positions,
            "fig5_angles.png": figure5_angles,
            "fig6_disturbances.png": lambda run: figure6_disturbances(run, summary["limits"]),
            "fig7_estimate.png": figure7_estimate,
            "fig8_grasp.png": figure8_grasp,
        }
        for name in drawn_figures(result.scenario, summary["limits"]):
            figure = makers[name](result)
            figure.savefig(staging / name, dpi=120)
            plt.close(figure)
        diagram_files = write_diagram_files(block_diagram(result), staging)
    drawn = any(path.suffix == ".svg" for path in diagram_files)
    return WrittenRun(summary, notes=() if drawn else (missing_dot_note(),))
