"""Running a scenario: the logged diagram, the run and its RunResult.

``run_scenario`` is MakeSimulator (systems/simulator.py) on the recovery diagram
with a logger, returning the logged trajectories and the event times.
"""

import collections
import dataclasses
import math
from dataclasses import dataclass

import numpy as np
from pydrake.geometry import Meshcat
from pydrake.systems.framework import Diagram, DiagramBuilder
from pydrake.systems.primitives import LogVectorOutput, Multiplexer

from recovery_drake.model.state import (
    POSITION,
    AirVelocity,
    ArmState,
    Estimate,
    EventState,
    ExternalForce,
    GraspForce,
    JointTorque,
    JointTorqueCommand,
    OutcomeState,
    QuadrotorInput,
    QuadrotorState,
    SatelliteMeasurement,
    ThrustCommand,
    TipPosition,
    VisionMeasurement,
    size,
)
from recovery_drake.scenario import (
    Scenario,
    ScenarioError,
    scenario_to_yaml,
    validate_scenario,
)
from recovery_drake.scenario.validation import is_factory_path
from recovery_drake.systems.diagrams import (
    OPTIONAL_OUTPUTS,
    QUERY_OBJECT_OUTPUT,
    MakeRecoveryDiagram,
)
from recovery_drake.systems.divergence import DIVERGENCE_REASONS, SimulationDiverged
from recovery_drake.systems.fused import (
    MakeFusedRecoveryDiagram,
    fused_canonical,
    fused_leaves_out,
)
from recovery_drake.systems.names import RECOVERY_DIAGRAM, SIMULATION_DIAGRAM, TRAJECTORY_LOGGER
from recovery_drake.systems.outcome import DIVERGED, outcome_name
from recovery_drake.systems.simulator import (
    LOG_PERIOD_ATTRIBUTE,
    SIMULATION_FIELDS,
    MakeSimulator,
    advance,
    check_duration,
    check_wall_time,
    event_times,
    grasp_lost_port,
    state_at_capture,
    trajectory_samples,
)
from recovery_drake.visualization.meshcat import (
    VISUALIZER_NAME,
    AddGraspMarkers,
    AddRecoveryVisualizer,
    AddWindArrow,
    PrepareMeshcatScene,
    visualizer_publish_period,
)

# Recovery-diagram outputs that a run logs, with their trajectory.csv columns.
LOGGED_OUTPUTS = {
    "quadrotor_state": QuadrotorState,
    "arm_state": ArmState,
    "tip_position": TipPosition,
    "joint_torque": JointTorque,
    "thrust_and_torques": ThrustCommand,
    "applied_thrust_and_torques": QuadrotorInput,
    "joint_torque_command": JointTorqueCommand,
    "air_velocity": AirVelocity,
    "quadrotor_external_force": ExternalForce,
    "estimate": Estimate,
    "satellite_measurement": SatelliteMeasurement,
    "vision_measurement": VisionMeasurement,
    "grasp_force": GraspForce,
}
# Logged outputs that a recovery diagram without their model does not export,
# logged as zeros: without an air model the air is still (validation refuses a
# wind or a carrier speed without drag); without sensors no measurement is
# valid; without a gripper it pulls with no force.
ZERO_WITHOUT_MODEL = tuple(OPTIONAL_OUTPUTS)
TRAJECTORY_COLUMNS = ("t",) + tuple(
    name for view in LOGGED_OUTPUTS.values() for name in view.get_fields()
)


def _units(names, unit, frame, what):
    return {name: {"unit": unit, "frame": frame, "what": what} for name in names}


# Every trajectory column's unit, the frame its vector is expressed in
# (model/frames.py: N the carrier's NED frame, B the quadrotor's body, A the
# arm's base; "-" for a scalar) and what it is: trajectory.units.json and
# RunResult.to_dataframe().attrs["units"].
COLUMN_UNITS = {
    **_units(["t"], "s", "-", "time"),
    **_units(["phi", "theta", "psi"], "rad", "N", "ZYX Euler angles of B in N"),
    **_units(["p", "q", "r"], "rad/s", "B", "body rates"),
    **_units(["x", "y", "z"], "m", "N", "quadrotor centre of mass p_NQ"),
    **_units(["vx", "vy", "vz"], "m/s", "N", "quadrotor velocity"),
    **_units(["q1", "q2", "q3"], "rad", "-", "joint angles"),
    **_units(["w1", "w2", "w3"], "rad/s", "-", "joint rates"),
    **_units(["tip_x", "tip_y", "tip_z"], "m", "N", "arm tip p_NT"),
    **_units(["tau1", "tau2", "tau3"], "N m", "-", "joint torques applied, after the limits"),
    **_units(["F_cmd"], "N", "B", "commanded total thrust, along -z_B"),
    **_units(["tau_x_cmd", "tau_y_cmd", "tau_z_cmd"], "N m", "B", "commanded body torques"),
    **_units(["F"], "N", "B", "total thrust on the quadrotor, after the rotors"),
    **_units(["tau_x", "tau_y", "tau_z"], "N m", "B", "body torques, after the rotors"),
    **_units(["tau1_cmd", "tau2_cmd", "tau3_cmd"], "N m", "-", "eq 11's joint torque command"),
    **_units(["v_air_x", "v_air_y", "v_air_z"], "m/s", "N", "the air's velocity through N"),
    **_units(
        ["f_ext_x", "f_ext_y", "f_ext_z"],
        "N",
        "N",
        "force of the air and the carrier on the quadrotor (not the gripper's)",
    ),
    **_units(["x_est", "y_est", "z_est"], "m", "N", "estimated position"),
    **_units(["vx_est", "vy_est", "vz_est"], "m/s", "N", "estimated velocity"),
    **_units(["bx_est", "by_est", "bz_est"], "m/s^2", "N", "estimated acceleration bias"),
    **_units(["sigma_x", "sigma_y", "sigma_z"], "m", "N", "position standard deviation"),
    **_units(["sigma_vx", "sigma_vy", "sigma_vz"], "m/s", "N", "velocity standard deviation"),
    **_units(["sigma_bx", "sigma_by", "sigma_bz"], "m/s^2", "N", "bias standard deviation"),
    **_units(["sat_x", "sat_y", "sat_z"], "m", "N", "satellite fix delivered by the row"),
    **_units(["sat_time"], "s", "-", "when the satellite fix was taken"),
    **_units(["sat_valid"], "1", "-", "1 for a real fix, 0 before the first"),
    **_units(["vis_x", "vis_y", "vis_z"], "m", "N", "camera sample delivered by the row"),
    **_units(["vis_time"], "s", "-", "when the camera sample was taken"),
    **_units(["vis_valid"], "1", "-", "1 for a sample within the camera's range"),
    **_units(["f_grasp_x", "f_grasp_y", "f_grasp_z"], "N", "N", "the gripper's force on it"),
}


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
    # Every one of LOGGED_OUTPUTS by name, (N, size) each.
    signals: dict = None
    # OUTCOMES (systems/outcome.py): "captured", "missed" or "diverged".
    outcome: str = "missed"
    # Why the run stopped early (the divergence's one-line message), or None;
    # a run captured before it diverged keeps its outcome "captured".
    divergence: str = None
    # The divergence's DIVERGENCE_REASONS entry, or None.
    divergence_reason: str = None
    # With a gripper, the time its grasp broke (NaN if it held or never closed).
    grasp_lost_time_s: float = math.nan
    # [time, quadrotor 12-state, arm [q, w]] at the capture itself (the step
    # its event fired at; None without a capture): what the summary says of
    # the capture comes from it, not from the nearest logged row.
    state_at_capture: np.ndarray = None

    def quadrotor(self) -> QuadrotorState:
        """The quadrotor's logged state as named time series (``.z``, ``.phi``)."""
        return QuadrotorState(self.quadrotor_state.T)

    def arm(self) -> ArmState:
        """The arm's logged state as named time series (``.q1``, ``.w3``)."""
        return ArmState(self.arm_state.T)

    def trajectory_table(self) -> np.ndarray:
        """Returns the (N, len(TRAJECTORY_COLUMNS)) table of TRAJECTORY_COLUMNS."""
        return np.column_stack([self.times, *(self.signals[name] for name in LOGGED_OUTPUTS)])

    def to_dataframe(self):
        """The trajectory as a pandas DataFrame: trajectory.csv's columns
        (TRAJECTORY_COLUMNS, ``t`` first), one row per logged instant, with
        each column's unit, frame and meaning in ``.attrs["units"]``
        (COLUMN_UNITS)."""
        import pandas

        frame = pandas.DataFrame(self.trajectory_table(), columns=list(TRAJECTORY_COLUMNS))
        frame.attrs["units"] = {name: dict(COLUMN_UNITS[name]) for name in TRAJECTORY_COLUMNS}
        return frame


def MakeSimulationDiagram(
    scenario: Scenario, *, recovery_diagram: Diagram = None, meshcat: Meshcat = None
):
    """The recovery diagram with a logger on each of LOGGED_OUTPUTS.

    Loggers are double-only, so they live in this outer diagram and the inner
    ``recovery_system`` stays convertible.

    Args:
        scenario: a validated Scenario.
        recovery_diagram: a prebuilt recovery diagram to log; by default
            MakeRunDiagram(scenario), with ``scene_graph=True`` when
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
        recovery_diagram = MakeRunDiagram(scenario, scene_graph=meshcat is not None)
    recovery = builder.AddNamedSystem(RECOVERY_DIAGRAM, recovery_diagram)
    # One logger on a multiplexer of all logged outputs: one publish event per
    # sample instead of one per output.  An output without its model is not
    # logged: its columns are zeros (_logged_blocks).
    names = _logged_names(recovery)
    multiplexer = builder.AddNamedSystem(
        "logged_outputs", Multiplexer([size(LOGGED_OUTPUTS[name]) for name in names])
    )
    for i, name in enumerate(names):
        builder.Connect(recovery.GetOutputPort(name), multiplexer.get_input_port(i))
    logger = LogVectorOutput(
        multiplexer.get_output_port(), builder, publish_period=scenario.log_period_s
    )
    logger.set_name(TRAJECTORY_LOGGER)
    # advance records its rows after each instant's updates (trajectory_samples).
    setattr(logger, LOG_PERIOD_ATTRIBUTE, scenario.log_period_s)
    if meshcat is not None:
        AddRecoveryVisualizer(
            builder,
            recovery.GetOutputPort(QUERY_OBJECT_OUTPUT),
            meshcat,
            visualizer_publish_period(scenario.log_period_s),
        )
    diagram = builder.Build()
    diagram.set_name(SIMULATION_DIAGRAM)
    return diagram, logger


def uses_fused_build(scenario: Scenario) -> bool:
    """Whether a run of the scenario builds the fused diagram (MakeRunDiagram)."""
    return scenario.systems == "fused" and not fused_leaves_out(scenario)


def MakeRunDiagram(scenario: Scenario, *, scene_graph: bool = False) -> Diagram:
    """The recovery diagram a run simulates: with ``systems: fused`` the fused
    build (systems/fused.py) where it covers the scenario's models, else
    MakeRecoveryDiagram's named systems (the same numbers)."""
    if uses_fused_build(scenario):
        return MakeFusedRecoveryDiagram(scenario, scene_graph=scene_graph)
    return MakeRecoveryDiagram(scenario, scene_graph=scene_graph)


def is_user_strategy(scenario: Scenario) -> bool:
    """Whether the scenario's planner or controller is a user's ``module:factory``."""
    return is_factory_path(scenario.arm_planner) or is_factory_path(scenario.quadrotor_controller)


class DiagramCache:
    """Simulation diagrams kept for reuse, by the structure of their scenario.

    Two scenarios that differ only in SIMULATION_FIELDS (the initial state,
    the random seed, the integrator, the duration ...) run on one diagram,
    each in a fresh Context: MakeSimulator applies those fields to the
    Context.  A sweep keeps one per worker process (sweep/engine.py): in
    pydrake 1.51 a diagram that holds a Python LeafSystem is never freed, so
    building one per sample grew a worker by megabytes a sample; reused, it
    grows by the Context alone.  The ``size`` most recently used structures
    are kept.
    """

    def __init__(self, size: int = 4):
        if not (isinstance(size, int) and size >= 1):
            raise ValueError(f"size must be a whole number of at least 1, got {size!r}")
        self._size = size
        self._entries = collections.OrderedDict()
        self.builds = 0

    @staticmethod
    def structure(scenario: Scenario) -> str:
        """The scenario's YAML with its SIMULATION_FIELDS at their defaults, but
        for log_period_s, which the logger of the simulation diagram holds."""
        defaults = Scenario()
        applied = [name for name in SIMULATION_FIELDS if name != "log_period_s"]
        fixed = dataclasses.replace(scenario, **{name: getattr(defaults, name) for name in applied})
        if uses_fused_build(scenario):
            # And the quantities a fused diagram holds as Context values.
            fixed = fused_canonical(fixed)
        return scenario_to_yaml(fixed)

    def get(self, scenario: Scenario):
        """(diagram, logger) of MakeSimulationDiagram for this scenario's structure.

        A user's strategy (``arm_planner`` or ``quadrotor_controller`` as
        ``module:factory``) gets the whole scenario, its start and seed
        included, and may build them in: its diagrams are built every time.
        """
        if is_user_strategy(scenario):
            self.builds += 1
            return MakeSimulationDiagram(scenario)
        key = self.structure(scenario)
        entry = self._entries.get(key)
        if entry is None:
            entry = MakeSimulationDiagram(scenario)
            self.builds += 1
            self._entries[key] = entry
            while len(self._entries) > self._size:
                self._entries.popitem(last=False)
        self._entries.move_to_end(key)
        return entry

    def __len__(self) -> int:
        return len(self._entries)


def _logged_names(recovery: Diagram) -> list:
    """The LOGGED_OUTPUTS a recovery diagram exports: all but those of absent models."""
    names = [name for name in LOGGED_OUTPUTS if recovery.HasOutputPort(name)]
    for name in LOGGED_OUTPUTS:
        if name not in names and name not in ZERO_WITHOUT_MODEL:
            raise ValueError(f"the recovery diagram has no output {name!r} to log")
    return names


def _logged_blocks(log, recovery: Diagram) -> tuple:
    """(times, blocks): the logger's instants (trajectory_samples: after each
    instant's updates) and its rows split into LOGGED_OUTPUTS by name, (N,
    size) each; zeros for the outputs of models the diagram does not hold."""
    names = _logged_names(recovery)
    times, data = trajectory_samples(log)
    blocks = np.split(data, np.cumsum([size(LOGGED_OUTPUTS[n]) for n in names])[:-1])
    logged = dict(zip(names, (block.T for block in blocks), strict=True))
    return times, {
        name: logged[name] if name in logged else np.zeros((times.size, size(view)))
        for name, view in LOGGED_OUTPUTS.items()
    }


def _is_real(value) -> bool:
    return isinstance(value, (int, float, np.integer, np.floating)) and not isinstance(value, bool)


def _grasp_lost_time(recovery: Diagram, recovery_context) -> float:
    """When the recovery diagram's grasp broke (NaN: no gripper, or it held)."""
    port = grasp_lost_port(recovery)
    if port is None:
        return math.nan
    system = port.get_system()
    lost = EventState(port.Eval(recovery.GetSubsystemContext(system, recovery_context)))
    return float(lost.time) if lost.fired > 0.5 else math.nan


class RunFailedAtOnce(ScenarioError):
    """A system failed in the run's first calculation, before anything was logged
    (a user's strategy that raises or returns NaN): one line, naming the field."""


def _strategy_fields(scenario: Scenario) -> str:
    """``"field 'module:factory': "`` for each strategy given as a factory path."""
    named = [
        f"{field} {getattr(scenario, field)!r}"
        for field in ("arm_planner", "quadrotor_controller")
        if ":" in getattr(scenario, field)
    ]
    return "".join(f"{n}: " for n in named)


def run_scenario(
    scenario: Scenario,
    duration_s: float = None,
    *,
    meshcat: Meshcat = None,
    realtime_rate: float = None,
    max_wall_time_s: float = None,
    progress: bool = False,
    stop_at_capture: bool = False,
    diagram_cache: DiagramCache = None,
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
        max_wall_time_s: stop with WallTimeExceeded once the run has taken
            this long in wall-clock time (None: no limit).
        progress: a progress bar on stderr once the run has taken 2 s, when
            stderr is a terminal.
        stop_at_capture: end the run once its outcome is decided
            (MakeSimulator): captured, or with a gripper held and stowed
            (without turbulence); its log up to there is the whole run's.
        diagram_cache: take the diagram from this DiagramCache (built there
            once per structure) instead of building one; not with meshcat.

    Raises:
        ScenarioError: the scenario is invalid, or the duration is shorter than
            one log period.
        WallTimeExceeded: the run took longer than ``max_wall_time_s``.

    A run whose state leaves the model's domain (systems/divergence.py) is
    an outcome, not an error: it stops there and the result, logged up to
    that time, has ``outcome == "diverged"`` (unless the capture came first)
    and the reason in ``divergence``.
    """
    validate_scenario(scenario)
    duration = check_duration(scenario.duration_s if duration_s is None else duration_s, scenario)
    check_wall_time(max_wall_time_s)
    if meshcat is not None and not isinstance(meshcat, Meshcat):
        raise ScenarioError(f"meshcat must be a pydrake Meshcat or None, got {meshcat!r}")
    if realtime_rate is not None:
        rate = realtime_rate if _is_real(realtime_rate) else math.nan
        if not (math.isfinite(rate) and rate >= 0):
            raise ScenarioError(
                f"realtime_rate must be a non-negative finite number or None, got {realtime_rate!r}"
            )
    if diagram_cache is not None and not isinstance(diagram_cache, DiagramCache):
        raise ScenarioError(f"diagram_cache must be a DiagramCache or None, got {diagram_cache!r}")
    if diagram_cache is not None and meshcat is not None:
        raise ScenarioError(
            "diagram_cache and meshcat cannot be combined: a drawn run builds its own"
        )
    if diagram_cache is not None:
        diagram, logger = diagram_cache.get(scenario)
    else:
        diagram, logger = MakeSimulationDiagram(scenario, meshcat=meshcat)
    recovery = diagram.GetSubsystemByName(RECOVERY_DIAGRAM)
    simulator = MakeSimulator(
        diagram, scenario, recovery_diagram=recovery, stop_at_capture=stop_at_capture
    )
    if realtime_rate is not None:
        simulator.set_target_realtime_rate(realtime_rate)
    context = simulator.get_mutable_context()
    visualizer = None
    if meshcat is not None:
        PrepareMeshcatScene(meshcat, scenario)
        visualizer = diagram.GetSubsystemByName(VISUALIZER_NAME)
        visualizer.DeleteRecording()
        visualizer.StartRecording()
    stopped = None
    try:
        advance(simulator, duration, max_wall_time_s=max_wall_time_s, progress=progress)
    except SimulationDiverged as error:
        stopped = str(error)
    finally:
        if visualizer is not None:
            # Published even when a run stops early: the replay shows how.
            visualizer.StopRecording()
            if recovery.HasOutputPort("air_velocity"):
                times, blocks = _logged_blocks(logger.FindLog(context), recovery)
                AddWindArrow(
                    meshcat,
                    visualizer.get_mutable_recording(),
                    times,
                    blocks["quadrotor_state"][:, POSITION],
                    blocks["air_velocity"],
                    visualizer_publish_period(scenario.log_period_s),
                )
            if grasp_lost_port(recovery) is not None:
                times, blocks = _logged_blocks(logger.FindLog(context), recovery)
                recovery_context = recovery.GetMyContextFromRoot(context)
                AddGraspMarkers(
                    meshcat,
                    visualizer.get_mutable_recording(),
                    times,
                    blocks["tip_position"],
                    blocks["quadrotor_state"][:, POSITION],
                    scenario.capture_radius_m,
                    event_times(recovery, recovery_context)[1],
                    _grasp_lost_time(recovery, recovery_context),
                    visualizer_publish_period(scenario.log_period_s),
                )
            visualizer.PublishRecording()
    log = logger.FindLog(context)
    if stopped is not None and log.num_samples() == 0:
        # A system failed in its first calculation (a user's strategy that
        # raises, or returns NaN): there is no run to summarize.
        raise RunFailedAtOnce(f"{_strategy_fields(scenario)}the run failed at once: {stopped}")
    times, logged = _logged_blocks(log, recovery)
    recovery_context = recovery.GetMyContextFromRoot(context)
    entry_time, capture_time = event_times(recovery, recovery_context)
    outcome = OutcomeState(recovery.GetOutputPort("outcome").Eval(recovery_context))
    reason = None
    if stopped is not None:
        # A Drake failure (a step-size underflow) leaves a state in the domain.
        reason = (
            DIVERGENCE_REASONS[int(outcome.reason)]
            if outcome.code == DIVERGED
            else "simulation_failed"
        )
        duration = context.get_time()
    if stopped is None:
        # Earlier than asked when stopped at the capture.
        duration = min(duration, context.get_time())
    lost_time = _grasp_lost_time(recovery, recovery_context)
    name = outcome_name(outcome.code)
    if stopped is not None and name == "missed":
        name = "diverged"
    return RunResult(
        scenario=scenario,
        times=times,
        quadrotor_state=logged["quadrotor_state"],
        arm_state=logged["arm_state"],
        tip_position=logged["tip_position"],
        joint_torque=logged["joint_torque"],
        scope_entry_time_s=entry_time,
        capture_time_s=capture_time,
        duration_s=duration,
        diagram=diagram,
        signals=logged,
        outcome=name,
        divergence=stopped,
        divergence_reason=reason,
        grasp_lost_time_s=lost_time,
        state_at_capture=state_at_capture(simulator),
    )
