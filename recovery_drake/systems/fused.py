"""The fused build: the recovery diagram in a few large systems, for simulation.

MakeRecoveryDiagram (systems/diagrams.py) builds one named system per part
(the quadrotor, its controller, the IK planner, the capture monitor, ...),
for reading, analysis and the block diagrams.  A run pays for every system at
every step: Drake dispatches events, copies state and invalidates caches per
system, and passes each signal through its own ports.  The fused build gives
the simulator the same equations in fewer systems:

- ``{block}_parameters``: the numeric constants (fused_parameters: the
  quadrotor's constants, the controller's gains, the drag, the motors'
  limits, the mean air and the Dryden filters' matrices), one
  ConstantVectorSource a block, Context values that MakeSimulator writes
  from the run's scenario (SetFusedParameters), so that one diagram runs
  every scenario of its canonical form (fused_canonical);
- ``quadrotor_dynamics``: the controller's law and the quadrotor's equations
  with every force on it (wind, drag, gusts, turbulence, the carrier's
  manoeuvres, the gripper) in one SymbolicVectorSystem, integrated by
  ``quadrotor`` (an Integrator: its state is the 12-state); with the rotor
  model, ``quadrotor_command``, the allocation's stages ``allocation`` and
  ``allocation_collective`` and ``rotor_lag`` (the thrusts' state);
  ``dryden_turbulence`` (the filters' state) fed by ``turbulence_noise``;
- ``event_distances``: the monitor's events' signed distances and the IK's
  target; ``observations``: the signals that are logged but drive nothing
  continuous (the tip, the external force, the air, the command, the exact
  estimate), with their Demultiplexers;
- ``arm_command``: the IK planner's desired joint state (Appendix 3) and
  once held the stow, into ``pd_gravity_controller`` (eq 11, Drake's
  JointStiffnessController) and ``arm_plant`` (the MultibodyPlant of the
  URDF); ``arm_actuation``: the torques after it (the grasp's pull
  cancelled, the motors' torque-speed curve) and the forces applied to the
  arm (the carrier's field, the grasp's), with ``grasp_forces``;
- the sensors (sensors.AddFusedSensors) and the ``estimator``, and a
  strategy's planner or controller as its own system;
- ``monitor``: the events (scope entry, capture, the grasp's loss) and the
  outcome (systems/monitor.py).

Each SymbolicVectorSystem reads only the blocks of signals it uses (through
a ``{name}_inputs`` Multiplexer, _Inputs).  Each expression comes from the
model functions the named systems call (model/, and the tracing functions of
systems/compiled.py, grasp.py, carrier.py), traced once with pydrake.symbolic
Variables: no equation is written here.  Where one stage's result feeds
another's many times the stages stay apart (Drake's expression evaluation
shares no subexpression).  tests/test_fused.py runs the fused and the
readable (``systems: python``) builds side by side.

fused_leaves_out lists what the fused build does not cover (nothing today);
MakeRunDiagram (systems/simulation.py) builds the named systems for it.
"""

import dataclasses

import numpy as np
from pydrake.common import RandomDistribution
from pydrake.geometry import SceneGraph
from pydrake.symbolic import (
    Expression,
    MakeVectorVariable,
    Variable,
    if_then_else,
)
from pydrake.symbolic import max as symbolic_max
from pydrake.symbolic import min as symbolic_min
from pydrake.systems.framework import Diagram, DiagramBuilder
from pydrake.systems.primitives import (
    ConstantVectorSource,
    Demultiplexer,
    Integrator,
    Multiplexer,
    RandomSource,
    SymbolicVectorSystem,
)

from recovery_drake.model import frames
from recovery_drake.model.actuators import (
    ALLOCATION_TERMS,
    allocation_collective_and_yaw,
    allocation_terms,
    allocation_thrusts,
    mixing_matrix,
    motor_lag_matrices,
    speed_limited_joint_torques,
)
from recovery_drake.model.aerodynamics import (
    air_velocity_in_carrier_frame,
    gust_velocity,
    rotor_drag_force,
)
from recovery_drake.model.arm_kinematics import ARM_LINK_LENGTHS_M, ArmKinematics, damped_solve
from recovery_drake.model.carrier import (
    carrier_inertial_force,
    carrier_velocity_change,
)
from recovery_drake.model.cascade_law import cascade_control_law
from recovery_drake.model.estimation import POSITION_ROWS, VELOCITY_ROWS
from recovery_drake.model.grasp import grasp_forces, grasp_margin
from recovery_drake.model.integral_law import (
    IntegralParameters,
    IntegralState,
    carrot_target,
    integral_bias,
    integral_rate,
)
from recovery_drake.model.quadrotor_dynamics import (
    HORIZONTAL_SIGN,
    QuadrotorConstants,
    quadrotor_state_derivative_of,
)
from recovery_drake.model.state import (
    ARM_JOINT_COUNT,
    ARM_STATE_SIZE,
    EVENT_STATE_SIZE,
    JOINT_ANGLES,
    JOINT_RATES,
    POSITION,
    QUADROTOR_INPUT_SIZE,
    QUADROTOR_STATE_SIZE,
    VECTOR3_SIZE,
    VELOCITY,
    EventState,
    size,
)
from recovery_drake.scenario import (
    SatelliteSensor,
    Scenario,
    Turbulence,
    VisionSensor,
    validate_scenario,
)
from recovery_drake.systems.actuators import ROTOR_COUNT, joint_motor_limits
from recovery_drake.systems.aerodynamics import (
    DRYDEN_STATE_SIZE,
    DrydenMatrices,
    drag_parameter_vector,
    gust_table,
)
from recovery_drake.systems.arm_plant import link_lengths_from_plant
from recovery_drake.systems.carrier import manoeuvre_table, trace_arm_carrier_forces
from recovery_drake.systems.cascade_controller import cascade_parameter_vector
from recovery_drake.systems.compiled import (
    _blend,
    _expressions,
    _tracing,
    trace_capture,
    trace_joint_angles,
    trace_reach,
)
from recovery_drake.systems.diagrams import (
    AddPdGravityController,
    BuildRecoveryDiagram,
    _add_arm_planner,
    _add_arm_plant,
    _add_quadrotor_controller,
    make_estimator,
    measurement_covariances,
    scenario_desired_state,
)
from recovery_drake.systems.divergence import flew_away_distance
from recovery_drake.systems.estimator import ESTIMATE_OUTPUT_SIZE
from recovery_drake.systems.grasp import IDLE_BLENDED, idle_thrust, stow_state, trace_handover
from recovery_drake.systems.integral_controller import integral_controller_vectors
from recovery_drake.systems.monitor import RecoveryMonitor
from recovery_drake.systems.names import (
    ALLOCATION,
    ALLOCATION_COLLECTIVE,
    ARM_ACTUATION,
    ARM_ACTUATION_OUTPUTS,
    ARM_COMMAND,
    ARM_PLANNED,
    ARM_PLANT,
    CONTROLLER_STATE,
    DRYDEN_TURBULENCE,
    ESTIMATOR,
    EVENT_DISTANCES,
    EVENT_DISTANCES_OUTPUTS,
    FUSED_PARAMETERS,
    GRASP_FORCES,
    IK_DAMPED_SOLVE,
    IK_INVERSE,
    IK_JACOBIAN,
    MONITOR,
    MOTOR_COMMANDS,
    OBSERVATION_OUTPUTS,
    OBSERVATIONS,
    QUADROTOR,
    QUADROTOR_COMMAND,
    QUADROTOR_DYNAMICS,
    QUADROTOR_DYNAMICS_OUTPUTS,
    RALLY_POINT,
    ROTOR_LAG,
    SCENE_GRAPH,
    SEEN_STATE,
    SENSOR_SIGMAS,
    TURBULENCE_NOISE,
)
from recovery_drake.systems.quadrotor import quadrotor_constant_vector
from recovery_drake.systems.sensors import INERTIAL_SIZE, AddFusedSensors, sensor_sigma_vector


def fused_leaves_out(scenario: Scenario) -> list:
    """The scenario's models the fused build does not cover (empty: it covers all).

    It covers every model of the scenario schema, and the strategies
    (systems/strategies.py) as the systems they are; this stays for a model
    to come that it does not yet cover.
    """
    del scenario
    return []


class _Inputs:
    """The fused systems' inputs: named blocks (a port each) and their Variables.

    A SymbolicVectorSystem has one input port and writes every one of its
    input Variables into its environment at each evaluation, so each fused
    system reads only the blocks its expressions use (``system``): one
    block's port directly, or a Multiplexer of them.
    """

    def __init__(self):
        self._blocks = {}
        # The Multiplexers built so far, by the blocks they join: systems
        # that read the same blocks share one.
        self._multiplexers = {}

    def add(self, name: str, n: int, port=None):
        """A block of n entries from ``port`` (or set_port later); returns its Expressions."""
        variables = MakeVectorVariable(n, name)
        self._blocks[name] = [variables, port]
        return _expressions(variables)

    def set_port(self, name: str, port) -> None:
        """The port of a block added before its system existed."""
        self._blocks[name][1] = port

    def _used(self, expressions) -> list:
        used = set()
        for expression in _expressions(expressions):
            used |= {v.get_id() for v in expression.GetVariables()}
        return [
            name
            for name, (variables, _) in self._blocks.items()
            if any(v.get_id() in used for v in variables)
        ]

    def system(self, builder, name: str, outputs, time=None, state=None, dynamics=None):
        """Adds the SymbolicVectorSystem ``name`` of ``outputs`` (with ``time``, and
        optionally ``state`` and its ``dynamics``), fed by the blocks it uses
        (through the Multiplexer ``{name}_inputs`` when more than one)."""
        blocks = self._used([*outputs, *([] if dynamics is None else dynamics)])
        variables = [v for block in blocks for v in self._blocks[block][0]]
        arguments = dict(output=_expressions(outputs))
        if variables:
            arguments["input"] = np.array(variables)
        if time is not None:
            arguments["time"] = time
        if state is None:
            arguments["dynamics"] = _expressions([0.0])
        else:
            arguments.update(state=state, dynamics=_expressions(dynamics))
        system = builder.AddNamedSystem(name, SymbolicVectorSystem(**arguments))
        if len(blocks) == 1:
            builder.Connect(self._blocks[blocks[0]][1], system.get_input_port())
        elif blocks:
            key = tuple(blocks)
            if key not in self._multiplexers:
                mux = builder.AddNamedSystem(
                    f"{name}_inputs",
                    Multiplexer([len(self._blocks[block][0]) for block in blocks]),
                )
                for i, block in enumerate(blocks):
                    builder.Connect(self._blocks[block][1], mux.get_input_port(i))
                self._multiplexers[key] = mux.get_output_port()
            builder.Connect(self._multiplexers[key], system.get_input_port())
        return system


def _when(condition, values) -> list:
    """``values`` where ``condition`` holds, else 0: an if-then-else, whose
    evaluation skips the values where they are zero anyway (a gripper open).
    The condition must not switch where a run sits (Drake's AutoDiffXd
    evaluation of an if-then-else fails on its boundary): the gripper's closed
    flag (0 or 1) against 0.5."""
    return [if_then_else(condition, v, Expression(0.0)) for v in _expressions(values)]


def _exact_estimate(x) -> list:
    """The estimate port of exact sensing: the true p and v, zero bias and sigmas."""
    estimate = [0.0] * ESTIMATE_OUTPUT_SIZE
    estimate[POSITION_ROWS] = list(x[POSITION])
    estimate[VELOCITY_ROWS] = list(x[VELOCITY])
    return estimate


def fused_parameters(scenario: Scenario, plant) -> dict:
    """The fused build's numeric constants by block, each a Context parameter.

    The quadrotor's constants, the controller's gains, the drag, the joint
    motors' limits, and the scenario's quantities a sweep varies without
    changing the diagram: the mean air's velocity through N and the airspeed
    (the gusts' build-up), and the Dryden filters' matrices (their intensity,
    scale lengths and the wind's direction).  Each block is its own source
    (``{block}_parameters``), so a system reads only the blocks it uses;
    SetFusedParameters writes them from the scenario a run has, so one
    diagram runs any of those (DiagramCache.structure).

    Returns:
        {block: vector}.
    """
    air, mass = scenario.air, scenario.quadrotor.mass_kg
    blocks = {"quadrotor": quadrotor_constant_vector(scenario.quadrotor)}
    if scenario.quadrotor_controller == "integral":
        blocks["cascade"], blocks["integral"] = integral_controller_vectors(
            scenario.integral_controller, scenario.cascade_gains, mass
        )
    else:
        blocks["cascade"] = cascade_parameter_vector(scenario.cascade_gains, mass)
    if air.has_drag():
        blocks["drag"] = drag_parameter_vector(air, mass)
        mean = air_velocity_in_carrier_frame(air.mean_wind_m_per_s, air.carrier_velocity_m_per_s)
        blocks["air"] = np.array([*mean, air.airspeed()])
        if air.turbulence.is_on():
            blocks["dryden"] = DrydenMatrices.of(air)
    if scenario.arm_motor_model == "torque_speed":
        max_torques, max_speeds = joint_motor_limits(plant)
        blocks["motor_limits"] = np.concatenate([max_torques, max_speeds])
    return {name: np.asarray(vector, dtype=float) for name, vector in blocks.items()}


def parameter_source(block: str) -> str:
    """The name of a fused_parameters block's ConstantVectorSource."""
    return f"{block}_{FUSED_PARAMETERS}"


def fused_canonical(scenario: Scenario) -> Scenario:
    """The scenario with the quantities a fused diagram holds as Context values
    (fused_parameters, sensors.sensor_sigma_vector, the filter's R) at fixed
    values: two scenarios with the same canonical form run on one fused
    diagram (MakeSimulator, DiagramCache).  What decides the diagram's systems
    stays: whether there is turbulence, its noise's sample period, the gusts,
    the sensors' rates and latencies."""
    air, sensing = scenario.air, scenario.sensing
    defaults = Turbulence()
    turbulence = dataclasses.replace(
        defaults,
        intensity="light" if air.turbulence.is_on() else "none",
        noise_sample_period_s=air.turbulence.noise_sample_period_s,
    )
    air = dataclasses.replace(
        air,
        mean_wind_m_per_s=[0.0, 0.0, 0.0],
        carrier_velocity_m_per_s=[0.0, 0.0, 0.0],
        turbulence=turbulence,
    )
    sensing = dataclasses.replace(
        sensing,
        satellite=dataclasses.replace(sensing.satellite, grade=SatelliteSensor().grade),
        vision=dataclasses.replace(sensing.vision, sigma_m=VisionSensor().sigma_m),
    )
    return dataclasses.replace(scenario, air=air, sensing=sensing)


def SetFusedParameters(diagram: Diagram, context, scenario: Scenario) -> None:
    """Writes the scenario's Context-valued quantities into a fused diagram's context.

    MakeSimulator calls it after SetInitialConditions: a fused diagram runs
    any scenario of its canonical form (fused_canonical).

    Args:
        diagram: a MakeFusedRecoveryDiagram diagram.
        context: that diagram's context.
        scenario: the run's scenario.
    """
    blocks = fused_parameters(scenario, diagram.GetSubsystemByName(ARM_PLANT))
    for block, values in blocks.items():
        source = diagram.GetSubsystemByName(parameter_source(block))
        source.get_mutable_source_value(
            diagram.GetMutableSubsystemContext(source, context)
        ).SetFromVector(values)
    if diagram.HasSubsystemNamed(SENSOR_SIGMAS):
        sigmas = diagram.GetSubsystemByName(SENSOR_SIGMAS)
        sigmas.get_mutable_source_value(
            diagram.GetMutableSubsystemContext(sigmas, context)
        ).SetFromVector(sensor_sigma_vector(scenario))
    if diagram.HasSubsystemNamed(ESTIMATOR):
        estimator = diagram.GetSubsystemByName(ESTIMATOR)
        estimator.set_measurement_covariances(
            diagram.GetMutableSubsystemContext(estimator, context),
            *measurement_covariances(scenario),
        )


def is_fused(diagram: Diagram) -> bool:
    """Whether a recovery diagram is the fused build's."""
    return diagram.HasSubsystemNamed(parameter_source("quadrotor")) and diagram.HasSubsystemNamed(
        MONITOR
    )


def _add_sensing(builder, scenario, quadrotor_state):
    """The sensors and the estimator, as MakeRecoveryDiagram's (systems/sensors.py).

    The estimator's thrust and known-force inputs are left for the caller.

    Returns:
        (the sensors' output ports by name, the estimator).
    """
    X_NA = scenario.arm_mount.GetDeterministicValue()
    p_NS = frames.ArmMount(X_NA).p_NQ(frames.p_AS(ARM_LINK_LENGTHS_M[0]))
    sensors = AddFusedSensors(builder, scenario, quadrotor_state, p_NS)
    estimator = builder.AddNamedSystem(ESTIMATOR, make_estimator(scenario))
    for name, port in sensors.items():
        builder.Connect(port, estimator.get_input_port_of(name))
    return sensors, estimator


def MakeFusedRecoveryDiagram(scenario: Scenario, *, scene_graph: bool = False) -> Diagram:
    """The recovery system of MakeRecoveryDiagram in the fused build's few systems.

    Same exported ports (EXPORTED_OUTPUTS, OPTIONAL_OUTPUTS with their models,
    and the query_object with ``scene_graph``), the same numbers; subsystems
    as the module says.  Its default context starts the quadrotor and the
    arm at the scenario's initial positions; SetInitialConditions sets the
    full initial state (the rotors' hover thrust, the random sources' seeds).
    Without turbulence, sensing and ``scene_graph`` it converts to AutoDiffXd
    and Expression.

    Raises:
        ValueError: the scenario has a model the fused build does not cover
            (fused_leaves_out).
    """
    validate_scenario(scenario)
    missing = fused_leaves_out(scenario)
    if missing:
        raise ValueError(f"the fused build does not cover {', '.join(missing)}")
    air, grasp, rotors = scenario.air, scenario.grasp, scenario.rotors
    has_drag, has_grasp, limited = air.has_drag(), grasp.is_on(), rotors.is_limited()
    estimated = scenario.sensing.is_estimated()
    integral = scenario.quadrotor_controller == "integral"
    manoeuvres = manoeuvre_table(scenario)

    builder = DiagramBuilder()
    scene = builder.AddNamedSystem(SCENE_GRAPH, SceneGraph()) if scene_graph else None
    # The plant first: the continuous state is laid out [q, v, z]
    # (MakeRecoveryDiagram says why).
    plant = _add_arm_plant(builder, scenario, scene_graph=scene)
    X_NA = scenario.arm_mount.GetDeterministicValue()
    mount = frames.ArmMount(X_NA)
    link_lengths = link_lengths_from_plant(plant)
    kinematics = ArmKinematics(link_lengths)
    sign = HORIZONTAL_SIGN[scenario.horizontal_model]
    mass = scenario.quadrotor.mass_kg

    quadrotor = builder.AddNamedSystem(QUADROTOR, Integrator(QUADROTOR_STATE_SIZE))
    quadrotor.set_default_integral_value(scenario.quadrotor_initial_state.to_vector())
    parameter_blocks = fused_parameters(scenario, plant)
    motor_limited = scenario.arm_motor_model == "torque_speed"
    sources = {
        block: builder.AddNamedSystem(parameter_source(block), ConstantVectorSource(values))
        for block, values in parameter_blocks.items()
    }
    # A strategy's planner or controller (systems/strategies.py: the
    # predictive planner, a user's own) is a system as it is; the paper's
    # planner and the cascade and integral controllers are traced below.
    planner = controller = None
    if scenario.arm_planner != "paper":
        planner = _add_arm_planner(builder, scenario, plant)
    if scenario.quadrotor_controller not in ("cascade", "integral"):
        controller = _add_quadrotor_controller(builder, scenario)
    monitor = builder.AddNamedSystem(
        MONITOR,
        RecoveryMonitor(
            rally_point=scenario.rally_point_m,
            max_distance_m=flew_away_distance(scenario),
            grasp=has_grasp,
            check_entry_every_step=estimated,
            entry=planner is None,
        ),
    )
    turbulence_noise = None
    if has_drag and air.turbulence.is_on():
        # Drake's RandomSource as AddDrydenTurbulence's; the filters below.
        turbulence_noise = builder.AddNamedSystem(
            TURBULENCE_NOISE,
            RandomSource(
                RandomDistribution.kGaussian, VECTOR3_SIZE, air.turbulence.noise_sample_period_s
            ),
        ).get_output_port()
    controller_state = None
    if integral:
        controller_state = builder.AddNamedSystem(CONTROLLER_STATE, Integrator(size(IntegralState)))

    # The fused systems' inputs, and what they compute from them.
    inputs = _Inputs()
    t_var = Variable("t")
    t = Expression(t_var)
    with _tracing():
        x = inputs.add("x", QUADROTOR_STATE_SIZE, quadrotor.get_output_port())
        arm = inputs.add("arm", ARM_STATE_SIZE, plant.get_state_output_port())
        p = {
            block: inputs.add(
                parameter_source(block), values.size, sources[block].get_output_port()
            )
            for block, values in parameter_blocks.items()
        }
        capture = lost = None
        if has_grasp:
            capture = inputs.add("capture", EVENT_STATE_SIZE, monitor.get_capture_output_port())
            lost = inputs.add("grasp_lost", EVENT_STATE_SIZE, monitor.get_grasp_lost_output_port())
        v_turbulence = None
        if turbulence_noise is not None:
            v_turbulence = inputs.add("turbulence", VECTOR3_SIZE)
            noise = inputs.add("turbulence_noise", VECTOR3_SIZE, turbulence_noise)
            # The Dryden filters (AddDrydenTurbulence's LinearSystem) with their
            # matrices, which the wind's speed and direction and the
            # intensity set, as Context parameters: x' = A x + B n, v = C x.
            dryden = DrydenMatrices(p["dryden"])
            x_d = MakeVectorVariable(DRYDEN_STATE_SIZE, "x_dryden")
            x_d_e = _expressions(x_d)
            dryden_rate = dryden.A() @ x_d_e + dryden.B() @ noise
            dryden_out = dryden.C() @ x_d_e
        xi = None
        if integral:
            xi = inputs.add("xi", size(IntegralState), controller_state.get_output_port())
        if estimated:
            # What the controllers see: the inertial sensor's attitude and
            # rates as they come, and the filter's position and velocity
            # (MakeRecoveryDiagram's seen_state); their ports come below.
            inertial = inputs.add("inertial", INERTIAL_SIZE)
            estimate = inputs.add("estimate", ESTIMATE_OUTPUT_SIZE)
            seen = np.concatenate([inertial[:6], estimate[POSITION_ROWS], estimate[VELOCITY_ROWS]])
        else:
            seen = x

        # The quadrotor's controller (eqs 13-15), and once held its thrust's
        # ramp to idle.
        desired_state = scenario_desired_state(scenario)
        xi_rate = None
        if controller is not None:
            u = inputs.add(
                "controller", QUADROTOR_INPUT_SIZE, controller.GetOutputPort("thrust_and_torques")
            )
        elif integral:
            j = IntegralParameters(p["integral"])
            u = cascade_control_law(
                seen,
                carrot_target(seen, desired_state, j.approach_limit_m),
                p["cascade"],
                sign,
                outer_bias=integral_bias(xi, p["integral"]),
            )
            xi_rate = integral_rate(seen, desired_state, j.band_m, j.speed_band_m_per_s)
        else:
            u = cascade_control_law(seen, desired_state, p["cascade"], sign)
        if has_grasp:
            u = trace_handover(
                t,
                u,
                capture,
                lost,
                idle_thrust(grasp, scenario.quadrotor),
                grasp.confirmation_s,
                grasp.thrust_ramp_s,
                IDLE_BLENDED,
            )

        # The rotors (Rotors): the allocation's three stages, each its own
        # system (substituted into one another their shared parts would repeat
        # at every use), then the thrusts' limits and lag; the state is f.
        if limited:
            l_m, k_m = scenario.quadrotor.arm_length_m, rotors.yaw_torque_per_thrust_m
            f_max = rotors.max_thrust_per_rotor_N
            command_in = inputs.add("command", QUADROTOR_INPUT_SIZE)
            terms = allocation_terms(command_in, l_m, k_m, f_max)
            terms_in = inputs.add("allocation_terms", ALLOCATION_TERMS)
            c_w = allocation_collective_and_yaw(terms_in, l_m, k_m, f_max)
            both = inputs.add("allocation_terms_c_w", ALLOCATION_TERMS + 2)
            thrusts = allocation_thrusts(both[:ALLOCATION_TERMS], both[ALLOCATION_TERMS:], l_m, k_m)
            f = MakeVectorVariable(ROTOR_COUNT, "f")
            f_e = _expressions(f)
            A, B = motor_lag_matrices(rotors.motor_time_constant_s, ROTOR_COUNT)
            limited_thrusts = [symbolic_min(symbolic_max(v, 0.0), f_max) for v in thrusts]
            lag = A @ f_e + B @ np.array(limited_thrusts)
            applied = inputs.add("applied", QUADROTOR_INPUT_SIZE)
            applied_out = mixing_matrix(l_m, k_m) @ f_e
            # What the flight controller commands its motors (Rotors'
            # motor_commands), the estimator's thrust.
            motor_commands = list(mixing_matrix(l_m, k_m) @ np.array(limited_thrusts))
        else:
            applied = u

        # The forces on the quadrotor: the wind, the air's drag, the
        # carrier's fictitious force and the gripper's.
        f_N = np.array(scenario.wind_force_N, dtype=float)
        v_air = None
        if has_drag:
            mean_air = p["air"]
            v_air = np.array(mean_air[:VECTOR3_SIZE])
            if air.gusts:
                v_air = v_air + gust_velocity(t, gust_table(air), mean_air[VECTOR3_SIZE])
            if v_turbulence is not None:
                v_air = v_air + v_turbulence
            if scenario.carrier_manoeuvres:
                v_air = v_air - carrier_velocity_change(t, manoeuvres)
            f_N = f_N + rotor_drag_force(x, v_air, p["drag"])
        if scenario.carrier_manoeuvres:
            f_N = f_N + carrier_inertial_force(t, manoeuvres, mass)
        f_grasp = tau_grasp = None
        if has_grasp:
            # The gripper's forces, their own system (the quadrotor, the arm,
            # the filter and the grasp's witness all use them); open, they
            # are zero and not evaluated (_when).
            closed = EventState(capture).fired * (1.0 - EventState(lost).fired)
            f_Q, tau_Q = grasp_forces(
                arm,
                x,
                closed,
                grasp.stiffness_N_per_m,
                grasp.damping_N_s_per_m,
                kinematics,
                X_NA.rotation().matrix(),
                X_NA.translation(),
            )
            grasp_outputs = [*_when(closed > 0.5, f_Q), *_when(closed > 0.5, tau_Q)]
            grasp_block = inputs.add("grasp", len(grasp_outputs) + 1)
            f_grasp, tau_grasp = grasp_block[:3], grasp_block[3:6]
            grasp_outputs.append(grasp_margin(grasp_outputs[:3], grasp.max_force_N))
        # Logged without the gripper's pull, which grasp_force logs.
        f_disturbances = f_N
        if has_grasp:
            f_N = f_N + f_grasp
        constants = QuadrotorConstants(p["quadrotor"])
        xdot = quadrotor_state_derivative_of(x, applied, f_N, constants, sign)

        # The events' signed distances and the logged signals.
        reach = trace_reach(mount, kinematics, seen[POSITION])
        capture_kinematics = trace_capture(
            mount,
            kinematics,
            x,
            arm,
            scenario.capture_radius_m,
            grasp.max_capture_speed_m_per_s if has_grasp else None,
        )
        # The capture's margin on its own: its witness is evaluated at every step.
        observed = {
            "tip_position": capture_kinematics[:3],
            "tip_to_quadrotor_distance": [capture_kinematics[3]],
            "quadrotor_external_force": list(f_disturbances),
        }
        if not limited:
            observed["thrust_and_torques"] = list(u)
        if not estimated:
            observed["estimate"] = _exact_estimate(x)
        if v_air is not None:
            observed["air_velocity"] = list(v_air)
        # The monitor's events' signed distances (RecoveryMonitor's order),
        # and the IK planner's first stage, the target: one system, which the
        # events' witness evaluates at every step.
        events = [] if planner is not None else [reach[-1]]
        events.append(capture_kinematics[-1])
        if has_grasp:
            observed["grasp_force"] = list(f_grasp)
            events.append(grasp_block[6])

        # The IK planner's second stage (its target enters its expressions
        # many times, so the first is a system of its own), then once held the
        # move to the stow pose.
        hold = np.concatenate(
            [np.array(scenario.arm_initial_positions_rad, float), np.zeros(ARM_JOINT_COUNT)]
        )
        jacobian_rates = planner is None and scenario.joint_velocity_reference == "jacobian"
        if planner is None:
            entry = inputs.add(
                "scope_entry", EVENT_STATE_SIZE, monitor.get_scope_entry_output_port()
            )
            target = inputs.add("target", VECTOR3_SIZE)
            fired = EventState(entry).fired
            q_d = trace_joint_angles(kinematics, scenario.elbow_branch, target, arm, fired)
        if planner is not None:
            planned = inputs.add("planned", ARM_STATE_SIZE, planner.GetOutputPort("desired_state"))
        elif jacobian_rates:
            # The Jacobian's rates (CompiledIkPlanner's stages): q_d, then J
            # and v_A, then the damped solve w, then J^T w, each a system.
            q_block = inputs.add("q_d", ARM_JOINT_COUNT)
            jacobian_outputs = [
                *kinematics.jacobian(q_block).ravel(),
                *mount.v_A(seen[VELOCITY]),
            ]
            J_block = inputs.add("jacobian", len(jacobian_outputs))
            J = J_block[:9].reshape(3, 3)
            solve_outputs = damped_solve(J, J_block[9:])
            w_block = inputs.add("damped_solve", VECTOR3_SIZE)
            planned = _blend(fired, np.array([*q_block, *(J.T @ w_block)]), hold)
        else:
            # With zero rates the hold and the IK of the target are the two
            # branches of an if-then-else on the entry (the value of the
            # named build's blend, bit for bit), so that before the entry
            # nothing is evaluated and after it the IK without the blend's
            # gating (trace_joint_angles with fired = 1: the target itself).
            q_target = trace_joint_angles(kinematics, scenario.elbow_branch, target, arm, 1.0)
            after = [*q_target, *([0.0] * ARM_JOINT_COUNT)]
            planned = np.array(
                [
                    if_then_else(fired > 0.5, a, b)
                    for a, b in zip(_expressions(after), _expressions(hold), strict=True)
                ]
            )
        desired_arm = planned
        if has_grasp:
            stow = stow_state(grasp)
            desired_arm = trace_handover(
                t,
                planned,
                capture,
                lost,
                stow,
                grasp.confirmation_s,
                grasp.stow_s,
                tuple(range(len(stow))),
            )

        # The arm's torques after its controller: the grasp's pull cancelled
        # (a wrist force sensor), then the motors' torque-speed curve; and the
        # generalized forces applied to it (the carrier's field, the grasp).
        tau_cmd = inputs.add("joint_torque_command", ARM_JOINT_COUNT)
        actuation, applied_forces = tau_cmd, []
        if scenario.carrier_manoeuvres:
            applied_forces.append(trace_arm_carrier_forces(plant, scenario, arm[JOINT_ANGLES], t))
        if has_grasp:
            actuation = actuation + (-1.0) * tau_grasp
            applied_forces.append(tau_grasp)
        if motor_limited:
            n = ARM_JOINT_COUNT
            limits = p["motor_limits"]
            actuation = speed_limited_joint_torques(
                actuation, arm[JOINT_RATES], limits[:n], limits[n:]
            )
        arm_actuation_outputs = [actuation]
        if applied_forces:
            arm_actuation_outputs.append(sum(applied_forces[1:], applied_forces[0]))

    # The systems.
    if turbulence_noise is not None:
        filters = inputs.system(
            builder, DRYDEN_TURBULENCE, dryden_out, state=x_d, dynamics=dryden_rate
        )
        inputs.set_port("turbulence", filters.get_output_port())
    if has_grasp:
        grasp_system = inputs.system(builder, GRASP_FORCES, grasp_outputs)
        inputs.set_port("grasp", grasp_system.get_output_port())
    estimator = sensors = None
    if estimated:
        sensors, estimator = _add_sensing(builder, scenario, quadrotor.get_output_port())
        inputs.set_port("inertial", sensors["inertial"])
        inputs.set_port("estimate", estimator.get_estimate_output_port())

    command = applied_port = None
    if limited:
        command_system = inputs.system(builder, QUADROTOR_COMMAND, u, time=t_var)
        command = command_system.get_output_port()
        inputs.set_port("command", command)
        terms_system = inputs.system(builder, ALLOCATION, terms)
        inputs.set_port("allocation_terms", terms_system.get_output_port())
        c_w_system = inputs.system(builder, ALLOCATION_COLLECTIVE, [*terms_in, *c_w])
        inputs.set_port("allocation_terms_c_w", c_w_system.get_output_port())
        rotor_lag = inputs.system(builder, ROTOR_LAG, applied_out, state=f, dynamics=lag)
        applied_port = rotor_lag.get_output_port()
        inputs.set_port("applied", applied_port)
        if estimated:
            motor_command = inputs.system(builder, MOTOR_COMMANDS, motor_commands)
            estimator_thrust = motor_command.get_output_port()

    dynamics = inputs.system(
        builder,
        QUADROTOR_DYNAMICS,
        list(xdot) + (list(xi_rate) if integral else []),
        time=t_var,
    )
    if integral:
        split = builder.AddNamedSystem(
            QUADROTOR_DYNAMICS_OUTPUTS,
            Demultiplexer([QUADROTOR_STATE_SIZE, size(IntegralState)]),
        )
        builder.Connect(dynamics.get_output_port(), split.get_input_port())
        builder.Connect(split.get_output_port(0), quadrotor.get_input_port())
        builder.Connect(split.get_output_port(1), controller_state.get_input_port())
    else:
        builder.Connect(dynamics.get_output_port(), quadrotor.get_input_port())

    observed_system = inputs.system(
        builder, OBSERVATIONS, [v for block in observed.values() for v in block], time=t_var
    )
    split = builder.AddNamedSystem(
        OBSERVATION_OUTPUTS, Demultiplexer([len(block) for block in observed.values()])
    )
    builder.Connect(observed_system.get_output_port(), split.get_input_port())
    observation = {name: split.get_output_port(i) for i, name in enumerate(observed)}
    if command is None:
        command = applied_port = observation["thrust_and_torques"]

    event_system = inputs.system(
        builder, EVENT_DISTANCES, events + (list(reach[:-1]) if planner is None else [])
    )
    event_distances = event_system.get_output_port()
    if planner is None:
        split = builder.AddNamedSystem(
            EVENT_DISTANCES_OUTPUTS, Demultiplexer([len(events), VECTOR3_SIZE])
        )
        builder.Connect(event_system.get_output_port(), split.get_input_port())
        event_distances = split.get_output_port(0)
        inputs.set_port("target", split.get_output_port(1))
    if planner is not None or controller is not None:
        # What the strategy's systems see: the true state, or the sensed one.
        seen_port = quadrotor.get_output_port()
        if estimated:
            seen_port = inputs.system(builder, SEEN_STATE, seen).get_output_port()
        if planner is not None:
            builder.Connect(seen_port, planner.GetInputPort("quadrotor_state"))
            builder.Connect(plant.get_state_output_port(), planner.GetInputPort("arm_state"))
        if controller is not None:
            builder.Connect(seen_port, controller.GetInputPort("quadrotor_state"))
            rally_point = builder.AddNamedSystem(RALLY_POINT, ConstantVectorSource(desired_state))
            builder.Connect(rally_point.get_output_port(), controller.GetInputPort("desired_state"))
    if jacobian_rates:
        for name, block, outputs in (
            (IK_INVERSE, "q_d", q_d),
            (IK_JACOBIAN, "jacobian", jacobian_outputs),
            (IK_DAMPED_SOLVE, "damped_solve", solve_outputs),
        ):
            inputs.set_port(block, inputs.system(builder, name, outputs).get_output_port())
    if planner is not None and not has_grasp:
        planned_port = desired_port = planner.GetOutputPort("desired_state")
    else:
        arm_command = inputs.system(builder, ARM_COMMAND, desired_arm, time=t_var)
        planned_port = desired_port = arm_command.get_output_port()
    if planner is not None:
        planned_port = planner.GetOutputPort("desired_state")
    elif has_grasp:
        # The planner's own desired state, logged (before the stow): its own
        # system, since one with both would evaluate the IK twice.
        planned_port = inputs.system(builder, ARM_PLANNED, planned).get_output_port()

    pd_gravity = AddPdGravityController(builder, plant, scenario.arm_gains, connect_actuation=False)
    builder.Connect(desired_port, pd_gravity.get_input_port_desired_state())
    inputs.set_port("joint_torque_command", pd_gravity.get_output_port_actuation())
    if len(arm_actuation_outputs) > 1 or has_grasp or motor_limited:
        arm_actuation = inputs.system(
            builder,
            ARM_ACTUATION,
            [v for block in arm_actuation_outputs for v in block],
            time=t_var,
        )
        actuation_port = arm_actuation.get_output_port()
        if len(arm_actuation_outputs) > 1:
            arm_split = builder.AddNamedSystem(
                ARM_ACTUATION_OUTPUTS, Demultiplexer([ARM_JOINT_COUNT, ARM_JOINT_COUNT])
            )
            builder.Connect(arm_actuation.get_output_port(), arm_split.get_input_port())
            actuation_port = arm_split.get_output_port(0)
            builder.Connect(
                arm_split.get_output_port(1), plant.get_applied_generalized_force_input_port()
            )
        builder.Connect(actuation_port, plant.get_actuation_input_port())
    else:
        builder.Connect(pd_gravity.get_output_port_actuation(), plant.get_actuation_input_port())

    if estimator is not None:
        # The thrust commanded to the motors, as in MakeRecoveryDiagram (_add_sensing).
        builder.Connect(
            estimator_thrust if limited else command,
            estimator.get_thrust_and_torques_input_port(),
        )
        if has_grasp:
            # The wrist's force sensor measures the gripper's pull (as in
            # MakeRecoveryDiagram).
            builder.Connect(
                observation["grasp_force"], estimator.get_known_external_force_input_port()
            )

    builder.Connect(quadrotor.get_output_port(), monitor.get_quadrotor_state_input_port())
    builder.Connect(plant.get_state_output_port(), monitor.get_arm_state_input_port())
    builder.Connect(event_distances, monitor.get_event_distances_input_port())

    exports = {
        "quadrotor_state": quadrotor.get_output_port(),
        "thrust_and_torques": command,
        "applied_thrust_and_torques": applied_port,
        "quadrotor_external_force": observation["quadrotor_external_force"],
        "estimate": (
            estimator.get_estimate_output_port() if estimated else observation["estimate"]
        ),
        "arm_state": plant.get_state_output_port(),
        "desired_joint_state": planned_port,
        "joint_torque_command": pd_gravity.get_output_port_actuation(),
        "joint_torque": plant.get_net_actuation_output_port(),
        "tip_position": observation["tip_position"],
        "tip_to_quadrotor_distance": observation["tip_to_quadrotor_distance"],
        "scope_entry": (
            monitor.get_scope_entry_output_port()
            if planner is None
            else planner.GetOutputPort("scope_entry")
        ),
        "capture": monitor.get_capture_output_port(),
        "outcome": monitor.get_outcome_output_port(),
    }
    return BuildRecoveryDiagram(
        builder,
        scenario,
        exports,
        air_velocity=observation["air_velocity"] if v_air is not None else None,
        sensors=sensors,
        grasp_force=observation["grasp_force"] if has_grasp else None,
        scene=scene,
        quadrotor_state=quadrotor.get_output_port(),
    )
