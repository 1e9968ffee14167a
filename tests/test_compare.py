"""recovery-drake compare: strategies on the same samples, the table, the figures."""

import json

import numpy as np
import pandas
import pytest

from recovery_drake.report.comparison import paired_counts, strategy_row
from recovery_drake.scenario import ScenarioError
from recovery_drake.scenario.sweep_spec import LoadSweepSpec
from recovery_drake.sweep.compare import COMPARISON_FILES, parse_strategies, run_comparison
from recovery_drake.sweep.engine import load_sweep, run_sweep
from tests.cli_process import run

# Three starts of the paper box: small enough to run serially in a test.
SPEC = "paper_start_box"
SAMPLES = "3"


@pytest.fixture(scope="module")
def compared(tmp_path_factory):
    output = tmp_path_factory.mktemp("compare") / "out"
    code, stdout, stderr = run(
        "compare",
        "--spec",
        SPEC,
        "--strategies",
        "paper,predictive",
        "--samples",
        SAMPLES,
        "--serial",
        "--output",
        str(output),
    )
    assert code == 0, stderr
    return output, stdout


def test_each_strategy_runs_the_same_samples(compared):
    output, _ = compared
    paper, predictive = load_sweep(output / "paper"), load_sweep(output / "predictive")
    assert list(paper["index"]) == list(predictive["index"]) == [0, 1, 2]
    parameters = [c for c in paper.columns if c.startswith("param:")]
    assert parameters
    pandas.testing.assert_frame_equal(paper[parameters], predictive[parameters])
    # Different strategies: the runs differ.
    assert not np.array_equal(paper["capture_time_s"], predictive["capture_time_s"])


def test_the_paper_strategy_is_the_plain_sweep_of_the_spec(compared):
    output, _ = compared
    spec = LoadSweepSpec(filename=SPEC)
    spec.samples = int(SAMPLES)
    plain = run_sweep(spec, serial=True)
    paper = load_sweep(output / "paper")
    for column in ("outcome", "scope_entry_time_s", "capture_time_s", "closest_approach_m"):
        assert list(paper[column]) == list(plain[column])


def test_the_comparison_table_and_figures(compared):
    output, stdout = compared
    folder = output / "comparison"
    assert sorted(p.name for p in folder.iterdir()) == sorted(COMPARISON_FILES)
    table = pandas.read_csv(folder / "table.csv")
    assert list(table["strategy"]) == ["paper", "predictive"]
    for name in ("paper", "predictive"):
        row = table[table["strategy"] == name].iloc[0]
        expected = strategy_row(name, load_sweep(output / name))
        assert row["successes"] == expected["successes"]
        assert row["capture_delay_median_s"] == pytest.approx(expected["capture_delay_median_s"])
    summary = json.loads((folder / "comparison.json").read_text())
    counts = summary["against_paper"]["predictive"]
    assert counts["paired_samples"] == int(SAMPLES)
    assert counts["both_recovered"] + counts["only_reference_recovered"] + counts[
        "only_other_recovered"
    ] + counts["neither_recovered"] == int(SAMPLES)
    for name in ("success_rate.png", "capture_delay.png", "relative_speed.png", "peak_torques.png"):
        assert (folder / name).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert "paper" in stdout and "predictive" in stdout and "McNemar" in stdout
    assert "| predictive |" in (folder / "table.md").read_text()


def test_a_second_run_is_refused_and_resume_runs_nothing_new(compared):
    output, _ = compared
    arguments = ["compare", "--spec", SPEC, "--strategies", "paper,predictive"]
    arguments += ["--samples", SAMPLES, "--serial", "--output", str(output)]
    before = load_sweep(output / "predictive")
    code, _, stderr = run(*arguments)
    assert code == 2 and "--resume" in stderr and len(stderr.strip().splitlines()) == 1
    code, _, stderr = run(*arguments, "--resume")
    assert code == 0, stderr
    pandas.testing.assert_frame_equal(load_sweep(output / "predictive"), before)


def test_the_mcnemar_counts_pair_samples_by_index():
    reference = pandas.DataFrame(
        {"index": [0, 1, 2, 3, 4], "outcome": ["held", "held", "missed", "missed", "invalid"]}
    )
    other = pandas.DataFrame(
        {"index": [4, 3, 2, 1, 0], "outcome": ["held", "held", "held", "missed", "held"]}
    )
    counts = paired_counts(reference, other)
    # Sample 4 is invalid for the reference: left out of the pairs.
    assert counts["paired_samples"] == 4
    assert counts["both_recovered"] == 1  # 0
    assert counts["only_reference_recovered"] == 1  # 1
    assert counts["only_other_recovered"] == 2  # 2 and 3
    assert counts["neither_recovered"] == 0
    assert counts["mcnemar_exact_p_value"] == pytest.approx(1.0)


@pytest.mark.parametrize(
    "strategies, message",
    [
        ("paper,paper", "paper is given twice"),
        ("paper,clever", "each strategy must be one of"),
        ("", "give one or more strategies"),
    ],
)
def test_bad_strategies_are_one_line_and_exit_2(tmp_path, strategies, message):
    code, _, stderr = run(
        "compare", "--spec", SPEC, "--strategies", strategies, "--output", str(tmp_path / "o")
    )
    assert code == 2
    assert message in stderr and len(stderr.strip().splitlines()) == 1
    assert not (tmp_path / "o").exists()
    with pytest.raises(ScenarioError, match=message):
        parse_strategies(strategies)


def test_a_folder_holding_another_strategys_rows_is_refused(tmp_path):
    (tmp_path / "integral").mkdir()
    (tmp_path / ".integral.lock").write_text("")  # output_lock's, beside it
    (tmp_path / "notes.txt").write_text("mine")
    spec = LoadSweepSpec(filename=SPEC)
    with pytest.raises(ScenarioError, match="holds integral, notes.txt, not part"):
        run_comparison(spec, ["paper", "predictive"], output_dir=tmp_path, serial=True)
    assert (tmp_path / "notes.txt").read_text() == "mine"
    assert not (tmp_path / "paper").exists()


def test_a_spec_may_name_its_strategy(tmp_path):
    spec = LoadSweepSpec(
        data="base: paper\nsamples: 1\nseed: 3\nstrategy: predictive\nparameters: []\n"
    )
    table = run_sweep(spec, serial=True)
    assert table["outcome"].iloc[0] == "captured"
    with pytest.raises(ScenarioError, match="strategy must be one of"):
        LoadSweepSpec(data="base: paper\nsamples: 1\nstrategy: fast\n")


def test_a_spec_may_not_vary_what_its_strategy_sets():
    with pytest.raises(ScenarioError, match="which strategy 'paper' sets"):
        LoadSweepSpec(
            data="base: paper\nsamples: 2\nstrategy: paper\nparameters:\n"
            "  - {path: arm_planner, distribution: choice, values: [predictive]}\n"
        )
    spec = LoadSweepSpec(
        data="base: paper\nsamples: 2\nparameters:\n"
        "  - {path: quadrotor_controller, distribution: choice, values: [integral]}\n"
    )
    with pytest.raises(ScenarioError, match="which strategy 'paper' sets"):
        run_comparison(spec, ["paper"], output_dir="unused", serial=True)


def test_a_comparison_file_in_the_way_is_refused_before_any_sample(tmp_path):
    (tmp_path / "comparison").write_text("not a folder")
    spec = LoadSweepSpec(filename=SPEC)
    with pytest.raises(Exception, match="comparison"):
        run_comparison(spec, ["paper"], output_dir=tmp_path, serial=True)
    assert not (tmp_path / "paper").exists()


def test_a_capture_before_the_scope_entry_counts_as_no_delay():
    from recovery_drake.report.comparison import capture_delays, captured_before_entry

    table = pandas.DataFrame(
        {
            "capture_time_s": [3.0, 2.5, np.nan, 4.0],
            "scope_entry_time_s": [2.8, np.nan, np.nan, 4.2],
        }
    )
    assert list(captured_before_entry(table)) == [False, True, False, True]
    np.testing.assert_allclose(capture_delays(table), [0.2, 0.0, 0.0])
