"""The paper run stays as it is: every logged column within 1e-9 of the reference.

The reference (tests/data/paper_trajectory.npz, written by
tools/record_paper_trajectory.py) is the paper run as of the speed issue.  New
models are off in paper.yaml; a change that moves this run must say why and
re-record the reference in the same commit.
"""

import dataclasses
from pathlib import Path

import numpy as np
import pytest

from recovery_drake.systems.simulation import TRAJECTORY_COLUMNS, run_scenario

REFERENCE = Path(__file__).resolve().parent / "data" / "paper_trajectory.npz"
TOLERANCE = 1e-9


@pytest.fixture(scope="module")
def reference():
    with np.load(REFERENCE) as data:
        return {key: data[key] for key in data.files}


def test_the_reference_has_trajectory_csvs_first_columns(reference):
    """Recorded before trajectory.csv gained the commands and the air (issue 10):
    its columns (25) are still the first ones, and the run must not move in them."""
    columns = tuple(reference["columns"])
    assert len(columns) >= 25 and TRAJECTORY_COLUMNS[: len(columns)] == columns
    assert reference["table"].shape == (1501, len(columns))


@pytest.mark.parametrize("backend", ["fused", "compiled", "python"])
def test_the_paper_run_keeps_its_trajectory(paper_scenario, paper_run, reference, backend):
    run = (
        paper_run
        if backend == paper_scenario.systems
        else run_scenario(dataclasses.replace(paper_scenario, systems=backend))
    )
    recorded = reference["table"]
    table = run.trajectory_table()[:, : recorded.shape[1]]
    assert table.shape == recorded.shape
    difference = np.abs(table - recorded).max(axis=0)
    moved = {
        name: float(value)
        for name, value in zip(reference["columns"], difference, strict=True)
        if value > TOLERANCE
    }
    assert not moved, f"the paper run moved (column: max difference): {moved}"
    np.testing.assert_allclose(
        [run.scope_entry_time_s, run.capture_time_s], reference["events"], rtol=0, atol=TOLERANCE
    )
