"""MakeSimulator: a Simulator configured from a scenario, and advancing it.

``MakeSimulator(diagram, scenario)`` is what a user who builds a recovery
diagram and runs it needs: it applies the scenario's SimulatorConfig, sets the
context's accuracy (witness functions isolate their events to it), sets the
initial conditions and installs the divergence monitor.
"""

import math
import re
import shutil
import sys
import time
import weakref

import numpy as np
from pydrake.systems.analysis import ApplySimulatorConfig, Simulator, SimulatorStatus
from pydrake.systems.framework import Context, Diagram, EventStatus
from tqdm import tqdm

from recovery_drake.model.aerodynamics import gust_build_up_s
from recovery_drake.model.state import EventState
from recovery_drake.scenario import (
    MAX_LOG_SAMPLES,
    MAX_MAGNITUDE,
    Scenario,
    ScenarioError,
    check_timed_inputs,
    scenario_differences,
    validate_scenario,
)
from recovery_drake.systems.diagrams import BUILT_FROM_ATTRIBUTE, SetInitialConditions
from recovery_drake.systems.divergence import DivergenceMonitor, SimulationDiverged
from recovery_drake.systems.fused import SetFusedParameters, fused_canonical, is_fused
from recovery_drake.systems.names import ARM_PLANT, GRASP, MONITOR, QUADROTOR, TRAJECTORY_LOGGER


def MakeSimulator(
    diagram: Diagram,
    scenario: Scenario,
    *,
    recovery_diagram: Diagram = None,
    context: Context = None,
    stop_at_capture: bool = False,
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
        scenario: the scenario the diagram was built from; only its
            quadrotor's initial state, the arm's initial velocities,
            simulator_config, duration, log period, settle tolerance and
            random seed (SIMULATION_FIELDS) may differ from that one.
        recovery_diagram: the recovery diagram inside ``diagram`` (found when
            None).
        context: a context of ``diagram`` to simulate (default: a new one).
        stop_at_capture: end the run (AdvanceTo returns) at the step where its
            outcome is decided: without a gripper (``grasp.model: none``) the
            capture; with one, held and stowed (the stow and the thrust's
            ramp over, no prescribed gust or manoeuvre left, the grasp
            unbroken; a grasp that breaks first, or any run with turbulence,
            runs on to the end).  The steps up to there are those of the whole
            run, so the event times and what was logged until then are
            unchanged.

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
    fused = is_fused(recovery_diagram)
    if built_from is not None:
        # A fused diagram holds some quantities as Context values (SetFusedParameters).
        canonical = fused_canonical if fused else (lambda s: s)
        differences = scenario_differences(
            canonical(built_from), canonical(scenario), ignore=SIMULATION_FIELDS
        )
        if differences:
            raise ScenarioError(
                "the scenario differs from the one the diagram was built from in "
                f"{', '.join(differences)}: build the diagram from this scenario"
            )
    if scenario.simulator_config.integration_scheme == "velocity_implicit_euler":
        _check_q_v_z_layout(diagram)
    simulator = Simulator(diagram, context) if context is not None else Simulator(diagram)
    ApplySimulatorConfig(scenario.simulator_config, simulator)
    root_context = simulator.get_mutable_context()
    root_context.SetAccuracy(scenario.simulator_config.accuracy)
    recovery_context = recovery_diagram.GetMyMutableContextFromRoot(root_context)
    SetInitialConditions(recovery_diagram, recovery_context, scenario)
    if fused:
        SetFusedParameters(recovery_diagram, recovery_context, scenario)
    monitor = DivergenceMonitor(diagram, recovery_diagram, scenario)
    _DIVERGENCE_MONITORS[simulator] = monitor
    if diagram.HasSubsystemNamed(TRAJECTORY_LOGGER):
        logger = diagram.GetSubsystemByName(TRAJECTORY_LOGGER)
        if hasattr(logger, LOG_PERIOD_ATTRIBUTE) and records_after_updates(diagram):
            _TRAJECTORY_LOGGERS[simulator] = logger
    inner = (
        _StopAtCapture(monitor, diagram, recovery_diagram, scenario) if stop_at_capture else monitor
    )
    recorder = _CaptureRecorder(inner, monitor, recovery_diagram)
    _CAPTURE_RECORDERS[simulator] = recorder
    _SCENARIOS[simulator] = scenario
    simulator.set_monitor(recorder)
    return simulator


def prescribed_end_s(scenario: Scenario) -> float:
    """When the scenario's last prescribed disturbance stops changing (s; 0 without one).

    A gust builds up over its length flown at the carrier's airspeed and then
    holds (model/aerodynamics.py), a manoeuvre lasts its duration (model/carrier.py).
    """
    ends = [m.start_s + m.duration_s for m in scenario.carrier_manoeuvres]
    if scenario.air.has_drag() and scenario.air.gusts:
        airspeed = scenario.air.airspeed()
        ends += [g.start_s + gust_build_up_s(g.length_m, airspeed) for g in scenario.air.gusts]
    return max(ends, default=0.0)


def grasp_lost_port(recovery: Diagram):
    """The ``[lost, time]`` output of a recovery diagram's gripper: the named
    build's ``grasp`` or the fused build's ``monitor``; None without one."""
    if recovery.HasSubsystemNamed(GRASP):
        return recovery.GetSubsystemByName(GRASP).get_grasp_lost_output_port()
    if recovery.HasSubsystemNamed(MONITOR):
        return recovery.GetSubsystemByName(MONITOR).get_grasp_lost_output_port()
    return None


class _StopAtCapture:
    """A Simulator monitor: the divergence monitor's checks, then the run's
    termination once its outcome is decided.

    Without a gripper that is the capture.  With one, it is the quadrotor
    held and stowed: the grasp has not broken, the stow and the thrust's ramp
    to idle are over (capture + confirmation_s + the longer of stow_s and
    thrust_ramp_s: the arm at its stow pose, the gripper carrying all it
    will), and so is every prescribed disturbance (the gusts, the carrier's
    manoeuvres), which could still have pulled it loose.  With turbulence,
    which acts until the end and can pull it loose at any time, a held run
    goes on to the end.
    """

    def __init__(
        self, divergence: DivergenceMonitor, diagram: Diagram, recovery: Diagram, scenario
    ):
        self._divergence = divergence
        self._diagram = diagram
        self._recovery = recovery
        self._capture = recovery.GetOutputPort("capture")
        self._grasp = grasp_lost_port(recovery)
        if self._grasp is not None:
            grasp = scenario.grasp
            self._stowed_after_s = grasp.confirmation_s + max(grasp.stow_s, grasp.thrust_ramp_s)
            turbulent = scenario.air.has_drag() and scenario.air.turbulence.is_on()
            self._quiet_from_s = math.inf if turbulent else prescribed_end_s(scenario)

    def __call__(self, root_context):
        status = self._divergence(root_context)
        if status.severity() != EventStatus.Severity.kSucceeded:
            return status
        recovery_context = self._recovery.GetMyContextFromRoot(root_context)
        latch = EventState(self._capture.Eval(recovery_context))
        if latch.fired < 0.5:
            return status
        if self._grasp is None:
            return EventStatus.ReachedTermination(self._diagram, "captured")
        now = root_context.get_time()
        if now < latch.time + self._stowed_after_s or now < self._quiet_from_s:
            return status
        lost = EventState(
            self._grasp.Eval(self._grasp.get_system().GetMyContextFromRoot(root_context))
        )
        if lost.fired > 0.5:
            return status
        return EventStatus.ReachedTermination(self._diagram, "held and stowed")


class _CaptureRecorder:
    """A Simulator monitor that keeps the state at the capture, then calls ``inner``.

    The capture's witness ends a step at the capture's time, and the latch
    fires as the next step starts: the state kept is that of the step that
    ended at the latch's time (or, for a capture the every-step check found,
    of the step it fired after).  What the summary says of the capture (the
    relative speed) is computed from this state, not from the nearest logged
    row, which a coarse log_period_s puts far from it.
    """

    def __init__(self, inner, divergence: DivergenceMonitor, recovery: Diagram):
        self._inner = inner
        self._divergence = divergence
        self._capture = recovery.GetOutputPort("capture")
        self._recovery = recovery
        self._previous = None
        self.state = None  # [time, the quadrotor's 12-state, the arm's [q, w]]

    def __call__(self, root_context):
        if self.state is None:
            now = np.concatenate(
                [[root_context.get_time()], self._divergence.state_of(root_context)]
            )
            latch = EventState(
                self._capture.Eval(self._recovery.GetMyContextFromRoot(root_context))
            )
            if latch.fired > 0.5:
                # A witnessed event is handled at the start of the step after
                # the one its witness ended at the event's time: that step's
                # end is the state at the capture.
                previous = self._previous
                self.state = previous if previous is not None and previous[0] == latch.time else now
            self._previous = now
        return self._inner(root_context)


def state_at_capture(simulator: Simulator):
    """[time, quadrotor 12-state, arm [q, w]] at the capture of a MakeSimulator
    Simulator's run (None before a capture, or for another Simulator)."""
    recorder = _CAPTURE_RECORDERS.get(simulator)
    return None if recorder is None or recorder.state is None else recorder.state.copy()


# Clocked events a simulated second past which they, not stiffness, are what
# a slow run spends its time on (the realistic scenario has about 650).
MANY_EVENTS_PER_S = 2000.0
# Fixed steps a run past which they are (the realistic run takes 3,000).
MANY_FIXED_STEPS = 100_000


def run_cost_cause(scenario: Scenario) -> str | None:
    """What makes a scenario's run slow, when it is its clock rather than its
    stiffness: its most frequent clocked events, or its fixed steps; None
    when neither is many (the hint is then about stiffness)."""
    rates = {"the log (log_period_s)": 1.0 / scenario.log_period_s}
    sensing = scenario.sensing
    if sensing.is_estimated():
        for name in ("satellite", "vision", "inertial", "estimator"):
            rates[f"sensing.{name}.rate_hz"] = getattr(sensing, name).rate_hz
    turbulence = scenario.air.turbulence
    if scenario.air.has_drag() and turbulence.is_on():
        rates["air.turbulence.noise_sample_period_s"] = 1.0 / turbulence.noise_sample_period_s
    if scenario.arm_planner == "predictive":
        planner = scenario.predictive_planner
        rates["predictive_planner.reference_period_s"] = 1.0 / planner.reference_period_s
        rates["predictive_planner.planning_period_s"] = 1.0 / planner.planning_period_s
    config = scenario.simulator_config
    if sum(rates.values()) > MANY_EVENTS_PER_S:
        name, rate = max(rates.items(), key=lambda item: item[1])
        return (
            f"its clocked events ({sum(rates.values()):.4g} a simulated second) cost the "
            f"time, most of all {name} ({rate:.4g} Hz): lower it"
        )
    if (
        not config.use_error_control
        and scenario.duration_s / config.max_step_size > MANY_FIXED_STEPS
    ):
        return (
            f"its fixed steps of simulator_config.max_step_size = {config.max_step_size:g} s "
            f"({scenario.duration_s / config.max_step_size:.3g} of them) cost the time: lengthen it"
        )
    return None


# Each MakeSimulator Simulator's scenario (for the cost's hint).
_SCENARIOS = weakref.WeakKeyDictionary()
# Each MakeSimulator Simulator's capture recorder.
_CAPTURE_RECORDERS = weakref.WeakKeyDictionary()
# Each MakeSimulator Simulator's DivergenceMonitor (Simulator.get_monitor()
# returns a wrapper, not the object), for advance to name a failed state.
_DIVERGENCE_MONITORS = weakref.WeakKeyDictionary()
# Each MakeSimulator Simulator's trajectory logger (MakeSimulationDiagram's),
# which advance records after each sample instant's updates.
_TRAJECTORY_LOGGERS = weakref.WeakKeyDictionary()
# The attribute of a trajectory logger that holds its publish period (s).
LOG_PERIOD_ATTRIBUTE = "recovery_drake_log_period_s"


# Scenario fields that MakeSimulator applies itself (the rest live in the diagram).
SIMULATION_FIELDS = (
    "quadrotor_initial_state",
    # Not arm_initial_positions_rad: the planners hold that pose until the
    # entry (built in), so a diagram runs only its own.
    "arm_initial_velocities_rad_per_s",
    "simulator_config",
    "duration_s",
    "log_period_s",
    "settle_tolerance_m",
    # Drawn into the context's random sources (SetInitialConditions).
    "random_seed",
)


def _check_q_v_z_layout(diagram: Diagram) -> None:
    """Refuses velocity_implicit_euler on a diagram whose state is not [q, v, z].

    Drake's VelocityImplicitEulerIntegrator (pydrake 1.51) reads the first
    nq entries of the whole continuous state vector as the positions and the
    next nv as the velocities.  A diagram concatenates its subsystems' states
    in the order they were added, so a subsystem with only miscellaneous state
    (the quadrotor's 12-state) added before the arm plant puts z first, and the
    integrator then advances the wrong entries: a 9 m error on the paper run.
    MakeRecoveryDiagram adds the plant first; a diagram of a user's own is
    checked here by writing 0, 1, 2, ... into a context and reading back.
    """
    context = diagram.CreateDefaultContext()
    state = context.get_mutable_continuous_state()
    state.SetFromVector(np.arange(state.size(), dtype=float))
    nq = state.get_generalized_position().size()
    nv = state.get_generalized_velocity().size()
    expected = np.arange(nq + nv, dtype=float)
    actual = np.concatenate(
        [
            state.get_generalized_position().CopyToVector(),
            state.get_generalized_velocity().CopyToVector(),
        ]
    )
    if not np.array_equal(actual, expected):
        raise ScenarioError(
            "simulator_config.integration_scheme: velocity_implicit_euler needs the "
            "diagram's continuous state laid out [q, v, z] (add the MultibodyPlant "
            "before systems with other continuous state)"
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


def _seconds(value) -> float | None:
    """``float(value)``, or None where value is no number of seconds: text
    ("0.2"), bytes, a bool, None, or anything float() refuses."""
    if isinstance(value, (bool, str, bytes)) or value is None:
        return None
    try:
        return float(value)
    except (TypeError, ValueError):
        return None


def check_duration(duration_s, scenario: Scenario) -> float:
    """A run's duration as a float, between one log period and MAX_MAGNITUDE s,
    long enough for the scenario's gusts and carrier manoeuvres.

    Raises:
        ScenarioError: naming the duration and the bound.
    """
    duration = _seconds(duration_s)
    if duration is None:
        message = f"the duration must be a number of seconds, got {duration_s!r}"
        raise ScenarioError(message)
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
    samples = duration / scenario.log_period_s
    if samples > MAX_LOG_SAMPLES:
        raise ScenarioError(
            f"the duration {duration:g} s over log_period_s = {scenario.log_period_s:g} s is "
            f"{samples:.7g} logged samples, more than the {MAX_LOG_SAMPLES:g} a run keeps "
            "in memory"
        )
    if duration != scenario.duration_s:
        # A gust or manoeuvre past a shorter run's end is refused as in a file.
        check_timed_inputs(scenario, duration)
    return duration


# How Drake's Simulator quotes a monitor's EventStatus message.
_MONITOR_MESSAGE = re.compile(r'because .*? failed with message: "(.*)"')


class WallTimeExceeded(RuntimeError):
    """A run stopped because it took longer than its wall-clock limit."""


def check_wall_time(max_wall_time_s) -> float | None:
    """A wall-clock limit as a positive finite float, or None for no limit.

    Raises:
        ScenarioError: naming the limit.
    """
    if max_wall_time_s is None:
        return None
    limit = _seconds(max_wall_time_s)
    if limit is None or not (math.isfinite(limit) and limit > 0):
        raise ScenarioError(
            "the wall-time limit must be a positive finite number of seconds, "
            f"got {max_wall_time_s!r}"
        )
    return limit


class _RunGuard:
    """Wraps a Simulator's monitor with a progress bar and a wall-clock limit.

    The bar (tqdm, on stderr) appears only once a run has taken
    PROGRESS_DELAY_S and only when stderr is a terminal.  Neither changes the
    steps the integrator takes: a guarded run is the same run.
    """

    def __init__(self, simulator, duration_s, max_wall_time_s, progress):
        self._inner = simulator.get_monitor()
        self._simulator = simulator
        self._system = simulator.get_system()
        self._duration = duration_s
        self._limit = max_wall_time_s
        self._start = time.monotonic()
        self._paced = simulator.get_target_realtime_rate()
        self.stopped_at = None
        self._bar = tqdm(
            total=duration_s,
            unit="s",
            desc="simulated",
            bar_format="{desc}: {n:.2f}/{total:g} s |{bar}| {elapsed} elapsed, {remaining} left",
            file=sys.stderr,
            # A terminal that reports no width (0 columns) would show nothing.
            ncols=shutil.get_terminal_size().columns or 80,
            delay=PROGRESS_DELAY_S,
            leave=False,
            disable=None if progress else True,  # None: off unless stderr is a terminal
        )

    def __call__(self, root_context):
        status = self._inner(root_context) if self._inner is not None else None
        if status is not None and status.severity() == EventStatus.Severity.kFailed:
            return status
        now = root_context.get_time()
        self._bar.update(now - self._bar.n)
        if self._limit is not None and time.monotonic() - self._start > self._limit:
            self.stopped_at = now
            return EventStatus.Failed(self._system, "wall-time limit")
        return status if status is not None else EventStatus.Succeeded()

    def close(self):
        self._bar.close()

    def message(self) -> str:
        elapsed = time.monotonic() - self._start
        text = (
            f"stopped at t = {self.stopped_at:.4f} s of {self._duration:g} s: the run took "
            f"longer than its wall-time limit of {self._limit:g} s ("
            f"{self.stopped_at / elapsed:.3g}x real time"
        )
        if self._paced:
            return text + f", paced at {self._paced:g}x real time)"
        scenario = _SCENARIOS.get(self._simulator)
        cause = run_cost_cause(scenario) if scenario is not None else None
        if cause is not None:
            return text + f"); {cause}"
        return text + (
            "); if the run is stiff (a very large gain, a small inertia), "
            "simulator_config.integration_scheme: implicit_euler copes with it better"
        )


# How long a run goes before its progress bar appears (s).
PROGRESS_DELAY_S = 2.0


def advance(
    simulator: Simulator,
    duration_s: float,
    *,
    max_wall_time_s: float = None,
    progress: bool = False,
) -> None:
    """Initializes a MakeSimulator Simulator and advances it to ``duration_s``.

    Args:
        simulator: a Simulator from MakeSimulator (its monitor's failures are
            recognised in Drake's message).
        duration_s: the time to advance to (s).
        max_wall_time_s: stop with WallTimeExceeded once the run has taken
            this long in wall-clock time (None: no limit).
        progress: show a progress bar on stderr once the run has taken 2 s,
            when stderr is a terminal.

    Raises:
        SimulationDiverged: naming the time and the quantity, for the divergence
            monitor's reasons and Drake's own failures (e.g. the integrator's
            step size underflowing).
        WallTimeExceeded: the run took longer than ``max_wall_time_s``.
        ScenarioError: ``max_wall_time_s`` is not a positive number.
    """
    if not isinstance(simulator, Simulator):
        raise TypeError(f"simulator must be a Drake Simulator, got {type(simulator).__name__}")
    context = simulator.get_context()
    until = _seconds(duration_s)
    if until is None or not (math.isfinite(until) and context.get_time() <= until <= MAX_MAGNITUDE):
        # Drake's own check of a time in the past ends the Python program.
        raise ScenarioError(
            f"advance: the time to advance to must be a finite number of seconds, no "
            f"earlier than the context's {context.get_time():g} s and at most "
            f"{MAX_MAGNITUDE:g}, got {duration_s!r}"
        )
    limit = check_wall_time(max_wall_time_s)
    divergence = _DIVERGENCE_MONITORS.get(simulator)
    guard = None
    if limit is not None or progress:
        guard = _RunGuard(simulator, duration_s, limit, progress)
        simulator.set_monitor(guard)
    try:
        simulator.Initialize()
        logger = _TRAJECTORY_LOGGERS.get(simulator)
        if logger is None:
            simulator.AdvanceTo(until)
        else:
            _advance_recording(simulator, logger, until)
    except (RuntimeError, ValueError) as error:
        # ValueError: a compiled system's expression met a NaN (Drake's
        # symbolic sqrt refuses one) before the monitor saw the state.
        if guard is not None and guard.stopped_at is not None:
            raise WallTimeExceeded(guard.message()) from None
        if divergence is not None:
            # The state the failure left behind, named as the monitor names it.
            divergence.failure = None
            divergence(context)
            if divergence.failure is not None:
                raise SimulationDiverged(divergence.failure) from None
        text = " ".join(str(error).split())
        # A monitor's failure reaches Python inside Drake's message.
        reason = _MONITOR_MESSAGE.search(text)
        if reason is not None:
            raise SimulationDiverged(reason.group(1)) from None
        first_line = str(error).strip().splitlines()[0]
        raise SimulationDiverged(
            f"simulation failed at t = {context.get_time():.4f} s: {first_line}"
        ) from None
    finally:
        if guard is not None:
            guard.close()
            if guard._inner is not None:
                simulator.set_monitor(guard._inner)
            else:
                simulator.clear_monitor()


def _advance_recording(simulator: Simulator, logger, until: float) -> None:
    """Advances to ``until``, recording the logger's input after each of its
    sample instants' updates.

    Drake's Simulator publishes at a time t before that time's discrete and
    unrestricted updates (the state x-(t); drake#20256), so a periodic
    logger's row at t holds what the discrete systems (the estimator, the
    sensors' delay lines) put out before t: their output of the previous
    sample, one period late.  Here the run stops at each of the logger's
    sample instants t_k = k T (the instants of its periodic event, where the
    integrator's steps end anyway, so the steps are those of one AdvanceTo),
    handles t_k's updates (``AdvancePendingEvents``: x+(t_k)) and has the
    logger record again: the row at t_k is then the state of t_k after its
    updates, which trajectory_samples keeps.  A run that a monitor ends
    (stop_at_capture) stops there.
    """
    context = simulator.get_context()
    logger_context = logger.GetMyContextFromRoot(context)
    period = getattr(logger, LOG_PERIOD_ATTRIBUTE)
    done = SimulatorStatus.ReturnReason.kReachedTerminationCondition
    # From the first instant at or after the context's time (a run continued
    # by a second advance starts mid-way; Drake ends the program on a time in
    # the past).
    now = context.get_time()
    k = max(0, math.ceil(now / period - 1e-9))
    while k * period <= until:
        t_k = k * period
        if t_k > now and simulator.AdvanceTo(t_k).reason() == done:
            return
        if simulator.AdvancePendingEvents().reason() == done:
            return
        logger.ForcedPublish(logger_context)
        now = context.get_time()
        k += 1
    if context.get_time() < until:
        simulator.AdvanceTo(until)


def _leaves(system):
    if isinstance(system, Diagram):
        for child in system.GetSystems():
            yield from _leaves(child)
    else:
        yield system


# The attribute of a diagram that caches records_after_updates.
_SAMPLED_ATTRIBUTE = "recovery_drake_samples_on_a_clock"


def records_after_updates(diagram: Diagram) -> bool:
    """Whether advance records a logged diagram's rows after each instant's updates.

    Only where it changes a row: where a leaf system holds discrete or
    abstract state that changes on a clock (the sensors' noise and delay
    lines, the estimator, a periodic planner, a user's strategy) rather than
    at events (the latches and monitors, EVENT_DRIVEN, whose updates come at
    witnessed instants and every step).  Recording after the updates costs an
    extra zero-length step at each logged instant (about a third of a
    realistic run); a diagram whose state all changes continuously or at
    events, such as the paper's, logs the same rows without it.
    """
    cached = getattr(diagram, _SAMPLED_ATTRIBUTE, None)
    if cached is None:
        context = diagram.CreateDefaultContext()
        cached = any(
            not getattr(leaf, "EVENT_DRIVEN", False)
            and (
                leaf.GetMyContextFromRoot(context).num_discrete_state_groups()
                or leaf.GetMyContextFromRoot(context).num_abstract_states()
            )
            for leaf in _leaves(diagram)
        )
        setattr(diagram, _SAMPLED_ATTRIBUTE, cached)
    return cached


def trajectory_samples(log) -> tuple:
    """(times, data) of a trajectory logger's VectorLog, one row an instant.

    ``advance`` records each sample instant twice, before and after its
    updates (_advance_recording); of two rows of one time the later is kept.
    A log of a plain ``simulator.AdvanceTo`` has one row an instant, each
    before that instant's updates.
    """
    times = log.sample_times()
    data = log.data()
    if times.size < 2:
        return times, data
    keep = np.append(times[1:] != times[:-1], True)
    return times[keep], data[:, keep]


def event_times(recovery_diagram: Diagram, context: Context) -> tuple:
    """(scope_entry_time_s, capture_time_s) from the exported event ports.

    Args:
        recovery_diagram: a MakeRecoveryDiagram diagram.
        context: the recovery diagram's own context (``GetMyContextFromRoot``).

    Returns:
        The two times (s), each NaN if it has not happened: its ``fired`` flag
        is 0 (a user's planner may leave any time beside a 0 flag).
    """

    def time_of(name):
        event = EventState(recovery_diagram.GetOutputPort(name).Eval(context))
        return float(event.time) if event.fired > 0.5 else math.nan

    return time_of("scope_entry"), time_of("capture")
