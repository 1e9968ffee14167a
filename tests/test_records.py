"""What a run records is what happened at each instant (issue 24's records).

Drake publishes at an instant before that instant's discrete updates, so a
plain periodic log holds, for the estimate and the sensors' delivered
samples, what they were before it (drake#20256).  ``advance`` records each
logged instant after its updates instead (systems/simulator.py).
"""

import json

import numpy as np
import pytest

from recovery_drake.model.state import SatelliteMeasurement, VisionMeasurement
from recovery_drake.report.estimation import SATELLITE_FROM_S, estimation_errors
from recovery_drake.report.summary import STOW_TOLERANCE_RAD, _activity, summarize
from recovery_drake.scenario import LoadScenario
from recovery_drake.systems.diagrams import MakeRecoveryDiagram
from recovery_drake.systems.names import ESTIMATOR, INERTIAL_SENSOR, RECOVERY_DIAGRAM, ROTORS
from recovery_drake.systems.simulation import (
    LOGGED_OUTPUTS,
    TRAJECTORY_COLUMNS,
    MakeSimulationDiagram,
    _logged_blocks,
    run_scenario,
)
from recovery_drake.systems.simulator import (
    MakeSimulator,
    advance,
    records_after_updates,
    trajectory_samples,
)

# The realistic run into the camera's range (it sees the quadrotor from about 2.9 s).
DURATION_S = 3.5


def _short_realistic(duration_s: float, extra: str = ""):
    """The realistic scenario cut to ``duration_s``, without its gust and climb
    (timed past the cut), with ``extra`` YAML over it."""
    return LoadScenario(
        scenario_name="realistic",
        data=f"duration_s: {duration_s}\ncarrier_manoeuvres: []\nair: {{gusts: []}}\n{extra}",
    )


@pytest.fixture(scope="module")
def realistic():
    scenario = _short_realistic(DURATION_S)
    return scenario, run_scenario(scenario)


def _plain_log(scenario):
    """The same run logged by a plain AdvanceTo, each row before its instant's
    updates: (times, its trajectory table without t)."""
    diagram, logger = MakeSimulationDiagram(scenario)
    simulator = MakeSimulator(diagram, scenario)
    simulator.AdvanceTo(scenario.duration_s)
    log = logger.FindLog(simulator.get_context())
    times, blocks = _logged_blocks(log, diagram.GetSubsystemByName(RECOVERY_DIAGRAM))
    return times, np.column_stack([blocks[name] for name in LOGGED_OUTPUTS])


def _columns(view, rows, name):
    return rows[:, view.get_fields().index(name)]


@pytest.mark.parametrize(
    "name, view, rate_hz, latency_s",
    [
        ("sat", SatelliteMeasurement, 10.0, 0.1),
        ("vis", VisionMeasurement, 30.0, 1.0 / 30.0),
    ],
)
def test_a_sample_appears_one_latency_after_it_was_taken(realistic, name, view, rate_hz, latency_s):
    scenario, result = realistic
    signal = {"sat": "satellite_measurement", "vis": "vision_measurement"}[name]
    rows = result.signals[signal]
    valid = _columns(view, rows, f"{name}_valid") > 0.5
    taken = _columns(view, rows, f"{name}_time")[valid]
    times = result.times[valid]
    assert times.size > 10
    age = times - taken
    # At each row the newest sample delivered: taken at least a latency before,
    # and the next one not yet delivered.
    assert age.min() == pytest.approx(latency_s, abs=1e-9)
    assert age.max() <= latency_s + 1.0 / rate_hz + 1e-9
    # Each sample first appears at the first logged instant at or after its
    # delivery: the delay line's update (k + N) T, as Drake times it.  Where
    # that instant is also a logged one to the last bit, it is that row.
    period = 1.0 / rate_hz
    steps = round(latency_s * rate_hz)
    first = {}
    for t, tau in zip(times, taken, strict=True):
        first.setdefault(tau, t)
    exact = 0
    for tau, t in first.items():
        delivered = (round(tau / period) + steps) * period
        expected = result.times[np.searchsorted(result.times, delivered, side="left")]
        assert t == expected, (tau, delivered, t)
        exact += t == delivered
    assert exact >= 3


def test_the_estimate_row_is_the_filter_after_its_update(realistic):
    scenario, result = realistic
    plain_times, plain = _plain_log(scenario)
    np.testing.assert_array_equal(plain_times, result.times)
    table = result.trajectory_table()[:, 1:]
    # The continuous state is the same run's, bit for bit.
    np.testing.assert_array_equal(table[:, :12], plain[:, :12])
    # The filter steps at every logged instant (100 Hz, log period 10 ms):
    # after its step at t_k it holds until t_k+1, where a plain log sees it.
    assert scenario.sensing.estimator.rate_hz * scenario.log_period_s == pytest.approx(1.0)
    columns = _estimate_columns()
    np.testing.assert_array_equal(table[:-1, columns], plain[1:, columns])
    # The plain log's rows are a step late: they differ.
    assert np.abs(table[1:, columns] - plain[1:, columns]).max() > 1e-3


def _estimate_columns():
    """The estimate's columns in a trajectory table without t."""
    return [
        i - 1
        for i, name in enumerate(TRAJECTORY_COLUMNS)
        if name.endswith("_est") or name.startswith("sigma_")
    ]


def test_a_run_without_clocked_state_records_as_a_plain_log():
    scenario = LoadScenario(scenario_name="paper", data="duration_s: 1.0")
    diagram, _ = MakeSimulationDiagram(scenario)
    assert not records_after_updates(diagram)
    result = run_scenario(scenario)
    plain_times, plain = _plain_log(scenario)
    np.testing.assert_array_equal(plain_times, result.times)
    np.testing.assert_array_equal(result.trajectory_table()[:, 1:], plain)


def test_a_periodic_planner_records_after_its_updates():
    scenario = LoadScenario(scenario_name="paper", data="arm_planner: predictive")
    diagram, _ = MakeSimulationDiagram(scenario)
    assert records_after_updates(diagram)


def test_the_filters_errors_name_their_windows(realistic):
    scenario, result = realistic
    errors = estimation_errors(result)
    vision = result.signals["vision_measurement"][
        :, VisionMeasurement.get_fields().index("vis_valid")
    ]
    camera_from = result.times[np.flatnonzero(vision > 0.5)[0]]
    assert errors["satellite"]["window_s"] == [SATELLITE_FROM_S, camera_from]
    assert errors["camera"]["window_s"][0] == camera_from
    assert errors["after_capture"] is None  # not caught within the 3.5 s
    # The camera's 5 mm beats the satellite's 2 to 3 cm fixes.
    assert max(errors["camera"]["rms_mm"]) < 10.0 < min(errors["satellite"]["rms_mm"])
    nees = errors["position_nees"]
    assert nees["window_s"] == [SATELLITE_FROM_S, result.times[-1]]
    assert nees["mean"] > 0 and 0 < nees["within_95_percent"] <= 1
    assert estimation_errors(run_scenario(LoadScenario(scenario_name="paper"))) is None


@pytest.fixture(scope="module")
def held_paper():
    """The paper run with limited rotors and a gripper: held, a rotor limited at the start."""
    # 10 s: stowed at 8.37 s.
    data = "rotors: {model: limited}\ngrasp: {model: spring_damper}\nduration_s: 10.0"
    return {
        every: run_scenario(
            LoadScenario(
                scenario_name="paper",
                data=data
                + ("\nsimulator_config: {publish_every_time_step: true}" if every else ""),
            )
        )
        for every in (False, True)
    }


def test_limits_are_timed_in_time_whatever_the_rows(held_paper):
    periodic, every_step = (summarize(held_paper[every])["limits"] for every in (False, True))
    assert held_paper[True].times.size > 2 * held_paper[False].times.size
    active = periodic["rotor_thrust"]["active_s"]
    assert 0.1 < active < 15.0
    # Rows every step stand for their own spans, not a log period each.
    assert every_step["rotor_thrust"]["active_s"] == pytest.approx(active, abs=0.02)


def test_an_interval_runs_to_the_row_after_its_last_active_one():
    times = np.array([0.0, 0.1, 0.15, 0.4])
    activity = _activity(times, [True, True, False, True], 0.5, None)
    assert activity["active_s"] == pytest.approx(0.25)
    assert activity["intervals"] == [[0.0, 0.15], [0.4, 0.5]]
    assert _activity(times, [True, False, True, False], 0.5, 1)["intervals"] == [[0.0, 0.1]]


def test_a_held_run_is_timed_to_its_stow_not_to_the_hover(held_paper):
    result = held_paper[False]
    assert result.outcome == "held"
    summary = summarize(result)
    for left_out in ("quad_settle_time_s", "tip_converged_time_s", "final_quad_error_m"):
        assert summary[left_out] is None
    stowed = summary["stowed_time_s"]
    assert result.capture_time_s < stowed < result.times[-1]
    stow = np.array(result.scenario.grasp.stow_positions_rad)
    after = result.times >= stowed
    assert np.abs(result.arm_state[after, :3] - stow).max() < STOW_TOLERANCE_RAD
    assert np.abs(result.arm_state[~after, :3] - stow).max(axis=1)[-1] >= STOW_TOLERANCE_RAD


@pytest.mark.parametrize("systems", ["fused", "python"])
def test_the_external_force_leaves_out_the_grippers_pull(systems):
    scenario = LoadScenario(
        scenario_name="paper",
        data=f"grasp: {{model: spring_damper}}\nsystems: {systems}\nduration_s: 6.0",
    )
    result = run_scenario(scenario)
    assert result.outcome == "held"
    pulled = result.times > result.capture_time_s
    # The paper's still air and carrier put no force on it; the gripper pulls.
    assert np.abs(result.signals["grasp_force"][pulled]).max() > 1.0
    np.testing.assert_array_equal(result.signals["quadrotor_external_force"], 0.0)


def test_the_inertial_units_samples_before_the_start_are_tagged_before_it():
    scenario = _short_realistic(1.0)
    diagram = MakeRecoveryDiagram(scenario)
    simulator = MakeSimulator(diagram, scenario)
    context = simulator.get_context()
    sensor = diagram.GetSubsystemByName(INERTIAL_SENSOR)
    port = sensor.get_output_port()
    period = 1.0 / scenario.sensing.inertial.rate_hz
    latency = round(scenario.sensing.inertial.latency_s * scenario.sensing.inertial.rate_hz)
    simulator.Initialize()
    seen = []
    for k in range(6):
        simulator.AdvanceTo(k * period)
        simulator.AdvancePendingEvents()
        sample = port.Eval(sensor.GetMyContextFromRoot(context))
        seen.append((sample[6], sample[7]))
    # After the update at k T the sample delivered is the one taken a latency
    # before: before the start for the first ones, each valid.
    for k, (taken, valid) in enumerate(seen):
        assert taken == pytest.approx((k - latency) * period, abs=1e-12) and valid == 1.0


def test_the_filter_is_given_the_thrust_commanded_to_the_motors():
    scenario = _short_realistic(1.0, "systems: python")
    diagram = MakeRecoveryDiagram(scenario)
    simulator = MakeSimulator(diagram, scenario)
    simulator.AdvanceTo(0.02)  # the prior's error saturates the rotors at the start
    context = simulator.get_context()
    estimator = diagram.GetSubsystemByName(ESTIMATOR)
    rotors = diagram.GetSubsystemByName(ROTORS)
    given = estimator.get_thrust_and_torques_input_port().Eval(
        estimator.GetMyContextFromRoot(context)
    )
    rotors_context = rotors.GetMyContextFromRoot(context)
    to_motors = rotors.get_motor_commands_output_port().Eval(rotors_context)
    np.testing.assert_array_equal(given, to_motors)
    # Neither the controller's raw command (the limits cut it) nor what the
    # lagging motors deliver.
    command = rotors.get_thrust_and_torques_command_input_port().Eval(rotors_context)
    delivered = rotors.get_thrust_and_torques_output_port().Eval(rotors_context)
    assert np.abs(given - command).max() > 0.1 and np.abs(given - delivered).max() > 1e-3


def test_the_capture_is_described_at_the_capture_whatever_the_log_period():
    speeds = {}
    for period in (0.01, 0.5, 15.0):
        result = run_scenario(LoadScenario(scenario_name="paper", data=f"log_period_s: {period}"))
        assert result.state_at_capture[0] == result.capture_time_s
        speeds[period] = summarize(result)["relative_speed_at_capture_m_per_s"]
    # The recorded state is the capture's, not the nearest row's (0.105 at a
    # 0.5 s period and 0.000 at 15 s, before).
    assert speeds[0.5] == pytest.approx(speeds[0.01], abs=1e-5)
    assert speeds[15.0] == pytest.approx(speeds[0.01], abs=1e-5)
    assert 0.15 < speeds[0.01] < 0.3


def test_the_trajectory_reads_into_pandas_with_its_units(tmp_path):
    from recovery_drake.report.files import write_run

    result = run_scenario(LoadScenario(scenario_name="paper", data="duration_s: 1.0"))
    frame = result.to_dataframe()
    assert list(frame.columns) == list(TRAJECTORY_COLUMNS)
    np.testing.assert_array_equal(frame["t"], result.times)
    np.testing.assert_array_equal(frame["z"], result.quadrotor().z)
    units = frame.attrs["units"]
    assert units["z"] == {"unit": "m", "frame": "N", "what": "quadrotor centre of mass p_NQ"}
    assert units["p"]["frame"] == "B" and units["q1"]["unit"] == "rad"
    write_run(result, tmp_path / "run")
    written = json.loads((tmp_path / "run" / "trajectory.units.json").read_text())
    assert list(written) == list(TRAJECTORY_COLUMNS) and written == units
    header = (tmp_path / "run" / "trajectory.csv").read_text().splitlines()[0].split(",")
    assert header == list(written)


def test_a_run_advanced_in_two_calls_records_each_instant_once():
    scenario = _short_realistic(1.0)
    diagram, logger = MakeSimulationDiagram(scenario)
    simulator = MakeSimulator(diagram, scenario)
    advance(simulator, 0.5)
    advance(simulator, 1.0)  # from mid-run: no instant in the past, none twice
    times, _ = trajectory_samples(logger.FindLog(simulator.get_context()))
    np.testing.assert_allclose(times, np.arange(101) * scenario.log_period_s, atol=1e-12)
