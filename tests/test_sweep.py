"""Monte Carlo sweeps: the spec, reproducible sampling, and runs on a real Dask cluster."""

import math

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
from recovery_drake.sweep.engine import load_rows, run_sweep, wilson_interval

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
        ("samples: 6", "samples: 0", "samples must be at least 1"),
        ("capture_radius_m", "capture_radius", "has no field 'capture_radius'"),
        ("low: 1.5, high: 3.0", "low: 3.0, high: 1.5", "low = 3 is above high = 1.5"),
        ("distribution: normal", "distribution: gaussian", "distribution must be one of"),
        ("position_m[1]", "position_m[5]", r"has no element \[5\]"),
    ],
)
def test_a_bad_spec_is_refused_naming_the_field(old, new, expected):
    with pytest.raises(ScenarioError, match=expected):
        LoadSweepSpec(data=START_BOX.replace(old, new))


def test_the_wilson_interval_is_the_textbook_one():
    # Wilson (1927): 8 successes in 10 at 95 %: [0.490, 0.943].
    low, high = wilson_interval(8, 10)
    assert low == pytest.approx(0.4902, abs=1e-4) and high == pytest.approx(0.9433, abs=1e-4)
    assert wilson_interval(0, 10)[0] == 0.0
    assert wilson_interval(10, 10)[1] == pytest.approx(1.0, abs=1e-12)
    assert all(math.isnan(v) for v in wilson_interval(0, 0))


def _comparable(table: pandas.DataFrame) -> pandas.DataFrame:
    return table.drop(columns=["wall_time_s"]).sort_values("index").reset_index(drop=True)


def test_a_sweep_on_two_worker_processes_equals_the_same_sweep_on_one(tmp_path):
    spec = LoadSweepSpec(data=START_BOX.replace("samples: 6", "samples: 3"))
    two = run_sweep(spec, workers=2, output_dir=tmp_path / "two")
    one = run_sweep(spec, workers=1, output_dir=tmp_path / "one")
    assert len(two) == sample_count(spec) == 6
    pandas.testing.assert_frame_equal(_comparable(two), _comparable(one))
    # What landed on disk is what was returned.
    pandas.testing.assert_frame_equal(_comparable(load_rows(tmp_path / "two")), _comparable(two))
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
            n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None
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
    on_disk = load_rows(tmp_path)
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
    block = section[section.index("```yaml") + len("```yaml") : section.index("```\n", 10)]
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
        rows = load_rows(tmp_path / "out")
        assert sorted(rows["index"]) == [0, 1, 2, 3]
        local = run_sweep(LoadSweepSpec(data=spec.read_text()), workers=1)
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
    spec.write_text(START_BOX.replace("samples: 6", "samples: 5"))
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
    partial = load_rows(out)
    assert 0 < len(partial) < 10 and partial["index"].is_unique
    done = subprocess.run([*command, "--resume"], capture_output=True, text=True, timeout=240)
    assert done.returncode == 0, done.stderr
    resumed = load_rows(out)
    assert sorted(resumed["index"]) == list(range(10))
    once = run_sweep(LoadSweepSpec(data=spec.read_text()), workers=2)
    pandas.testing.assert_frame_equal(_comparable(resumed), _comparable(once))
