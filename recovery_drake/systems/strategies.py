"""The recovery strategies: which arm planner and which quadrotor controller.

A scenario names each (``arm_planner``, ``quadrotor_controller``): one of the
package's, or a user's own as ``"package.module:factory"``.  MakeRecoveryDiagram
also takes a factory, or a System, directly.  What a strategy's system must
offer is its ports, by name:

- an arm planner: inputs ``quadrotor_state`` (the 12-state the controllers
  see, in N) and ``arm_state`` (``[q, v]``); outputs ``desired_state``
  (``[q_d, v_d]`` for eq 11's PD + gravity) and ``scope_entry``
  (``[entered, time_s]``, EventState: when the quadrotor entered the reach);
- a quadrotor controller: inputs ``quadrotor_state`` and ``desired_state``
  (the target ``[p, v]`` in N); output ``thrust_and_torques``
  (``[F tau_x tau_y tau_z]``).

A factory is called ``factory(scenario, plant)`` for a planner (``plant``:
the finalized arm MultibodyPlant) and ``factory(scenario)`` for a controller,
and returns a new System.  The named strategies compared by ``recovery-drake
compare`` are scenario/strategies.py's STRATEGIES: the fields each sets.
"""

import importlib

import numpy as np
from pydrake.systems.framework import PortDataType, System

from recovery_drake.model.aerodynamics import air_velocity_in_carrier_frame, rotor_drag_force
from recovery_drake.model.intercept import closed_loop_model
from recovery_drake.model.quadrotor_dynamics import HORIZONTAL_SIGN
from recovery_drake.model.state import (
    ARM_STATE_SIZE,
    EVENT_STATE_SIZE,
    QUADROTOR_INPUT_SIZE,
    QUADROTOR_STATE_SIZE,
    QUADROTOR_TARGET_SIZE,
)
from recovery_drake.scenario import ScenarioError
from recovery_drake.scenario.validation import is_factory_path
from recovery_drake.systems.aerodynamics import drag_parameter_vector
from recovery_drake.systems.cascade_controller import cascade_parameter_vector
from recovery_drake.systems.integral_controller import integral_controller_vectors
from recovery_drake.systems.quadrotor import quadrotor_constant_vector

# Ports a planner and a controller must have, by name, with their sizes.
PLANNER_INPUTS = {"quadrotor_state": QUADROTOR_STATE_SIZE, "arm_state": ARM_STATE_SIZE}
PLANNER_OUTPUTS = {"desired_state": ARM_STATE_SIZE, "scope_entry": EVENT_STATE_SIZE}
CONTROLLER_INPUTS = {
    "quadrotor_state": QUADROTOR_STATE_SIZE,
    "desired_state": QUADROTOR_TARGET_SIZE,
}
CONTROLLER_OUTPUTS = {"thrust_and_torques": QUADROTOR_INPUT_SIZE}


def import_factory(path: str, field: str):
    """The callable a ``"package.module:factory"`` names, or a one-line error."""
    if not is_factory_path(path):
        raise ScenarioError(f"{field}: {path!r} is not a 'package.module:factory' path")
    module_name, attribute = path.split(":")
    try:
        module = importlib.import_module(module_name)
    except Exception as error:  # any import failure of the user's module
        raise ScenarioError(
            f"{field}: cannot import {module_name!r}: {type(error).__name__}: {error}"
        ) from None
    factory = getattr(module, attribute, None)
    if not callable(factory):
        raise ScenarioError(f"{field}: {module_name!r} has no callable {attribute!r}")
    return factory


def make_strategy_system(factory, arguments: tuple, field: str):
    """``factory(*arguments)``, a System, or a one-line error naming the field."""
    name = getattr(factory, "__qualname__", type(factory).__name__)
    try:
        system = factory(*arguments)
    except (Exception, SystemExit) as error:  # the user's code: whatever it raises
        message = " ".join(str(error).split())[:200]
        raise ScenarioError(
            f"{field}: the factory {name} failed: {type(error).__name__}: {message}"
        ) from None
    if not isinstance(system, System):
        raise ScenarioError(
            f"{field}: the factory {name} returned a {type(system).__name__}, not a Drake System"
        )
    return system


def check_ports(system, inputs: dict, outputs: dict, field: str) -> None:
    """Refuses a strategy's system without the ports it must have, of their sizes."""
    shown = system.get_name() or type(system).__name__
    for kind, ports, has, get in (
        ("input", inputs, system.HasInputPort, system.GetInputPort),
        ("output", outputs, system.HasOutputPort, system.GetOutputPort),
    ):
        missing = [name for name in ports if not has(name)]
        if missing:
            raise ScenarioError(
                f"{field}: the system {shown!r} has no {kind} port {', '.join(missing)} "
                f"(a strategy needs inputs {list(inputs)} and outputs {list(outputs)})"
            )
        for name, size in ports.items():
            port = get(name)
            if port.get_data_type() != PortDataType.kVectorValued or port.size() != size:
                raise ScenarioError(
                    f"{field}: the system {shown!r} has its {kind} port {name} of "
                    f"{port.size()} values (or not a vector); it must be a vector of {size}"
                )


def forecast_model(scenario, target):
    """``(A, c, x_h)`` of the quadrotor's closed loop for the predictive planner.

    ``target``: the quadrotor's target ``[p_d, v_d]`` in N (the diagrams'
    scenario_desired_state).

    The scenario's controller's cascade law (the integral controller's derived
    PD gains; a user's controller is taken to act as the cascade), with its
    rotor drag in the mean air and its wind_force_N (model/intercept.py).
    """
    if scenario.quadrotor_controller == "integral":
        parameters, _ = integral_controller_vectors(
            scenario.integral_controller, scenario.cascade_gains, scenario.quadrotor.mass_kg
        )
    else:
        parameters = cascade_parameter_vector(scenario.cascade_gains, scenario.quadrotor.mass_kg)
    air = scenario.air
    v_air = air_velocity_in_carrier_frame(air.mean_wind_m_per_s, air.carrier_velocity_m_per_s)
    drag = drag_parameter_vector(air, scenario.quadrotor.mass_kg)
    wind = np.asarray(scenario.wind_force_N, float)

    def external_force(x):
        return rotor_drag_force(x, v_air, drag) + wind

    A, c, x_h = closed_loop_model(
        target,
        parameters,
        quadrotor_constant_vector(scenario.quadrotor),
        HORIZONTAL_SIGN[scenario.horizontal_model],
        external_force,
    )
    if scenario.quadrotor_controller == "integral":
        c = np.zeros_like(c)  # its integral state balances the steady force
    return A, c, x_h
