"""The strategies: pluggable planners and controllers, the integral controller, the
predictive planner, and the targets of beating the paper's planner."""

import numpy as np
import pytest
from pydrake.systems.controllers import LinearQuadraticRegulator

from recovery_drake import LoadScenario, MakeRecoveryDiagram, run_scenario
from recovery_drake.model.frames import GRAVITY_M_PER_S2
from recovery_drake.model.integral_law import augmented_axis_model
from recovery_drake.model.intercept import forecast_states, forecast_transitions
from recovery_drake.model.state import POSITION, VELOCITY
from recovery_drake.report.summary import relative_speed_at_capture
from recovery_drake.scenario import ScenarioError
from recovery_drake.scenario.strategies import STRATEGIES, apply_strategy
from recovery_drake.systems.diagrams import scenario_desired_state
from recovery_drake.systems.integral_controller import derive_integral_gains
from recovery_drake.systems.names import (
    ARM_PLANNER,
    CASCADE_CONTROLLER,
    IK_PLANNER,
    INTEGRAL_CONTROLLER,
    INTERCEPT_PLANNER,
    QUADROTOR_CONTROLLER,
)
from recovery_drake.systems.strategies import forecast_model

WIND_N = 0.5


def _scenario(data: str = "", name: str = "paper"):
    return LoadScenario(scenario_name=name, data=data) if data else LoadScenario(scenario_name=name)


def _offset_at_end(result):
    return float(
        np.linalg.norm(result.quadrotor_state[-1, POSITION] - result.scenario.rally_point_m)
    )


@pytest.fixture(scope="module")
def predictive_run():
    return run_scenario(apply_strategy(_scenario(), "predictive"))


def test_the_paper_scenario_names_the_papers_planner_and_controller(paper_scenario):
    assert (paper_scenario.arm_planner, paper_scenario.quadrotor_controller) == (
        "paper",
        "cascade",
    )
    diagram = MakeRecoveryDiagram(paper_scenario)
    assert diagram.HasSubsystemNamed(IK_PLANNER)
    assert diagram.HasSubsystemNamed(CASCADE_CONTROLLER)


def test_each_named_strategy_builds_its_own_systems():
    names = {
        "paper": (IK_PLANNER, CASCADE_CONTROLLER),
        "integral": (IK_PLANNER, INTEGRAL_CONTROLLER),
        "predictive": (INTERCEPT_PLANNER, INTEGRAL_CONTROLLER),
    }
    assert set(names) == set(STRATEGIES)
    for strategy, (planner, controller) in names.items():
        diagram = MakeRecoveryDiagram(apply_strategy(_scenario(), strategy))
        assert diagram.HasSubsystemNamed(planner), strategy
        assert diagram.HasSubsystemNamed(controller), strategy


@pytest.mark.parametrize("axis", [0, 1, 2])
def test_the_integral_controller_holds_its_target_in_a_constant_wind(axis):
    wind = [0.0, 0.0, 0.0]
    wind[axis] = WIND_N
    cascade = run_scenario(_scenario(f"wind_force_N: {wind}"))
    integral = run_scenario(
        _scenario(f"wind_force_N: {wind}\nquadrotor_controller: integral"), stop_at_capture=False
    )
    # The cascade law's offset is f / (m g K_xy_p) horizontally, f / (m K_z_p) vertically.
    gains = cascade.scenario.cascade_gains
    stiffness = GRAVITY_M_PER_S2 * gains.K_xy[0] if axis < 2 else gains.K_z[0]
    expected = WIND_N / (cascade.scenario.quadrotor.mass_kg * stiffness)
    assert _offset_at_end(cascade) == pytest.approx(expected, rel=0.02)
    assert integral.times[-1] == pytest.approx(15.0)
    assert _offset_at_end(integral) < 0.01


def test_the_integral_gains_are_the_lqr_gains_of_the_augmented_model(paper_scenario):
    design = paper_scenario.integral_controller
    gains = derive_integral_gains(design)
    for (K_i, K_p, K_d), weights, input_gain, poles in (
        (gains.K_xy, design.Q_xy, GRAVITY_M_PER_S2, gains.closed_loop_poles_xy),
        (gains.K_z, design.Q_z, 1.0, gains.closed_loop_poles_z),
    ):
        A, B = augmented_axis_model(input_gain)
        K, S = LinearQuadraticRegulator(A, B, np.diag(weights), np.eye(1))
        np.testing.assert_allclose([K_i, K_p, K_d], -K.ravel(), rtol=1e-12)
        # The Riccati equation holds and the loop is stable.
        riccati = A.T @ S + S @ A - S @ B @ B.T @ S + np.diag(weights)
        assert np.max(np.abs(riccati)) < 1e-9
        np.testing.assert_allclose(
            np.sort_complex(np.linalg.eigvals(A - B @ K)), np.sort_complex(poles)
        )
        assert np.max(poles.real) < 0
    # Heavier integral weights give a larger integral gain.
    heavier = derive_integral_gains(
        type(design)(Q_xy=[10 * design.Q_xy[0], *design.Q_xy[1:]], Q_z=design.Q_z)
    )
    assert heavier.K_xy[0] > gains.K_xy[0]


def test_the_compiled_integral_controller_is_the_python_one():
    data = "quadrotor_controller: integral\nwind_force_N: [0.3, -0.2, 0.1]\nduration_s: 6.0"
    python = run_scenario(_scenario(data + "\nsystems: python"), stop_at_capture=False)
    compiled = run_scenario(_scenario(data + "\nsystems: compiled"), stop_at_capture=False)
    np.testing.assert_allclose(compiled.quadrotor_state, python.quadrotor_state, atol=1e-9)


def test_the_forecast_follows_the_quadrotors_path(paper_run, paper_scenario):
    A, c, x_h = forecast_model(paper_scenario, scenario_desired_state(paper_scenario))
    transitions = forecast_transitions(A, c, 0.05, 31)
    k = int(np.searchsorted(paper_run.times, 1.5))
    states = forecast_states(transitions, x_h, paper_run.quadrotor_state[k])
    for step in (10, 20, 30):  # 0.5, 1.0 and 1.5 s ahead
        later = int(np.searchsorted(paper_run.times, paper_run.times[k] + 0.05 * step - 1e-9))
        assert (
            np.linalg.norm(states[step, POSITION] - paper_run.quadrotor_state[later, POSITION])
            < 0.02
        )
        assert (
            np.linalg.norm(states[step, VELOCITY] - paper_run.quadrotor_state[later, VELOCITY])
            < 0.05
        )


def test_the_predictive_planner_catches_soon_after_the_entry_and_softly(paper_run, predictive_run):
    assert predictive_run.outcome == "captured"
    delay = predictive_run.capture_time_s - predictive_run.scope_entry_time_s
    assert delay <= 0.3
    assert relative_speed_at_capture(predictive_run) <= 0.2
    # The paper's planner, from the same start, takes over 1.5 s.
    assert paper_run.capture_time_s - paper_run.scope_entry_time_s > 1.5


def test_the_predictive_planner_keeps_within_the_joint_limits_it_is_given():
    # With 5 % of the effort limit (7.5 N m) no move holds the arm up
    # against gravity: the planner never leaves its hold, and the arm stays.
    run = run_scenario(
        _scenario(
            "arm_planner: predictive\nquadrotor_controller: integral\n"
            "predictive_planner: {torque_limit_fraction: 0.05}\nduration_s: 4.0"
        ),
        stop_at_capture=False,
    )
    np.testing.assert_allclose(run.arm_state[:, :3], 0.0, atol=1e-9)
    # With the default fractions the arm moves to meet the quadrotor.
    moved = run_scenario(
        _scenario("arm_planner: predictive\nquadrotor_controller: integral\nduration_s: 4.0")
    )
    assert np.max(np.abs(moved.arm_state[:, :3])) > 0.3


def test_a_users_own_planner_and_controller_by_name():
    scenario = _scenario("arm_planner: tests.strategy_examples:paper_planner_of")
    diagram = MakeRecoveryDiagram(scenario)
    assert diagram.HasSubsystemNamed(ARM_PLANNER)
    own = run_scenario(scenario)
    paper = run_scenario(_scenario())
    assert own.capture_time_s == paper.capture_time_s
    controller = _scenario("quadrotor_controller: tests.strategy_examples:hover_controller")
    assert MakeRecoveryDiagram(controller).HasSubsystemNamed(QUADROTOR_CONTROLLER)


def test_a_users_scope_entry_flag_is_read_not_only_its_time():
    held = run_scenario(
        _scenario("arm_planner: tests.strategy_examples:planner_that_never_enters\nduration_s: 1.0")
    )
    assert held.outcome == "missed"
    assert np.isnan(held.scope_entry_time_s)


def test_a_users_strategy_that_fails_at_once_is_one_line_naming_it():
    field = "quadrotor_controller 'tests.strategy_examples:controller_that_raises'"
    with pytest.raises(ScenarioError, match=f"^{field}: the run failed at once: .*broke"):
        run_scenario(
            _scenario("quadrotor_controller: tests.strategy_examples:controller_that_raises")
        )


def test_a_users_own_system_given_to_the_factory(paper_scenario):
    from tests.strategy_examples import hover_controller

    diagram = MakeRecoveryDiagram(paper_scenario, quadrotor_controller=hover_controller)
    assert diagram.HasSubsystemNamed(QUADROTOR_CONTROLLER)
    with pytest.raises(TypeError, match="System or a factory"):
        MakeRecoveryDiagram(paper_scenario, arm_planner="not a factory")


@pytest.mark.parametrize(
    "data, message",
    [
        ("arm_planner: clever", "arm_planner must be one of"),
        ("quadrotor_controller: pid", "quadrotor_controller must be one of"),
        ("arm_planner: 'no_such_module_xyz:make'", "cannot import 'no_such_module_xyz'"),
        ("arm_planner: 'tests.strategy_examples:missing'", "has no callable 'missing'"),
        ("arm_planner: 'tests.strategy_examples:NOT_CALLABLE'", "has no callable"),
        (
            "quadrotor_controller: 'tests.strategy_examples:controller_without_target'",
            "has no input port desired_state",
        ),
        ("integral_controller: {Q_xy: [0.0, 1.0, 1.0]}", "positive integral weight"),
        ("integral_controller: {Q_z: [1.0, 1.0]}", "must have 3 weights"),
        ("integral_controller: {anti_windup_band_m: 0.0}", "anti_windup_band_m must be positive"),
        ("predictive_planner: {planning_period_s: 0.0123}", "whole multiple"),
        ("predictive_planner: {speed_limit_fraction: 1.5}", "at most 1"),
        ("predictive_planner: {lead_s: -0.1}", "lead_s must be non-negative"),
        ("predictive_planner: {lead_s: 1.0}", "at most half its converge_s"),
        ("predictive_planner: {lead_s: 0.525}", "lead_s must be a whole multiple"),
        (
            "predictive_planner: {planning_period_s: 0.051}",
            "planning_period_s must go into its lead_s a whole number of times .* 0.051 and 0.5",
        ),
        ("predictive_planner: {lead_s: 0.5000001}", "got 0.5000001 and 0.05"),
        (
            "predictive_planner: {planning_period_s: 1000.0, reference_period_s: 1000.0,"
            " horizon_s: 1000.0, lead_s: 0.0}",
            "planning_period_s must be at most 1 s",
        ),
        (
            "predictive_planner: {reference_period_s: 1.0e-9, planning_period_s: 1.0e-9}",
            "reference_period_s must be at least",
        ),
        ("predictive_planner: {horizon_s: 1000.0}", "forecast steps"),
        ("predictive_planner: {reach_margin_m: 5.0}", "below half the arm's reach"),
        ("predictive_planner: {freeze_s: 3.0}", "below half its horizon_s"),
        ("arm_planner: 'tests.strategy_examples:raises'", "failed: RuntimeError: the user's"),
        ("quadrotor_controller: 'tests.strategy_examples:raises'", "failed: RuntimeError"),
        ("quadrotor_controller: 'tests.strategy_examples:returns_a_number'", "not a Drake System"),
        ("quadrotor_controller: 'sys:exit'", "failed: SystemExit"),
        (
            "quadrotor_controller: 'tests.strategy_examples:wrong_port_size'",
            "input port desired_state of 3 values",
        ),
    ],
)
def test_bad_strategies_are_refused_naming_the_field(data, message):
    with pytest.raises(ScenarioError, match=message):
        MakeRecoveryDiagram(_scenario(data))


def test_the_analysis_covers_the_integral_controller(tmp_path):
    from recovery_drake.analysis.analyze import analyze
    from recovery_drake.analysis.operating_point import find_quadrotor_equilibrium
    from recovery_drake.report.analysis_json import analysis_json

    data = f"quadrotor_controller: integral\nwind_force_N: [{WIND_N}, 0.0, 0.0]"
    scenario = _scenario(data)
    point = find_quadrotor_equilibrium(scenario)
    # The integral action removes the wind's offset: the hover is on the rally point.
    assert np.max(np.abs(point.offset_from_rally_point())) < 1e-9
    cascade_point = find_quadrotor_equilibrium(_scenario(f"wind_force_N: [{WIND_N}, 0.0, 0.0]"))
    assert np.linalg.norm(cascade_point.offset_from_rally_point()) > 0.1
    analysis = analyze(scenario, sweep_scales=[0.5, 1.0, 2.0])
    closed = analysis.quadrotor_closed_loop
    assert closed.A.shape == (15, 15) and closed.state_names[-3:] == ("xi_x", "xi_y", "xi_z")
    assert np.max(closed.eigenvalues().real) < 0
    assert analysis.cascade_jacobian.shape == (4, 15)
    for loop in ("altitude", "x", "y", "roll", "pitch", "yaw"):
        margins = analysis.margins[loop]
        assert margins.closed_loop_stable
        assert margins.phase_margin_deg > 20 and margins.delay_margin_s > 0.005
    # Breaking the x loop with its integrator in it: L(s) has the integrator's
    # extra pole at 0, so |L| grows without bound at low frequency.
    loop = analysis.broken_loops["x"]
    assert abs(loop.frequency_response([1e-4])[0]) > 100 * abs(loop.frequency_response([1e-2])[0])
    document = analysis_json(analysis)
    assert document["quadrotor_controller"] == "integral"
    assert document["integral_controller"]["K_xy"]["K_i"] == pytest.approx(
        derive_integral_gains(scenario.integral_controller).K_xy[0]
    )


def test_the_forecast_transitions_are_the_exponential_of_the_affine_model():
    import scipy.linalg

    rng = np.random.default_rng(7)
    A = rng.normal(size=(4, 4)) - 2.0 * np.eye(4)
    c = rng.normal(size=4)
    Phi, gamma, Gamma = forecast_transitions(A, c, 0.1, 6)
    x0, x_h, d = rng.normal(size=4), rng.normal(size=4), rng.normal(size=4)
    for k in range(6):
        t = 0.1 * k
        np.testing.assert_allclose(Phi[k], scipy.linalg.expm(A * t), atol=1e-12)
        # x(t) of x' = A (x - x_h) + c + d, integrated by scipy.
        from scipy.integrate import solve_ivp

        solved = solve_ivp(
            lambda _, x: A @ (x - x_h) + c + d, (0, max(t, 1e-12)), x0, rtol=1e-11, atol=1e-12
        ).y[:, -1]
        np.testing.assert_allclose(
            x_h + Phi[k] @ (x0 - x_h) + gamma[k] + Gamma[k] @ d, solved, atol=1e-8
        )


def test_the_integral_is_fed_at_rest_near_the_target_and_starved_far_away_or_moving():
    from recovery_drake.model.integral_law import integral_rate
    from recovery_drake.model.intercept import hover_state

    target = np.array([0.5, 0.5, 0.5, 0.0, 0.0, 0.0])
    at_rest_off = hover_state([0.52, 0.5, 0.5])
    rate = integral_rate(at_rest_off, target, 0.5, 0.3)
    assert rate[0] == pytest.approx(-0.02, rel=2e-3)  # e = -0.02 m, at nearly the full rate
    far = hover_state([3.5, 0.5, 0.5])
    assert abs(integral_rate(far, target, 0.5, 0.3)[0]) < 0.1 * 3.0
    moving = at_rest_off.copy()
    moving[VELOCITY] = [1.0, 0.0, 0.0]
    assert abs(integral_rate(moving, target, 0.5, 0.3)[0]) < 0.1 * 0.02


def test_a_context_run_before_starts_afresh():
    from recovery_drake import MakeSimulator

    scenario = apply_strategy(_scenario("duration_s: 4.0"), "predictive")
    diagram = MakeRecoveryDiagram(scenario)
    first = MakeSimulator(diagram, scenario)
    first.AdvanceTo(4.0)
    state = diagram.GetOutputPort("quadrotor_state")
    after_first = state.Eval(first.get_context()).copy()
    context = first.get_mutable_context()
    context.SetTime(0.0)
    again = MakeSimulator(diagram, scenario, context=context)
    again.AdvanceTo(4.0)
    np.testing.assert_array_equal(state.Eval(again.get_context()), after_first)


def test_the_analysis_says_when_a_closed_loop_is_unstable():
    from recovery_drake.analysis.analyze import analyze
    from recovery_drake.report.analysis_text import summary_text

    heavy = "quadrotor_controller: integral\nintegral_controller: {Q_xy: [1.0e6, 1.0e6, 1.0e6]}"
    analysis = analyze(_scenario(heavy), sweep_scales=[1.0])
    assert np.max(analysis.quadrotor_closed_loop.eigenvalues().real) > 0
    assert summary_text(analysis).startswith("UNSTABLE           quad closed loop")
    calm = analyze(_scenario("quadrotor_controller: integral"), sweep_scales=[1.0])
    assert "UNSTABLE" not in summary_text(calm)
