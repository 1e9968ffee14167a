"""Monte Carlo sweeps: the spec, reproducible sampling, and runs on a real Dask cluster."""

import math
import re

import numpy as np
import pandas
import pytest

from recovery_drake.scenario import ScenarioError
from recovery_drake.scenario.sweep_spec import (
    LoadSweepSpec,
    sample_count,
    sample_scenario,
    sample_values,
)
from recovery_drake.sweep.engine import load_sweep, run_sweep, wilson_interval

START_BOX = """
base: paper
samples: 6
seed: 3
parameters:
  - {path: "quadrotor_initial_state.position_m[0]", distribution: uniform, low: 1.5, high: 3.0}
  - {path: "quadrotor_initial_state.position_m[1]", distribution: uniform, low: 1.0, high: 2.5}
  - {path: "quadrotor_initial_state.euler_angles_rad[0]", distribution: normal, mean: 0.0,
     std: 0.2}
  - {path: "capture_radius_m", distribution: grid, values: ["0.04", "0.05"]}
"""


def test_a_sample_is_regenerated_from_the_seed_and_its_index_alone():
    spec = LoadSweepSpec(data=START_BOX)
    assert sample_count(spec) == 12
    forward = [sample_values(spec, i) for i in range(12)]
    backward = [sample_values(spec, i) for i in reversed(range(12))][::-1]
    assert forward == backward
    # The grid's point is index // samples; the draws differ between samples.
    assert [v["capture_radius_m"] for v in forward] == [0.04] * 6 + [0.05] * 6
    xs = [v["quadrotor_initial_state.position_m[0]"] for v in forward]
    assert len(set(xs)) == 12 and all(1.5 <= x <= 3.0 for x in xs)
    scenario = sample_scenario(spec, 7)
    assert scenario.quadrotor_initial_state.position_m[0] == xs[7]
    assert scenario.capture_radius_m == 0.05
    assert scenario.random_seed == forward[7]["random_seed"]
    # Another seed, other draws.
    other = LoadSweepSpec(data=START_BOX.replace("seed: 3", "seed: 4"))
    assert sample_values(other, 0) != forward[0]


@pytest.mark.parametrize(
    "old, new, expected",
    [
        ("samples: 6", "samples: [6", "while parsing a flow sequence"),
        ("samples: 6", 'samples: "six"', "samples must be a whole number"),
        ("samples: 6", "samples: 6\nbogus: 1", "bogus is not a sweep spec field"),
        ("base: paper", "base: nowhere.yaml", "base: nowhere.yaml: scenario file not found"),
        ("distribution: normal, mean", "mean", r"parameters\[2\].distribution must be one of"),
        (
            "std: 0.2}",
            "std: 0.2, low: 0, high: 1}",
            "a normal distribution takes mean and std only",
        ),
        ('values: ["0.04", "0.05"]', 'values: ["1_0"]', "'1_0' is not a number"),
        ("low: 1.5, high: 3.0", "low: -1e308, high: 1e308", r"within \+-1e\+06"),
        ("samples: 6", "samples: 0", "samples must be at least 1"),
        ("capture_radius_m", "capture_radius", "has no field 'capture_radius'"),
        ("low: 1.5, high: 3.0", "low: 3.0, high: 1.5", "low = 3 is above high = 1.5"),
        ("distribution: normal", "distribution: gaussian", "distribution must be one of"),
        ("position_m[1]", "position_m[5]", r"has no element \[5\]"),
    ],
)
def test_a_bad_spec_is_refused_naming_the_field(old, new, expected):
    assert old in START_BOX
    with pytest.raises(ScenarioError, match=expected):
        LoadSweepSpec(data=START_BOX.replace(old, new))


def test_choice_values_may_be_numbers_and_keep_every_digit():
    spec = LoadSweepSpec(
        data="""
samples: 1
parameters:
  - {path: capture_radius_m, distribution: choice, values: [0.04, 1e-2]}
  - {path: random_seed, distribution: grid, values: ["12345678901234567"]}
  - {path: simulator_config.accuracy, distribution: choice, values: [1e-6]}
  - {path: "arm_mount.translation[2]", distribution: uniform, low: 0.0, high: 0.1}
"""
    )
    scenario = sample_scenario(spec, 0)
    assert scenario.random_seed == 12345678901234567  # not rounded through a float
    assert scenario.capture_radius_m in (0.04, 0.01)
    assert scenario.simulator_config.accuracy == 1e-6
    assert 0.0 <= scenario.arm_mount.translation[2] <= 0.1
    with pytest.raises(ScenarioError, match="'extreme': air.turbulence.intensity must be one"):
        LoadSweepSpec(
            data="parameters:\n  - {path: air.turbulence.intensity, distribution: choice, "
            "values: [extreme]}\n"
        )


def test_the_wilson_interval_is_the_textbook_one():
    # Wilson (1927): 8 successes in 10 at 95 %: [0.490, 0.943].
    low, high = wilson_interval(8, 10)
    assert low == pytest.approx(0.4902, abs=1e-4) and high == pytest.approx(0.9433, abs=1e-4)
    # Newcombe (1998), Stat. Med. 17, Table I, method 3 (Wilson, no continuity
    # correction): 81 of 263 and 0 of 20.
    assert wilson_interval(81, 263) == pytest.approx((0.2553, 0.3662), abs=1e-4)
    assert wilson_interval(0, 20) == pytest.approx((0.0, 0.1611), abs=1e-4)
    assert wilson_interval(0, 10)[0] == 0.0
    assert wilson_interval(10, 10)[1] == pytest.approx(1.0, abs=1e-12)
    assert all(math.isnan(v) for v in wilson_interval(0, 0))


def _comparable(table: pandas.DataFrame) -> pandas.DataFrame:
    return table.drop(columns=["wall_time_s"]).sort_values("index").reset_index(drop=True)


def test_a_sweep_on_two_worker_processes_equals_the_same_sweep_run_serially(tmp_path, capfd):
    spec = LoadSweepSpec(data=START_BOX.replace("samples: 6", "samples: 3"))
    two = run_sweep(spec, workers=2, output_dir=tmp_path / "two", progress="bar")
    # Not a terminal here: the dashboard's address, then progress lines.
    lines = capfd.readouterr().err.strip().splitlines()
    assert re.fullmatch(r"sweep: Dask dashboard at http://\S+", lines[0]), lines
    assert lines[-1].startswith("sweep: 6/6 runs,"), lines
    serial = run_sweep(spec, serial=True, output_dir=tmp_path / "serial")
    assert len(two) == sample_count(spec) == 6
    pandas.testing.assert_frame_equal(_comparable(two), _comparable(serial))
    # What landed on disk is what was returned.
    pandas.testing.assert_frame_equal(_comparable(load_sweep(tmp_path / "two")), _comparable(two))
    assert set(two["outcome"]) <= {"captured", "missed", "diverged", "invalid"}
    assert np.isfinite(two["wall_time_s"]).all()


def test_a_worker_killed_mid_sweep_loses_no_sample_and_repeats_none(tmp_path):
    import os
    import signal
    import threading
    import time

    from distributed import Client, LocalCluster

    spec = LoadSweepSpec(data=START_BOX.replace("samples: 6", "samples: 8"))
    with (
        LocalCluster(
            n_workers=2, threads_per_worker=1, processes=True, dashboard_address=":0"
        ) as cluster,
        Client(cluster) as client,
    ):
        pids = list(client.run(os.getpid).values())
        landed = []
        result = {}

        def sweep():
            result["table"] = run_sweep(
                spec,
                client,
                output_dir=tmp_path,
                progress=lambda done, total, ok: landed.append(done),
                batch_rows=1,
            )

        thread = threading.Thread(target=sweep)
        thread.start()
        deadline = time.monotonic() + 120
        while (not landed or landed[-1] < 3) and time.monotonic() < deadline:
            time.sleep(0.05)
        os.kill(pids[0], signal.SIGKILL)  # mid-sweep: rows landed, others running
        thread.join(timeout=300)
    table = result["table"]
    assert sorted(table["index"]) == list(range(sample_count(spec)))
    on_disk = load_sweep(tmp_path)
    assert sorted(on_disk["index"]) == list(range(sample_count(spec)))
    assert not list((tmp_path / "rows").glob(".*tmp"))


def test_the_command_refuses_bad_input_in_one_line(tmp_path):
    import subprocess
    import sys
    import time

    spec = tmp_path / "spec.yaml"
    spec.write_text(START_BOX.replace("samples: 6", "samples: 0"))
    run = [sys.executable, "-m", "recovery_drake", "sweep", "--spec", str(spec)]
    done = subprocess.run([*run, "--output", str(tmp_path / "o")], capture_output=True, text=True)
    assert done.returncode == 2 and done.stderr.count("\n") == 1
    assert "samples must be at least 1" in done.stderr
    spec.write_text(START_BOX)
    start = time.monotonic()
    done = subprocess.run(
        [*run, "--output", str(tmp_path / "o"), "--scheduler", "tcp://127.0.0.1:9"],
        capture_output=True,
        text=True,
    )
    assert done.returncode == 2 and "no Dask scheduler answered" in done.stderr
    assert time.monotonic() - start < 30
    assert done.stderr.count("\n") == 1


def test_the_readmes_example_spec_loads_and_its_samples_validate():
    from pathlib import Path

    readme = (Path(__file__).resolve().parents[1] / "README.md").read_text(encoding="utf-8")
    section = readme[readme.index("## Sweeps") :]
    start = section.index("```yaml") + len("```yaml")
    block = section[start : section.index("```\n", start)]
    spec = LoadSweepSpec(data=block)
    assert sample_count(spec) == spec.samples * 2
    for index in (0, sample_count(spec) - 1):
        sample_scenario(spec, index)  # validates


def _free_port() -> int:
    import socket

    with socket.socket() as probe:
        probe.bind(("127.0.0.1", 0))
        return probe.getsockname()[1]


def test_a_sweep_runs_on_a_scheduler_and_a_worker_started_as_processes(tmp_path):
    """`dask scheduler` and `dask worker` as their own processes on localhost, the
    sweep sent to them with --scheduler, as on a cluster."""
    import subprocess
    import sys
    import time
    from pathlib import Path

    dask = Path(sys.executable).with_name("dask")
    port = _free_port()
    address = f"tcp://127.0.0.1:{port}"
    quiet = {"stdout": subprocess.DEVNULL, "stderr": subprocess.DEVNULL}
    scheduler = subprocess.Popen(
        [
            str(dask),
            "scheduler",
            "--host",
            "127.0.0.1",
            "--port",
            str(port),
            "--dashboard-address",
            ":0",
            "--no-show",
        ],
        **quiet,
    )
    worker = None
    try:
        from recovery_drake.sweep.engine import connect

        # A scheduler without a worker is refused, not waited on for ever.
        with pytest.raises(ScenarioError, match="no worker joined the scheduler within 2 s"):
            connect(address, worker_timeout_s=2.0)
        worker = subprocess.Popen(
            [str(dask), "worker", address, "--nworkers", "1", "--nthreads", "1", "--no-dashboard"],
            **quiet,
        )
        spec = tmp_path / "spec.yaml"
        spec.write_text(START_BOX.replace("samples: 6", "samples: 2"))
        start = time.monotonic()
        done = subprocess.run(
            [
                sys.executable,
                "-m",
                "recovery_drake",
                "sweep",
                "--spec",
                str(spec),
                "--output",
                str(tmp_path / "out"),
                "--scheduler",
                address,
            ],
            capture_output=True,
            text=True,
            timeout=240,
        )
        assert done.returncode == 0, done.stderr
        rows = load_sweep(tmp_path / "out")
        assert sorted(rows["index"]) == [0, 1, 2, 3]
        local = run_sweep(LoadSweepSpec(data=spec.read_text()), serial=True)
        pandas.testing.assert_frame_equal(_comparable(rows), _comparable(local))
        assert time.monotonic() - start < 240
    finally:
        for process in (worker, scheduler):
            if process is not None:
                process.terminate()
                try:
                    process.wait(timeout=20)
                except subprocess.TimeoutExpired:
                    process.kill()
                    process.wait()


def test_a_killed_command_leaves_whole_files_and_resume_completes_it(tmp_path):
    import signal
    import subprocess
    import sys
    import time

    spec = tmp_path / "spec.yaml"
    spec.write_text(START_BOX.replace("samples: 6", "samples: 12"))
    out = tmp_path / "out"
    command = [
        sys.executable,
        "-m",
        "recovery_drake",
        "sweep",
        "--spec",
        str(spec),
        "--output",
        str(out),
        "--workers",
        "2",
    ]
    process = subprocess.Popen(command, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    rows = out / "rows"
    deadline = time.monotonic() + 180
    while not list(rows.glob("part-*.parquet")) and time.monotonic() < deadline:
        time.sleep(0.05)
    process.send_signal(signal.SIGKILL)
    process.wait()
    # Whatever landed is whole: every part file reads, no index twice.
    partial = load_sweep(out)
    assert 0 < len(partial) < 24 and partial["index"].is_unique
    done = subprocess.run([*command, "--resume"], capture_output=True, text=True, timeout=240)
    assert done.returncode == 0, done.stderr
    resumed = load_sweep(out)
    assert sorted(resumed["index"]) == list(range(24))
    once = run_sweep(LoadSweepSpec(data=spec.read_text()), serial=True)
    pandas.testing.assert_frame_equal(_comparable(resumed), _comparable(once))


def test_a_row_stopped_at_the_capture_has_the_whole_runs_event_figures():
    """stop_at_capture ends a run without a gripper at its capture: its entry and
    capture times and relative speed are those of simulate's whole run."""
    from recovery_drake.report.summary import summarize
    from recovery_drake.sweep.engine import base_yaml_text, run_sample, spec_yaml_text
    from recovery_drake.systems.simulation import run_scenario

    spec = LoadSweepSpec(data=START_BOX)
    row = run_sample(spec_yaml_text(spec), base_yaml_text(spec), 4)
    whole = summarize(run_scenario(sample_scenario(spec, 4)))
    assert row["outcome"] == whole["outcome"] == "captured"
    for name in ("scope_entry_time_s", "capture_time_s", "relative_speed_at_capture_m_per_s"):
        assert row[name] == whole[name]
    assert row["capture_time_s"] <= row["simulated_s"] < row["capture_time_s"] + 0.05
    assert (
        row["closest_approach_m"] <= 0.05
        and row["closest_approach_m"] >= whole["closest_approach_m"]
    )
    spec.stop_at_capture = False
    full = run_sample(spec_yaml_text(spec), base_yaml_text(spec), 4)
    assert full["simulated_s"] == 15.0 and full["closest_approach_m"] == whole["closest_approach_m"]
    assert full["max_abs_joint_torque_2_Nm"] == whole["max_abs_joint_torque_Nm"][1]


def test_a_sample_whose_strategy_fails_at_once_is_a_diverged_row(tmp_path):
    from recovery_drake.sweep.engine import (
        RESULT_COLUMNS,
        base_yaml_text,
        run_sample,
        spec_yaml_text,
    )

    base = tmp_path / "base.yaml"
    base.write_text("quadrotor_controller: tests.strategy_examples:controller_that_raises\n")
    spec = LoadSweepSpec(data=START_BOX.replace("base: paper", f"base: {base}"))
    row = run_sample(spec_yaml_text(spec), base_yaml_text(spec), 0)
    assert row["outcome"] == "diverged"
    assert "controller_that_raises" in row["reason"] and "broke" in row["reason"]
    assert all(math.isnan(row[name]) for name in RESULT_COLUMNS[3:-2])


def test_resume_refuses_a_folder_of_another_sweep_and_a_held_folder(tmp_path):
    from recovery_drake.report.output_set import OutputError, output_lock

    spec = LoadSweepSpec(data=START_BOX.replace("samples: 6", "samples: 1"))
    run_sweep(spec, serial=True, output_dir=tmp_path)
    other = LoadSweepSpec(
        data=START_BOX.replace("samples: 6", "samples: 1").replace("seed: 3", "seed: 5")
    )
    with pytest.raises(ScenarioError, match="rows of another sweep"):
        run_sweep(other, serial=True, output_dir=tmp_path, resume=True)
    with pytest.raises(ScenarioError, match="holds rows of a sweep already"):
        run_sweep(spec, serial=True, output_dir=tmp_path)
    with output_lock(tmp_path), pytest.raises(OutputError, match="another run is writing"):
        run_sweep(spec, serial=True, output_dir=tmp_path, resume=True)
    # The same spec resumes: nothing left to run, the rows unchanged.
    again = run_sweep(spec, serial=True, output_dir=tmp_path, resume=True)
    assert sorted(again["index"]) == [0, 1]


def test_success_by_parameter_counts_every_sample_once_with_its_outcome():
    from recovery_drake.report.sweep_figures import success_by_parameter

    rng = np.random.default_rng(0)
    x = rng.uniform(0.0, 1.0, 400)
    table = pandas.DataFrame(
        {
            "index": np.arange(400),
            "param:a": x,
            "param:kind": np.where(x < 0.25, "light", "moderate"),
            "outcome": np.where(x < 0.5, "captured", "missed"),
        }
    )
    bins = success_by_parameter(table, "a")
    assert len(bins) == 8 and sum(b[3] for b in bins) == 400
    # Every sample below 0.5 was caught, none above (the bins split at 0.5 here
    # only approximately: the edges span the drawn minimum to maximum).
    assert [b[2] == b[3] for b in bins[:3]] == [True] * 3
    assert [b[2] for b in bins[-3:]] == [0, 0, 0]
    kinds = {b[0]: (b[2], b[3]) for b in success_by_parameter(table, "kind")}
    assert kinds["light"] == ((x < 0.25).sum(),) * 2
    assert kinds["moderate"] == (((x >= 0.25) & (x < 0.5)).sum(), (x >= 0.25).sum())


def test_the_command_writes_the_report_and_refuses_two_ways_to_run(tmp_path):
    import json
    import subprocess
    import sys

    from PIL import Image

    spec = tmp_path / "spec.yaml"
    spec.write_text(START_BOX.replace("samples: 6", "samples: 2"))
    run = [sys.executable, "-m", "recovery_drake", "sweep", "--spec", str(spec)]
    done = subprocess.run(
        [*run, "--output", str(tmp_path / "o"), "--serial", "--workers", "2"],
        capture_output=True,
        text=True,
    )
    assert done.returncode == 2 and done.stderr.count("\n") == 1
    assert "--serial and --workers: choose one way" in done.stderr
    done = subprocess.run(
        [*run, "--output", str(tmp_path / "o"), "--serial"], capture_output=True, text=True
    )
    assert done.returncode == 0, done.stderr
    report = tmp_path / "o" / "report"
    summary = json.loads((report / "summary.json").read_text())
    rows = load_sweep(tmp_path / "o")
    assert summary["samples"] == len(rows) == 4
    assert summary["successes"] == int(rows["outcome"].isin(["captured", "held"]).sum())
    for name in ("success_rate.png", "capture_map.png", "distributions.png"):
        with Image.open(report / name) as image:
            assert image.size[0] >= 500 and image.size[1] >= 350


def test_the_shipped_specs_load_their_samples_validate_and_help_names_them(tmp_path):
    import subprocess
    import sys

    from recovery_drake.scenario import LoadScenario
    from recovery_drake.scenario.sweep_spec import base_scenario, shipped_sweep_names
    from recovery_drake.sweep.engine import base_yaml_text

    assert {"paper_start_box", "realistic_disturbances"} <= set(shipped_sweep_names())
    for name in shipped_sweep_names():
        spec = LoadSweepSpec(filename=name)
        for index in (0, 1, sample_count(spec) - 1):
            sample_scenario(spec, index)
        # What the workers receive loads back to the base scenario (an identity
        # arm_mount rotation once came out as "{}", which LoadScenario refused).
        assert LoadScenario(data=base_yaml_text(spec)) == base_scenario(spec)
    text = subprocess.run(
        [sys.executable, "-m", "recovery_drake", "sweep", "--help"], capture_output=True, text=True
    ).stdout
    assert all(name in " ".join(text.split()) for name in shipped_sweep_names())
    # A base scenario file is found beside the spec that names it.
    (tmp_path / "sub").mkdir()
    (tmp_path / "sub" / "mine.yaml").write_text("capture_radius_m: 0.07\n")
    (tmp_path / "sub" / "spec.yaml").write_text("base: mine.yaml\nsamples: 1\n")
    spec = LoadSweepSpec(filename=tmp_path / "sub" / "spec.yaml")
    assert sample_scenario(spec, 0).capture_radius_m == 0.07


def test_the_progress_bar_shows_runs_per_second_time_left_and_successes(tmp_path):
    """On a terminal (a pseudo-terminal here) stderr shows the bar; piped, lines."""
    import fcntl
    import os
    import struct
    import subprocess
    import sys
    import termios

    spec = tmp_path / "spec.yaml"
    spec.write_text(START_BOX.replace("samples: 6", "samples: 2"))
    command = [sys.executable, "-m", "recovery_drake", "sweep", "--spec", str(spec), "--serial"]
    leader, follower = os.openpty()
    fcntl.ioctl(follower, termios.TIOCSWINSZ, struct.pack("HHHH", 40, 120, 0, 0))
    process = subprocess.Popen(
        [*command, "--output", str(tmp_path / "tty")], stderr=follower, stdout=subprocess.DEVNULL
    )
    os.close(follower)
    shown = b""
    while True:
        try:
            chunk = os.read(leader, 4096)
        except OSError:  # the follower closed: the process is done
            break
        if not chunk:
            break
        shown += chunk
    os.close(leader)
    assert process.wait(timeout=120) == 0
    last = shown.decode().replace("\r", "\n").strip().splitlines()[-1]
    assert "4/4" in last and "run/s" in last and "4 recovered" in last and "<00:00" in last
    # Piped (a log, a batch job): a line every few seconds and one at the end
    # (a local cluster's dashboard address first: the two-worker test).
    piped = subprocess.run(
        [*command, "--output", str(tmp_path / "pipe")], capture_output=True, text=True
    )
    assert piped.returncode == 0, piped.stderr
    lines = piped.stderr.strip().splitlines()
    assert all(
        re.fullmatch(r"sweep: \d+/4 runs, (\d+\.\d\d|-) runs/s, .+ left, \d+ recovered", line)
        for line in lines
    ), lines
    assert lines[-1].startswith("sweep: 4/4 runs,") and lines[-1].endswith(", 4 recovered")


def test_a_folder_of_foreign_or_broken_files_is_refused_and_nothing_of_the_users_is_touched(
    tmp_path,
):
    spec = LoadSweepSpec(data=START_BOX.replace("samples: 6", "samples: 1"))
    mine = tmp_path / "mine"
    mine.mkdir()
    (mine / ".draft.tmp").write_text("the user's")
    (mine / "spec.yaml.bak").write_text("the user's")
    from recovery_drake.report.output_set import OutputError

    with pytest.raises(OutputError, match="holds files that are not a sweep's"):
        run_sweep(spec, serial=True, output_dir=mine)
    assert (mine / ".draft.tmp").read_text() == "the user's"
    assert sorted(p.name for p in mine.iterdir()) == [".draft.tmp", "spec.yaml.bak"]
    # A foreign file in DIR/report is refused before any sample runs.
    report = tmp_path / "report_held" / "report"
    report.mkdir(parents=True)
    (report / "notes.txt").write_text("x")
    with pytest.raises(OutputError, match="notes.txt"):
        run_sweep(spec, serial=True, output_dir=tmp_path / "report_held")
    assert not (tmp_path / "report_held" / "rows").exists()
    # A part file that does not read, or one that repeats a sample, is named.
    done = tmp_path / "done"
    run_sweep(spec, serial=True, output_dir=done)
    part = next((done / "rows").glob("part-*.parquet"))
    (done / "rows" / "part-000000099-1.parquet").write_bytes(part.read_bytes())
    with pytest.raises(
        ScenarioError, match=r"sample 0 is in part-000000000-2.parquet and part-000000099-1.parquet"
    ):
        run_sweep(spec, serial=True, output_dir=done, resume=True)
    (done / "rows" / "part-000000099-1.parquet").write_text("garbage")
    with pytest.raises(ScenarioError, match="part-000000099-1.parquet: is not a whole part file"):
        load_sweep(done)


def test_invalid_samples_are_left_out_of_the_rate():
    from recovery_drake.sweep.engine import sweep_summary

    table = pandas.DataFrame(
        {
            "index": range(6),
            "outcome": ["captured", "captured", "missed", "invalid", "invalid", "invalid"],
            "closest_approach_m": [0.0, 0.0, 0.3, math.nan, math.nan, math.nan],
        }
    )
    summary = sweep_summary(table)
    assert summary["samples"] == 6 and summary["valid_samples"] == 3
    assert summary["success_rate"] == pytest.approx(2 / 3)
    assert summary["success_rate_wilson_95"] == list(wilson_interval(2, 3))
    assert [case["index"] for case in summary["worst_cases"]] == [2]


def test_a_server_that_is_no_dask_scheduler_and_too_many_workers_are_one_line(tmp_path):
    import socket
    import subprocess
    import sys
    import time

    spec = tmp_path / "spec.yaml"
    spec.write_text(START_BOX.replace("samples: 6", "samples: 1"))
    run = [sys.executable, "-m", "recovery_drake", "sweep", "--spec", str(spec)]
    with socket.socket() as silent:  # accepts a connection, never answers
        silent.bind(("127.0.0.1", 0))
        silent.listen(4)
        address = f"tcp://127.0.0.1:{silent.getsockname()[1]}"
        start = time.monotonic()
        done = subprocess.run(
            [*run, "--output", str(tmp_path / "o"), "--scheduler", address],
            capture_output=True,
            text=True,
            timeout=120,
        )
    assert done.returncode == 2 and done.stderr.count("\n") == 1, done.stderr
    assert "no Dask scheduler answered within 5 s" in done.stderr
    assert time.monotonic() - start < 60
    for option in (["--scheduler", ""], ["--workers", "100000"]):
        done = subprocess.run(
            [*run, "--output", str(tmp_path / "o"), *option], capture_output=True, text=True
        )
        assert done.returncode == 2 and done.stderr.count("\n") == 1, done.stderr
    assert not (tmp_path / "o").exists()


def test_a_folder_with_another_sweeps_spec_or_part_is_refused(tmp_path):
    spec = LoadSweepSpec(data=START_BOX.replace("samples: 6", "samples: 1"))
    theirs = tmp_path / "theirs"
    theirs.mkdir()
    (theirs / "spec.yaml").write_text("# the user's own spec\n")
    with pytest.raises(ScenarioError, match="holds another sweep's spec"):
        run_sweep(spec, serial=True, output_dir=theirs)
    assert (theirs / "spec.yaml").read_text() == "# the user's own spec\n"
    # A part file of another sweep (another seed) in place of one of this one's.
    other = LoadSweepSpec(data=START_BOX.replace("samples: 6", "samples: 1").replace("3", "4"))
    run_sweep(other, serial=True, output_dir=tmp_path / "other")
    run_sweep(spec, serial=True, output_dir=tmp_path / "mine")
    mine = tmp_path / "mine" / "rows"
    first = sorted(mine.glob("part-*.parquet"))[0]
    first.unlink()
    for part in (tmp_path / "other" / "rows").glob("part-*.parquet"):
        (mine / part.name).write_bytes(part.read_bytes())
    with pytest.raises(ScenarioError, match="holds rows of another sweep") as refused:
        run_sweep(spec, serial=True, output_dir=tmp_path / "mine", resume=True)
    # The rows are another sweep's data: no advice to remove them.
    assert "remove" not in str(refused.value) and "another folder" in str(refused.value)


def test_a_sweep_is_extended_with_more_samples_and_never_shrunk(tmp_path):
    import dataclasses

    from recovery_drake.scenario.sweep_spec import LoadSweepSpec
    from recovery_drake.sweep.engine import load_sweep, run_sweep

    spec = dataclasses.replace(LoadSweepSpec(filename="paper_start_box"), samples=2)
    folder = tmp_path / "box"
    first = run_sweep(spec, serial=True, output_dir=folder)
    calls = []
    more = dataclasses.replace(spec, samples=4)
    extended = run_sweep(
        more, serial=True, output_dir=folder, resume=True, progress=lambda *a: calls.append(a)
    )
    # Only the new samples ran: the progress starts at the two already there.
    assert calls[0][0] == 2 and calls[-1][0] == 4
    assert list(extended["index"]) == [0, 1, 2, 3]
    fresh = run_sweep(more, serial=True)
    for column in ("outcome", "capture_time_s", "sweep_id"):
        assert list(extended[column]) == list(fresh[column])
        assert list(extended[column][:2]) == list(first[column])
    assert "samples: 4" in (folder / "spec.yaml").read_text()
    with pytest.raises(ScenarioError, match="resume it with at least 4"):
        run_sweep(spec, serial=True, output_dir=folder, resume=True)
    assert len(load_sweep(folder)) == 4


def test_sweep_runs_the_samples_asked_for(tmp_path):
    import subprocess
    import sys

    spec = tmp_path / "spec.yaml"
    spec.write_text(START_BOX)  # 6 samples, each at 2 capture radii (a grid)
    output = tmp_path / "out"
    command = [sys.executable, "-m", "recovery_drake", "sweep", "--spec", str(spec), "--serial"]
    done = subprocess.run(
        [*command, "--samples", "2", "--output", str(output)], capture_output=True, text=True
    )
    assert done.returncode == 0, done.stderr
    asked = sample_count(LoadSweepSpec(data=START_BOX.replace("samples: 6", "samples: 2")))
    assert asked == 4
    assert sorted(load_sweep(output)["index"]) == list(range(asked))
    refused = subprocess.run([*command, "--samples", "0"], capture_output=True, text=True)
    assert refused.returncode == 2 and "--samples" in refused.stderr
    assert len(refused.stderr.strip().splitlines()) == 1


def test_a_spec_is_read_with_data_over_its_file(tmp_path):
    shipped = LoadSweepSpec(filename="paper_start_box")
    layered = LoadSweepSpec(filename="paper_start_box", data="samples: 7\nseed: 11")
    assert (layered.samples, layered.seed) == (7, 11)
    assert layered.parameters == shipped.parameters and layered.base == shipped.base
    # A relative base in the file is found beside the file, under data too.
    (tmp_path / "base.yaml").write_text("duration_s: 6.0\n")
    (tmp_path / "spec.yaml").write_text(START_BOX.replace("base: paper", "base: base.yaml"))
    spec = LoadSweepSpec(filename=tmp_path / "spec.yaml", data="samples: 1")
    assert spec.base == str(tmp_path / "base.yaml") and spec.samples == 1
    with pytest.raises(ScenarioError, match="samples must be at least 1"):
        LoadSweepSpec(filename="paper_start_box", data="samples: 0")
    with pytest.raises(ScenarioError, match="give a file, YAML text, or both"):
        LoadSweepSpec()


def test_the_figures_count_whole_samples_and_keep_labels_off_the_points():
    import matplotlib

    matplotlib.use("Agg")
    from recovery_drake.report.sweep_figures import (
        LABEL_Y,
        figure_distributions,
        figure_success_rate,
    )

    table = pandas.DataFrame(
        {
            "index": [0, 1, 2],
            "param:a": [0.1, 0.2, 0.3],
            "outcome": ["captured", "missed", "captured"],
            "scope_entry_time_s": [3.1, 3.3, 3.2],
            "capture_time_s": [4.5, math.nan, 4.7],
            "relative_speed_at_capture_m_per_s": [0.2, math.nan, 0.25],
            "closest_approach_m": [0.0, 0.12, 0.0],
        }
    )
    figure = figure_distributions(table, capture_radius_m=0.05)
    assert figure.axes[2].get_title() == "Closest approach of the 1 sample not recovered"
    for ax in figure.axes:
        ticks = ax.get_yticks()
        assert np.allclose(ticks, np.round(ticks)), ticks
    rate = figure_success_rate(table.iloc[:1])
    assert "of 1 sample " in rate._suptitle.get_text()
    ax = rate.axes[0]
    counts = [text for text in ax.texts if text.get_text().startswith("n=")]
    assert counts and all(text.xy[1] == LABEL_Y > 100 for text in counts)
    assert max(ax.get_yticks()) <= 100


def test_progress_lines_name_what_is_done_and_left():
    import io

    from recovery_drake.sweep.progress import SweepProgress

    stream = io.StringIO()
    progress = SweepProgress(total=10, initial=2, label="realistic", stream=stream)
    progress(3, 10, 1)  # the first line at once, the next after LINE_PERIOD_S
    progress(4, 10, 2)
    progress.close()
    lines = stream.getvalue().splitlines()
    assert len(lines) == 2 and lines[0].startswith("realistic: 3/10 runs, ")
    assert lines[1].startswith("realistic: 4/10 runs, ") and lines[1].endswith("2 recovered")


def test_a_report_killed_while_written_leaves_nothing_that_stops_the_sweep(tmp_path):
    import subprocess
    import sys

    spec = tmp_path / "spec.yaml"
    spec.write_text(START_BOX.replace("samples: 6", "samples: 1"))
    output = tmp_path / "out"
    command = [sys.executable, "-m", "recovery_drake", "sweep", "--spec", str(spec)]
    run_sweep(LoadSweepSpec(filename=spec), serial=True, output_dir=output)
    # What a report killed by SIGKILL while it was swapped in leaves in DIR.
    for name in (".report.staging-k1ll3d_x", ".report.staging-k1ll3d_y.old"):
        (output / name).mkdir()
        (output / name / "summary.json").write_text("{")
    resumed = subprocess.run(
        [*command, "--serial", "--resume", "--output", str(output)],
        capture_output=True,
        text=True,
    )
    assert resumed.returncode == 0, resumed.stderr
    assert not any(p.name.startswith(".report.staging-") for p in output.iterdir())
    assert (output / "report" / "summary.json").is_file()
    # A name like the stagings' but not one (a user's) is still refused.
    (output / ".report.staging-mine").mkdir()
    refused = subprocess.run(
        [*command, "--serial", "--resume", "--output", str(output)],
        capture_output=True,
        text=True,
    )
    assert refused.returncode == 2 and ".report.staging-mine" in refused.stderr


@pytest.mark.parametrize(
    "arguments, message",
    [
        ({"progress": 5}, "progress must be None"),
        ({"output_dir": 5}, "output_dir must be a folder's path"),
        ({"serial": "yes"}, "serial must be True or False"),
        ({"workers": 0}, "workers must be a whole number"),
        ({"client": object(), "serial": True}, "client and serial=True cannot be combined"),
        ({"batch_s": -1.0}, "batch_s must be a non-negative number"),
    ],
)
def test_run_sweep_names_an_argument_of_the_wrong_kind(arguments, message):
    spec = LoadSweepSpec(data=START_BOX.replace("samples: 6", "samples: 1"))
    with pytest.raises(ScenarioError, match=message):
        run_sweep(spec, **arguments)


def test_a_range_no_sample_of_which_could_run_is_refused_before_the_first():
    with pytest.raises(ScenarioError, match=r"parameters\[0\]\.low -10: random_seed must be in"):
        LoadSweepSpec(
            data="base: paper\nparameters:\n"
            "  - {path: random_seed, distribution: uniform, low: -10, high: -1}\n"
        )
    with pytest.raises(ScenarioError, match=r"parameters\[0\]\.values '-1.0'"):
        LoadSweepSpec(
            data="base: paper\nparameters:\n"
            "  - {path: capture_radius_m, distribution: choice, values: ['0.05', '-1.0']}\n"
        )
