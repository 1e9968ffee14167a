"""Simulating a scenario: the logged diagram, the run, and its summary."""

import math
from dataclasses import dataclass

import numpy as np
from pydrake.geometry import Meshcat
from pydrake.systems.analysis import ApplySimulatorConfig, Simulator
from pydrake.systems.framework import Diagram, DiagramBuilder, EventStatus
from pydrake.systems.primitives import LogVectorOutput, Multiplexer

from recovery_drake.recovery_diagram import (
    QUERY_OBJECT_OUTPUT,
    MakeRecoveryDiagram,
    SetInitialConditions,
)
from recovery_drake.scenario import Scenario, ScenarioError
from recovery_drake.visualization import (
    VISUALIZER_NAME,
    AddRecoveryVisualizer,
    PrepareMeshcatScene,
    visualizer_publish_period,
)

SIMULATION_DIAGRAM_NAME = "recovery_simulation"
# Recovery-diagram outputs that a run logs, with their trajectory.csv columns.
LOGGED_OUTPUTS = {
    "quadrotor_state": (
        "phi", "theta", "psi", "p", "q", "r", "x", "y", "z", "vx", "vy", "vz",
    ),
    "arm_state": ("q1", "q2", "q3", "w1", "w2", "w3"),
    "tip_position": ("tip_x", "tip_y", "tip_z"),
    "joint_torque": ("tau1", "tau2", "tau3"),
}  # fmt: skip
TRAJECTORY_COLUMNS = ("t",) + tuple(c for cols in LOGGED_OUTPUTS.values() for c in cols)


# A joint rate past which a run is stopped as diverged (rad/s).
MAX_JOINT_RATE_RAD_PER_S = 50.0


class SimulationDiverged(RuntimeError):
    """The state left the model's domain (NaN, or tilted past the thrust guard)."""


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
    recovery = builder.AddNamedSystem("recovery_system", recovery_diagram)
    # One logger on a multiplexer of all logged outputs: one publish event per
    # sample instead of one per output.
    multiplexer = builder.AddNamedSystem(
        "logged_outputs", Multiplexer([len(columns) for columns in LOGGED_OUTPUTS.values()])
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


class _DivergenceMonitor:
    """A Simulator monitor that stops a run whose state left the model's domain.

    It fails on a non-finite quadrotor or arm state, when the attitude
    passes the thrust guard of eq (13b) (cos(phi) cos(theta) < min_cos_tilt),
    and when a joint spins faster than MAX_JOINT_RATE_RAD_PER_S (five times the
    URDF's velocity limit: the arm's loop has gone unstable).  The reason is
    kept in ``failure`` for the caller's error message.
    """

    def __init__(self, diagram: Diagram, scenario: Scenario):
        recovery = diagram.GetSubsystemByName("recovery_system")
        self._diagram = diagram
        self._quadrotor = recovery.GetSubsystemByName("quadrotor")
        self._plant = recovery.GetSubsystemByName("arm_plant")
        self._min_cos_tilt = scenario.cascade_gains.min_cos_tilt
        self.failure = None

    def _fail(self, message: str):
        self.failure = message
        # The status names the root diagram: naming a Python leaf system here
        # crashes pydrake 1.51 when the Simulator formats its message.
        return EventStatus.Failed(self._diagram, message)

    def __call__(self, root_context):
        x = self._quadrotor.GetMyContextFromRoot(root_context).get_continuous_state_vector()
        x = x.CopyToVector()
        arm = self._plant.GetPositionsAndVelocities(self._plant.GetMyContextFromRoot(root_context))
        time = root_context.get_time()
        for name, value in zip(LOGGED_OUTPUTS["quadrotor_state"], x, strict=True):
            if not math.isfinite(value):
                return self._fail(f"quadrotor {name} = {value} at t = {time:.4f} s")
        for name, value in zip(LOGGED_OUTPUTS["arm_state"], arm, strict=True):
            if not math.isfinite(value):
                return self._fail(f"arm {name} = {value} at t = {time:.4f} s")
        for name, value in zip(LOGGED_OUTPUTS["arm_state"][3:], arm[3:], strict=True):
            if abs(value) > MAX_JOINT_RATE_RAD_PER_S:
                return self._fail(
                    f"arm {name} = {value:.1f} rad/s at t = {time:.4f} s exceeds "
                    f"{MAX_JOINT_RATE_RAD_PER_S:g} rad/s: the arm diverged"
                )
        cos_tilt = math.cos(x[0]) * math.cos(x[1])
        if cos_tilt < self._min_cos_tilt:
            return self._fail(
                f"quadrotor tilted past the thrust guard at t = {time:.4f} s: "
                f"cos(phi) cos(theta) = {cos_tilt:.4f} < min_cos_tilt = {self._min_cos_tilt}"
            )
        return EventStatus.Succeeded()


def run_scenario(
    scenario: Scenario,
    duration_s: float = None,
    *,
    meshcat: Meshcat = None,
    realtime_rate: float = None,
) -> RunResult:
    """Simulates a scenario with its SimulatorConfig and logs it.

    Args:
        scenario: a validated Scenario.
        duration_s: overrides scenario.duration_s.
        meshcat: if given, the run is drawn in this Meshcat as it goes and
            recorded into its animation, which is published when the run
            ends (then ``meshcat.StaticHtml()`` holds the whole animation).
            The camera is set to frame the scene (PrepareMeshcatScene).
        realtime_rate: overrides the SimulatorConfig's target_realtime_rate
            (e.g. 1.0 to watch a run live).

    Raises:
        ScenarioError: the duration is shorter than one log period.
        SimulationDiverged: naming the time and the quantity.
    """
    duration = scenario.duration_s if duration_s is None else float(duration_s)
    if not duration >= scenario.log_period_s:
        raise ScenarioError(
            f"the duration {duration:g} s is shorter than log_period_s = "
            f"{scenario.log_period_s:g} s"
        )
    diagram, logger = MakeSimulationDiagram(scenario, meshcat=meshcat)
    recovery = diagram.GetSubsystemByName("recovery_system")
    simulator = Simulator(diagram)
    ApplySimulatorConfig(scenario.simulator_config, simulator)
    if realtime_rate is not None:
        simulator.set_target_realtime_rate(realtime_rate)
    context = simulator.get_mutable_context()
    # Witness functions isolate their event times to the context's accuracy.
    context.SetAccuracy(scenario.simulator_config.accuracy)
    SetInitialConditions(recovery, recovery.GetMyMutableContextFromRoot(context), scenario)
    monitor = _DivergenceMonitor(diagram, scenario)
    simulator.set_monitor(monitor)
    visualizer = None
    if meshcat is not None:
        PrepareMeshcatScene(meshcat, scenario)
        visualizer = diagram.GetSubsystemByName(VISUALIZER_NAME)
        visualizer.DeleteRecording()
        visualizer.StartRecording()
    try:
        simulator.Initialize()
        simulator.AdvanceTo(duration)
    except RuntimeError as error:
        if monitor.failure is not None:
            raise SimulationDiverged(monitor.failure) from None
        # Drake's own failures (e.g. the integrator's step size underflowing).
        first_line = str(error).strip().splitlines()[0]
        raise SimulationDiverged(
            f"simulation failed at t = {context.get_time():.4f} s: {first_line}"
        ) from None
    finally:
        if visualizer is not None:
            # Published even when a run stops early: the replay shows how.
            visualizer.StopRecording()
            visualizer.PublishRecording()
    log = logger.FindLog(context)
    data = log.data().T
    planner = recovery.GetSubsystemByName("ik_planner")
    monitor = recovery.GetSubsystemByName("capture_monitor")
    _, entry_time = planner.engagement(planner.GetMyContextFromRoot(context))
    _, capture_time = monitor.capture(monitor.GetMyContextFromRoot(context))
    return RunResult(
        scenario=scenario,
        times=log.sample_times(),
        quadrotor_state=data[:, 0:12],
        arm_state=data[:, 12:18],
        tip_position=data[:, 18:21],
        joint_torque=data[:, 21:24],
        scope_entry_time_s=float(entry_time),
        capture_time_s=float(capture_time),
        duration_s=duration,
        diagram=diagram,
    )


def settle_time(times: np.ndarray, error: np.ndarray, tolerance: float) -> float:
    """First sample time after which ``error`` stays below ``tolerance``.

    Returns NaN if the error is above the tolerance at the last sample.
    """
    outside = np.flatnonzero(error >= tolerance)
    if outside.size == 0:
        return float(times[0])
    if outside[-1] == len(times) - 1:
        return math.nan
    return float(times[outside[-1] + 1])


def summarize(result: RunResult) -> dict:
    """The run's key figures (each defined in the README)."""
    scenario = result.scenario
    position = result.quadrotor_state[:, 6:9]
    quad_error = np.linalg.norm(position - np.array(scenario.rally_point_m), axis=1)
    tip_error = np.linalg.norm(result.tip_position - position, axis=1)
    tolerance = scenario.settle_tolerance_m

    def number(value):
        return None if not math.isfinite(value) else round(float(value), 6)

    return {
        "scope_entry_time_s": number(result.scope_entry_time_s),
        "capture_time_s": number(result.capture_time_s),
        "quad_settle_time_s": number(settle_time(result.times, quad_error, tolerance)),
        "tip_converged_time_s": number(settle_time(result.times, tip_error, tolerance)),
        "tip_converged_1mm_time_s": number(settle_time(result.times, tip_error, 0.001)),
        "final_tip_error_m": number(tip_error[-1]),
        "final_quad_error_m": number(quad_error[-1]),
        "max_abs_joint_torque_Nm": [number(v) for v in np.max(np.abs(result.joint_torque), axis=0)],
        "settle_tolerance_m": tolerance,
        "capture_radius_m": scenario.capture_radius_m,
        "duration_s": number(result.duration_s),
        "horizontal_model": scenario.horizontal_model,
    }
