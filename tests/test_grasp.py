"""The gripper: equal and opposite forces, a grasp that holds, and one that breaks."""

import numpy as np
import pytest
from pydrake.math import RigidTransform, RotationMatrix

from recovery_drake.model import frames
from recovery_drake.model.arm_kinematics import ArmKinematics
from recovery_drake.model.grasp import grasp_forces, grasp_margin
from recovery_drake.scenario import LoadScenario, ScenarioError
from recovery_drake.systems.diagrams import MakeRecoveryDiagram
from recovery_drake.systems.names import GRASP
from recovery_drake.systems.simulation import run_scenario

GRASPING = "grasp: {model: spring_damper}\n"


def test_the_grasp_forces_are_equal_and_opposite():
    """f_Q = k dp + c dv on the quadrotor; on the arm tau = J^T (-f_Q), so the
    power tau . w the arm receives is that of -f_Q at the tip, -f_Q . v_T."""
    rng = np.random.default_rng(2)
    kinematics = ArmKinematics()
    mount = frames.ArmMount(RigidTransform(RotationMatrix.MakeXRotation(0.3), [0.1, 0, 0]))
    R_NA, p_NA = mount.X_NA.rotation().matrix(), mount.X_NA.translation()
    k, c = 2000.0, 80.0
    for _ in range(20):
        arm = rng.uniform(-2, 2, 6)
        quad = rng.uniform(-1, 1, 12)
        f_Q, tau = grasp_forces(arm, quad, 1.0, k, c, kinematics, R_NA, p_NA)
        q, w = arm[:3], arm[3:]
        p_NT = R_NA @ kinematics.forward(q) + p_NA
        v_NT = R_NA @ (kinematics.jacobian(q) @ w)
        np.testing.assert_allclose(f_Q, k * (p_NT - quad[6:9]) + c * (v_NT - quad[9:12]))
        assert tau @ w == pytest.approx(-f_Q @ v_NT, rel=1e-12, abs=1e-9)
        open_f, open_tau = grasp_forces(arm, quad, 0.0, k, c, kinematics, R_NA, p_NA)
        assert not open_f.any() and not open_tau.any()
        assert grasp_margin(f_Q, 40.0) == pytest.approx(1600.0 - f_Q @ f_Q)


def scenario_grasp():
    return LoadScenario(scenario_name="paper", data=GRASPING).grasp


def test_the_captured_quadrotor_is_held_at_the_tip():
    result = run_scenario(LoadScenario(scenario_name="paper", data=GRASPING), 10.0)
    assert result.outcome == "held"
    gap = np.linalg.norm(result.tip_position - result.quadrotor_state[:, 6:9], axis=1)
    # Still flying itself (before the thrust ramps to idle), it is held within 1 cm.
    flying = (result.times > result.capture_time_s + 0.3) & (
        result.times < result.capture_time_s + scenario_grasp().confirmation_s
    )
    assert flying.any() and gap[flying].max() < 0.01
    # Without the gripper it is the paper's run: captured, nothing holds it.
    assert run_scenario(LoadScenario(scenario_name="paper"), 6.0).outcome == "captured"


def _gusted(amplitude):
    """A soft gripper (200 N/m: 10 N as it closes at 5 cm) that breaks at 20 N:
    from 6.4 s, at idle thrust, it carries 14.5 N of the weight."""
    return LoadScenario(
        scenario_name="paper",
        data="grasp: {model: spring_damper, stiffness_N_per_m: 200.0, damping_N_s_per_m: 25.0, "
        "max_force_N: 20.0}\n"
        "air: {carrier_velocity_m_per_s: [1.0, 0, 0], rotor_drag_per_s: [0.4, 0.4, 0.1], "
        f"gusts: [{{start_s: 7.0, length_m: 1.0, amplitude_m_per_s: {amplitude}, "
        "direction: [0, 1, 0]}]}\n",
    )


def test_a_gust_within_the_grasps_limit_does_not_break_it_and_one_above_does():
    """Drag m d V: 4 m/s of sideways gust pull 2.6 N, with the weight's 14.5 N
    within the 20 N limit; 30 m/s pull 19.7 N, past it: lost at the gust (7 s)."""
    held = run_scenario(_gusted(4.0), 10.0)
    assert held.outcome == "held"
    lost = run_scenario(_gusted(30.0), 10.0)
    assert lost.outcome == "lost"
    gap = np.linalg.norm(lost.tip_position - lost.quadrotor_state[:, 6:9], axis=1)
    assert gap[-1] > 0.05  # blown off the tip


def test_a_run_stopped_when_decided_stops_held_and_stowed_after_the_last_gust():
    """stop_at_capture with a gripper: held, it ends once stowed and past the
    gust (the later of capture + 0.5 s + 3 s and the gust's end at 8 s), with
    the whole run's outcome and events; a grasp that breaks runs on."""
    from recovery_drake.systems.simulator import prescribed_end_s

    scenario = _gusted(4.0)
    assert prescribed_end_s(scenario) == pytest.approx(8.0)
    whole = run_scenario(scenario, 10.0)
    stopped = run_scenario(scenario, 10.0, stop_at_capture=True)
    assert stopped.outcome == whole.outcome == "held"
    assert stopped.capture_time_s == whole.capture_time_s
    assert stopped.scope_entry_time_s == whole.scope_entry_time_s
    decided = max(whole.capture_time_s + 3.5, 8.0)
    assert decided <= stopped.duration_s < decided + 0.02
    samples = len(stopped.times)
    np.testing.assert_array_equal(stopped.quadrotor_state, whole.quadrotor_state[:samples])
    lost = run_scenario(_gusted(30.0), 10.0, stop_at_capture=True)
    assert lost.outcome == "lost" and lost.duration_s == 10.0


def test_a_held_run_waits_for_the_thrust_ramp_and_never_stops_in_turbulence():
    """The stop waits for the longer of the stow and the thrust's ramp to idle
    (until then the gripper's load still grows); turbulence can pull the
    quadrotor loose at any time, so with it a held run goes on to the end."""
    ramp = LoadScenario(
        scenario_name="paper",
        data="grasp: {model: spring_damper, thrust_ramp_s: 5.0}\n",
    )
    stopped = run_scenario(ramp, 12.0, stop_at_capture=True)
    assert stopped.outcome == "held"
    decided = stopped.capture_time_s + 0.5 + 5.0
    assert decided <= stopped.duration_s < decided + 0.02
    turbulent = LoadScenario(
        scenario_name="paper",
        data="grasp: {model: spring_damper}\n"
        "air: {carrier_velocity_m_per_s: [1.0, 0, 0], rotor_drag_per_s: [0.4, 0.4, 0.1], "
        "turbulence: {intensity: light, altitude_m: 30.0}}\n",
    )
    whole = run_scenario(turbulent, 10.0, stop_at_capture=True)
    assert whole.outcome == "held" and whole.duration_s == 10.0


def test_the_paper_diagram_holds_no_gripper(paper_scenario):
    assert not MakeRecoveryDiagram(paper_scenario).HasSubsystemNamed(GRASP)


@pytest.mark.parametrize(
    "grasp, message",
    [
        ("{model: glue}", r"grasp\.model must be one of \['none', 'spring_damper'\]"),
        (
            "{model: spring_damper, stiffness_N_per_m: 0.0}",
            r"grasp\.stiffness_N_per_m must be positive",
        ),
        (
            "{model: spring_damper, damping_N_s_per_m: -1.0}",
            r"grasp\.damping_N_s_per_m must be non-negative",
        ),
        ("{model: spring_damper, max_force_N: 0.0}", r"grasp\.max_force_N must be positive"),
        (
            "{model: spring_damper, stiffness_N_per_m: 1.0e6, max_force_N: 1.0e5}",
            r"natural frequency of 780\.9 rad/s",
        ),
        ("{model: spring_damper, max_force_N: 20.0}", r"the grasp would break as it closes"),
        ("{model: spring_damper, confirmation_s: -1.0}", r"grasp\.confirmation_s must be"),
        ("{model: spring_damper, thrust_ramp_s: 0.0}", r"grasp\.thrust_ramp_s must be at least"),
        ("{model: spring_damper, stow_s: -3.0}", r"grasp\.stow_s must be at least"),
        ("{model: spring_damper, idle_thrust_fraction: -0.5}", r"idle_thrust_fraction must"),
        ("{model: spring_damper, idle_thrust_fraction: 1.0}", r"idle_thrust_fraction must"),
        ("{model: spring_damper, stow_positions_rad: [0, 0]}", r"grasp\.stow_positions_rad"),
        (
            "{model: spring_damper, stow_positions_rad: [100, -50, 30]}",
            r"grasp\.stow_positions_rad\[0\] must be within the joint limits",
        ),
        (
            "{model: spring_damper, stiffness_N_per_m: 1.0e-6, max_force_N: 40.0}",
            r"grasp\.stiffness_N_per_m = 1e-06 N/m is too soft",
        ),
    ],
)
def test_bad_grasps_are_refused_naming_the_field(grasp, message):
    with pytest.raises(ScenarioError, match=message):
        LoadScenario(scenario_name="paper", data=f"grasp: {grasp}\n")


def test_the_gripper_closes_only_on_a_soft_catch():
    """With a 0.1 m/s limit the tip must also match the quadrotor's velocity:
    the capture comes later than at 0.5 m/s, and slower."""
    from recovery_drake.report.summary import relative_speed_at_capture

    runs = {
        limit: run_scenario(
            LoadScenario(
                scenario_name="paper",
                data=f"grasp: {{model: spring_damper, max_capture_speed_m_per_s: {limit}}}\n",
            ),
            8.0,
        )
        for limit in (0.5, 0.1)
    }
    assert runs[0.1].capture_time_s > runs[0.5].capture_time_s + 0.1
    assert relative_speed_at_capture(runs[0.1]) < 0.12
    assert relative_speed_at_capture(runs[0.5]) < 0.52
    # Without a gripper, assumption 8: the distance alone (the paper's 4.856 s).
    paper = run_scenario(LoadScenario(scenario_name="paper"), 6.0)
    assert paper.capture_time_s == pytest.approx(4.856261, abs=1e-6)


def test_held_at_idle_thrust_the_arm_carries_the_quadrotor_to_the_stow_pose():
    """After the confirmation time the thrust ramps to idle (10 % of m g) and
    the arm carries the 1.64 kg to the stow pose, within its effort limits."""
    scenario = LoadScenario(scenario_name="paper", data=GRASPING)
    result = run_scenario(scenario, 13.0)
    assert result.outcome == "held"
    grasp = scenario.grasp
    done = result.capture_time_s + grasp.confirmation_s + max(grasp.thrust_ramp_s, grasp.stow_s)
    after = result.times > done + 2.5
    idle = grasp.idle_thrust_fraction * scenario.quadrotor.mass_kg * frames.GRAVITY_M_PER_S2
    applied = result.signals["applied_thrust_and_torques"]
    np.testing.assert_allclose(applied[after, 0], idle, rtol=1e-9)
    # Its attitude loop still acts (the gripper holds the centre of mass, not
    # the attitude): it holds the attitude its position loop asks for, 7 deg
    # from level here (the stow pose is 0.5 m from its rally point), where
    # with no torques it would tumble.
    angles = result.quadrotor_state[after, 0:2]
    assert np.abs(angles).max() < 0.2
    assert np.abs(result.quadrotor_state[after, 3:6]).max() < 0.01
    assert np.abs(applied[after, 1:]).max() < 0.5
    # Before the confirmation, the controller's own command; after the ramp
    # the command to the rotors (thrust_and_torques) is idle too.
    before = result.times < result.capture_time_s + grasp.confirmation_s
    np.testing.assert_array_equal(applied[before], result.signals["thrust_and_torques"][before])
    np.testing.assert_allclose(result.signals["thrust_and_torques"][after, 0], idle, rtol=1e-9)
    stowed = result.arm_state[after, :3] - np.array(grasp.stow_positions_rad)
    assert np.abs(stowed).max() < 0.01
    assert np.abs(result.joint_torque).max() < 150.0
    # The spring carries the weight less the idle thrust: k x sag = m g - F_idle.
    gap = np.linalg.norm(result.tip_position - result.quadrotor_state[:, 6:9], axis=1)
    sag = (scenario.quadrotor.mass_kg * frames.GRAVITY_M_PER_S2 - idle) / grasp.stiffness_N_per_m
    assert gap[after].mean() == pytest.approx(sag, rel=0.05)
    # The held weight pulls joint 2 harder than the arm alone (its 33.2 N m at rest).
    assert np.abs(result.joint_torque[after, 1]).max() > 34.0


def test_fig8_draws_the_grasp_force_the_thrust_ramp_and_the_stow(tmp_path):
    import matplotlib.pyplot as plt

    from recovery_drake.report.figures import figure8_grasp

    scenario = LoadScenario(scenario_name="paper", data=GRASPING)
    result = run_scenario(scenario, 9.0)
    force = result.signals["grasp_force"]
    # The logged force is zero until the capture, then the spring's pull.
    assert np.all(force[result.times < result.capture_time_s] == 0.0)
    assert np.linalg.norm(force[-1]) > 5.0
    figure = figure8_grasp(result)
    axes = figure.axes
    assert len(axes) == 5 and "held" in figure.texts[0].get_text()
    labels = [text.get_text() for text in axes[0].get_legend().get_texts()]
    held_from = result.capture_time_s + scenario.grasp.confirmation_s
    assert "force limit" in labels and f"to idle and stow {held_from:.2f} s" in labels
    limit = [line for line in axes[0].lines if line.get_label() == "force limit"][0]
    assert limit.get_ydata()[0] == scenario.grasp.max_force_N
    # The |f| line is the logged force's size.
    np.testing.assert_allclose(axes[0].lines[0].get_ydata(), np.linalg.norm(force, axis=1))
    figure.savefig(tmp_path / "fig8.png")
    plt.close(figure)
    # Without a gripper the figure says so, and the force is zero.
    paper = run_scenario(LoadScenario(scenario_name="paper"), 1.0)
    np.testing.assert_array_equal(paper.signals["grasp_force"], 0.0)
    figure = figure8_grasp(paper)
    assert "no gripper" in figure.texts[0].get_text()
    plt.close(figure)
