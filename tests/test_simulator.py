"""MakeSimulator, the event output ports, the divergence monitor and settling under wind."""

import math
import re

import numpy as np
import pytest
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder

from recovery_drake import (
    LoadScenario,
    MakeQuadrotorControlDiagram,
    MakeRecoveryDiagram,
    MakeSimulator,
    ScenarioError,
    SimulationDiverged,
    advance,
    run_scenario,
)
from recovery_drake.model.state import EventState, OutcomeState, QuadrotorState
from recovery_drake.report.summary import summarize
from recovery_drake.systems.divergence import DIVERGENCE_REASONS
from recovery_drake.systems.names import QUADROTOR
from recovery_drake.systems.outcome import CAPTURED, DIVERGED, IN_FLIGHT
from recovery_drake.systems.simulator import event_times


def test_a_plain_simulator_needs_the_accuracy_that_make_simulator_sets():
    scenario = LoadScenario(scenario_name="paper")
    diagram = MakeRecoveryDiagram(scenario)
    plain = Simulator(diagram)
    with pytest.raises(RuntimeError, match="accuracy"):
        plain.AdvanceTo(4.0)  # the scope-entry witness fires at 3.25 s
    simulator = MakeSimulator(diagram, scenario)
    simulator.AdvanceTo(4.0)
    x = QuadrotorState(diagram.GetOutputPort("quadrotor_state").Eval(simulator.get_context()))
    start = scenario.quadrotor_initial_state.position_m
    assert math.dist((x.x, x.y, x.z), start) > 1.0  # it flew from the start


def test_event_ports_give_the_run_scope_entry_and_capture(paper_run, paper_scenario):
    diagram = MakeRecoveryDiagram(paper_scenario)
    simulator = MakeSimulator(diagram, paper_scenario)
    context = simulator.get_context()
    assert EventState(diagram.GetOutputPort("capture").Eval(context)).fired == 0.0
    advance(simulator, 6.0)
    entry = EventState(diagram.GetOutputPort("scope_entry").Eval(context))
    capture = EventState(diagram.GetOutputPort("capture").Eval(context))
    assert entry.fired == 1.0 and capture.fired == 1.0
    # The logged run steps also at its sample times, so its witnesses isolate
    # the same crossings to within the accuracy, not bit for bit.
    accuracy = paper_scenario.simulator_config.accuracy
    assert entry.time == pytest.approx(paper_run.scope_entry_time_s, abs=accuracy)
    assert capture.time == pytest.approx(paper_run.capture_time_s, abs=accuracy)
    assert event_times(diagram, context) == (entry.time, capture.time)


def test_before_the_events_their_times_are_nan(paper_scenario):
    diagram = MakeRecoveryDiagram(paper_scenario)
    simulator = MakeSimulator(diagram, paper_scenario)
    advance(simulator, 1.0)
    entry, capture = event_times(diagram, simulator.get_context())
    assert math.isnan(entry) and math.isnan(capture)


def test_a_run_that_starts_steeply_tilted_recovers_and_is_caught():
    """Past the thrust guard at t = 0 (cos phi cos theta = 0.026 < 0.1) is no divergence."""
    scenario = LoadScenario(
        scenario_name="paper", data="quadrotor_initial_state: {euler_angles_rad: [1.5, 1.2, 0]}"
    )
    assert math.cos(1.5) * math.cos(1.2) < scenario.cascade_gains.min_cos_tilt
    summary = summarize(run_scenario(scenario))
    assert summary["capture_time_s"] is not None
    assert summary["final_tip_error_m"] < 1e-3


def test_a_run_that_flies_away_is_stopped_with_the_time():
    """advance raises; run_scenario records it as the run's outcome."""
    scenario = LoadScenario(scenario_name="paper", data="wind_force_N: [200.0, 0.0, 0.0]")
    simulator = MakeSimulator(MakeRecoveryDiagram(scenario), scenario)
    with pytest.raises(SimulationDiverged, match=r"at t = \d+\.\d+ s.*flew away"):
        advance(simulator, scenario.duration_s)
    result = run_scenario(scenario)
    assert result.outcome == "diverged" and result.divergence_reason == "flew_away"
    assert re.fullmatch(r"quadrotor .* at t = \d+\.\d{4} s, .*: it flew away", result.divergence)
    # Stopped where it diverged (a 12 g push: within a second), logged up to there.
    assert 0.5 < result.duration_s < 1.5
    assert result.times[-1] <= result.duration_s
    assert np.isnan(result.capture_time_s)


def test_the_outcome_port_says_captured_missed_or_diverged(paper_scenario):
    diagram = MakeRecoveryDiagram(paper_scenario)
    simulator = MakeSimulator(diagram, paper_scenario)
    context = diagram.GetMyContextFromRoot(simulator.get_context())
    port = diagram.GetOutputPort("outcome")
    advance(simulator, 4.0)
    before = OutcomeState(port.Eval(context))
    assert before.code == IN_FLIGHT and np.isnan(before.time)
    advance(simulator, 6.0)
    after = OutcomeState(port.Eval(context))
    assert after.code == CAPTURED and after.time == pytest.approx(4.856261, abs=1e-6)
    # A run that ends before the capture has missed.
    assert run_scenario(paper_scenario, 4.0).outcome == "missed"
    assert run_scenario(paper_scenario, 6.0).outcome == "captured"


def test_the_outcome_port_names_the_divergence(paper_scenario):
    diagram = MakeRecoveryDiagram(paper_scenario)
    context = diagram.CreateDefaultContext()
    quadrotor = diagram.GetSubsystemByName(QUADROTOR)
    x = paper_scenario.quadrotor_initial_state.to_vector()
    x[QuadrotorState.get_fields().index("q")] = 150.0
    quadrotor.GetMyMutableContextFromRoot(context).SetContinuousState(x)
    outcome = OutcomeState(diagram.GetOutputPort("outcome").Eval(context))
    assert outcome.code == DIVERGED
    assert DIVERGENCE_REASONS[int(outcome.reason)] == "body_rate"


def test_settling_under_a_constant_wind_is_measured_against_the_offset_hover():
    scenario = LoadScenario(scenario_name="paper", data="wind_force_N: [0.5, 0.0, 0.0]")
    result = run_scenario(scenario)
    summary = summarize(result)
    # The paper's controller has no integral action: the hover is offset.
    assert summary["final_quad_error_m"] > 0.1
    assert summary["hover_offset_m"] == pytest.approx(summary["final_quad_error_m"], abs=1e-3)
    assert summary["quad_settle_time_s"] is not None
    settle = summary["quad_settle_time_s"]
    after = result.times >= settle
    offset = result.quadrotor_state[after, 6:9] - np.array(summary["settle_reference_m"])
    assert np.linalg.norm(offset, axis=1).max() < scenario.settle_tolerance_m
    # ... and it had not settled a moment before.
    before = np.flatnonzero(result.times < settle)[-1]
    offset = result.quadrotor_state[before, 6:9] - np.array(summary["settle_reference_m"])
    assert np.linalg.norm(offset) >= scenario.settle_tolerance_m


def test_without_wind_the_settle_reference_is_the_rally_point(paper_summary, paper_scenario):
    assert paper_summary["settle_reference_m"] == pytest.approx(paper_scenario.rally_point_m)
    assert paper_summary["hover_offset_m"] == pytest.approx(0.0, abs=1e-9)


def test_the_controller_gains_live_in_the_context(paper_scenario):
    """A sweep edits a Context: a tenfold K_xy in one context changes only that run."""
    diagram = MakeRecoveryDiagram(paper_scenario)
    controller = diagram.GetSubsystemByName("cascade_controller")

    def x_after(scale):
        simulator = MakeSimulator(diagram, paper_scenario)
        context = controller.GetMyMutableContextFromRoot(simulator.get_mutable_context())
        controller.SetGains(context, "K_xy", [scale * k for k in paper_scenario.cascade_gains.K_xy])
        advance(simulator, 1.0)
        return QuadrotorState(
            diagram.GetOutputPort("quadrotor_state").Eval(simulator.get_context())
        )

    default, stiff, again = x_after(1.0), x_after(3.0), x_after(1.0)
    assert abs(stiff.x - default.x) > 0.01
    assert np.array_equal(np.asarray(default), np.asarray(again))


def test_make_simulator_refuses_a_scenario_other_than_the_diagrams(paper_scenario):
    diagram = MakeRecoveryDiagram(paper_scenario)
    other = LoadScenario(scenario_name="paper", data="rally_point_m: [0.6, 0.5, 0.5]")
    with pytest.raises(ScenarioError, match="differs .* in rally_point_m"):
        MakeSimulator(diagram, other)
    # What MakeSimulator applies itself may differ.
    shorter = LoadScenario(scenario_name="paper", data="duration_s: 2.0")
    MakeSimulator(diagram, shorter)


def test_make_simulator_finds_the_recovery_diagram_under_any_name(paper_scenario):
    builder = DiagramBuilder()
    builder.AddNamedSystem("my_recovery", MakeRecoveryDiagram(paper_scenario))
    outer = builder.Build()
    simulator = MakeSimulator(outer, paper_scenario)
    advance(simulator, 0.1)
    with pytest.raises(ValueError, match="holds 0 recovery diagrams"):
        MakeSimulator(MakeQuadrotorControlDiagram(paper_scenario), paper_scenario)


@pytest.mark.parametrize("duration", [1e300, float("inf"), float("nan"), 1e7])
def test_an_unbounded_duration_is_refused(paper_scenario, duration):
    with pytest.raises(ScenarioError, match="finite number of seconds up to"):
        run_scenario(paper_scenario, duration_s=duration)


def test_a_wind_that_leaves_no_hover_is_said_in_the_summary():
    """20 N upwards lifts more than the 16.1 N weight: no hover to settle to."""
    scenario = LoadScenario(scenario_name="paper", data="wind_force_N: [0.0, 0.0, -20.0]")
    summary = summarize(run_scenario(scenario, duration_s=0.5))
    assert summary["settle_reference"] == "rally_point"
    assert summary["hover_offset_m"] is None
    assert summary["settle_reference_m"] == pytest.approx(scenario.rally_point_m)


def test_with_wind_the_settle_reference_is_the_hover():
    scenario = LoadScenario(scenario_name="paper", data="wind_force_N: [0.5, 0.0, 0.0]")
    summary = summarize(run_scenario(scenario, duration_s=0.5))
    assert summary["settle_reference"] == "hover" and summary["hover_offset_m"] > 0.1


def test_a_quadrotor_starting_at_the_shoulder_runs():
    """The reach mapping divides by the distance from the shoulder: not by zero."""
    scenario = LoadScenario(
        scenario_name="paper",
        data="duration_s: 1.0\nquadrotor_initial_state: {position_m: [0.0, 0.0, 0.5]}",
    )
    result = run_scenario(scenario)
    assert result.scope_entry_time_s == 0.0  # inside the reach from the start
    assert np.all(np.isfinite(result.arm_state))


def test_the_relative_speed_at_capture_is_the_tips_velocity_less_the_quadrotors(paper_run):
    """Against a central difference of the logged tip-to-quadrotor vector."""
    from recovery_drake.report.summary import relative_speed_at_capture

    speed = relative_speed_at_capture(paper_run)
    k = int(np.flatnonzero(paper_run.times <= paper_run.capture_time_s)[-1])
    gap = paper_run.tip_position - paper_run.quadrotor_state[:, 6:9]
    dt = paper_run.times[k + 1] - paper_run.times[k - 1]
    difference = np.linalg.norm((gap[k + 1] - gap[k - 1]) / dt)
    assert speed == pytest.approx(difference, rel=0.02)
    assert 0.05 < speed < 1.0
    assert summarize(paper_run)["relative_speed_at_capture_m_per_s"] == pytest.approx(
        speed, abs=1e-6
    )
