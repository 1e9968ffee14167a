"""MakeSimulator: a Simulator configured from a scenario, and advancing it.

``MakeSimulator(diagram, scenario)`` is what a user who builds a recovery
diagram and runs it needs: it applies the scenario's SimulatorConfig, sets the
context's accuracy (witness functions isolate their events to it), sets the
initial conditions and installs the divergence monitor.
"""

import math
import re

import numpy as np
from pydrake.systems.analysis import ApplySimulatorConfig, Simulator
from pydrake.systems.framework import Context, Diagram

from recovery_drake.model.state import EventState
from recovery_drake.scenario import (
    MAX_MAGNITUDE,
    Scenario,
    ScenarioError,
    scenario_differences,
    validate_scenario,
)
from recovery_drake.systems.diagrams import BUILT_FROM_ATTRIBUTE, SetInitialConditions
from recovery_drake.systems.divergence import DivergenceMonitor, SimulationDiverged
from recovery_drake.systems.names import ARM_PLANT, QUADROTOR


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
    if scenario.simulator_config.integration_scheme == "velocity_implicit_euler":
        _check_q_v_z_layout(diagram)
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

    Args:
        simulator: a Simulator from MakeSimulator (its monitor's failures are
            recognised in Drake's message).
        duration_s: the time to advance to (s).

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

    Args:
        recovery_diagram: a MakeRecoveryDiagram diagram.
        context: the recovery diagram's own context (``GetMyContextFromRoot``).

    Returns:
        The two times (s), each NaN if it has not happened.
    """
    entry = EventState(recovery_diagram.GetOutputPort("scope_entry").Eval(context))
    capture = EventState(recovery_diagram.GetOutputPort("capture").Eval(context))
    return float(entry.time), float(capture.time)
