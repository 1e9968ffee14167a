"""The recovery-drake command line: the end-to-end run and every bad input."""

import csv
import json
import os
import random
import shutil
import signal
import subprocess
import sys
import time
import tomllib
from pathlib import Path

import numpy as np
import pytest

import recovery_drake
from recovery_drake.cli import EXIT_BROKEN_PIPE, EXIT_INTERRUPTED, main
from recovery_drake.report import files
from recovery_drake.scenario import LoadScenario, ScenarioError, paper_scenario_path
from recovery_drake.systems.simulation import TRAJECTORY_COLUMNS
from tests.cli_process import command, interrupt, read_until, reap, run, start_meshcat_run

EXPECTED_COLUMNS = (
    "t phi theta psi p q r x y z vx vy vz q1 q2 q3 w1 w2 w3 tip_x tip_y tip_z tau1 tau2 tau3 "
    "F_cmd tau_x_cmd tau_y_cmd tau_z_cmd F tau_x tau_y tau_z tau1_cmd tau2_cmd tau3_cmd "
    "v_air_x v_air_y v_air_z f_ext_x f_ext_y f_ext_z "
    "x_est y_est z_est vx_est vy_est vz_est bx_est by_est bz_est "
    "sigma_x sigma_y sigma_z sigma_vx sigma_vy sigma_vz sigma_bx sigma_by sigma_bz "
    "sat_x sat_y sat_z sat_time sat_valid vis_x vis_y vis_z vis_time vis_valid "
    "f_grasp_x f_grasp_y f_grasp_z"
).split()
SUMMARY_KEYS = {
    "scope_entry_time_s",
    "capture_time_s",
    "quad_settle_time_s",
    "tip_converged_time_s",
    "final_tip_error_m",
    "max_abs_joint_torque_Nm",
}


def test_columns_are_the_documented_ones():
    assert list(TRAJECTORY_COLUMNS) == EXPECTED_COLUMNS


@pytest.fixture(scope="module")
def simulated(tmp_path_factory):
    out = tmp_path_factory.mktemp("paper")
    code, stdout, stderr = run("simulate", "--scenario", "paper", "--output", str(out))
    assert code == 0, stderr
    return out, stdout, stderr


def test_simulate_writes_every_output(simulated):
    out, stdout, stderr = simulated
    names = {p.name for p in out.iterdir()}
    figures = {"fig4_positions.png", "fig5_angles.png"}
    assert {"trajectory.csv", "summary.json"} | figures <= names
    # The paper has no disturbance, no estimate and no gripper: Fig. 6 to 8
    # would hold zeros and the truth, and are not drawn.
    assert not {"fig6_disturbances.png", "fig7_estimate.png", "fig8_grasp.png"} & names
    assert "diagram.dot" in names
    if shutil.which("dot"):
        assert (out / "diagram.svg").read_text().lstrip().startswith("<?xml")
        assert stderr == ""
    else:  # make test installs graphviz; without it the command says what is missing
        assert "diagram.svg" not in names
        assert stderr == f"recovery-drake: note: {files.missing_dot_note()}\n"
    assert not any(name.startswith(".staging") for name in names)
    assert "scope entry" in stdout and "results written to" in stdout


def test_missing_dot_is_one_note(tmp_path, monkeypatch, capsys):
    """Without Graphviz's dot, simulate writes diagram.dot, says so on stderr, exits 0."""
    which = shutil.which
    (tmp_path / "diagram.svg").write_text("<svg>an older run's</svg>")
    monkeypatch.setattr(files.shutil, "which", lambda name: None if name == "dot" else which(name))
    assert main(["simulate", "--output", str(tmp_path), "--duration", "0.1"]) == 0
    captured = capsys.readouterr()
    assert captured.err == (
        "recovery-drake: note: Graphviz's dot is not installed; diagram.svg not drawn "
        "(diagram.dot written)\n"
    )
    # The older run's diagram.svg is gone: the folder holds one run's set.
    assert (tmp_path / "diagram.dot").is_file() and not (tmp_path / "diagram.svg").exists()
    assert "results written to" in captured.out


def test_trajectory_csv(simulated):
    out, _, _ = simulated
    with open(out / "trajectory.csv") as file:
        header = next(csv.reader(file))
    assert header == EXPECTED_COLUMNS
    table = np.loadtxt(out / "trajectory.csv", delimiter=",", skiprows=1)
    assert table.shape == (1501, len(EXPECTED_COLUMNS))
    np.testing.assert_allclose(np.diff(table[:, 0]), 0.01, atol=1e-9)
    np.testing.assert_allclose(table[0, 7:10], [2.657, 2.0, 3.0])
    np.testing.assert_allclose(table[-1, 19:22], table[-1, 7:10], atol=1e-3)


def test_summary_json(simulated):
    out, _, _ = simulated
    summary = json.loads((out / "summary.json").read_text())
    assert SUMMARY_KEYS <= set(summary)
    assert 3.0 <= summary["scope_entry_time_s"] <= 3.5
    assert summary["scope_entry_time_s"] < summary["capture_time_s"] < 15
    assert len(summary["max_abs_joint_torque_Nm"]) == 3


def test_figures_are_real_pictures(simulated):
    out, _, _ = simulated
    for name in ("fig4_positions.png", "fig5_angles.png"):
        data = (out / name).read_bytes()
        assert data[:8] == b"\x89PNG\r\n\x1a\n" and len(data) > 20_000


def test_duration_option(tmp_path):
    assert main(["simulate", "--output", str(tmp_path), "--duration", "0.5"]) == 0
    table = np.loadtxt(tmp_path / "trajectory.csv", delimiter=",", skiprows=1)
    assert table[-1, 0] == pytest.approx(0.5)
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert summary["scope_entry_time_s"] is None


def test_version():
    pyproject = tomllib.loads((Path(__file__).parents[1] / "pyproject.toml").read_text())
    assert recovery_drake.__version__ == pyproject["project"]["version"]
    code, stdout, stderr = run("--version")
    assert (code, stdout, stderr) == (0, f"recovery-drake {recovery_drake.__version__}\n", "")


def _run_into_closed_pipe(*args):
    """Runs the command with its stdout a pipe whose reader is gone; (code, stderr)."""
    reader, writer = os.pipe()
    os.close(reader)
    try:
        completed = subprocess.run(
            command(*args), stdout=writer, stderr=subprocess.PIPE, text=True, timeout=300
        )
    finally:
        os.close(writer)
    return completed.returncode, completed.stderr


@pytest.mark.parametrize(
    "args",
    [
        ("simulate", "--duration", "0.1", "--output", "{tmp}"),
        ("analyze", "--output", "{tmp}"),
    ],
    ids=["simulate", "analyze"],
)
def test_closed_stdout_ends_quietly(args, tmp_path):
    """`recovery-drake analyze | head`: no traceback, exit 141 as after a SIGPIPE."""
    code, stderr = _run_into_closed_pipe(*(arg.format(tmp=tmp_path) for arg in args))
    assert code == EXIT_BROKEN_PIPE, stderr
    assert "Traceback" not in stderr and "Exception ignored" not in stderr
    assert "error" not in stderr
    assert (tmp_path / "summary.json").is_file() or (tmp_path / "linearization.json").is_file()


def test_closed_stdout_for_help_is_quiet():
    # argparse ignores its own write errors, so --help may also end with 0.
    code, stderr = _run_into_closed_pipe("--help")
    assert code in (0, EXIT_BROKEN_PIPE) and stderr == ""


def test_help_explains_every_option():
    code, stdout, _ = run("simulate", "--help")
    assert code == 0
    for option in ("--scenario", "--output", "--duration", "--max-wall-time"):
        assert option in stdout


# ---- bad input -------------------------------------------------------------


def _paper_text():
    return paper_scenario_path().read_text()


BAD_SCENARIOS = {
    "unknown_key": (_paper_text() + "colour: red\n", "colour"),
    "malformed": ("duration_s: [1, 2\n", "scenario"),
    "nan": (_paper_text().replace("mass_kg: 1.64", "mass_kg: .nan"), "quadrotor.mass_kg"),
    "infinite": (_paper_text().replace("duration_s: 15.0", "duration_s: .inf"), "duration_s"),
    "negative_mass": (_paper_text().replace("mass_kg: 1.64", "mass_kg: -1.0"), "mass_kg"),
    "zero_length": (_paper_text().replace("arm_length_m: 0.4", "arm_length_m: 0.0"), "arm_length"),
    "zero_inertia": (_paper_text().replace("Izz_kg_m2: 0.088", "Izz_kg_m2: 0"), "Izz"),
    "capture_radius": (
        _paper_text().replace("capture_radius_m: 0.05", "capture_radius_m: 0.0"),
        "capture_radius_m",
    ),
    "out_of_reach": (
        _paper_text().replace("rally_point_m: [0.5, 0.5, 0.5]", "rally_point_m: [3.0, 0, 0.5]"),
        "reach",
    ),
    "wrong_length": (
        _paper_text().replace("rally_point_m: [0.5, 0.5, 0.5]", "rally_point_m: [0.5, 0.5]"),
        "rally_point_m",
    ),
    "bad_choice": (
        _paper_text().replace("elbow_branch: positive", "elbow_branch: sideways"),
        "elbow_branch",
    ),
    "string_for_number": ('duration_s: "abc"\n', "duration_s must be a number"),
    "string_in_list": ('rally_point_m: [0.5, 0.5, "x"]\n', "rally_point_m[2] must be a number"),
    "number_for_list": ("rally_point_m: 3\n", "rally_point_m must be a list"),
    "number_for_mapping": ("quadrotor: 5\n", "quadrotor must be a mapping"),
    "string_for_mount": ('arm_mount: "hello"\n', "arm_mount must be a mapping"),
    "empty": ("", "the scenario file is empty"),
    "huge_position": (
        "quadrotor_initial_state:\n  position_m: [1.0e300, 0, 0]\n",
        "quadrotor_initial_state.position_m[0] = 1e+300 is beyond",
    ),
    "tiny_inertia": ("quadrotor:\n  Ixx_kg_m2: 1.0e-300\n", "quadrotor.Ixx_kg_m2 = 1e-300"),
    "list_root": ("- 1\n- 2\n", "a scenario must be a mapping"),
    "integration_scheme": (
        "simulator_config:\n  integration_scheme: nope\n",
        "simulator_config.integration_scheme must be one of",
    ),
    "random_mount": (
        "arm_mount:\n  translation: [0, 0, 0]\n  rotation: !Uniform {}\n",
        "arm_mount must be a fixed pose",
    ),
    "negative_gain": (
        "arm_gains:\n  kp: [20, 40, 20]\n  kd: [-6, -15, -6]\n",
        "arm_gains.kd must be non-negative",
    ),
}


@pytest.mark.parametrize("case", sorted(BAD_SCENARIOS))
def test_bad_scenario_is_one_line_exit_2(case, tmp_path):
    text, expected = BAD_SCENARIOS[case]
    path = tmp_path / f"{case}.yaml"
    path.write_text(text)
    out = tmp_path / "out"
    out.mkdir()
    (out / "keep.txt").write_text("untouched")
    code, stdout, stderr = run("simulate", "--scenario", str(path), "--output", str(out))
    assert code == 2
    assert "Traceback" not in stderr
    lines = stderr.strip().splitlines()
    assert len(lines) == 1, stderr
    assert lines[0].startswith("recovery-drake: error:") and expected in lines[0]
    assert str(path) in lines[0]
    assert sorted(p.name for p in out.iterdir()) == ["keep.txt"]


def test_missing_scenario_file(tmp_path):
    code, _, stderr = run("simulate", "--scenario", str(tmp_path / "nope.yaml"))
    assert code == 2 and "not found" in stderr and len(stderr.strip().splitlines()) == 1


@pytest.mark.parametrize("value", ["-1", "0", "nan", "abc"])
def test_bad_duration(value):
    code, _, stderr = run("simulate", "--duration", value)
    assert code == 2 and "Traceback" not in stderr
    assert len(stderr.strip().splitlines()) == 1


def test_unwritable_output(tmp_path):
    blocker = tmp_path / "file"
    blocker.write_text("x")
    code, _, stderr = run("simulate", "--output", str(blocker / "sub"), "--duration", "0.1")
    assert code == 2 and "Traceback" not in stderr
    assert f"cannot write the results: {blocker} is not a folder" in stderr


def test_diverging_simulation_names_time_and_quantity(tmp_path):
    # A 200 N side wind, 12 g: the quadrotor is blown away from the carrier.
    text = _paper_text().replace("wind_force_N: [0.0, 0.0, 0.0]", "wind_force_N: [200.0, 0.0, 0.0]")
    path = tmp_path / "unstable.yaml"
    path.write_text(text)
    out = tmp_path / "out"
    code, stdout, stderr = run("simulate", "--scenario", str(path), "--output", str(out))
    # A diverged run is an outcome, not an error: its results are written.
    assert code == 0 and "Traceback" not in stderr
    assert "outcome            diverged (the run stopped: quadrotor " in stdout
    assert "from the rally point at t = " in stdout and "flew away" in stdout
    summary = json.loads((out / "summary.json").read_text())
    assert summary["outcome"] == "diverged" and summary["divergence_reason"] == "flew_away"
    assert summary["duration_s"] < 1.5


def test_nan_state_is_reported(paper_scenario):
    from pydrake.systems.analysis import Simulator

    from recovery_drake.systems.divergence import DivergenceMonitor
    from recovery_drake.systems.simulation import MakeSimulationDiagram

    diagram, _ = MakeSimulationDiagram(paper_scenario)
    simulator = Simulator(diagram)
    context = simulator.get_mutable_context()
    quadrotor = diagram.GetSubsystemByName("recovery_system").GetSubsystemByName("quadrotor")
    state = paper_scenario.quadrotor_initial_state.to_vector()
    state[8] = np.nan
    quadrotor.GetMyMutableContextFromRoot(context).SetContinuousState(state)
    status = DivergenceMonitor(
        diagram, diagram.GetSubsystemByName("recovery_system"), paper_scenario
    )(context)
    assert status.severity() == status.Severity.kFailed
    assert "quadrotor z = nan at t = 0.0000 s" in status.message()


def test_yaml_1_2_numbers_are_numbers(tmp_path):
    """1e-5 (a string to YAML 1.1 readers) is a number to Drake and to us."""
    path = tmp_path / "s.yaml"
    path.write_text("simulator_config:\n  accuracy: 1e-6\nquadrotor:\n  Jr_kg_m2: 9e-5\n")
    scenario = LoadScenario(filename=path)
    assert scenario.simulator_config.accuracy == 1e-6
    assert scenario.quadrotor.Jr_kg_m2 == 9e-5


def test_load_scenario_errors_are_scenario_errors(tmp_path):
    path = tmp_path / "s.yaml"
    path.write_text("duration_s: -3\n")
    with pytest.raises(ScenarioError, match="duration_s must be positive"):
        LoadScenario(filename=path)
    # A partial file keeps the paper's defaults for what it leaves out.
    path.write_text("duration_s: 2.0\n")
    assert LoadScenario(filename=path).rally_point_m == [0.5, 0.5, 0.5]


def test_interrupt_is_one_line(monkeypatch, capsys):
    """Ctrl+C (e.g. during a live --meshcat run) gives one line, no traceback."""
    import recovery_drake.cli as cli

    def interrupted(args):
        raise KeyboardInterrupt

    monkeypatch.setattr(cli, "_simulate", interrupted)
    assert cli.main(["simulate"]) == cli.EXIT_INTERRUPTED
    assert capsys.readouterr().err == "recovery-drake: interrupted\n"


def _interrupt_after(process, text, delay_s):
    """Reads stdout up to a line holding ``text``, waits, sends SIGINT.

    Returns:
        (exit code, stdout, stderr).
    """
    lines = []
    try:
        read_until(process, text, lines)
        time.sleep(delay_s)
    except BaseException:
        reap(process)
        raise
    code, stdout, stderr = interrupt(process)
    return code, "".join(lines) + stdout, stderr


def test_meshcat_ctrl_c_once_written_always_stops_serving(tmp_path):
    """Ctrl+C at a random instant after the results are written: "stopped", exit 130.

    The signal is sent at random delays after the first summary line, the first
    line printed once every file is in place: while the summary is printed, while
    "press Ctrl+C" is printed, or while the replay is served.
    """
    rng = random.Random(349)  # seeded: the same instants on every run
    delays = [0.0, rng.uniform(0, 0.002), rng.uniform(0, 0.02), rng.uniform(0.02, 0.3)]
    for attempt, delay in enumerate(delays):
        out = tmp_path / f"out{attempt}"
        code, stdout, stderr = _interrupt_after(start_meshcat_run(out), "scope entry", delay)
        assert code == 130, f"delay {delay:.4f} s: exit {code}\n{stdout}{stderr}"
        assert stdout.rstrip().endswith("meshcat: stopped"), stdout
        assert stderr == f"recovery-drake: interrupted; the results were written to {out}/\n"
        assert (out / "summary.json").is_file()


def test_meshcat_ctrl_c_during_the_run_is_an_interrupt(tmp_path):
    """Ctrl+C while the run is drawn live: one line, exit 130, nothing written."""
    out = tmp_path / "out"
    code, stdout, stderr = _interrupt_after(start_meshcat_run(out), "meshcat: http://", 0.0)
    assert code == EXIT_INTERRUPTED and stderr == "recovery-drake: interrupted\n"
    assert "results written" not in stdout and not (out / "summary.json").exists()


def test_output_collision_writes_nothing(tmp_path):
    """A target that is a folder stops the move before any file is replaced."""
    out = tmp_path / "out"
    (out / "summary.json").mkdir(parents=True)
    (out / "trajectory.csv").write_text("old")
    code, _, stderr = run("simulate", "--output", str(out), "--duration", "0.1")
    assert code == 2 and "Traceback" not in stderr and "is not a file" in stderr
    assert (out / "trajectory.csv").read_text() == "old"
    assert sorted(p.name for p in out.iterdir()) == ["summary.json", "trajectory.csv"]


def test_duration_shorter_than_a_log_period():
    code, _, stderr = run("simulate", "--duration", "0.005")
    assert code == 2 and "shorter than log_period_s" in stderr
    assert len(stderr.strip().splitlines()) == 1


def test_summary_duration_is_the_simulated_time(tmp_path):
    assert main(["simulate", "--output", str(tmp_path), "--duration", "0.015"]) == 0
    assert json.loads((tmp_path / "summary.json").read_text())["duration_s"] == 0.015


def test_runaway_arm_is_reported(paper_scenario):
    from pydrake.systems.analysis import Simulator

    from recovery_drake.systems.divergence import DivergenceMonitor
    from recovery_drake.systems.simulation import MakeSimulationDiagram

    diagram, _ = MakeSimulationDiagram(paper_scenario)
    simulator = Simulator(diagram)
    context = simulator.get_mutable_context()
    plant = diagram.GetSubsystemByName("recovery_system").GetSubsystemByName("arm_plant")
    plant.SetVelocities(plant.GetMyMutableContextFromRoot(context), [0.0, 80.0, 0.0])
    status = DivergenceMonitor(
        diagram, diagram.GetSubsystemByName("recovery_system"), paper_scenario
    )(context)
    assert status.severity() == status.Severity.kFailed
    assert "arm w2 = 80.0 rad/s" in status.message() and "diverged" in status.message()


@pytest.fixture
def loaded_machine():
    """Both cores busy (two spinning processes) while the test runs."""
    spinners = [subprocess.Popen([sys.executable, "-c", "while True: pass"]) for _ in range(2)]
    yield
    for spinner in spinners:
        spinner.kill()
        spinner.wait()


def test_a_stop_signal_right_after_the_start_is_one_line(loaded_machine, tmp_path):
    """On a loaded machine, 0.1 to 0.25 s after the start (the imports: recovery_drake._entry
    holds the signal from its first line): exit 130 and one line, never a traceback."""
    environment = {k: v for k, v in os.environ.items() if k != "PYTHONWARNINGS"}
    for signal_number in (signal.SIGINT, signal.SIGTERM):
        for delay_s in (0.1, 0.15, 0.2, 0.25):
            out = tmp_path / f"out-{signal_number}-{delay_s}"
            process = subprocess.Popen(
                command("simulate", "--duration", "1", "--output", str(out)),
                stdout=subprocess.PIPE,
                stderr=subprocess.PIPE,
                text=True,
                env=environment,
            )
            time.sleep(delay_s)
            process.send_signal(signal_number)
            _, stderr = process.communicate(timeout=120)
            where = f"signal {signal_number} at {delay_s} s"
            assert process.returncode == EXIT_INTERRUPTED, (where, stderr)
            assert stderr == "recovery-drake: interrupted\n", (where, stderr)
            assert not out.exists(), where


# From 0.3 s: a signal within the interpreter's own start-up (about 0.1 s, before any
# code of ours runs) is Python's to report.
@pytest.mark.parametrize("delay_s", [0.3, 0.6, 1.0, 1.6, 2.2, 3.0])
def test_ctrl_c_at_any_moment_is_one_line_and_all_or_nothing(tmp_path, delay_s):
    """From Drake's import to the last file: exit 130, one line, never a half set."""
    out = tmp_path / "out"
    # As a user runs it: without the suite's PYTHONWARNINGS=error, under which an
    # import cut short prints "Exception ignored" lines for its half-written .pyc.
    environment = {k: v for k, v in os.environ.items() if k != "PYTHONWARNINGS"}
    process = subprocess.Popen(
        command("simulate", "--duration", "2", "--output", str(out)),
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        env=environment,
    )
    time.sleep(delay_s)
    code, _, stderr = interrupt(process)
    if code == 0:  # the run was over before the signal
        assert (out / "summary.json").is_file()
        return
    assert code == EXIT_INTERRUPTED, stderr
    assert len(stderr.splitlines()) == 1 and stderr.startswith("recovery-drake: interrupted")
    written = {p.name for p in out.iterdir()} if out.exists() else set()
    paper_files = files.run_file_names(LoadScenario(scenario_name="paper"))
    assert written in (set(), set(paper_files)), written
    assert ("results were written" in stderr) == (written != set())


def test_an_unusable_output_folder_fails_before_the_run(tmp_path):
    blocker = tmp_path / "a_file"
    blocker.write_text("x")
    started = time.perf_counter()
    code, stdout, stderr = run("simulate", "--output", str(blocker), "--duration", "15")
    assert code == 2 and stdout == "" and "it is not a folder" in stderr
    assert time.perf_counter() - started < 10  # no 15 s run first
    code, _, stderr = run("simulate", "--output", "", "--duration", "1")
    assert code == 2 and "must name a folder" in stderr


def test_a_closed_or_full_stdout_is_no_traceback(tmp_path):
    closed = subprocess.run(command("--version"), stdout=subprocess.DEVNULL, close_fds=True)
    assert closed.returncode == 0
    no_stdout = subprocess.run(
        " ".join(command("--version")) + " >&-", shell=True, capture_output=True, text=True
    )
    assert no_stdout.returncode == 0 and "Traceback" not in no_stdout.stderr
    with open("/dev/full", "w") as full:
        completed = subprocess.run(
            command("simulate", "--duration", "0.1", "--output", str(tmp_path / "o")),
            stdout=full,
            stderr=subprocess.PIPE,
            text=True,
        )
    assert completed.returncode == 2
    assert completed.stderr.strip().splitlines() == [
        "recovery-drake: error: No space left on device: standard output"
    ]


@pytest.mark.parametrize(
    "option, suffix", [("--scenario", ".yaml"), ("--animation", ".html"), ("--output", "")]
)
def test_a_name_longer_than_the_file_system_allows_is_one_line(tmp_path, option, suffix):
    name = str(tmp_path / ("a" * 300 + suffix))
    code, stdout, stderr = run(
        "simulate", "--duration", "0.1", "--output", str(tmp_path / "o"), option, name
    )
    assert code == 2 and stdout == "" and "Traceback" not in stderr
    assert stderr.splitlines() == [f"recovery-drake: error: File name too long: {name}"]


# ---- found by the hostile review of issue 8 --------------------------------------


@pytest.mark.parametrize("signal_number", [signal.SIGTERM, signal.SIGHUP])
@pytest.mark.parametrize("delay_s", [0.0, 0.05])
def test_a_stop_signal_as_the_command_finishes_is_no_traceback(tmp_path, signal_number, delay_s):
    """SIGTERM just after the last line gave an atexit traceback (exit 0) or killed
    the process silently (143)."""
    out = tmp_path / "out"
    process = subprocess.Popen(
        command("simulate", "--duration", "0.3", "--output", str(out)),
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        env={**os.environ, "PYTHONUNBUFFERED": "1"},
    )
    lines = []
    try:
        read_until(process, "results written to", lines)
        time.sleep(delay_s)
        process.send_signal(signal_number)
        stdout, stderr = process.communicate(timeout=60)
    finally:
        reap(process)
    assert process.returncode in (0, EXIT_INTERRUPTED), (process.returncode, stderr)
    assert "Traceback" not in stderr and "Exception ignored" not in stderr, stderr
    assert stderr.count("\n") <= 1
    assert (out / "summary.json").is_file()


@pytest.mark.parametrize("redirect", ["2>&-", "2>/dev/full"])
def test_a_closed_or_full_stderr_still_exits_2(redirect, tmp_path):
    script = " ".join(command("simulate", "--scenario", str(tmp_path / "missing.yaml")))
    completed = subprocess.run(["sh", "-c", f"{script} {redirect}"], capture_output=True)
    assert completed.returncode == 2


def test_a_duration_past_the_logged_sample_limit_is_refused(tmp_path):
    code, stdout, stderr = run("simulate", "--duration", "999999", "--output", str(tmp_path / "o"))
    assert (code, stdout) == (2, "")
    assert "logged samples, more than the 1e+06 a run keeps in memory" in stderr
    assert not (tmp_path / "o").exists()


def test_two_ctrl_c_while_serving_print_one_message(tmp_path):
    out = tmp_path / "out"
    process = start_meshcat_run(out)
    lines = []
    try:
        read_until(process, "press Ctrl+C", lines)
        process.send_signal(signal.SIGINT)
        time.sleep(0.01)
        process.send_signal(signal.SIGINT)
        stdout, stderr = process.communicate(timeout=60)
    finally:
        reap(process)
    assert process.returncode == EXIT_INTERRUPTED
    assert stderr == f"recovery-drake: interrupted; the results were written to {out}/\n"


def test_a_stop_signal_between_main_and_exit_is_absorbed(monkeypatch):
    """A SIGTERM landing after main() returned, while the handlers are switched off."""
    from recovery_drake import cli

    calls = []

    def interrupted_once():
        calls.append(1)
        if len(calls) == 1:
            raise KeyboardInterrupt  # the signal, as its handler raises it
        signal.signal(signal.SIGINT, signal.default_int_handler)

    monkeypatch.setattr(cli, "main", lambda: 0)
    monkeypatch.setattr(cli, "_ignore_stop_signals", interrupted_once)
    assert cli.run_command() == 0 and len(calls) == 2


def test_an_interrupt_once_the_results_are_in_place_says_so(tmp_path, monkeypatch, capsys):
    """Wherever it lands after the set is in place, even as the folder is released."""
    import contextlib

    from recovery_drake.report import output_set

    real_lock = output_set.output_lock

    @contextlib.contextmanager
    def lock_released_by_a_signal(folder):
        with real_lock(folder) as held:
            yield held
        raise KeyboardInterrupt

    monkeypatch.setattr(output_set, "output_lock", lock_released_by_a_signal)
    out = tmp_path / "out"
    code = main(["simulate", "--duration", "0.2", "--output", str(out)])
    stderr = capsys.readouterr().err
    signal.signal(signal.SIGINT, signal.default_int_handler)
    assert code == EXIT_INTERRUPTED
    assert stderr == f"recovery-drake: interrupted; the results were written to {out}/\n"
    assert (out / "summary.json").is_file()


@pytest.mark.parametrize("args", [["--version"], ["--help"], ["simulate", "--help"]])
def test_help_and_version_to_a_full_disk_exit_2(args):
    completed = subprocess.run(
        ["sh", "-c", " ".join(command(*args)) + " >/dev/full"], capture_output=True, text=True
    )
    assert completed.returncode == 2, completed.stderr
    assert completed.stderr.startswith("recovery-drake: error: No space left on device")


@pytest.mark.parametrize("value", ["1_0", "0x10"])
def test_a_duration_python_reads_but_a_user_would_not_write_is_refused(value, tmp_path):
    code, _, stderr = run("simulate", "--duration", value, "--output", str(tmp_path / "o"))
    assert code == 2 and "--duration" in stderr


def test_the_realistic_scenario_runs_from_the_command_line(tmp_path):
    out = tmp_path / "realistic"
    code, stdout, stderr = run("simulate", "--scenario", "realistic", "--output", str(out))
    assert code == 0, stderr
    summary = json.loads((out / "summary.json").read_text())
    # On estimates, with the gripper: caught softly and held.
    assert summary["outcome"] == "held" and "outcome            held" in stdout
    assert 0.0 < summary["relative_speed_at_capture_m_per_s"] < 0.5
    # The paper's tilted start saturates the rotors; no joint limit is reached.
    assert summary["limits"]["rotor_thrust"]["first_s"] == 0.0
    assert summary["limits"]["rotor_thrust"]["active_s"] > 0.1
    assert summary["limits"]["joint_torque_speed"]["active_s"] == 0.0
    table = np.loadtxt(out / "trajectory.csv", delimiter=",", skiprows=1)
    air = table[:, EXPECTED_COLUMNS.index("v_air_x") : EXPECTED_COLUMNS.index("v_air_z") + 1]
    # The air streams south through N (a 5 m/s carrier against a 2 m/s tailwind),
    # the turbulence moving it about that.
    assert -6.0 < air[:, 0].mean() < -2.0 and air[:, 0].std() > 0.05
    # The controllers act on the filter's estimate, within a few cm of the truth
    # once the camera sees the quadrotor.
    estimate = table[:, EXPECTED_COLUMNS.index("x_est") : EXPECTED_COLUMNS.index("z_est") + 1]
    truth = table[:, EXPECTED_COLUMNS.index("x") : EXPECTED_COLUMNS.index("z") + 1]
    seen = table[:, EXPECTED_COLUMNS.index("vis_valid")] > 0.5
    t = table[:, 0]
    after = t > t[np.argmax(seen)] + 0.3
    assert seen.any() and np.abs(estimate - truth)[after].max() < 0.03
    assert (out / "fig8_grasp.png").stat().st_size > 10_000


@pytest.mark.parametrize(
    "data, extra",
    [
        ("{}", set()),
        ("sensing: {model: estimated}", {"fig7_estimate.png"}),
        ("grasp: {model: spring_damper}", {"fig8_grasp.png"}),
        ("wind_force_N: [0.5, 0.0, 0.0]", {"fig6_disturbances.png"}),
        ("arm_motor_model: torque_speed", {"fig6_disturbances.png"}),
    ],
)
def test_a_run_draws_the_figures_it_has_content_for(data, extra):
    scenario = LoadScenario(scenario_name="paper", data=data)
    assert set(files.drawn_figures(scenario)) == {"fig4_positions.png", "fig5_angles.png"} | extra
    realistic = LoadScenario(scenario_name="realistic")
    assert len(files.drawn_figures(realistic)) == 5


def test_a_run_with_an_active_limit_draws_fig6():
    """Fig. 6 shades the intervals a limit was active in: a run whose tilt guard
    (eq 13b) acted draws it, though its scenario has no disturbance model."""
    scenario = LoadScenario(scenario_name="paper")
    limits = {"thrust_guard": {"active_s": 0.78}, "joint_effort": {"active_s": 0.0}}
    assert "fig6_disturbances.png" in files.drawn_figures(scenario, limits)
    assert "fig6_disturbances.png" not in files.drawn_figures(scenario, {"thrust_guard": {}})
