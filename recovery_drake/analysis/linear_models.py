"""The recovery system's loops linearised at their operating points (Drake's Linearize).

- the quadrotor plant (``Quadrotor``, Appendix 1) alone, at hover;
- the cascade controller (``CascadeController``, eqs 13-15) alone, as the
  Jacobian ``D = du/dx`` of its output with respect to the quadrotor state;
- the quadrotor closed loop (``MakeQuadrotorControlDiagram``), in a fresh
  context or in a given one (``linearize_quadrotor_closed_loop``, for sweeps
  that change the controller's gains in a Context);
- the arm plant (``MakeArmPlant``) and the PD + gravity controller of eq (11)
  (Drake's ``JointStiffnessController`` as ``AddPdGravityController`` wires it
  in ``MakeArmClosedLoop``), alone and closed, about the configuration whose tip is on the hover
  point, with the target held fixed.
"""

import numpy as np
from pydrake.systems.framework import Context, Diagram

from recovery_drake.analysis.linearize import AnalysisError, LinearModel, linearize
from recovery_drake.analysis.loops import (
    ARM_INPUT_NAMES,
    ARM_STATE_NAMES,
    QUADROTOR_INPUT_NAMES,
    QUADROTOR_STATE_NAMES,
)
from recovery_drake.analysis.operating_point import (
    EQUILIBRIUM_TOLERANCE,
    ArmOperatingPoint,
    MakeArmClosedLoop,
    QuadrotorOperatingPoint,
    closed_loop_derivatives,
)
from recovery_drake.model.integral_law import IntegralState
from recovery_drake.model.state import JOINT_ANGLES, ArmState
from recovery_drake.scenario import ArmGains, Scenario
from recovery_drake.systems.arm_plant import MakeArmPlant
from recovery_drake.systems.cascade_controller import CascadeController
from recovery_drake.systems.diagrams import MakeQuadrotorControlDiagram, MakeQuadrotorPlantDiagram
from recovery_drake.systems.integral_controller import IntegralController
from recovery_drake.systems.names import ARM_PLANT, PD_GRAVITY_CONTROLLER

# ---- the quadrotor ----------------------------------------------------------


def quadrotor_open_loop(
    scenario: Scenario, operating_point: QuadrotorOperatingPoint
) -> LinearModel:
    """The quadrotor plant linearised at the operating point, input u = [F tau].

    Without wind this is the hover at the rally point with ``F = m g``.  The
    plant is MakeQuadrotorPlantDiagram's: with drag in the scenario's air, the
    drag (a force that depends on the state) is part of it.
    """
    plant = MakeQuadrotorPlantDiagram(scenario)
    context = plant.CreateDefaultContext()
    context.SetContinuousState(operating_point.state)
    thrust_and_torques = plant.GetInputPort("thrust_and_torques")
    thrust_and_torques.FixValue(context, operating_point.thrust_and_torques)
    linear = linearize(
        plant,
        context,
        input_port_index=thrust_and_torques.get_index(),
        what="the quadrotor plant",
    )
    return LinearModel(linear.A(), linear.B(), QUADROTOR_STATE_NAMES, QUADROTOR_INPUT_NAMES)


def _controller_jacobian(controller, operating_point, controller_state, what) -> np.ndarray:
    """``[D, C]`` of a quadrotor controller linearised at the operating point:
    its output's Jacobian over the 12-state input, then over its own state."""
    context = controller.CreateDefaultContext()
    context.SetContinuousState(controller_state)
    controller.get_quadrotor_state_input_port().FixValue(context, operating_point.state)
    controller.get_desired_state_input_port().FixValue(context, operating_point.desired_state)
    linear = linearize(
        controller,
        context,
        input_port_index=controller.get_quadrotor_state_input_port().get_index(),
        output_port_index=controller.get_thrust_and_torques_output_port().get_index(),
        what=what,
        equilibrium_check_tolerance=1e3 * EQUILIBRIUM_TOLERANCE,
    )
    return np.hstack([linear.D(), linear.C()]) if len(controller_state) else linear.D()


def cascade_controller_jacobian(
    scenario: Scenario, operating_point: QuadrotorOperatingPoint
) -> np.ndarray:
    """``D = du/dx`` (4 x 12) of the cascade controller at the operating point."""
    controller = CascadeController(
        gains=scenario.cascade_gains,
        mass_kg=scenario.quadrotor.mass_kg,
        horizontal_model=scenario.horizontal_model,
    )
    return _controller_jacobian(controller, operating_point, [], "the cascade controller")


def quadrotor_controller_jacobian(
    scenario: Scenario, operating_point: QuadrotorOperatingPoint
) -> np.ndarray:
    """``D = du/dx`` of the scenario's quadrotor controller at the operating point.

    The cascade's is 4 x 12 (cascade_controller_jacobian).  The integral
    controller's is 4 x 15: over the 12-state, then its integrated error
    (``[D, C]`` of its linearisation, its state at the operating point's).
    """
    if scenario.quadrotor_controller != "integral":
        return cascade_controller_jacobian(scenario, operating_point)
    controller = IntegralController(
        design=scenario.integral_controller,
        attitude_gains=scenario.cascade_gains,
        mass_kg=scenario.quadrotor.mass_kg,
        horizontal_model=scenario.horizontal_model,
    )
    state = operating_point.full_state()[len(operating_point.state) :]
    return _controller_jacobian(controller, operating_point, state, "the integral controller")


def linearize_quadrotor_closed_loop(diagram: Diagram, context: Context, state) -> LinearModel:
    """A MakeQuadrotorControlDiagram linearised at ``state`` with the context's parameters.

    ``state`` is the closed loop's continuous state (QuadrotorOperatingPoint.full_state):
    the 12-state, then the controller's own, named ``xi_x``, ``xi_y``, ``xi_z`` for
    the integral controller.

    Raises:
        AnalysisError: the state is not an equilibrium of the closed loop.
    """
    residual = closed_loop_derivatives(diagram, context, state)
    names = closed_loop_state_names(len(residual))
    if np.max(np.abs(residual)) > 1e3 * EQUILIBRIUM_TOLERANCE:
        worst = int(np.argmax(np.abs(residual)))
        raise AnalysisError(
            "the quadrotor operating point is not an equilibrium of the closed loop: "
            f"d{names[worst]}/dt = {residual[worst]:.3g}"
        )
    linear = linearize(diagram, context, what="the quadrotor closed loop")
    return LinearModel(linear.A(), None, names)


def closed_loop_state_names(size: int) -> tuple:
    """The quadrotor closed loop's state names: the 12-state's, then the integral
    controller's xi (IntegralState) when the loop has it."""
    if size == len(QUADROTOR_STATE_NAMES):
        return QUADROTOR_STATE_NAMES
    extra = IntegralState.get_fields()
    if size != len(QUADROTOR_STATE_NAMES) + len(extra):
        raise AnalysisError(f"the quadrotor closed loop has {size} states: no names for them")
    return tuple(QUADROTOR_STATE_NAMES) + tuple(extra)


def quadrotor_closed_loop(
    scenario: Scenario, operating_point: QuadrotorOperatingPoint
) -> LinearModel:
    """The quadrotor + cascade controller closed loop, linearised (A only)."""
    diagram = MakeQuadrotorControlDiagram(scenario)
    return linearize_quadrotor_closed_loop(
        diagram, diagram.CreateDefaultContext(), operating_point.full_state()
    )


# ---- the arm ----------------------------------------------------------------


def _rest_state(operating_point: ArmOperatingPoint) -> np.ndarray:
    state = ArmState.Zero()
    state[JOINT_ANGLES] = operating_point.positions
    return np.array(state[:], dtype=float)


def arm_open_loop(scenario: Scenario, operating_point: ArmOperatingPoint) -> LinearModel:
    """The arm plant linearised at rest at q*, input the joint torques."""
    plant = MakeArmPlant(scenario.arm_mount.GetDeterministicValue())
    context = plant.CreateDefaultContext()
    plant.SetPositions(context, operating_point.positions)
    plant.get_actuation_input_port().FixValue(context, operating_point.torques)
    linear = linearize(
        plant,
        context,
        input_port_index=plant.get_actuation_input_port().get_index(),
        what="the arm plant",
        equilibrium_check_tolerance=1e3 * EQUILIBRIUM_TOLERANCE,
    )
    return LinearModel(linear.A(), linear.B(), ARM_STATE_NAMES, ARM_INPUT_NAMES)


def arm_controller_jacobian(
    scenario: Scenario, operating_point: ArmOperatingPoint, *, gains: ArmGains | None = None
) -> np.ndarray:
    """``D = d tau / d x`` (3 x 6) of eq (11) at q*, gravity compensation included.

    With ``gains = ArmGains(kp=[0]*3, kd=[0]*3)`` this is the Jacobian of the
    gravity compensation alone.
    """
    # The controller of the arm closed loop (eq 11 as AddPdGravityController
    # wires it), linearised alone with its inputs fixed.
    diagram = MakeArmClosedLoop(scenario, operating_point.positions, gains=gains)
    controller = diagram.GetSubsystemByName(PD_GRAVITY_CONTROLLER)
    context = controller.CreateDefaultContext()
    state = _rest_state(operating_point)
    controller.get_input_port_estimated_state().FixValue(context, state)
    controller.get_input_port_desired_state().FixValue(context, state)
    linear = linearize(
        controller,
        context,
        input_port_index=controller.get_input_port_estimated_state().get_index(),
        output_port_index=controller.get_output_port_actuation().get_index(),
        what="the PD + gravity controller",
    )
    return linear.D()


def arm_closed_loop(
    scenario: Scenario, operating_point: ArmOperatingPoint, *, gains: ArmGains | None = None
) -> LinearModel:
    """The arm + PD/gravity closed loop about q*, the target fixed (A only)."""
    diagram = MakeArmClosedLoop(scenario, operating_point.positions, gains=gains)
    context = diagram.CreateDefaultContext()
    arm = diagram.GetSubsystemByName(ARM_PLANT)
    arm.SetPositions(arm.GetMyMutableContextFromRoot(context), operating_point.positions)
    residual = diagram.EvalTimeDerivatives(context).CopyToVector()
    if np.max(np.abs(residual)) > 1e3 * EQUILIBRIUM_TOLERANCE:
        raise AnalysisError(
            "the arm configuration that reaches the hover point is not an equilibrium of "
            f"eq (11): |qddot| = {np.max(np.abs(residual)):.3g}"
        )
    linear = linearize(diagram, context, what="the arm closed loop")
    return LinearModel(linear.A(), None, ARM_STATE_NAMES)
