"""Simulating a scenario: the Simulator, the logged diagram and the run.

``MakeSimulator(diagram, scenario)`` is what a user who builds a recovery
diagram and runs it needs: it applies the scenario's SimulatorConfig, sets the
context's accuracy (witness functions isolate their events to it), sets the
initial conditions and installs the divergence monitor.  ``run_scenario`` is
that plus logging, returning a RunResult.
"""

import math
import re
from dataclasses import dataclass

import numpy as np
from pydrake.geometry import Meshcat
from pydrake.systems.analysis import ApplySimulatorConfig, Simulator
from pydrake.systems.framework import Context, Diagram, DiagramBuilder, EventStatus
from pydrake.systems.primitives import LogVectorOutput, Multiplexer

from recovery_drake.model.state import (
    ArmState,
    EventState,
    JointTorque,
    QuadrotorState,
    TipPosition,
    size,
)
from recovery_drake.scenario import (
    MAX_MAGNITUDE,
    Scenario,
    ScenarioError,
    scenario_differences,
    validate_scenario,
)
from recovery_drake.systems.diagrams import (
    ARM_PLANT,
    BUILT_FROM_ATTRIBUTE,
    DIAGRAM_NAME,
    QUADROTOR,
    QUERY_OBJECT_OUTPUT,
    MakeRecoveryDiagram,
    SetInitialConditions,
)
from recovery_drake.visualization.meshcat import (
    VISUALIZER_NAME,
    AddRecoveryVisualizer,
    PrepareMeshcatScene,
    visualizer_publish_period,
)

SIMULATION_DIAGRAM_NAME = "recovery_simulation"
# Recovery-diagram outputs that a run logs, with their trajectory.csv columns.
LOGGED_OUTPUTS = {
    "quadrotor_state": QuadrotorState,
    "arm_state": ArmState,
    "tip_position": TipPosition,
    "joint_torque": JointTorque,
}
TRAJECTORY_COLUMNS = ("t",) + tuple(
    name for view in LOGGED_OUTPUTS.values() for name in view.get_fields()
)


# Past these a run is stopped as diverged.  A joint rate five times the URDF's
# velocity limit: the arm's loop has gone unstable (rad/s).
MAX_JOINT_RATE_RAD_PER_S = 50.0
# A body rate of 16 turns a second: the attitude loop has gone unstable (rad/s).
MAX_BODY_RATE_RAD_PER_S = 100.0
# Appendix 1's rows 1-3 divide by cos(theta): at theta = +-90 deg the ZYX Euler
# angles are singular and the 12-state no longer describes the attitude.
MIN_ABS_COS_PITCH = 1e-3
# The quadrotor this much farther from the rally point than it started: it has
# flown or fallen away for good (m).
MAX_EXTRA_DISTANCE_M = 100.0


class SimulationDiverged(RuntimeError):
    """The state left the model's domain (see DivergenceMonitor), or Drake failed."""


@dataclass
class RunResult:
    """One simulated run, sampled every scenario.log_period_s."""

    scenario: Scenario
    times: np.ndarray  # (N,)
    quadrotor_state: np.ndarray  # (N, 12), in N
    arm_state: np.ndarray  # (N, 6)
    tip_position: np.ndarray  # (N, 3), p_NT
    joint_torque: np.ndarray  # (N, 3), after saturation
    scope_entry_time_s: float  # NaN if the quadrotor never entered the reach
    capture_time_s: float  # NaN if never captured
    duration_s: float  # the simulated time (the last sample may be earlier)
    diagram: Diagram

    def quadrotor(self) -> QuadrotorState:
        """The quadrotor's logged state as named time series (``.z``, ``.phi``)."""
        return QuadrotorState(self.quadrotor_state.T)

    def arm(self) -> ArmState:
        """The arm's logged state as named time series (``.q1``, ``.w3``)."""
        return ArmState(self.arm_state.T)

    def trajectory_table(self) -> np.ndarray:
        """Returns the (N, 25) table of TRAJECTORY_COLUMNS."""
        return np.column_stack(
            [
                self.times,
                self.quadrotor_state,
                self.arm_state,
                self.tip_position,
                self.joint_torque,
            ]
        )


def MakeSimulationDiagram(
    scenario: Scenario, *, recovery_diagram: Diagram = None, meshcat: Meshcat = None
):
    """The recovery diagram with a logger on each of LOGGED_OUTPUTS.

    Loggers are double-only, so they live in this outer diagram and the inner
    ``recovery_system`` stays convertible.

    Args:
        scenario: a validated Scenario.
        recovery_diagram: a prebuilt recovery diagram to log; by default
            MakeRecoveryDiagram(scenario), with ``scene_graph=True`` when
            ``meshcat`` is given.
        meshcat: if given, a MeshcatVisualizer named ``meshcat_visualizer``
            draws the recovery diagram's ``query_object`` output (so a given
            recovery_diagram must then be built with ``scene_graph=True``).

    Returns:
        (diagram named ``recovery_simulation``, its VectorLogSink, whose rows
        are TRAJECTORY_COLUMNS without ``t``).
    """
    builder = DiagramBuilder()
    if recovery_diagram is None:
        recovery_diagram = MakeRecoveryDiagram(scenario, scene_graph=meshcat is not None)
    recovery = builder.AddNamedSystem(DIAGRAM_NAME, recovery_diagram)
    # One logger on a multiplexer of all logged outputs: one publish event per
    # sample instead of one per output.
    multiplexer = builder.AddNamedSystem(
        "logged_outputs", Multiplexer([size(view) for view in LOGGED_OUTPUTS.values()])
    )
    for i, name in enumerate(LOGGED_OUTPUTS):
        builder.Connect(recovery.GetOutputPort(name), multiplexer.get_input_port(i))
    logger = LogVectorOutput(
        multiplexer.get_output_port(), builder, publish_period=scenario.log_period_s
    )
    logger.set_name("trajectory_logger")
    if meshcat is not None:
        AddRecoveryVisualizer(
            builder,
            recovery.GetOutputPort(QUERY_OBJECT_OUTPUT),
            meshcat,
            visualizer_publish_period(scenario.log_period_s),
        )
    diagram = builder.Build()
    diagram.set_name(SIMULATION_DIAGRAM_NAME)
    return diagram, logger


class DivergenceMonitor:
    """A Simulator monitor that stops a run whose state left the model's domain.

    It fails on a non-finite quadrotor or arm state; at the pitch singularity
    of the Euler angles (``|cos theta| < MIN_ABS_COS_PITCH``, where Appendix 1
    is undefined); when a body rate passes MAX_BODY_RATE_RAD_PER_S or a joint
    rate MAX_JOINT_RATE_RAD_PER_S (a loop has gone unstable); and when the
    quadrotor is more than MAX_EXTRA_DISTANCE_M farther from the rally point
    than it started.  A large tilt alone is no divergence: past the thrust
    guard of eq (13b) the controller holds no altitude, but a run that starts
    tilted and rights itself is a valid run.  The reason is kept in
    ``failure`` for the caller's error message.

    Args:
        diagram: the root diagram the Simulator runs.
        recovery_diagram: the recovery diagram inside it (or the root itself).
        scenario: the scenario (rally point, initial state).
    """

    def __init__(self, diagram: Diagram, recovery_diagram: Diagram, scenario: Scenario):
        self._diagram = diagram
        self._quadrotor = recovery_diagram.GetSubsystemByName(QUADROTOR)
        self._plant = recovery_diagram.GetSubsystemByName(ARM_PLANT)
        self._rally_point = np.array(scenario.rally_point_m, dtype=float)
        start = QuadrotorState(scenario.quadrotor_initial_state.to_vector())
        initial_distance = np.linalg.norm(np.array([start.x, start.y, start.z]) - self._rally_point)
        self._max_distance = initial_distance + MAX_EXTRA_DISTANCE_M
        self.failure = None

    def _fail(self, message: str):
        self.failure = message
        # The status names the root diagram: naming a Python leaf system here
        # crashes pydrake 1.51 when the Simulator formats its message.
        return EventStatus.Failed(self._diagram, message)

    def __call__(self, root_context):
        quadrotor_context = self._quadrotor.GetMyContextFromRoot(root_context)
        x = quadrotor_context.get_continuous_state_vector().CopyToVector()
        arm = self._plant.GetPositionsAndVelocities(self._plant.GetMyContextFromRoot(root_context))
        time = root_context.get_time()
        for name, value in zip(QuadrotorState.get_fields(), x, strict=True):
            if not math.isfinite(value):
                return self._fail(f"quadrotor {name} = {value} at t = {time:.4f} s")
        for name, value in zip(ArmState.get_fields(), arm, strict=True):
            if not math.isfinite(value):
                return self._fail(f"arm {name} = {value} at t = {time:.4f} s")
        s = QuadrotorState(x)
        if abs(math.cos(s.theta)) < MIN_ABS_COS_PITCH:
            return self._fail(
                f"quadrotor pitch theta = {s.theta:.4f} rad at t = {time:.4f} s reached the "
                "Euler-angle singularity (+-90 deg), where Appendix 1 is undefined"
            )
        joints = ArmState(arm)
        for view, names, limit, what, loop in (
            (s, ("p", "q", "r"), MAX_BODY_RATE_RAD_PER_S, "quadrotor body rate", "attitude"),
            (joints, ("w1", "w2", "w3"), MAX_JOINT_RATE_RAD_PER_S, "arm", "arm"),
        ):
            for name in names:
                value = getattr(view, name)
                if abs(value) > limit:
                    return self._fail(
                        f"{what} {name} = {value:.1f} rad/s at t = {time:.4f} s exceeds "
                        f"{limit:g} rad/s: the {loop} diverged"
                    )
        distance = math.dist((s.x, s.y, s.z), self._rally_point)
        if distance > self._max_distance:
            return self._fail(
                f"quadrotor {distance:.1f} m from the rally point at t = {time:.4f} s, "
                f"{MAX_EXTRA_DISTANCE_M:g} m farther than it started: it flew away"
            )
        return EventStatus.Succeeded()


def MakeSimulator(
    diagram: Diagram,
    scenario: Scenario,
    *,
    recovery_diagram: Diagram = None,
    context: Context = None,
) -> Simulator:
    """A Simulator for a recovery diagram, configured from the scenario.

    Applies ``scenario.simulator_config`` (integrator, accuracy, step), sets the
    context's accuracy to it (witness functions need it unless the step is
    fixed), sets the scenario's initial conditions, and installs a
    DivergenceMonitor.  A plain ``simulator.AdvanceTo`` then stops a diverging
    run with Drake's RuntimeError; ``advance(simulator, t)`` raises it as one
    SimulationDiverged line instead.

    Args:
        diagram: MakeRecoveryDiagram(scenario), or a diagram that holds one
            recovery diagram among its direct subsystems (any name).
        scenario: the scenario the diagram was built from; only its initial
            state, simulator_config, duration, log period and settle tolerance
            may differ from that one.
        recovery_diagram: the recovery diagram inside ``diagram`` (found when
            None).
        context: a context of ``diagram`` to simulate (default: a new one).

    Returns:
        The Simulator, not yet initialized.

    Raises:
        ScenarioError: the scenario is invalid, or differs from the one the
            diagram was built from in a field the diagram holds.
        ValueError: ``diagram`` holds no recovery diagram, or several.
    """
    validate_scenario(scenario)
    if not isinstance(diagram, Diagram):
        raise ValueError(f"diagram must be a Drake Diagram, got {type(diagram).__name__}")
    if recovery_diagram is None:
        recovery_diagram = _find_recovery_diagram(diagram)
    built_from = getattr(recovery_diagram, BUILT_FROM_ATTRIBUTE, None)
    if built_from is not None:
        differences = scenario_differences(built_from, scenario, ignore=_SIMULATION_FIELDS)
        if differences:
            raise ScenarioError(
                "the scenario differs from the one the diagram was built from in "
                f"{', '.join(differences)}: build the diagram from this scenario"
            )
    simulator = Simulator(diagram, context) if context is not None else Simulator(diagram)
    ApplySimulatorConfig(scenario.simulator_config, simulator)
    root_context = simulator.get_mutable_context()
    root_context.SetAccuracy(scenario.simulator_config.accuracy)
    SetInitialConditions(
        recovery_diagram, recovery_diagram.GetMyMutableContextFromRoot(root_context), scenario
    )
    simulator.set_monitor(DivergenceMonitor(diagram, recovery_diagram, scenario))
    return simulator


# Scenario fields that MakeSimulator applies itself (the rest live in the diagram).
_SIMULATION_FIELDS = (
    "quadrotor_initial_state",
    "arm_initial_positions_rad",
    "arm_initial_velocities_rad_per_s",
    "simulator_config",
    "duration_s",
    "log_period_s",
    "settle_tolerance_m",
)


def _is_recovery_diagram(system) -> bool:
    return (
        isinstance(system, Diagram)
        and system.HasSubsystemNamed(QUADROTOR)
        and system.HasSubsystemNamed(ARM_PLANT)
    )


def _find_recovery_diagram(diagram: Diagram) -> Diagram:
    """The recovery diagram: ``diagram`` itself, or its one direct subsystem that is one."""
    if _is_recovery_diagram(diagram):
        return diagram
    found = [system for system in diagram.GetSystems() if _is_recovery_diagram(system)]
    if len(found) != 1:
        raise ValueError(
            f"diagram {diagram.get_name()!r} holds {len(found)} recovery diagrams "
            "(MakeRecoveryDiagram) among its subsystems; pass recovery_diagram="
        )
    return found[0]


def check_duration(duration_s, scenario: Scenario) -> float:
    """A run's duration as a float, between one log period and MAX_MAGNITUDE s.

    Raises:
        ScenarioError: naming the duration and the bound.
    """
    try:
        duration = float(duration_s)
    except (TypeError, ValueError):
        message = f"the duration must be a number of seconds, got {duration_s!r}"
        raise ScenarioError(message) from None
    if not math.isfinite(duration) or duration > MAX_MAGNITUDE:
        raise ScenarioError(
            f"the duration must be a finite number of seconds up to {MAX_MAGNITUDE:g}, "
            f"got {duration_s!r}"
        )
    if not duration >= scenario.log_period_s:
        raise ScenarioError(
            f"the duration {duration:g} s is shorter than log_period_s = "
            f"{scenario.log_period_s:g} s"
        )
    return duration


# How Drake's Simulator quotes a monitor's EventStatus message.
_MONITOR_MESSAGE = re.compile(r'because .*? failed with message: "(.*)"')


def advance(simulator: Simulator, duration_s: float) -> None:
    """Initializes a MakeSimulator Simulator and advances it to ``duration_s``.

    Raises:
        SimulationDiverged: naming the time and the quantity, for the divergence
            monitor's reasons and Drake's own failures (e.g. the integrator's
            step size underflowing).
    """
    context = simulator.get_context()
    try:
        simulator.Initialize()
        simulator.AdvanceTo(duration_s)
    except RuntimeError as error:
        text = " ".join(str(error).split())
        # A monitor's failure reaches Python inside Drake's message.
        reason = _MONITOR_MESSAGE.search(text)
        if reason is not None:
            raise SimulationDiverged(reason.group(1)) from None
        first_line = str(error).strip().splitlines()[0]
        raise SimulationDiverged(
            f"simulation failed at t = {context.get_time():.4f} s: {first_line}"
        ) from None


def event_times(recovery_diagram: Diagram, context: Context) -> tuple:
    """(scope_entry_time_s, capture_time_s) from the exported event ports.

    Either is NaN if it has not happened.  ``context`` is the recovery
    diagram's own context (``GetMyContextFromRoot``).
    """
    entry = EventState(recovery_diagram.GetOutputPort("scope_entry").Eval(context))
    capture = EventState(recovery_diagram.GetOutputPort("capture").Eval(context))
    return float(entry.time), float(capture.time)


def run_scenario(
    scenario: Scenario,
    duration_s: float = None,
    *,
    meshcat: Meshcat = None,
    realtime_rate: float = None,
) -> RunResult:
    """Simulates a scenario with its SimulatorConfig and logs it.

    Args:
        scenario: a Scenario (validated here).
        duration_s: overrides scenario.duration_s.
        meshcat: if given, the run is drawn in this Meshcat as it goes and
            recorded into its animation, which is published when the run
            ends (then ``meshcat.StaticHtml()`` holds the whole animation).
            The camera is set to frame the scene (PrepareMeshcatScene).
        realtime_rate: overrides the SimulatorConfig's target_realtime_rate
            (e.g. 1.0 to watch a run live).

    Raises:
        ScenarioError: the scenario is invalid, or the duration is shorter than
            one log period.
        SimulationDiverged: naming the time and the quantity.
    """
    validate_scenario(scenario)
    duration = check_duration(scenario.duration_s if duration_s is None else duration_s, scenario)
    diagram, logger = MakeSimulationDiagram(scenario, meshcat=meshcat)
    recovery = diagram.GetSubsystemByName(DIAGRAM_NAME)
    simulator = MakeSimulator(diagram, scenario, recovery_diagram=recovery)
    if realtime_rate is not None:
        simulator.set_target_realtime_rate(realtime_rate)
    context = simulator.get_mutable_context()
    visualizer = None
    if meshcat is not None:
        PrepareMeshcatScene(meshcat, scenario)
        visualizer = diagram.GetSubsystemByName(VISUALIZER_NAME)
        visualizer.DeleteRecording()
        visualizer.StartRecording()
    try:
        advance(simulator, duration)
    finally:
        if visualizer is not None:
            # Published even when a run stops early: the replay shows how.
            visualizer.StopRecording()
            visualizer.PublishRecording()
    log = logger.FindLog(context)
    blocks = np.split(log.data(), np.cumsum([size(v) for v in LOGGED_OUTPUTS.values()])[:-1])
    logged = dict(zip(LOGGED_OUTPUTS, (block.T for block in blocks), strict=True))
    entry_time, capture_time = event_times(recovery, recovery.GetMyContextFromRoot(context))
    return RunResult(
        scenario=scenario,
        times=log.sample_times(),
        quadrotor_state=logged["quadrotor_state"],
        arm_state=logged["arm_state"],
        tip_position=logged["tip_position"],
        joint_torque=logged["joint_torque"],
        scope_entry_time_s=entry_time,
        capture_time_s=capture_time,
        duration_s=duration,
        diagram=diagram,
    )
