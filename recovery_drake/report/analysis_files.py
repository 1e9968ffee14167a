"""The stability analysis written to a folder: linearization.json and three figures."""

import json
from pathlib import Path

from recovery_drake.analysis.analyze import StabilityAnalysis
from recovery_drake.report.analysis_figures import (
    figure_eigenvalues,
    figure_gain_sweep,
    figure_margins,
)
from recovery_drake.report.analysis_json import JSON_NAME, analysis_json
from recovery_drake.report.files import check_output_folder
from recovery_drake.report.output_set import output_set

FIGURE_NAMES = ("closed_loop_eigenvalues.png", "loop_margins.png", "gain_sweep.png")
ANALYSIS_FILE_NAMES = (JSON_NAME, *FIGURE_NAMES)


def check_analysis_folder(output_dir) -> Path:
    """Checks, before the analysis, that write_analysis can write into ``output_dir``.

    Raises:
        OutputError: naming the folder and the reason.
    """
    return check_output_folder(output_dir, ANALYSIS_FILE_NAMES, patterns=())


def write_analysis(analysis: StabilityAnalysis, output_dir: Path) -> dict:
    """Writes linearization.json and the figures into output_dir, all or none.

    Args:
        analysis: the result of ``analyze``.
        output_dir: the folder (created if missing); it is replaced as one set.

    Returns:
        The JSON dictionary.
    """
    content = analysis_json(analysis)
    with output_set(Path(output_dir), ANALYSIS_FILE_NAMES) as staging:
        (staging / JSON_NAME).write_text(json.dumps(content, indent=1, allow_nan=False) + "\n")
        for name, make in zip(
            FIGURE_NAMES, (figure_eigenvalues, figure_margins, figure_gain_sweep), strict=True
        ):
            make(analysis).savefig(staging / name, dpi=110)
    return content
