"""Actuator limits: the rotors' mixing, thrust limits and lag; the joint motors' torque-speed."""

import math

import numpy as np
import pytest
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import ConstantVectorSource, LogVectorOutput

from recovery_drake.model.actuators import (
    joint_torque_limits,
    mixing_matrix,
    prioritized_rotor_commands,
    speed_limited_joint_torques,
)
from recovery_drake.model.frames import GRAVITY_M_PER_S2
from recovery_drake.report.summary import summarize
from recovery_drake.scenario import ArmGains, LoadScenario, ScenarioError
from recovery_drake.systems.actuators import JointMotorLimits, Rotors, joint_motor_limits
from recovery_drake.systems.arm_plant import MakeArmPlant
from recovery_drake.systems.compiled import CompiledJointMotorLimits
from recovery_drake.systems.diagrams import AddPdGravityController, MakeRecoveryDiagram
from recovery_drake.systems.names import JOINT_MOTOR_LIMITS, ROTORS
from recovery_drake.systems.simulation import run_scenario

LIMITED = "rotors: {model: limited}\n"


def test_the_mixing_gives_thrust_and_torques_of_the_plus_configuration():
    l, k = 0.4, 0.016
    M = mixing_matrix(l, k)
    # Rotor 2 (right, +y_B) alone: thrust along -z_B at +y rolls left, tau_x < 0.
    np.testing.assert_allclose(M @ [0, 1, 0, 0], [1, -l, 0, -k])
    # Rotor 1 (front, +x_B) alone pitches the nose up, tau_y > 0.
    np.testing.assert_allclose(M @ [1, 0, 0, 0], [1, 0, l, k])
    # Hover: four equal thrusts, no torque.
    hover = 1.64 * GRAVITY_M_PER_S2
    np.testing.assert_allclose(
        np.linalg.solve(M, [hover, 0, 0, 0]), np.full(4, hover / 4), rtol=1e-15
    )


def test_r_cross_f_of_each_rotor_is_its_torque_column():
    """tau = sum p_i x f_i with f_i = -f z_B at p_i, and the yaw reaction +-k f."""
    l, k = 0.4, 0.016
    M = mixing_matrix(l, k)
    positions = [[l, 0, 0], [0, l, 0], [-l, 0, 0], [0, -l, 0]]
    spins = [1, -1, 1, -1]
    for i, (p, spin) in enumerate(zip(positions, spins, strict=True)):
        torque = np.cross(p, [0, 0, -1.0]) + [0, 0, spin * k]
        np.testing.assert_allclose(M[1:, i], torque, atol=1e-15)


def _rotor_response(scenario, command, duration):
    builder = DiagramBuilder()
    rotors = builder.AddSystem(Rotors(scenario.rotors, scenario.quadrotor))
    source = builder.AddSystem(ConstantVectorSource(np.asarray(command, dtype=float)))
    builder.Connect(source.get_output_port(), rotors.get_thrust_and_torques_command_input_port())
    log = LogVectorOutput(rotors.get_rotor_thrusts_output_port(), builder, publish_period=1e-3)
    applied = LogVectorOutput(
        rotors.get_thrust_and_torques_output_port(), builder, publish_period=1e-3
    )
    diagram = builder.Build()
    simulator = Simulator(diagram)
    simulator.get_mutable_integrator().set_target_accuracy(1e-10)
    simulator.AdvanceTo(duration)
    context = simulator.get_context()
    return log.FindLog(context), applied.FindLog(context)


def test_each_rotor_follows_its_command_with_the_first_order_lag():
    scenario = LoadScenario(scenario_name="paper", data=LIMITED)
    tau = scenario.rotors.motor_time_constant_s
    M = mixing_matrix(scenario.quadrotor.arm_length_m, scenario.rotors.yaw_torque_per_thrust_m)
    target = np.array([5.0, 3.0, 4.0, 6.0])  # all within [0, 8.04] N
    thrusts, applied = _rotor_response(scenario, M @ target, 5 * tau)
    t = thrusts.sample_times()
    expected = np.outer(target, 1 - np.exp(-t / tau))
    assert np.abs(thrusts.data() - expected).max() < 1e-6
    np.testing.assert_allclose(applied.data(), M @ thrusts.data(), atol=1e-12)


def test_rotor_commands_beyond_the_limits_keep_roll_and_pitch_first():
    scenario = LoadScenario(scenario_name="paper", data=LIMITED)
    f_max = scenario.rotors.max_thrust_per_rotor_N
    M = mixing_matrix(scenario.quadrotor.arm_length_m, scenario.rotors.yaw_torque_per_thrust_m)
    command = M @ [20.0, -3.0, 4.0, 9.0]  # rotor 1 at 20 N, rotor 2 at -3 N
    thrusts, applied = _rotor_response(scenario, command, 0.5)
    assert thrusts.data().min() >= -1e-12 and thrusts.data().max() <= f_max + 1e-12
    final = applied.data()[:, -1]
    # The roll-pitch demand alone spans 16 N across the rotors: scaled to the
    # 8.04 N range, its direction kept; no room is left for the yaw.
    np.testing.assert_allclose(final[1:3], command[1:3] * f_max / 16.0, rtol=1e-6)
    assert final[3] == pytest.approx(0.0, abs=1e-6)


L, K, F_MAX = 0.4, 0.016, 8.04


def test_allocation_within_the_limits_is_the_inverse_of_the_mixing():
    M = mixing_matrix(L, K)
    rng = np.random.default_rng(0)
    for _ in range(500):
        f = rng.uniform(0.0, F_MAX, 4)
        np.testing.assert_allclose(prioritized_rotor_commands(M @ f, L, K, F_MAX), f, atol=1e-12)


def _by_brute_force(u):
    """The priorities on a grid of yaw scales s: (the thrust nearest the one
    asked for that some s allows, the largest s that thrust allows)."""
    M_inverse = np.linalg.inv(mixing_matrix(L, K))
    roll_pitch = M_inverse[:, 1] * u[1] + M_inverse[:, 2] * u[2]
    yaw = M_inverse[:, 3] * u[3]
    scales = np.linspace(0.0, 1.0, 20001)
    rotors = roll_pitch[None, :] + scales[:, None] * yaw[None, :]  # (s, rotor) without c
    lower, upper = (-rotors).max(axis=1), (F_MAX - rotors).min(axis=1)
    feasible = lower <= upper
    c = np.clip(u[0] / 4, lower[feasible].min(), upper[feasible].max())
    fits = feasible & (lower <= c + 1e-9) & (c <= upper + 1e-9)
    return 4 * c, scales[fits].max()


def test_allocation_gives_up_yaw_before_thrust_and_thrust_before_roll_and_pitch():
    M = mixing_matrix(L, K)
    rng = np.random.default_rng(1)
    for _ in range(300):
        u = np.array([rng.uniform(0.0, 40.0), *rng.normal(0.0, 2.0, 2), rng.normal(0.0, 0.5)])
        f = prioritized_rotor_commands(u, L, K, F_MAX)
        assert f.min() >= -1e-12 and f.max() <= F_MAX + 1e-12
        achieved = M @ f
        roll_pitch = np.linalg.solve(M, [0.0, u[1], u[2], 0.0])
        if np.ptp(roll_pitch) <= F_MAX:
            # Roll and pitch fit: they are met exactly; then the thrust is the
            # nearest to the one asked for that some share of the yaw allows,
            # and the yaw the largest share that this thrust allows.
            np.testing.assert_allclose(achieved[1:3], u[1:3], atol=1e-9)
            thrust, scale = _by_brute_force(u)
            # The grid's resolution: 1/20000 of the yaw's share per rotor.
            resolution = abs(u[3]) / (4 * K) / 20000
            assert achieved[0] == pytest.approx(thrust, abs=8 * resolution + 1e-9)
            assert achieved[3] == pytest.approx(scale * u[3], abs=2e-4 * abs(u[3]) + 1e-9)
        else:
            # Scaled to fit, their direction kept.
            direction = achieved[1:3] / np.linalg.norm(achieved[1:3])
            np.testing.assert_allclose(direction, u[1:3] / np.linalg.norm(u[1:3]), atol=1e-9)


def test_allocation_is_continuous_across_the_edge_of_the_limits():
    """Just inside and just outside the feasible commands give nearly the same
    thrusts (a clip of the thrust by roll and pitch alone jumped there by 0.37 N
    a rotor, found in review)."""
    M = mixing_matrix(0.23, K)
    edge = M @ np.array([7.58, 6.04, 7.96, F_MAX])  # rotor 4 at its limit, yaw lowering it
    inside = prioritized_rotor_commands(edge * (1 - 1e-6), 0.23, K, F_MAX)
    outside = prioritized_rotor_commands(edge * (1 + 1e-6), 0.23, K, F_MAX)
    assert np.abs(outside - inside).max() < 1e-3
    rng = np.random.default_rng(2)
    for _ in range(2000):
        u = np.array([rng.uniform(0.0, 40.0), *rng.normal(0.0, 3.0, 2), rng.normal(0.0, 0.5)])
        step = rng.normal(0.0, 1e-7, 4)
        change = prioritized_rotor_commands(u + step, L, K, F_MAX) - prioritized_rotor_commands(
            u, L, K, F_MAX
        )
        # Bounded by the mixing's inverse (its largest row sum is 1/(4k) + 1/l + 1/4,
        # with the roll-pitch scale's own slope): no jump.
        assert np.abs(change).max() < 100.0 * np.abs(step).max()

    # A large yaw command on top of a roll command: the plain inverse clipped
    # rotor by rotor would lose the roll; the allocation keeps it, yaw last.
    M = mixing_matrix(L, K)
    u = np.array([16.0, 2.0, 0.0, 2.0])
    clipped = M @ np.clip(np.linalg.solve(M, u), 0.0, F_MAX)
    assert abs(clipped[1] - 2.0) > 0.5
    achieved = M @ prioritized_rotor_commands(u, L, K, F_MAX)
    np.testing.assert_allclose(achieved[:3], u[:3], atol=1e-9)
    assert 0.0 < achieved[3] < u[3]


def test_allocation_traces_to_expression_and_autodiff():
    from pydrake.autodiffutils import InitializeAutoDiff
    from pydrake.symbolic import Expression, MakeVectorVariable

    u = [Expression(v) for v in MakeVectorVariable(4, "u")]
    # numpy's stale invalid flag after symbolic arithmetic (systems/compiled._tracing).
    with np.errstate(invalid="ignore"):
        traced = prioritized_rotor_commands(u, L, K, F_MAX)
    assert all(isinstance(f, Expression) for f in traced)
    point = np.array([16.0, 0.5, -0.3, 0.05])
    derivatives = np.array(
        [
            f.derivatives()
            for f in prioritized_rotor_commands(InitializeAutoDiff(point).flatten(), L, K, F_MAX)
        ]
    )
    # Within the limits the Jacobian is M^-1.
    np.testing.assert_allclose(derivatives, np.linalg.inv(mixing_matrix(L, K)), atol=1e-12)


def test_the_paper_start_saturates_the_rotors_and_the_summary_says_when():
    scenario = LoadScenario(scenario_name="paper", data=LIMITED)
    result = run_scenario(scenario, 6.0)
    assert result.outcome == "captured"
    # Rotor thrusts never leave [0, f_max]; the commands did at the start.
    applied = result.signals["applied_thrust_and_torques"]
    M = mixing_matrix(scenario.quadrotor.arm_length_m, scenario.rotors.yaw_torque_per_thrust_m)
    thrusts = applied @ np.linalg.inv(M).T
    assert thrusts.min() >= -1e-9
    assert thrusts.max() <= scenario.rotors.max_thrust_per_rotor_N + 1e-9
    commanded = result.signals["thrust_and_torques"] @ np.linalg.inv(M).T
    assert commanded.max() > scenario.rotors.max_thrust_per_rotor_N  # it saturated
    limits = summarize(result)["limits"]
    rotor = limits["rotor_thrust"]
    assert rotor["first_s"] == 0.0 and 0.1 < rotor["active_s"] < 1.0
    beyond = (commanded > scenario.rotors.max_thrust_per_rotor_N + 1e-9) | (commanded < -1e-9)
    assert rotor["active_s"] == pytest.approx(beyond.any(axis=1).sum() * scenario.log_period_s)
    # The lag and the saturation slow the approach: the paper's entry is 3.2527 s.
    assert result.scope_entry_time_s > 3.26


def test_the_rotors_start_at_hover_thrust(paper_scenario):
    scenario = LoadScenario(scenario_name="paper", data=LIMITED)
    result = run_scenario(scenario, 0.05)
    F = result.signals["applied_thrust_and_torques"][0, 0]
    assert F == pytest.approx(scenario.quadrotor.mass_kg * GRAVITY_M_PER_S2, rel=1e-12)
    assert not MakeRecoveryDiagram(paper_scenario).HasSubsystemNamed(ROTORS)


def test_the_torque_speed_curve():
    tau_max, w_max = 150.0, 10.0
    assert joint_torque_limits(0.0, tau_max, w_max) == (-150.0, 150.0)
    assert joint_torque_limits(5.0, tau_max, w_max) == (-150.0, 75.0)
    assert joint_torque_limits(10.0, tau_max, w_max) == (-150.0, 0.0)
    assert joint_torque_limits(15.0, tau_max, w_max) == (-150.0, -75.0)
    assert joint_torque_limits(-10.0, tau_max, w_max) == (0.0, 150.0)
    assert joint_torque_limits(40.0, tau_max, w_max) == (-150.0, -150.0)
    np.testing.assert_array_equal(
        speed_limited_joint_torques(
            [100.0, 100.0, -100.0], [0.0, 10.0, 5.0], [150.0] * 3, [10.0] * 3
        ),
        [100.0, 0.0, -100.0],
    )


def _spun_joint(motor_limits_class):
    """Joint 1 (about the vertical, no gravity) driven hard to q1 = 3 rad."""
    scenario = LoadScenario(scenario_name="paper")
    builder = DiagramBuilder()
    plant = builder.AddSystem(MakeArmPlant(scenario.arm_mount.GetDeterministicValue()))
    limits = None
    if motor_limits_class is not None:
        limits = builder.AddSystem(motor_limits_class(*joint_motor_limits(plant)))
    gains = ArmGains(kp=[5000.0, 40.0, 20.0], kd=[60.0, 15.0, 6.0])
    pd = AddPdGravityController(builder, plant, gains, limits)
    target = builder.AddSystem(ConstantVectorSource(np.array([3.0, 0, 0, 0, 0, 0])))
    builder.Connect(target.get_output_port(), pd.get_input_port_desired_state())
    log = LogVectorOutput(plant.get_state_output_port(), builder, publish_period=1e-3)
    diagram = builder.Build()
    simulator = Simulator(diagram)
    simulator.AdvanceTo(3.0)
    return log.FindLog(simulator.get_context()).data()


def test_the_joint_velocity_limit_holds_with_the_torque_speed_curve():
    free = _spun_joint(None)
    assert np.abs(free[3]).max() > 15.0  # effort limits alone let it spin past 10 rad/s
    for limits in (JointMotorLimits, CompiledJointMotorLimits):
        held = _spun_joint(limits)
        assert 9.0 < np.abs(held[3]).max() <= 10.0 + 1e-6
        assert held[0, -1] == pytest.approx(3.0, abs=0.05)  # it still gets there


def test_both_backends_agree_with_every_actuator_limit():
    data = LIMITED + "arm_motor_model: torque_speed\n"
    runs = [
        run_scenario(LoadScenario(scenario_name="paper", data=data + f"systems: {b}\n"), 6.0)
        for b in ("compiled", "python")
    ]
    assert np.abs(runs[0].trajectory_table() - runs[1].trajectory_table()).max() < 1e-9
    assert MakeRecoveryDiagram(runs[0].scenario).HasSubsystemNamed(JOINT_MOTOR_LIMITS)


@pytest.mark.parametrize(
    "data, message",
    [
        (
            "rotors: {model: limited, motor_time_constant_s: 0.0}",
            r"rotors\.motor_time_constant_s must be positive",
        ),
        (
            "rotors: {model: limited, motor_time_constant_s: 1e-4}",
            r"rotors\.motor_time_constant_s must be in \[0\.001, 1\] s",
        ),
        (
            "rotors: {model: limited, max_thrust_per_rotor_N: 4.0}",
            r"rotors\.max_thrust_per_rotor_N = 4 N is below the hover thrust per rotor",
        ),
        ("rotors: {model: turbo}", r"rotors\.model must be one of \['ideal', 'limited'\]"),
        (
            "rotors: {yaw_torque_per_thrust_m: -0.01}",
            r"rotors\.yaw_torque_per_thrust_m must be positive",
        ),
        ("arm_motor_model: servo", r"arm_motor_model must be one of"),
    ],
)
def test_bad_actuators_are_refused_naming_the_field(data, message):
    with pytest.raises(ScenarioError, match=message):
        LoadScenario(scenario_name="paper", data=data + "\n")


def test_the_hover_thrust_check_uses_the_quadrotors_mass():
    # 3 kg: m g / 4 = 7.36 N, below the default 8.04 N: it can hover.
    LoadScenario(scenario_name="paper", data=LIMITED + "quadrotor: {mass_kg: 3.0}\n")
    with pytest.raises(ScenarioError, match=r"8\.04 N is below the hover thrust per rotor"):
        LoadScenario(scenario_name="paper", data=LIMITED + "quadrotor: {mass_kg: 3.4}\n")
    assert math.isclose(3.4 * GRAVITY_M_PER_S2 / 4, 8.3385)


def test_the_analysis_says_which_models_it_leaves_out(paper_scenario):
    from recovery_drake.systems.diagrams import (
        MakeQuadrotorControlDiagram,
        analysis_model_leaves_out,
    )

    assert analysis_model_leaves_out(paper_scenario) == []
    realistic = LoadScenario(scenario_name="realistic")
    left_out = analysis_model_leaves_out(realistic)
    assert len(left_out) == 6 and "gusts" in left_out[0] and "rotor" in left_out[3]
    # The analysed loop is the exact state's: the sensing and the gripper are named.
    assert "Kalman filter" in left_out[4] and "about 7.5 ms of delay" in left_out[4]
    assert "gripper" in left_out[5]
    loop = MakeQuadrotorControlDiagram(realistic)
    assert not loop.HasSubsystemNamed(ROTORS)
    assert loop.num_continuous_states() == 12  # the paper's 12-state loop, nothing else


@pytest.mark.parametrize(
    "rotors, message",
    [
        (
            "{model: limited, yaw_torque_per_thrust_m: 100}",
            r"rotors\.yaw_torque_per_thrust_m must be at most 0\.3 m",
        ),
        (
            "{model: ideal, max_thrust_per_rotor_N: 1.0}",
            r"rotors\.max_thrust_per_rotor_N has no effect with rotors\.model ideal",
        ),
        ("{motor_time_constant_s: 0.05}", r"rotors\.motor_time_constant_s has no effect"),
    ],
)
def test_rotor_numbers_are_refused_where_they_mean_nothing(rotors, message):
    with pytest.raises(ScenarioError, match=message):
        LoadScenario(scenario_name="paper", data=f"rotors: {rotors}\n")
