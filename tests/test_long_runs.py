"""Long runs: a wall-clock limit that stops them in one line, a progress bar that
shows on a terminal only, and neither changing the run."""

import fcntl
import os
import pty
import select
import struct
import subprocess
import termios
import time

import numpy as np
import pytest

from recovery_drake import LoadScenario, ScenarioError, WallTimeExceeded, run_scenario
from recovery_drake.scenario import scenario_to_yaml
from tests.cli_process import command, reap, run

# Gains that made a run hang without a word: a roll loop at 2e7 rad/s.
STIFF = "cascade_gains: {K_tau_roll: [1.0e6, 1.0e6]}"
# A yaw loop at 3000 rad/s (the paper's: 161): about 1 s of wall time per simulated s.
# A stiff yaw loop on the Python backend: 5 s simulated take well over the
# progress bar's 2 s delay (the compiled backend runs it in about 1 s).
SLOW = "systems: python\ncascade_gains: {K_tau_yaw: [1.0e3, 264.0]}"


def _scenario_file(tmp_path, data: str):
    path = tmp_path / "scenario.yaml"
    path.write_text(scenario_to_yaml(LoadScenario(scenario_name="paper", data=data)))
    return path


def test_a_run_past_its_wall_time_limit_stops_with_the_time_reached():
    scenario = LoadScenario(scenario_name="paper", data=STIFF)
    start = time.monotonic()
    with pytest.raises(WallTimeExceeded, match=r"stopped at t = \S+ s of 15 s: .* limit of 0.5 s"):
        run_scenario(scenario, max_wall_time_s=0.5)
    assert time.monotonic() - start < 10  # building the diagram, then 0.5 s


@pytest.mark.parametrize("limit", [0, -1.0, float("nan"), float("inf"), "abc", True])
def test_a_bad_wall_time_limit_is_refused_before_the_run(limit):
    scenario = LoadScenario(scenario_name="paper")
    with pytest.raises(ScenarioError, match="wall-time limit must be a positive finite number"):
        run_scenario(scenario, max_wall_time_s=limit)


def test_the_limit_and_the_progress_bar_do_not_change_the_run():
    scenario = LoadScenario(scenario_name="paper", data="duration_s: 5.0")
    plain = run_scenario(scenario)
    guarded = run_scenario(scenario, max_wall_time_s=1e4, progress=True)
    for name in ("times", "quadrotor_state", "arm_state", "joint_torque"):
        np.testing.assert_array_equal(getattr(plain, name), getattr(guarded, name))
    assert (plain.scope_entry_time_s, plain.capture_time_s) == (
        guarded.scope_entry_time_s,
        guarded.capture_time_s,
    )


def test_the_command_stops_a_hanging_run_in_one_line_and_writes_nothing(tmp_path):
    """stderr is a pipe here: no progress bar, only the error line."""
    scenario = _scenario_file(tmp_path, STIFF)
    out = tmp_path / "out"
    code, stdout, stderr = run(
        "simulate", "--scenario", str(scenario), "--output", str(out), "--max-wall-time", "3"
    )
    assert code == 2 and stdout == ""
    assert stderr.startswith("recovery-drake: error: stopped at t = ")
    assert stderr.count("\n") == 1 and "wall-time limit of 3 s" in stderr
    assert not out.exists()


@pytest.mark.parametrize("value", ["0", "-2", "nan", "inf", "x"])
def test_a_bad_max_wall_time_option_is_a_usage_error(value, tmp_path):
    code, _, stderr = run("simulate", "--output", str(tmp_path / "o"), "--max-wall-time", value)
    assert code == 2 and stderr.startswith("recovery-drake: error: argument --max-wall-time")
    assert stderr.count("\n") == 1


@pytest.mark.parametrize("columns", [100, 0])  # 0: a terminal that reports no size
def test_a_slow_run_shows_a_progress_bar_on_a_terminal(tmp_path, columns):
    scenario = _scenario_file(tmp_path, SLOW)
    controller, terminal = pty.openpty()
    fcntl.ioctl(terminal, termios.TIOCSWINSZ, struct.pack("HHHH", 24, columns, 0, 0))
    process = subprocess.Popen(
        command(
            "simulate",
            "--scenario",
            str(scenario),
            "--output",
            str(tmp_path / "out"),
            # 10 s simulated take about 5 s: well past the bar's 2 s delay, also on a busy machine.
            "--duration",
            "10",
        ),
        stdin=subprocess.DEVNULL,
        stdout=subprocess.PIPE,
        stderr=terminal,
    )
    os.close(terminal)
    shown = b""
    try:
        while True:
            ready, _, _ = select.select([controller], [], [], 120)
            if not ready:
                break
            try:
                chunk = os.read(controller, 4096)
            except OSError:  # the terminal closed: the command has ended
                break
            if not chunk:
                break
            shown += chunk
        stdout = process.communicate(timeout=120)[0].decode()
    finally:
        os.close(controller)
        reap(process)
    assert process.returncode == 0, shown.decode(errors="replace")
    assert "results written to" in stdout
    bars = [line for line in shown.decode().split("\r") if line.startswith("simulated: ")]
    assert bars, shown
    assert "/10 s |" in bars[-1] and "elapsed" in bars[-1]


@pytest.mark.parametrize("until", [-1.0, float("nan"), float("inf"), "abc", None, True])
def test_advance_to_a_bad_time_is_a_scenario_error_not_an_exit(until):
    """Drake's own check of a time in the past raised SystemExit into the caller."""
    from recovery_drake import MakeRecoveryDiagram, MakeSimulator, advance

    scenario = LoadScenario(scenario_name="paper")
    simulator = MakeSimulator(MakeRecoveryDiagram(scenario), scenario)
    with pytest.raises(ScenarioError, match="the time to advance to must be a finite number"):
        advance(simulator, until)
    with pytest.raises(TypeError, match="simulator must be a Drake Simulator"):
        advance(None, 1.0)


@pytest.mark.parametrize(
    "arguments, message",
    [
        ({"realtime_rate": "x"}, "realtime_rate must be a non-negative finite number"),
        ({"realtime_rate": -1.0}, "realtime_rate must be a non-negative finite number"),
        ({"meshcat": "x"}, "meshcat must be a pydrake Meshcat"),
        ({"duration_s": "0.2"}, "the duration must be a number of seconds, got '0.2'"),
        ({"duration_s": True}, "the duration must be a number of seconds, got True"),
        ({"duration_s": 999999}, "logged samples, more than"),
    ],
)
def test_run_scenario_arguments_are_checked(arguments, message):
    with pytest.raises(ScenarioError, match=message):
        run_scenario(LoadScenario(scenario_name="paper"), **arguments)


def test_advance_past_the_time_bound_is_refused():
    from recovery_drake import MakeRecoveryDiagram, MakeSimulator, advance

    scenario = LoadScenario(scenario_name="paper")
    simulator = MakeSimulator(MakeRecoveryDiagram(scenario), scenario)
    with pytest.raises(ScenarioError, match="at most 1e"):
        advance(simulator, 1e300)


@pytest.mark.parametrize("limit", ["0.001", b"1"])
def test_a_wall_time_limit_given_as_text_is_refused(limit):
    with pytest.raises(ScenarioError, match="wall-time limit must be a positive finite number"):
        run_scenario(LoadScenario(scenario_name="paper"), max_wall_time_s=limit)


def test_a_slow_runs_hint_names_its_cause():
    stiff = LoadScenario(scenario_name="paper", data=STIFF)
    with pytest.raises(WallTimeExceeded, match="implicit_euler copes with it better"):
        run_scenario(stiff, max_wall_time_s=0.3)
    clocked = LoadScenario(
        scenario_name="realistic",
        data="sensing: {inertial: {rate_hz: 1000.0, latency_s: 0.005}, estimator: {rate_hz: 1000}}",
    )
    with pytest.raises(WallTimeExceeded, match="most of all sensing.inertial.rate_hz") as slow:
        run_scenario(clocked, max_wall_time_s=0.3)
    assert "implicit_euler" not in str(slow.value)
