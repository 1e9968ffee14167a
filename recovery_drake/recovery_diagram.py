"""The whole recovery system as one named Drake Diagram."""

import numpy as np
from pydrake.multibody.plant import MultibodyPlant
from pydrake.systems.controllers import JointStiffnessController
from pydrake.systems.framework import Context, Diagram, DiagramBuilder
from pydrake.systems.primitives import ConstantVectorSource

from recovery_drake import frames
from recovery_drake.arm_model import AddRecoveryArm, link_lengths_from_plant
from recovery_drake.capture_monitor import CaptureMonitor
from recovery_drake.cascade_controller import CascadeController
from recovery_drake.ik_planner import IkPlanner
from recovery_drake.quadrotor import Quadrotor
from recovery_drake.scenario import Scenario

DIAGRAM_NAME = "recovery_system"
# Exported output ports of the recovery diagram, and what each carries.
EXPORTED_OUTPUTS = {
    "quadrotor_state": "quadrotor 12-state in N",
    "thrust_and_torques": "cascade controller output [F tau_x tau_y tau_z]",
    "arm_state": "arm plant state [q1 q2 q3 w1 w2 w3]",
    "desired_joint_state": "IK planner output [q_d, w_d]",
    "joint_torque_command": "PD + gravity torque before saturation (eq 11)",
    "joint_torque": "net actuation applied to the arm after effort limits",
    "tip_position": "arm tip p_NT in N",
    "tip_to_quadrotor_distance": "|p_NT - p_NQ|",
}


def MakeRecoveryDiagram(scenario: Scenario) -> Diagram:
    """Builds the recovery system of section 3 (Fig. 3) from a scenario.

    Subsystems (all named): ``quadrotor`` (Appendix 1), ``rally_point`` and
    ``wind`` (constant sources), ``cascade_controller`` (eqs 13-15),
    ``arm_plant`` (MultibodyPlant of recovery_arm.urdf, continuous time),
    ``ik_planner`` (Appendix 3), ``pd_gravity_controller`` (eq 11, Drake's
    JointStiffnessController) and ``capture_monitor`` (assumption 8).  The
    outputs in EXPORTED_OUTPUTS are exported.  The diagram holds no
    visualiser or logger, so it converts to AutoDiffXd and Expression.

    Args:
        scenario: a validated Scenario.

    Returns:
        The Diagram, named ``recovery_system``.  Its default context starts
        the quadrotor and the arm at the scenario's initial positions; call
        SetInitialConditions for the full initial state.
    """
    builder = DiagramBuilder()
    X_NA = scenario.arm_mount.GetDeterministicValue()

    quadrotor = builder.AddNamedSystem(
        "quadrotor",
        Quadrotor(
            parameters=scenario.quadrotor,
            horizontal_model=scenario.horizontal_model,
            default_state=scenario.quadrotor_initial_state.to_vector(),
        ),
    )
    controller = builder.AddNamedSystem(
        "cascade_controller",
        CascadeController(
            gains=scenario.cascade_gains,
            mass_kg=scenario.quadrotor.mass_kg,
            horizontal_model=scenario.horizontal_model,
        ),
    )
    rally_point = builder.AddNamedSystem(
        "rally_point",
        ConstantVectorSource(
            np.concatenate([scenario.rally_point_m, scenario.rally_velocity_m_per_s])
        ),
    )
    wind = builder.AddNamedSystem("wind", ConstantVectorSource(np.array(scenario.wind_force_N)))
    builder.Connect(quadrotor.get_state_output_port(), controller.get_quadrotor_state_input_port())
    builder.Connect(rally_point.get_output_port(), controller.get_desired_state_input_port())
    builder.Connect(
        controller.get_thrust_and_torques_output_port(),
        quadrotor.get_thrust_and_torques_input_port(),
    )
    builder.Connect(wind.get_output_port(), quadrotor.get_external_force_input_port())

    plant = builder.AddNamedSystem("arm_plant", MultibodyPlant(time_step=0.0))
    AddRecoveryArm(plant, frames.X_WA_from_mount(X_NA))
    plant.mutable_gravity_field().set_gravity_vector(frames.gravity_in_world())
    plant.Finalize()
    plant.SetDefaultPositions(np.array(scenario.arm_initial_positions_rad))
    link_lengths = link_lengths_from_plant(plant)

    planner = builder.AddNamedSystem(
        "ik_planner",
        IkPlanner(
            X_NA=X_NA,
            hold_positions=scenario.arm_initial_positions_rad,
            elbow_branch=scenario.elbow_branch,
            joint_velocity_reference=scenario.joint_velocity_reference,
            link_lengths_m=link_lengths,
        ),
    )
    # eq (11): tau = Kp (q_d - q) + Kd (w_d - w) + tau_com, with tau_com the
    # plant's own gravity compensation.  JointStiffnessController is exactly
    # this law (its tau_g is the plant's gravity generalized force).
    pd_gravity = builder.AddNamedSystem(
        "pd_gravity_controller",
        JointStiffnessController(
            plant, np.array(scenario.arm_gains.kp), np.array(scenario.arm_gains.kd)
        ),
    )
    monitor = builder.AddNamedSystem(
        "capture_monitor",
        CaptureMonitor(
            X_NA=X_NA,
            capture_radius_m=scenario.capture_radius_m,
            link_lengths_m=link_lengths,
        ),
    )
    builder.Connect(quadrotor.get_state_output_port(), planner.get_quadrotor_state_input_port())
    builder.Connect(plant.get_state_output_port(), planner.get_arm_state_input_port())
    builder.Connect(
        planner.get_desired_state_output_port(), pd_gravity.get_input_port_desired_state()
    )
    builder.Connect(plant.get_state_output_port(), pd_gravity.get_input_port_estimated_state())
    builder.Connect(pd_gravity.get_output_port_actuation(), plant.get_actuation_input_port())
    builder.Connect(quadrotor.get_state_output_port(), monitor.get_quadrotor_state_input_port())
    builder.Connect(plant.get_state_output_port(), monitor.get_arm_state_input_port())

    exports = {
        "quadrotor_state": quadrotor.get_state_output_port(),
        "thrust_and_torques": controller.get_thrust_and_torques_output_port(),
        "arm_state": plant.get_state_output_port(),
        "desired_joint_state": planner.get_desired_state_output_port(),
        "joint_torque_command": pd_gravity.get_output_port_actuation(),
        "joint_torque": plant.get_net_actuation_output_port(),
        "tip_position": monitor.get_tip_position_output_port(),
        "tip_to_quadrotor_distance": monitor.get_tip_to_quadrotor_distance_output_port(),
    }
    for name, port in exports.items():
        builder.ExportOutput(port, name)
    diagram = builder.Build()
    diagram.set_name(DIAGRAM_NAME)
    return diagram


def SetInitialConditions(diagram: Diagram, context: Context, scenario: Scenario) -> None:
    """Sets the scenario's initial quadrotor and arm state.

    Args:
        diagram: a recovery diagram (MakeRecoveryDiagram).
        context: that diagram's context (a root or a subsystem context).
        scenario: the scenario.
    """
    quadrotor = diagram.GetSubsystemByName("quadrotor")
    diagram.GetMutableSubsystemContext(quadrotor, context).SetContinuousState(
        scenario.quadrotor_initial_state.to_vector()
    )
    plant = diagram.GetSubsystemByName("arm_plant")
    plant_context = diagram.GetMutableSubsystemContext(plant, context)
    plant.SetPositions(plant_context, np.array(scenario.arm_initial_positions_rad))
    plant.SetVelocities(plant_context, np.array(scenario.arm_initial_velocities_rad_per_s))
