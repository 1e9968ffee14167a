"""Every diagram factory of the recovery system, and the names of its parts.

``MakeRecoveryDiagram`` (the whole system, Fig. 3), ``MakeQuadrotorControlDiagram``
(the quadrotor loop alone) and ``MakeArmControlDiagram`` (the arm loop alone)
share one builder function per part, so each part, eq (11)'s wiring included
(``AddPdGravityController``), is written once.  Every subsystem name is a
constant here; other modules look subsystems up by these constants.
"""

import copy
from dataclasses import dataclass

import numpy as np
from pydrake.geometry import SceneGraph
from pydrake.multibody.plant import MultibodyPlant
from pydrake.systems.controllers import JointStiffnessController
from pydrake.systems.framework import Context, Diagram, DiagramBuilder, System
from pydrake.systems.primitives import Adder, ConstantVectorSource, Gain, MatrixGain, Multiplexer

from recovery_drake.model import frames
from recovery_drake.model.aerodynamics import air_velocity_in_carrier_frame
from recovery_drake.model.arm_kinematics import ARM_LINK_LENGTHS_M
from recovery_drake.model.estimation import POSITION_ROWS, VELOCITY_ROWS
from recovery_drake.model.frames import GRAVITY_M_PER_S2
from recovery_drake.model.quadrotor_dynamics import HORIZONTAL_SIGN
from recovery_drake.model.state import (
    BODY_RATES,
    EULER_ANGLES,
    POSITION,
    QUADROTOR_STATE_SIZE,
    VECTOR3_SIZE,
    VELOCITY,
)
from recovery_drake.scenario import ArmGains, Scenario, validate_scenario
from recovery_drake.systems.actuators import (
    JointMotorLimits,
    Rotors,
    hover_thrusts,
    joint_motor_limits,
)
from recovery_drake.systems.aerodynamics import (
    AddDrydenTurbulence,
    AerodynamicDrag,
    SeedDrydenTurbulence,
    WindGusts,
    gust_table,
)
from recovery_drake.systems.arm_plant import MakeArmPlant, link_lengths_from_plant
from recovery_drake.systems.capture_monitor import CaptureMonitor
from recovery_drake.systems.carrier import (
    ArmCarrierForces,
    CarrierAirVelocityChange,
    CarrierInertialForce,
)
from recovery_drake.systems.cascade_controller import CascadeController
from recovery_drake.systems.compiled import (
    CompiledAerodynamicDrag,
    CompiledCaptureMonitor,
    CompiledCascadeController,
    CompiledIkPlanner,
    CompiledIntegralController,
    CompiledJointMotorLimits,
    CompiledQuadrotor,
    CompiledWindGusts,
)
from recovery_drake.systems.divergence import flew_away_distance
from recovery_drake.systems.estimator import ESTIMATE_OUTPUT_SIZE, TranslationalEstimator
from recovery_drake.systems.grasp import (
    IDLE_BLENDED,
    Grasp,
    GraspHandover,
    idle_thrust,
    stow_state,
)
from recovery_drake.systems.ik_planner import IkPlanner
from recovery_drake.systems.integral_controller import IntegralController
from recovery_drake.systems.intercept_planner import InterceptPlanner
from recovery_drake.systems.names import (
    AERODYNAMIC_DRAG,
    AIR_VELOCITY,
    ARM_APPLIED_FORCES,
    ARM_CARRIER_FORCES,
    ARM_CONTROL_DIAGRAM,
    ARM_PLANNER,
    ARM_PLANT,
    ARM_TORQUE_FEEDFORWARD,
    CAPTURE_MONITOR,
    CARRIER_AIR_VELOCITY_CHANGE,
    CARRIER_INERTIAL_FORCE,
    CASCADE_CONTROLLER,
    DISTURBANCE_FORCES,
    ESTIMATOR,
    EXACT_ESTIMATE,
    EXTERNAL_FORCE_INPUT,
    EXTERNAL_FORCES,
    GRASP,
    GRASP_COMPENSATION,
    IK_PLANNER,
    INERTIAL_SENSOR,
    INTEGRAL_CONTROLLER,
    INTERCEPT_PLANNER,
    JOINT_MOTOR_LIMITS,
    MEAN_AIR_VELOCITY,
    MONITOR,
    OUTCOME_MONITOR,
    PD_GRAVITY_CONTROLLER,
    QUADROTOR,
    QUADROTOR_CONTROL_DIAGRAM,
    QUADROTOR_CONTROLLER,
    QUADROTOR_PLANT_DIAGRAM,
    RALLY_POINT,
    RECOVERY_DIAGRAM,
    ROTOR_LAG,
    ROTORS,
    SATELLITE_SENSOR,
    SCENE_GRAPH,
    SEEN_STATE,
    SEEN_STATE_INPUTS,
    STOW,
    THRUST_TO_IDLE,
    VISION_SENSOR,
    WIND,
    WIND_GUSTS,
)
from recovery_drake.systems.optional_input import ZeroIfUnconnected
from recovery_drake.systems.outcome import OutcomeMonitor
from recovery_drake.systems.quadrotor import Quadrotor, quadrotor_constant_vector
from recovery_drake.systems.randomness import (
    ESTIMATOR_INITIAL_STREAM,
    INERTIAL_NOISE_STREAM,
    SATELLITE_NOISE_STREAM,
    VISION_NOISE_STREAM,
    drake_generator,
    numpy_generator,
)
from recovery_drake.systems.sensors import INERTIAL_SIZE, AddSensors, satellite_sigmas
from recovery_drake.systems.strategies import (
    CONTROLLER_INPUTS,
    CONTROLLER_OUTPUTS,
    PLANNER_INPUTS,
    PLANNER_OUTPUTS,
    check_ports,
    forecast_model,
    import_factory,
    make_strategy_system,
)
from recovery_drake.visualization.quadrotor_geometry import QuadrotorGeometry
from recovery_drake.visualization.scene import RegisterSceneGeometry

# A recovery diagram carries the YAML of the scenario it was built from under
# this attribute, so MakeSimulator can refuse a different one.
BUILT_FROM_ATTRIBUTE = "recovery_drake_scenario"
# Exported output ports of the recovery diagram, and what each carries.
EXPORTED_OUTPUTS = {
    "quadrotor_state": "quadrotor 12-state in N",
    "thrust_and_torques": "the command [F tau_x tau_y tau_z] to the rotors: the cascade"
    " controller's (with a gripper, ramped to idle once held)",
    "applied_thrust_and_torques": "[F tau_x tau_y tau_z] on the quadrotor, after the rotors",
    "quadrotor_external_force": (
        "external force on the quadrotor's CoM in N from the air and the carrier (wind, "
        "drag, the manoeuvres' fictitious force); the gripper's pull is grasp_force"
    ),
    "estimate": "[p, v, b, sigma(p, v, b)]: the estimator's (sensing: estimated) or the true p, v",
    "arm_state": "arm plant state [q1 q2 q3 w1 w2 w3]",
    "desired_joint_state": "IK planner output [q_d, w_d]",
    "joint_torque_command": "PD + gravity torque before saturation (eq 11)",
    "joint_torque": "net actuation applied to the arm after effort limits",
    "tip_position": "arm tip p_NT in N",
    "tip_to_quadrotor_distance": "|p_NT - p_NQ|",
    "scope_entry": "[entered, time_s]: the quadrotor's CoM entered the arm's reach (NaN before)",
    "capture": "[captured, time_s]: the tip came within capture_radius_m (NaN before)",
    "outcome": "[code, time_s, reason]: 0 in flight, 1 captured, 2 diverged (systems/outcome.py)",
}


# Exported only when the diagram holds the model behind them.
OPTIONAL_OUTPUTS = {
    "air_velocity": "the air's velocity through N in m/s (with the air model: air with drag)",
    "satellite_measurement": "[p (m, in N), sample time, valid] as the estimator receives it"
    " (sensing: estimated)",
    "vision_measurement": "[p (m, in N), sample time, valid] as the estimator receives it"
    " (sensing: estimated)",
    "grasp_force": "the gripper's force on the quadrotor in N, along N (with a grasp)",
}


# The hot-path systems of each backend (Scenario.systems): the readable Python
# TemplateSystems, or the same equations as C++ SymbolicVectorSystems
# (systems/compiled.py), with the same names, ports and accessors.
SYSTEM_CLASSES = {
    "python": {
        AERODYNAMIC_DRAG: AerodynamicDrag,
        WIND_GUSTS: WindGusts,
        QUADROTOR: Quadrotor,
        CASCADE_CONTROLLER: CascadeController,
        INTEGRAL_CONTROLLER: IntegralController,
        IK_PLANNER: IkPlanner,
        CAPTURE_MONITOR: CaptureMonitor,
        JOINT_MOTOR_LIMITS: JointMotorLimits,
    },
    "compiled": {
        AERODYNAMIC_DRAG: CompiledAerodynamicDrag,
        WIND_GUSTS: CompiledWindGusts,
        QUADROTOR: CompiledQuadrotor,
        CASCADE_CONTROLLER: CompiledCascadeController,
        INTEGRAL_CONTROLLER: CompiledIntegralController,
        IK_PLANNER: CompiledIkPlanner,
        CAPTURE_MONITOR: CompiledCaptureMonitor,
        JOINT_MOTOR_LIMITS: CompiledJointMotorLimits,
    },
}


# Each sensor's RandomSource (systems/sensors.py) and its stream.
SENSOR_NOISE_STREAMS = {
    f"{SATELLITE_SENSOR}_noise": SATELLITE_NOISE_STREAM,
    f"{VISION_SENSOR}_noise": VISION_NOISE_STREAM,
    f"{INERTIAL_SENSOR}_noise": INERTIAL_NOISE_STREAM,
}


def _system_class(scenario: Scenario, name: str):
    # The fused backend's named systems (MakeRecoveryDiagram, the analysis)
    # are the compiled ones; its runs build systems/fused.py's diagram.
    backend = "compiled" if scenario.systems == "fused" else scenario.systems
    return SYSTEM_CLASSES[backend][name]


# Exported output ports of the quadrotor-with-controller diagram.
QUADROTOR_CONTROL_OUTPUTS = ("quadrotor_state", "thrust_and_torques")
# Exported ports of the arm-with-planner-and-controller diagram.
ARM_CONTROL_OUTPUTS = ("arm_state", "desired_joint_state", "joint_torque_command", "joint_torque")
# Inputs exported by MakeRecoveryDiagram(export_inputs=True) in place of the
# scenario's constant rally point and wind.
EXPORTED_INPUTS = {
    "desired_state": "quadrotor target [x y z xdot ydot zdot] in N (cascade controller)",
    "external_force": "force on the quadrotor's CoM in N, newtons (wind); zero if unconnected",
}
# The SceneGraph's query port, exported by MakeRecoveryDiagram(scene_graph=True).
QUERY_OBJECT_OUTPUT = "query_object"


def _add_quadrotor(builder: DiagramBuilder, scenario: Scenario):
    """Adds the quadrotor (Appendix 1) of the scenario's backend, named ``quadrotor``."""
    return builder.AddNamedSystem(
        QUADROTOR,
        _system_class(scenario, QUADROTOR)(
            parameters=scenario.quadrotor,
            horizontal_model=scenario.horizontal_model,
            default_state=scenario.quadrotor_initial_state.to_vector(),
        ),
    )


@dataclass
class _QuadrotorLoop:
    """What _add_quadrotor_loop added, and the ports the diagrams export."""

    quadrotor: object
    controller: object
    # The [F, tau_x, tau_y, tau_z] that acts on the quadrotor: the rotors'
    # output, or with ideal rotors the controller's command.
    applied_thrust_and_torques: object
    # The output that drives the quadrotor's external_force input: the total
    # external force on it (N, along N).
    external_force: object
    rotors: object = None
    # The air's velocity through N (with the air model), or None.
    air_velocity: object = None
    # The 12-state the controllers and the planner act on: the true state, or
    # the estimator's (scenario.sensing).
    seen_state: object = None
    # [p, v, b, sigma(p, v, b)] (systems/estimator.py): the estimator's, or the
    # true p and v with zero bias and sigma.
    estimate: object = None
    # With a gripper: the ramp of the thrust to idle once held.
    thrust_handover: object = None
    # With sensing: estimated, the sensors' output ports by name (AddSensors),
    # and the estimator.
    sensors: dict = None
    estimator: object = None
    # The command [F, tau] to the rotors: the controller's, after the ramp to
    # idle once held.
    command: object = None


def measurement_covariances(scenario: Scenario) -> tuple:
    """R of the satellite fix and of the camera (3 x 3 each, diagonal)."""
    return (
        np.diag(satellite_sigmas(scenario) ** 2),
        np.eye(3) * scenario.sensing.vision.sigma_m**2,
    )


def make_estimator(scenario: Scenario) -> TranslationalEstimator:
    """The scenario's Kalman filter (sensing: estimated), systems/estimator.py."""
    sensing = scenario.sensing
    satellite_covariance, vision_covariance = measurement_covariances(scenario)
    return TranslationalEstimator(
        rate_hz=sensing.estimator.rate_hz,
        satellite_covariance=satellite_covariance,
        vision_covariance=vision_covariance,
        acceleration_noise=sensing.estimator.acceleration_noise,
        bias_noise=sensing.estimator.bias_noise,
        initial_state=scenario.quadrotor_initial_state.to_vector(),
        initial_sigma=sensing.estimator.initial_sigma,
        quadrotor_constants=quadrotor_constant_vector(scenario.quadrotor),
        horizontal_sign=HORIZONTAL_SIGN[scenario.horizontal_model],
        # Back to the oldest measurement that can arrive, and a step more.
        history_s=max(sensing.satellite.latency_s, sensing.vision.latency_s)
        + 2.0 / sensing.estimator.rate_hz
        + max(1.0 / sensing.satellite.rate_hz, 1.0 / sensing.vision.rate_hz),
    )


def _add_sensing(builder: DiagramBuilder, scenario: Scenario, quadrotor, commanded_thrust):
    """Adds the sensors (systems/sensors.py) and the estimator (``estimator``).

    The estimator's thrust is the one the flight controller commands its
    motors (the controller's, ramped to idle once held, and with the rotor
    model after its allocation's thrust limits, which are the flight
    controller's own; before the motors' lag): it knows what it asks its
    motors for, not what they deliver.

    Returns:
        (the estimated 12-state output, the estimator, the sensors' output
        ports by name).
    """
    X_NA = scenario.arm_mount.GetDeterministicValue()
    p_NS = frames.ArmMount(X_NA).p_NQ(frames.p_AS(ARM_LINK_LENGTHS_M[0]))
    sensors = AddSensors(builder, scenario, quadrotor.get_state_output_port(), p_NS)
    estimator = builder.AddNamedSystem(ESTIMATOR, make_estimator(scenario))
    for name, port in sensors.items():
        builder.Connect(port, estimator.get_input_port_of(name))
    builder.Connect(commanded_thrust, estimator.get_thrust_and_torques_input_port())
    # What the controllers see: the inertial sensor's attitude and rates as
    # they come (at its rate, not the filter's: the attitude loops' delay
    # margins are 15 ms and 9.5 ms), and the filter's position and velocity.
    seen = builder.AddNamedSystem(
        SEEN_STATE_INPUTS, Multiplexer([INERTIAL_SIZE, ESTIMATE_OUTPUT_SIZE])
    )
    builder.Connect(sensors["inertial"], seen.get_input_port(0))
    builder.Connect(estimator.get_estimate_output_port(), seen.get_input_port(1))
    select = np.zeros((QUADROTOR_STATE_SIZE, INERTIAL_SIZE + ESTIMATE_OUTPUT_SIZE))
    for row in range(6):  # attitude and rates
        select[row, row] = 1.0
    for row in range(6):  # position and velocity
        select[POSITION.start + row, INERTIAL_SIZE + POSITION_ROWS.start + row] = 1.0
    state = builder.AddNamedSystem(SEEN_STATE, MatrixGain(select))
    builder.Connect(seen.get_output_port(), state.get_input_port())
    return state.get_output_port(), estimator, sensors


def _exact_estimate(builder: DiagramBuilder, quadrotor):
    """The estimate output of exact sensing: the true p and v, zero bias and sigma."""
    E = np.zeros((ESTIMATE_OUTPUT_SIZE, QUADROTOR_STATE_SIZE))
    for row, column in zip(
        range(POSITION_ROWS.start, VELOCITY_ROWS.stop),
        [*range(POSITION.start, POSITION.stop), *range(VELOCITY.start, VELOCITY.stop)],
        strict=True,
    ):
        E[row, column] = 1.0
    exact = builder.AddNamedSystem(EXACT_ESTIMATE, MatrixGain(E))
    builder.Connect(quadrotor.get_state_output_port(), exact.get_input_port())
    return exact.get_output_port()


def analysis_model_leaves_out(scenario: Scenario) -> list:
    """The scenario's models that the analysis loops (``analysis_model``) leave out.

    The gusts and the carrier manoeuvres (prescribed in time), the
    turbulence (random), the rotor model (the paper's ideal actuators are
    analysed), the sensors and the filter (the exact state is analysed; the
    inertial unit's latency and hold are named against the delay margins) and
    the gripper (closed only after the capture): the loops are those of the
    mean air.  The arm's torque-speed curve is inactive at the operating point
    (the arm at rest).
    """
    left_out = []
    if scenario.air.has_drag() and scenario.air.gusts:
        left_out.append("the gusts (prescribed in time)")
    if scenario.air.has_drag() and scenario.air.turbulence.is_on():
        left_out.append("the Dryden turbulence (random)")
    if scenario.carrier_manoeuvres:
        left_out.append("the carrier manoeuvres (prescribed in time)")
    if scenario.rotors.is_limited():
        left_out.append("the rotor limits and lag (ideal actuators analysed)")
    if scenario.sensing.is_estimated():
        inertial = scenario.sensing.inertial
        # A sample held for a period is, on average, half a period old.
        delay_ms = 1000.0 * (inertial.latency_s + 0.5 / inertial.rate_hz)
        left_out.append(
            "the sensors and the Kalman filter (the exact state analysed; the attitude "
            f"loops see the inertial unit's {inertial.latency_s * 1000:g} ms latency and "
            f"its {1000.0 / inertial.rate_hz:g} ms hold, about {delay_ms:.3g} ms of delay, "
            "against their delay margins below)"
        )
    if scenario.grasp.is_on():
        left_out.append("the gripper (it acts only from the capture on)")
    return left_out


def _strategy_system(override, field, scenario, *factory_arguments):
    """A strategy's system given to a factory: the System itself, or a factory's."""
    if isinstance(override, System):
        return override
    if callable(override):
        return make_strategy_system(override, (scenario, *factory_arguments), field)
    raise TypeError(f"expected a System or a factory, got {type(override).__name__}")


def _add_quadrotor_controller(builder: DiagramBuilder, scenario: Scenario, override=None):
    """Adds the scenario's quadrotor controller (systems/strategies.py), or ``override``."""
    field = "quadrotor_controller"
    if override is not None:
        name = QUADROTOR_CONTROLLER
        controller = _strategy_system(override, field, scenario)
    elif scenario.quadrotor_controller == "cascade":
        name = CASCADE_CONTROLLER
        controller = _system_class(scenario, CASCADE_CONTROLLER)(
            gains=scenario.cascade_gains,
            mass_kg=scenario.quadrotor.mass_kg,
            horizontal_model=scenario.horizontal_model,
        )
    elif scenario.quadrotor_controller == "integral":
        name = INTEGRAL_CONTROLLER
        controller = _system_class(scenario, INTEGRAL_CONTROLLER)(
            design=scenario.integral_controller,
            attitude_gains=scenario.cascade_gains,
            mass_kg=scenario.quadrotor.mass_kg,
            horizontal_model=scenario.horizontal_model,
        )
    else:
        name = QUADROTOR_CONTROLLER
        controller = make_strategy_system(
            import_factory(scenario.quadrotor_controller, field), (scenario,), field
        )
    check_ports(controller, CONTROLLER_INPUTS, CONTROLLER_OUTPUTS, field)
    return builder.AddNamedSystem(name, controller)


def _add_arm_planner(builder: DiagramBuilder, scenario: Scenario, plant, override=None):
    """Adds the scenario's arm planner (systems/strategies.py), or ``override``."""
    field = "arm_planner"
    X_NA = scenario.arm_mount.GetDeterministicValue()
    # A sampled estimate jumps into the reach between steps.
    check_every_step = scenario.sensing.is_estimated()
    if override is not None:
        name = ARM_PLANNER
        planner = _strategy_system(override, field, scenario, plant)
    elif scenario.arm_planner == "paper":
        name = IK_PLANNER
        planner = _system_class(scenario, IK_PLANNER)(
            X_NA=X_NA,
            hold_positions=scenario.arm_initial_positions_rad,
            elbow_branch=scenario.elbow_branch,
            joint_velocity_reference=scenario.joint_velocity_reference,
            link_lengths_m=link_lengths_from_plant(plant),
            check_every_step=check_every_step,
        )
    elif scenario.arm_planner == "predictive":
        name = INTERCEPT_PLANNER
        planner = InterceptPlanner(
            plant,
            X_NA,
            forecast_model(scenario, scenario_desired_state(scenario)),
            scenario.arm_gains.kp,
            parameters=scenario.predictive_planner,
            hold_positions=scenario.arm_initial_positions_rad,
            elbow_branch=scenario.elbow_branch,
            link_lengths_m=link_lengths_from_plant(plant),
            check_every_step=check_every_step,
            capture_radius_m=scenario.capture_radius_m,
        )
    else:
        name = ARM_PLANNER
        planner = make_strategy_system(
            import_factory(scenario.arm_planner, field), (scenario, plant), field
        )
    check_ports(planner, PLANNER_INPUTS, PLANNER_OUTPUTS, field)
    return builder.AddNamedSystem(name, planner)


def _add_quadrotor_loop(
    builder: DiagramBuilder,
    scenario: Scenario,
    export_inputs=False,
    analysis_model=False,
    controller_override=None,
) -> _QuadrotorLoop:
    """Adds the quadrotor, its cascade controller, the rally point and the wind.

    With ``export_inputs`` the two constant sources are left out and the
    controller's ``desired_state`` and the quadrotor's ``external_force``
    inputs are exported instead (EXPORTED_INPUTS).  With ``analysis_model``
    the scenario's gusts and carrier manoeuvres (prescribed in time), its
    Dryden turbulence (random) and its rotor model (``rotors``) are left out:
    the loop the analysis trims and linearises, with the paper's ideal actuators.
    """
    quadrotor = _add_quadrotor(builder, scenario)
    controller = _add_quadrotor_controller(builder, scenario, controller_override)
    applied = controller.GetOutputPort("thrust_and_torques")
    thrust_handover = None
    if scenario.grasp.is_on() and not analysis_model:
        # Held, the quadrotor ramps its thrust to idle (its capture and loss
        # inputs are connected once the arm's side exists).
        thrust_handover = builder.AddNamedSystem(
            THRUST_TO_IDLE,
            GraspHandover(
                scenario.grasp,
                idle_thrust(scenario.grasp, scenario.quadrotor),
                scenario.grasp.thrust_ramp_s,
                blended=IDLE_BLENDED,
            ),
        )
        builder.Connect(applied, thrust_handover.get_u_input_port())
        applied = thrust_handover.get_y_output_port()
    command = applied
    rotors = None
    if scenario.rotors.is_limited() and not analysis_model:
        rotors = builder.AddNamedSystem(ROTORS, Rotors(scenario.rotors, scenario.quadrotor))
        builder.Connect(applied, rotors.get_thrust_and_torques_command_input_port())
        applied = rotors.get_thrust_and_torques_output_port()
    builder.Connect(applied, quadrotor.get_thrust_and_torques_input_port())
    seen, estimate, sensors, estimator = quadrotor.get_state_output_port(), None, None, None
    if scenario.sensing.is_estimated() and not analysis_model:
        # The thrust the flight controller commands its motors: after the
        # rotors' limits (its own allocation) where they are modelled.
        motor_commands = rotors.get_motor_commands_output_port() if rotors else command
        seen, estimator, sensors = _add_sensing(builder, scenario, quadrotor, motor_commands)
        estimate = estimator.get_estimate_output_port()
    builder.Connect(seen, controller.GetInputPort("quadrotor_state"))
    external_force, total_force, air_velocity = _external_force_input(
        builder, scenario, quadrotor, analysis_model
    )
    if export_inputs:
        builder.ExportInput(controller.GetInputPort("desired_state"), "desired_state")
        # The force may go into a C++ input (the compiled quadrotor's, or the
        # air model's Adder), which has no default: a ZeroIfUnconnected in
        # front makes it zero while unconnected, alike for every backend.
        optional = builder.AddNamedSystem(
            EXTERNAL_FORCE_INPUT,
            ZeroIfUnconnected(size=external_force.size(), input_port_name="external_force"),
        )
        builder.Connect(optional.get_output_port(), external_force)
        builder.ExportInput(optional.get_input_port(), "external_force")
        other_force = optional.get_output_port()
    else:
        rally_point = builder.AddNamedSystem(
            RALLY_POINT, ConstantVectorSource(scenario_desired_state(scenario))
        )
        builder.Connect(rally_point.get_output_port(), controller.GetInputPort("desired_state"))
        other_force = _add_wind(builder, scenario, external_force)
    return _QuadrotorLoop(
        quadrotor,
        controller,
        applied,
        other_force if total_force is None else total_force,
        rotors=rotors,
        air_velocity=air_velocity,
        seen_state=seen,
        estimate=estimate if estimate is not None else _exact_estimate(builder, quadrotor),
        thrust_handover=thrust_handover,
        sensors=sensors,
        estimator=estimator,
        command=command,
    )


def _external_force_input(
    builder: DiagramBuilder, scenario: Scenario, quadrotor, analysis_model=False
):
    """Adds the forces on the quadrotor other than a given one: the air's drag
    (_add_air) and the carrier manoeuvres' fictitious force
    ``carrier_inertial_force``.  ``analysis_model`` leaves out what the
    analysis does not linearise: the turbulence (random) and the manoeuvres
    (prescribed in time).

    With either, ``external_forces`` (an Adder) sums them and the other force
    into the quadrotor's ``external_force``.

    Returns:
        (the input for the other force (the scenario's wind_force_N, or an
        exported input), the output of the total external force on the
        quadrotor or None when that input is the quadrotor's own, the air
        velocity's output or None without the air model).
    """
    forces, air_velocity = [], None
    if scenario.air.has_drag():
        drag, air_velocity = _add_air(builder, scenario, quadrotor, analysis_model)
        forces.append(drag)
    if scenario.carrier_manoeuvres and not analysis_model:
        inertial = builder.AddNamedSystem(CARRIER_INERTIAL_FORCE, CarrierInertialForce(scenario))
        forces.append(inertial.get_output_port())
    # The grasp's force comes from the arm, added later: its input is the last.
    grasp = scenario.grasp.is_on() and not analysis_model
    if not forces and not grasp:
        return quadrotor.get_external_force_input_port(), None, None
    total = builder.AddNamedSystem(
        EXTERNAL_FORCES, Adder(1 + (len(forces) if not grasp else 0) + int(grasp), VECTOR3_SIZE)
    )
    builder.Connect(total.get_output_port(), quadrotor.get_external_force_input_port())
    if not forces:
        # The other force alone is what the air and the carrier put on it.
        return total.get_input_port(0), None, air_velocity
    disturbances = total
    if grasp:
        # The forces of the air and the carrier, logged without the gripper's
        # pull (quadrotor_external_force), then with it into the quadrotor.
        disturbances = builder.AddNamedSystem(
            DISTURBANCE_FORCES, Adder(1 + len(forces), VECTOR3_SIZE)
        )
        builder.Connect(disturbances.get_output_port(), total.get_input_port(0))
    for i, port in enumerate(forces, start=1):
        builder.Connect(port, disturbances.get_input_port(i))
    return disturbances.get_input_port(0), disturbances.get_output_port(), air_velocity


def _builder_system(builder: DiagramBuilder, name: str):
    """The system of that name already in a builder."""
    for system in builder.GetSystems():
        if system.get_name() == name:
            return system
    raise ValueError(f"the builder holds no {name}")


def diagram_external_forces(builder: DiagramBuilder):
    """The ``external_forces`` Adder already in a builder."""
    return _builder_system(builder, EXTERNAL_FORCES)


def _add_wind(builder: DiagramBuilder, scenario: Scenario, external_force):
    """Adds the scenario's constant wind_force_N, named ``wind``, into ``external_force``.

    Returns:
        The source's output port.
    """
    wind = builder.AddNamedSystem(WIND, ConstantVectorSource(np.array(scenario.wind_force_N)))
    builder.Connect(wind.get_output_port(), external_force)
    return wind.get_output_port()


def _add_air(builder: DiagramBuilder, scenario: Scenario, quadrotor, analysis_model=False):
    """Adds the air model (scenario.air with drag), fed by the quadrotor's state.

    ``air_velocity`` (the air's velocity through N: a constant source, or
    with gusts, turbulence or carrier manoeuvres an Adder of
    ``mean_air_velocity``, ``wind_gusts``, ``dryden_turbulence`` and
    ``carrier_air_velocity_change``) and ``aerodynamic_drag`` (the rotor
    drag).  With ``analysis_model`` the gusts, the Dryden turbulence and the
    manoeuvres' change are left out: the analysis linearises about the mean air.

    Returns:
        (the drag force's output, the air velocity's output).
    """
    air = scenario.air
    mean = air_velocity_in_carrier_frame(air.mean_wind_m_per_s, air.carrier_velocity_m_per_s)
    # The air's velocity: its mean plus the gusts and the turbulence.
    parts = []
    if air.gusts and not analysis_model:
        gusts = builder.AddNamedSystem(
            WIND_GUSTS,
            _system_class(scenario, WIND_GUSTS)(
                gusts=gust_table(air), airspeed_m_per_s=air.airspeed()
            ),
        )
        parts.append(gusts.get_gust_velocity_output_port())
    if air.turbulence.is_on() and not analysis_model:
        parts.append(AddDrydenTurbulence(builder, air))
    if scenario.carrier_manoeuvres and not analysis_model:
        change = builder.AddNamedSystem(
            CARRIER_AIR_VELOCITY_CHANGE, CarrierAirVelocityChange(scenario)
        )
        parts.append(change.get_output_port())
    if parts:
        air_velocity = builder.AddNamedSystem(AIR_VELOCITY, Adder(1 + len(parts), VECTOR3_SIZE))
        mean_source = builder.AddNamedSystem(MEAN_AIR_VELOCITY, ConstantVectorSource(mean))
        for i, port in enumerate([mean_source.get_output_port(), *parts]):
            builder.Connect(port, air_velocity.get_input_port(i))
    else:
        air_velocity = builder.AddNamedSystem(AIR_VELOCITY, ConstantVectorSource(mean))
    drag = builder.AddNamedSystem(
        AERODYNAMIC_DRAG,
        _system_class(scenario, AERODYNAMIC_DRAG)(air=air, mass_kg=scenario.quadrotor.mass_kg),
    )
    builder.Connect(quadrotor.get_state_output_port(), drag.get_quadrotor_state_input_port())
    builder.Connect(air_velocity.get_output_port(), drag.get_air_velocity_input_port())
    return drag.get_drag_force_output_port(), air_velocity.get_output_port()


def scenario_desired_state(scenario: Scenario) -> np.ndarray:
    """The quadrotor's constant target ``[rally point, rally velocity]`` in N."""
    return np.concatenate([scenario.rally_point_m, scenario.rally_velocity_m_per_s]).astype(float)


def _add_arm_plant(builder: DiagramBuilder, scenario: Scenario, scene_graph=None):
    """Adds the finalized continuous-time arm plant named ``arm_plant``.

    With a ``scene_graph``, the plant registers the URDF's geometry and the
    capture sphere on the tip with it, and collisions among the arm's links
    are filtered out: the geometry is for looking at and must not add contact
    forces, so the dynamics are those of the plant without a SceneGraph.
    """
    plant = builder.AddNamedSystem(
        ARM_PLANT,
        MakeArmPlant(
            scenario.arm_mount.GetDeterministicValue(),
            scene_graph=scene_graph,
            capture_radius_m=scenario.capture_radius_m,
        ),
    )
    plant.SetDefaultPositions(np.array(scenario.arm_initial_positions_rad))
    if scene_graph is not None:
        builder.Connect(
            plant.get_geometry_pose_output_port(),
            scene_graph.get_source_pose_port(plant.get_source_id()),
        )
        builder.Connect(scene_graph.get_query_output_port(), plant.get_geometry_query_input_port())
    return plant


def AddPdGravityController(
    builder: DiagramBuilder,
    plant: MultibodyPlant,
    gains: ArmGains,
    motor_limits=None,
    feedforward: bool = False,
    connect_actuation: bool = True,
):
    """Adds eq (11) around the arm plant: the one place it is wired.

    ``tau = Kp (q_d - q) + Kd (w_d - w) + tau_com``, with ``tau_com`` the
    plant's own gravity compensation: Drake's JointStiffnessController is
    exactly this law (its tau_g is the plant's gravity generalized force;
    eq 12 equals it for the upright mount and is its negative for the hanging
    one, tests/test_arm_dynamics.py).  Its estimated state is the plant's
    state and its actuation drives the plant; its ``desired_state`` input is
    left for the caller (the IK planner, or a constant in the analysis).

    Drake's JointStiffnessController holds Kp and Kd as constants of the
    system, not as Context parameters, so a change of arm gains rebuilds it.

    Args:
        builder: the builder that holds ``plant``.
        plant: the finalized arm plant (MakeArmPlant).
        gains: Kp and Kd of eq (11).
        motor_limits: a JointMotorLimits (either backend) already in the
            builder, put between the controller and the plant's actuation
            (the motors' torque-speed curve); None: the controller drives the
            actuation directly (the plant applies the URDF's effort limits).
        feedforward: add ``arm_torque_feedforward``, an Adder after the
            controller whose second input (for the caller) adds a torque.
        connect_actuation: False leaves the plant's actuation input to the
            caller (the fused build's arm_actuation); motor_limits and
            feedforward must then be None and False.

    Returns:
        The JointStiffnessController, named ``pd_gravity_controller``.
    """
    pd_gravity = builder.AddNamedSystem(
        PD_GRAVITY_CONTROLLER,
        JointStiffnessController(plant, np.array(gains.kp, float), np.array(gains.kd, float)),
    )
    builder.Connect(plant.get_state_output_port(), pd_gravity.get_input_port_estimated_state())
    command = pd_gravity.get_output_port_actuation()
    if not connect_actuation:
        if motor_limits is not None or feedforward:
            raise ValueError("connect_actuation=False takes no motor_limits or feedforward")
        return pd_gravity
    if feedforward:
        total = builder.AddNamedSystem(ARM_TORQUE_FEEDFORWARD, Adder(2, plant.num_actuated_dofs()))
        builder.Connect(command, total.get_input_port(0))
        command = total.get_output_port()
    if motor_limits is None:
        builder.Connect(command, plant.get_actuation_input_port())
        return pd_gravity
    builder.Connect(command, motor_limits.get_joint_torque_command_input_port())
    builder.Connect(plant.get_state_output_port(), motor_limits.get_arm_state_input_port())
    builder.Connect(motor_limits.get_joint_torque_output_port(), plant.get_actuation_input_port())
    return pd_gravity


def _add_arm_control(
    builder: DiagramBuilder,
    scenario: Scenario,
    plant: MultibodyPlant,
    with_grasp=False,
    planner_override=None,
):
    """Adds the IK planner and the PD + gravity controller around the arm plant.

    Returns:
        (IK planner, PD + gravity controller, the plant's input for the
        grasp's generalized force or None).  The planner's quadrotor_state
        input is left for the caller to connect.
    """
    planner = _add_arm_planner(builder, scenario, plant, planner_override)
    motor_limits = None
    if scenario.arm_motor_model == "torque_speed":
        motor_limits = builder.AddNamedSystem(
            JOINT_MOTOR_LIMITS,
            _system_class(scenario, JOINT_MOTOR_LIMITS)(*joint_motor_limits(plant)),
        )
    grasp = with_grasp and scenario.grasp.is_on()
    pd_gravity = AddPdGravityController(
        builder, plant, scenario.arm_gains, motor_limits, feedforward=grasp
    )
    builder.Connect(plant.get_state_output_port(), planner.GetInputPort("arm_state"))
    applied = []
    if scenario.carrier_manoeuvres:
        # The fictitious force -m a_C on every link (model/carrier.py); the PD +
        # gravity controller does not know of it, as the arm's would not.
        forces = builder.AddNamedSystem(ARM_CARRIER_FORCES, ArmCarrierForces(plant, scenario))
        builder.Connect(plant.get_state_output_port(), forces.get_input_port())
        applied.append(forces.get_output_port())
    grasp_input = None
    if with_grasp and scenario.grasp.is_on():
        applied.append(None)  # the grasp's, connected by the caller
    if len(applied) == 1 and applied[0] is not None:
        builder.Connect(applied[0], plant.get_applied_generalized_force_input_port())
    elif len(applied) == 1:
        grasp_input = plant.get_applied_generalized_force_input_port()
    elif applied:
        total = builder.AddNamedSystem(
            ARM_APPLIED_FORCES, Adder(len(applied), plant.num_velocities())
        )
        for i, port in enumerate(applied):
            if port is None:
                grasp_input = total.get_input_port(i)
            else:
                builder.Connect(port, total.get_input_port(i))
        builder.Connect(total.get_output_port(), plant.get_applied_generalized_force_input_port())
    desired = planner.GetOutputPort("desired_state")
    stow = None
    if grasp:
        # Held, the arm carries the quadrotor to the stow pose.
        stow = builder.AddNamedSystem(
            STOW, GraspHandover(scenario.grasp, stow_state(scenario.grasp), scenario.grasp.stow_s)
        )
        builder.Connect(desired, stow.get_u_input_port())
        desired = stow.get_y_output_port()
    builder.Connect(desired, pd_gravity.get_input_port_desired_state())
    return planner, pd_gravity, grasp_input, stow


def MakeRecoveryDiagram(
    scenario: Scenario,
    *,
    scene_graph: bool = False,
    export_inputs: bool = False,
    arm_planner=None,
    quadrotor_controller=None,
) -> Diagram:
    """Builds the recovery system of section 3 (Fig. 3) from a scenario.

    Subsystems (all named): ``quadrotor`` (Appendix 1), ``rally_point`` and
    ``wind`` (constant sources), ``cascade_controller`` (eqs 13-15),
    ``arm_plant`` (MultibodyPlant of recovery_arm.urdf, continuous time),
    ``ik_planner`` (Appendix 3), ``pd_gravity_controller`` (eq 11, Drake's
    JointStiffnessController), ``capture_monitor`` (assumption 8) and
    ``outcome_monitor`` (systems/outcome.py).  The models beyond the paper
    are added only when the scenario turns them on: the air
    (``air_velocity``, ``aerodynamic_drag``, ``wind_gusts``,
    ``turbulence_noise`` and ``dryden_turbulence``), the carrier manoeuvres
    (``carrier_inertial_force``, ``arm_carrier_forces``,
    ``carrier_air_velocity_change``), the ``rotors``, the
    ``joint_motor_limits``, the sensors and the ``estimator`` and the
    ``grasp``; ``external_forces`` sums the forces on the quadrotor and
    ``arm_applied_forces`` those applied to the arm.  The outputs in
    EXPORTED_OUTPUTS (and OPTIONAL_OUTPUTS, with their models) are exported.
    By default the diagram holds no geometry, visualiser or logger, so it
    converts to AutoDiffXd and Expression (not with turbulence or sensors:
    Drake's RandomSource is double only).

    Args:
        scenario: a validated Scenario.
        scene_graph: also add a ``scene_graph`` (SceneGraph) holding the arm's
            URDF visuals, the capture sphere on its tip, the quadrotor
            (``quadrotor_geometry``, QuadrotorGeometry) and the carrier
            underside and rally point (scene.py), and export its
            ``query_object`` output for a visualiser.  The dynamics are
            unchanged, but QuadrotorGeometry is double-only, so this diagram
            does not convert.
        export_inputs: leave out the ``rally_point`` and ``wind`` sources and
            export EXPORTED_INPUTS instead, for a moving target or a gusting
            wind from outside (``desired_state`` must then be connected or
            fixed; ``external_force`` defaults to zero, through
            ``external_force_input``, a ZeroIfUnconnected, since the C++
            input it may feed has no default).
            With drag in the scenario's air, ``air_velocity``,
            ``aerodynamic_drag`` and ``external_forces`` (their sum with the
            wind force) are added too.
        arm_planner: a System with the planner's ports, or a factory
            ``f(scenario, plant) -> System`` (systems/strategies.py), in place
            of the scenario's ``arm_planner``; named ``arm_planner``.
        quadrotor_controller: a System with the controller's ports, or a
            factory ``f(scenario) -> System``, in place of the scenario's
            ``quadrotor_controller``; named ``quadrotor_controller``.

    Returns:
        The Diagram, named ``recovery_system``.  Its default context starts
        the quadrotor and the arm at the scenario's initial positions; call
        SetInitialConditions for the full initial state.
    """
    validate_scenario(scenario)
    builder = DiagramBuilder()
    X_NA = scenario.arm_mount.GetDeterministicValue()
    scene = builder.AddNamedSystem(SCENE_GRAPH, SceneGraph()) if scene_graph else None

    # The arm plant is added before the quadrotor: the diagram's continuous
    # state is then laid out [q, v, z] (the plant's positions and velocities,
    # then the quadrotor's 12-state), which Drake's velocity_implicit_euler
    # integrator assumes of the whole vector; with the quadrotor first it
    # integrated the wrong entries as positions (tests/test_integrators.py).
    plant = _add_arm_plant(builder, scenario, scene_graph=scene)
    loop = _add_quadrotor_loop(
        builder, scenario, export_inputs, controller_override=quadrotor_controller
    )
    quadrotor = loop.quadrotor
    planner, pd_gravity, grasp_arm_input, stow = _add_arm_control(
        builder, scenario, plant, with_grasp=True, planner_override=arm_planner
    )
    monitor = builder.AddNamedSystem(
        CAPTURE_MONITOR,
        _system_class(scenario, CAPTURE_MONITOR)(
            X_NA=X_NA,
            capture_radius_m=scenario.capture_radius_m,
            link_lengths_m=link_lengths_from_plant(plant),
            # A gripper closes only on a soft catch (model/grasp.py).
            max_capture_speed_m_per_s=(
                scenario.grasp.max_capture_speed_m_per_s if scenario.grasp.is_on() else None
            ),
        ),
    )
    # The planner acts on what the controllers see; the capture is physical.
    builder.Connect(loop.seen_state, planner.GetInputPort("quadrotor_state"))
    builder.Connect(quadrotor.get_state_output_port(), monitor.get_quadrotor_state_input_port())
    builder.Connect(plant.get_state_output_port(), monitor.get_arm_state_input_port())
    grasp = None
    if scenario.grasp.is_on():
        grasp = builder.AddNamedSystem(
            GRASP, Grasp(scenario.grasp, X_NA, link_lengths_from_plant(plant))
        )
        builder.Connect(plant.get_state_output_port(), grasp.get_arm_state_input_port())
        builder.Connect(quadrotor.get_state_output_port(), grasp.get_quadrotor_state_input_port())
        builder.Connect(monitor.get_capture_output_port(), grasp.get_capture_input_port())
        builder.Connect(grasp.get_arm_generalized_force_output_port(), grasp_arm_input)
        for handover in (loop.thrust_handover, stow):
            builder.Connect(monitor.get_capture_output_port(), handover.get_capture_input_port())
            builder.Connect(
                grasp.get_grasp_lost_output_port(), handover.get_grasp_lost_input_port()
            )
        # The arm's controller feels the held quadrotor through a wrist force
        # sensor and cancels its pull: it adds -tau_grasp to its command.
        cancel = builder.AddNamedSystem(GRASP_COMPENSATION, Gain(-1.0, plant.num_actuated_dofs()))
        builder.Connect(grasp.get_arm_generalized_force_output_port(), cancel.get_input_port())
        builder.Connect(
            cancel.get_output_port(),
            _builder_system(builder, ARM_TORQUE_FEEDFORWARD).get_input_port(1),
        )
        forces = diagram_external_forces(builder)
        builder.Connect(
            grasp.get_force_on_quadrotor_output_port(),
            forces.get_input_port(forces.num_input_ports() - 1),
        )
    outcome = builder.AddNamedSystem(
        OUTCOME_MONITOR,
        OutcomeMonitor(
            rally_point=scenario.rally_point_m,
            max_distance_m=flew_away_distance(scenario),
            grasp=grasp is not None,
        ),
    )
    if grasp is not None:
        builder.Connect(grasp.get_grasp_lost_output_port(), outcome.get_grasp_lost_input_port())
        if loop.estimator is not None:
            # The wrist's force sensor measures the gripper's pull: the filter
            # knows it (without it, the thrust's ramp to idle reads as a fall).
            builder.Connect(
                grasp.get_force_on_quadrotor_output_port(),
                loop.estimator.get_known_external_force_input_port(),
            )
    builder.Connect(quadrotor.get_state_output_port(), outcome.get_quadrotor_state_input_port())
    builder.Connect(plant.get_state_output_port(), outcome.get_arm_state_input_port())
    builder.Connect(monitor.get_capture_output_port(), outcome.get_capture_input_port())

    exports = {
        "quadrotor_state": quadrotor.get_state_output_port(),
        "thrust_and_torques": loop.command,
        "applied_thrust_and_torques": loop.applied_thrust_and_torques,
        "quadrotor_external_force": loop.external_force,
        "estimate": loop.estimate,
        "arm_state": plant.get_state_output_port(),
        "desired_joint_state": planner.GetOutputPort("desired_state"),
        "joint_torque_command": pd_gravity.get_output_port_actuation(),
        "joint_torque": plant.get_net_actuation_output_port(),
        "tip_position": monitor.get_tip_position_output_port(),
        "tip_to_quadrotor_distance": monitor.get_tip_to_quadrotor_distance_output_port(),
        "scope_entry": planner.GetOutputPort("scope_entry"),
        "capture": monitor.get_capture_output_port(),
        "outcome": outcome.get_outcome_output_port(),
    }
    return BuildRecoveryDiagram(
        builder,
        scenario,
        exports,
        air_velocity=loop.air_velocity,
        sensors=loop.sensors,
        grasp_force=None if grasp is None else grasp.get_force_on_quadrotor_output_port(),
        scene=scene,
        quadrotor_state=quadrotor.get_state_output_port(),
    )


def BuildRecoveryDiagram(
    builder: DiagramBuilder,
    scenario: Scenario,
    exports: dict,
    *,
    air_velocity=None,
    sensors=None,
    grasp_force=None,
    scene=None,
    quadrotor_state=None,
) -> Diagram:
    """Exports a recovery diagram's outputs and builds it (MakeRecoveryDiagram's
    and the fused build's, systems/fused.py, alike).

    ``exports`` are EXPORTED_OUTPUTS' ports by name; the OPTIONAL_OUTPUTS come
    from the models the diagram holds (None: not held).  With a ``scene``,
    the quadrotor's geometry (on ``quadrotor_state``) and the scene's are
    registered and its query_object exported.

    Returns:
        The Diagram, named ``recovery_system``, carrying the scenario it was
        built from (BUILT_FROM_ATTRIBUTE).
    """
    exports = dict(exports)
    if air_velocity is not None:
        exports["air_velocity"] = air_velocity
    if sensors is not None:
        exports["satellite_measurement"] = sensors["satellite"]
        exports["vision_measurement"] = sensors["vision"]
    if grasp_force is not None:
        exports["grasp_force"] = grasp_force
    if scene is not None:
        QuadrotorGeometry.AddToBuilder(
            builder, quadrotor_state, scene, scenario.quadrotor.arm_length_m
        )
        RegisterSceneGeometry(scene, scenario)
        exports[QUERY_OBJECT_OUTPUT] = scene.get_query_output_port()
    for name, port in exports.items():
        builder.ExportOutput(port, name)
    diagram = builder.Build()
    diagram.set_name(RECOVERY_DIAGRAM)
    setattr(diagram, BUILT_FROM_ATTRIBUTE, copy.deepcopy(scenario))
    return diagram


def MakeQuadrotorControlDiagram(scenario: Scenario) -> Diagram:
    """The quadrotor with its cascade controller alone (eqs 10, 13-15).

    Subsystems ``quadrotor``, ``cascade_controller``, ``rally_point`` and
    ``wind`` (and, with drag in the scenario's air, ``air_velocity``,
    ``aerodynamic_drag`` and ``external_forces``), wired as in
    MakeRecoveryDiagram; exports QUADROTOR_CONTROL_OUTPUTS.  The scenario's
    Dryden turbulence (random), carrier manoeuvres (prescribed in time) and
    rotor model are left out, and so are the gusts: this is the loop that the
    analysis trims and linearises, about the mean air, with ideal actuators.

    Args:
        scenario: a validated Scenario (its quadrotor, gains, rally point,
            wind and initial state are used).

    Returns:
        The Diagram, named ``quadrotor_control``; its default context starts
        at the scenario's initial quadrotor state.
    """
    validate_scenario(scenario)
    builder = DiagramBuilder()
    loop = _add_quadrotor_loop(builder, scenario, analysis_model=True)
    quadrotor, controller = loop.quadrotor, loop.controller
    builder.ExportOutput(quadrotor.get_state_output_port(), "quadrotor_state")
    builder.ExportOutput(controller.GetOutputPort("thrust_and_torques"), "thrust_and_torques")
    diagram = builder.Build()
    diagram.set_name(QUADROTOR_CONTROL_DIAGRAM)
    return diagram


def MakeQuadrotorPlantDiagram(scenario: Scenario) -> Diagram:
    """The quadrotor plant alone, with the forces on it (eq 10 and the air).

    Subsystems ``quadrotor``, ``wind`` and, when the scenario's air has drag,
    ``air_velocity``, ``aerodynamic_drag`` and ``external_forces``, wired as
    in MakeRecoveryDiagram, without the turbulence, the carrier manoeuvres
    and the rotor model (as MakeQuadrotorControlDiagram).
    Exports the input ``thrust_and_torques`` and the output
    ``quadrotor_state``: the open loop an analysis linearises.

    Returns:
        The Diagram, named ``quadrotor_plant``.
    """
    validate_scenario(scenario)
    builder = DiagramBuilder()
    quadrotor = _add_quadrotor(builder, scenario)
    external_force, _, _ = _external_force_input(builder, scenario, quadrotor, analysis_model=True)
    _add_wind(builder, scenario, external_force)
    builder.ExportInput(quadrotor.get_thrust_and_torques_input_port(), "thrust_and_torques")
    builder.ExportOutput(quadrotor.get_state_output_port(), "quadrotor_state")
    diagram = builder.Build()
    diagram.set_name(QUADROTOR_PLANT_DIAGRAM)
    return diagram


def MakeArmControlDiagram(scenario: Scenario) -> Diagram:
    """The arm with its IK planner and PD + gravity controller alone (Fig. 3).

    Subsystems ``arm_plant``, ``ik_planner`` and ``pd_gravity_controller``,
    wired as in MakeRecoveryDiagram.  The planner's target comes in on the
    exported input ``quadrotor_state`` (the 12-state in N; only its position
    is tracked); the outputs are ARM_CONTROL_OUTPUTS.

    Args:
        scenario: a validated Scenario (its arm mount, gains, IK options and
            initial arm state are used).

    Returns:
        The Diagram, named ``arm_control``; its default context starts the
        arm at the scenario's initial joint angles.
    """
    validate_scenario(scenario)
    builder = DiagramBuilder()
    plant = _add_arm_plant(builder, scenario)
    planner, pd_gravity, _, _ = _add_arm_control(builder, scenario, plant)
    builder.ExportInput(planner.GetInputPort("quadrotor_state"), "quadrotor_state")
    builder.ExportOutput(plant.get_state_output_port(), "arm_state")
    builder.ExportOutput(planner.GetOutputPort("desired_state"), "desired_joint_state")
    builder.ExportOutput(pd_gravity.get_output_port_actuation(), "joint_torque_command")
    builder.ExportOutput(plant.get_net_actuation_output_port(), "joint_torque")
    diagram = builder.Build()
    diagram.set_name(ARM_CONTROL_DIAGRAM)
    return diagram


def SetInitialConditions(diagram: Diagram, context: Context, scenario: Scenario) -> None:
    """Sets the scenario's initial quadrotor and arm state, and seeds its randomness.

    With turbulence, its noise is seeded and its filters' state drawn from
    scenario.random_seed (SeedDrydenTurbulence): a context that has not been
    through here holds Drake's own seed, which differs between instances.

    Args:
        diagram: a recovery diagram (MakeRecoveryDiagram).
        context: that diagram's context (a root or a subsystem context).
        scenario: the scenario.
    """
    # Every state back to its default first (the parameters are left as the
    # context holds them): a context run before starts afresh, the integral
    # controller's integrated error, the planners' plans and the latches too.
    parameters = context.get_parameters().Clone()
    diagram.SetDefaultContext(context)
    context.get_mutable_parameters().SetFrom(parameters)
    quadrotor = diagram.GetSubsystemByName(QUADROTOR)
    diagram.GetMutableSubsystemContext(quadrotor, context).SetContinuousState(
        scenario.quadrotor_initial_state.to_vector()
    )
    plant = diagram.GetSubsystemByName(ARM_PLANT)
    plant_context = diagram.GetMutableSubsystemContext(plant, context)
    plant.SetPositions(plant_context, np.array(scenario.arm_initial_positions_rad))
    plant.SetVelocities(plant_context, np.array(scenario.arm_initial_velocities_rad_per_s))
    if diagram.HasSubsystemNamed(ROTOR_LAG):
        # The fused build's rotors (systems/fused.py): their state is the thrusts.
        lag = diagram.GetSubsystemByName(ROTOR_LAG)
        diagram.GetMutableSubsystemContext(lag, context).SetContinuousState(
            hover_thrusts(scenario.quadrotor, GRAVITY_M_PER_S2)
        )
    if diagram.HasSubsystemNamed(ROTORS):
        # The rotors start at hover thrust (the initial state is at rest).
        rotors = diagram.GetSubsystemByName(ROTORS)
        rotors.set_thrusts(
            diagram.GetMutableSubsystemContext(rotors, context),
            hover_thrusts(scenario.quadrotor, GRAVITY_M_PER_S2),
        )
    SeedDrydenTurbulence(diagram, context, scenario.air, scenario.random_seed)
    for name, stream in SENSOR_NOISE_STREAMS.items():
        if diagram.HasSubsystemNamed(name):
            noise = diagram.GetSubsystemByName(name)
            noise.SetRandomContext(
                diagram.GetMutableSubsystemContext(noise, context),
                drake_generator(scenario.random_seed, stream),
            )
    if diagram.HasSubsystemNamed(INERTIAL_SENSOR):
        # The flight controller had been measuring before t = 0: its delay
        # line holds samples of the initial attitude and rates, valid, taken
        # at the periods before 0 (not zeros, and not tagged 0, which would
        # claim a sample not yet taken).  Drake's DiscreteTimeDelay of N
        # steps holds N + 1 samples and puts out block i from its update at
        # (i - 1) T, so block i was taken at (i - 1 - N) T.
        sensor = diagram.GetSubsystemByName(INERTIAL_SENSOR)
        sensor_context = diagram.GetMutableSubsystemContext(sensor, context)
        x0 = scenario.quadrotor_initial_state.to_vector()
        attitude = np.concatenate([x0[EULER_ANGLES], x0[BODY_RATES]])
        size = attitude.size + 2
        blocks = sensor_context.get_discrete_state_vector().size() // size
        period = 1.0 / scenario.sensing.inertial.rate_hz
        sensor_context.SetDiscreteState(
            np.concatenate(
                [np.concatenate([attitude, [(i - blocks) * period, 1.0]]) for i in range(blocks)]
            )
        )
    if diagram.HasSubsystemNamed(ESTIMATOR):
        estimator = diagram.GetSubsystemByName(ESTIMATOR)
        estimator.set_initial_estimate(
            diagram.GetMutableSubsystemContext(estimator, context),
            numpy_generator(scenario.random_seed, ESTIMATOR_INITIAL_STREAM),
            scenario.quadrotor_initial_state.to_vector(),
        )
    for name in (OUTCOME_MONITOR, MONITOR):
        if not diagram.HasSubsystemNamed(name):
            continue
        outcome = diagram.GetSubsystemByName(name)
        outcome.set_max_distance(
            diagram.GetMutableSubsystemContext(outcome, context), flew_away_distance(scenario)
        )
