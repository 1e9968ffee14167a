"""Operating points and linearisations of the recovery system's two loops.

Everything here linearises the package's own systems with Drake's
``pydrake.systems.primitives.Linearize``, which differentiates through the
AutoDiffXd scalar type (no finite differences):

- the quadrotor plant (``Quadrotor``, Appendix 1) alone, at hover;
- the cascade controller (``CascadeController``, eqs 13-15) alone, as the
  Jacobian ``D = du/dx`` of its output with respect to the quadrotor state;
- the quadrotor closed loop (plant + controller, ``MakeQuadrotorClosedLoop``);
- the arm plant (``MakeArmPlant``) and the PD + gravity controller of eq (11)
  (Drake's ``JointStiffnessController``), alone and closed
  (``MakeArmClosedLoop``), about the configuration whose tip is on the hover
  point, with the target held fixed.

The symbolic linearisation (``symbolic_hover_linearization``) instead converts
the Quadrotor to the ``Expression`` scalar type, with its numeric parameters
set to symbolic variables, and differentiates the time derivatives it returns.

Operating point.  The quadrotor's operating point is the equilibrium of the
closed loop, found by Newton's method on the closed loop's own time
derivatives.  Without wind it is the hover at the rally point (thrust ``m g``,
level).  A constant wind (``wind_force_N``) needs a tilt to hold against, and
the paper's controller has no integral action, so the quadrotor then hovers
tilted and *offset* from the rally point; that offset hover is what a run
converges to, so it is the point we linearise about (and the arm's target).  A
wind "leaves no hover" when no such equilibrium exists inside the controller's
guards: the thrust would have to pull (the wind lifts more than the weight),
or the tilt needed passes the thrust guard of eq (13b)
(``cos(phi) cos(theta) <= min_cos_tilt``; the asin clips of eq 15 lie beyond
it), or the closed loop has no isolated equilibrium (a zero gain against the
wind).  Then, as for a hover point outside the arm's reach, an ``AnalysisError``
says so in one line.
"""

import dataclasses
import math
from dataclasses import dataclass

import numpy as np
from pydrake.symbolic import Expression, ExpressionKind, Jacobian, Variable
from pydrake.systems.controllers import JointStiffnessController
from pydrake.systems.framework import (
    Context,
    Diagram,
    DiagramBuilder,
    InputPortSelection,
    OutputPortSelection,
    System,
)
from pydrake.systems.primitives import ConstantVectorSource, Linearize

from recovery_drake.model import frames
from recovery_drake.model.arm_kinematics import ELBOW_SIGN, ArmKinematics
from recovery_drake.model.quadrotor_dynamics import QuadrotorConstants
from recovery_drake.model.state import ArmState, JointTorque, QuadrotorInput, QuadrotorState
from recovery_drake.scenario import ArmGains, CascadeGains, Scenario
from recovery_drake.systems.arm_plant import MakeArmPlant, link_lengths_from_plant
from recovery_drake.systems.cascade_controller import CascadeController
from recovery_drake.systems.diagrams import MakeQuadrotorControlDiagram, scenario_desired_state
from recovery_drake.systems.quadrotor import Quadrotor

QUADROTOR_STATE_NAMES = QuadrotorState.get_fields()
QUADROTOR_INPUT_NAMES = QuadrotorInput.get_fields()
ARM_STATE_NAMES = ArmState.get_fields()
ARM_INPUT_NAMES = JointTorque.get_fields()
PARAMETER_NAMES = QuadrotorConstants.get_fields()
# How the symbolic linearisation names the Quadrotor's numeric parameters.
PARAMETER_SYMBOLS = {"mass": "m", "gravity": "g"}

# The paper's gain sets (section 4.1), by their scenario field names.
GAIN_SETS = ("K_z", "K_xy", "K_tau_roll", "K_tau_pitch", "K_tau_yaw", "K_arm")

ARM_CLOSED_LOOP_NAME = "arm_closed_loop"

# |xdot| below which a point counts as an equilibrium (m/s^2, rad/s^2).
EQUILIBRIUM_TOLERANCE = 1e-9
_NEWTON_ITERATIONS = 50
_SINGULAR_CONDITION = 1e12


class AnalysisError(ValueError):
    """An operating point that is not an equilibrium, or a system that cannot be linearised."""


@dataclass
class LinearModel:
    """``xdot = A x + B u`` about an operating point (deviations from it).

    ``B`` is ``None`` for an autonomous (closed-loop) model.
    """

    A: np.ndarray
    B: np.ndarray | None
    state_names: tuple
    input_names: tuple = ()

    def eigenvalues(self) -> np.ndarray:
        """The eigenvalues of A."""
        return np.linalg.eigvals(self.A)


@dataclass
class QuadrotorOperatingPoint:
    """The closed-loop equilibrium of the quadrotor (see the module doc)."""

    state: np.ndarray  # the 12-state, in N
    thrust_and_torques: np.ndarray  # u = [F tau_x tau_y tau_z] the controller gives there
    desired_state: np.ndarray  # [rally point, rally velocity]
    wind_force_N: np.ndarray

    @property
    def position(self) -> np.ndarray:
        return self.state[6:9]

    def offset_from_rally_point(self) -> np.ndarray:
        """Hover position minus rally point (zero without wind), m."""
        return self.position - self.desired_state[:3]


@dataclass
class ArmOperatingPoint:
    """The arm at rest with its tip on a target, held by eq (11)."""

    target_p_NQ: np.ndarray  # the target in N (the quadrotor's hover point)
    positions: np.ndarray  # q*, rad
    torques: np.ndarray  # the actuation there (the gravity compensation), N m
    effort_limits: np.ndarray  # the plant's actuator limits, N m
    mass_matrix: np.ndarray  # M(q*)


def linearize(
    system: System,
    context: Context,
    *,
    input_port_index=InputPortSelection.kNoInput,
    output_port_index=OutputPortSelection.kNoOutput,
    what: str,
    equilibrium_check_tolerance: float = 1e-6,
):
    """Drake's Linearize (AutoDiffXd), with its failures as one-line AnalysisErrors.

    Args:
        system, context: as for ``pydrake.systems.primitives.Linearize``.
        input_port_index, output_port_index: the ports to keep (default none).
        what: names the system in the error message.
        equilibrium_check_tolerance: Linearize's own check that xdot = 0.

    Returns:
        The LinearSystem.

    Raises:
        AnalysisError: the system does not convert to AutoDiffXd, the point
            is not an equilibrium, or the Jacobians are not finite.
    """
    try:
        linear = Linearize(
            system,
            context,
            input_port_index=input_port_index,
            output_port_index=output_port_index,
            equilibrium_check_tolerance=equilibrium_check_tolerance,
        )
    except (RuntimeError, ValueError, TypeError) as error:
        first_line = (str(error).strip().splitlines() or [type(error).__name__])[0]
        raise AnalysisError(f"cannot linearise {what}: {first_line}") from None
    for name in ("A", "B", "C", "D"):
        matrix = getattr(linear, name)()
        if not np.all(np.isfinite(matrix)):
            raise AnalysisError(f"cannot linearise {what}: its Jacobian {name} is not finite")
    return linear


# ---- the quadrotor ----------------------------------------------------------


def MakeQuadrotorClosedLoop(scenario: Scenario, *, gains: CascadeGains | None = None) -> Diagram:
    """The quadrotor and its cascade controller: MakeQuadrotorControlDiagram.

    The arm side (which the quadrotor does not feel) is left out, so the
    diagram is purely continuous and Linearize accepts it.

    Args:
        scenario: the scenario (quadrotor, rally point, wind, horizontal model).
        gains: replaces ``scenario.cascade_gains`` (gain sweeps).

    Returns:
        The ``quadrotor_control`` Diagram of recovery_diagram.py.
    """
    if gains is not None:
        scenario = dataclasses.replace(scenario, cascade_gains=gains)
    return MakeQuadrotorControlDiagram(scenario)


def _hover_guess(scenario: Scenario) -> np.ndarray:
    x = np.zeros(12)
    x[6:9] = scenario.rally_point_m
    return x


def _closed_loop_derivatives(diagram: Diagram, context: Context, x: np.ndarray) -> np.ndarray:
    diagram.GetSubsystemByName("quadrotor").GetMyMutableContextFromRoot(context).SetContinuousState(
        x
    )
    return diagram.EvalTimeDerivatives(context).CopyToVector()


def _required_tilt_cosine(scenario: Scenario) -> float:
    """cos of the tilt at which thrust balances weight and wind (force balance in N)."""
    weight_and_wind = scenario.quadrotor.mass_kg * frames.gravity_in_ned() + np.array(
        scenario.wind_force_N
    )
    return weight_and_wind[2] / np.linalg.norm(weight_and_wind)


def _no_hover(scenario: Scenario, reason: str) -> AnalysisError:
    wind = list(scenario.wind_force_N)
    return AnalysisError(f"wind_force_N {wind} leaves no hover for the quadrotor: {reason}")


def _newton(diagram: Diagram, context: Context, x: np.ndarray):
    """Newton's method with backtracking on the closed loop's xdot; None on failure."""
    residual = _closed_loop_derivatives(diagram, context, x)
    for _ in range(_NEWTON_ITERATIONS):
        if np.max(np.abs(residual)) < EQUILIBRIUM_TOLERANCE:
            return x
        jacobian = linearize(
            diagram, context, what="the quadrotor closed loop", equilibrium_check_tolerance=math.inf
        ).A()
        if np.linalg.cond(jacobian) > _SINGULAR_CONDITION:
            return None
        step = np.linalg.solve(jacobian, -residual)
        for _ in range(20):  # halve the step until the residual decreases
            trial = _closed_loop_derivatives(diagram, context, x + step)
            if np.all(np.isfinite(trial)) and np.linalg.norm(trial) < np.linalg.norm(residual):
                break
            step = step / 2
        else:
            return None
        x, residual = x + step, trial
    return None


def _is_singular(diagram: Diagram, context: Context, x: np.ndarray) -> bool:
    _closed_loop_derivatives(diagram, context, x)
    jacobian = linearize(
        diagram, context, what="the quadrotor closed loop", equilibrium_check_tolerance=math.inf
    ).A()
    return np.linalg.cond(jacobian) > _SINGULAR_CONDITION


def find_quadrotor_equilibrium(
    scenario: Scenario, *, gains: CascadeGains | None = None
) -> QuadrotorOperatingPoint:
    """The closed-loop equilibrium of the quadrotor: hover, offset by any wind.

    Newton's method on the closed loop's time derivatives, with Jacobians from
    Linearize, continued in the wind from the level hover at the rally point
    (no wind) to the scenario's wind.

    Args:
        scenario: the scenario.
        gains: replaces ``scenario.cascade_gains``.

    Returns:
        The operating point.

    Raises:
        AnalysisError: the wind leaves no hover (module doc).
    """
    gains = scenario.cascade_gains if gains is None else gains
    weight_and_wind_z = (
        scenario.quadrotor.mass_kg * frames.GRAVITY_M_PER_S2 + scenario.wind_force_N[2]
    )
    if weight_and_wind_z <= 0:
        raise _no_hover(
            scenario,
            f"it lifts more than the weight ({-scenario.wind_force_N[2]:.3g} N up against "
            f"{scenario.quadrotor.mass_kg * frames.GRAVITY_M_PER_S2:.3g} N), so the thrust "
            "would have to pull",
        )
    cos_needed = _required_tilt_cosine(scenario)
    if cos_needed <= gains.min_cos_tilt:
        raise _no_hover(
            scenario,
            f"holding against it needs cos(tilt) = {cos_needed:.4f}, past the thrust guard "
            f"min_cos_tilt = {gains.min_cos_tilt}",
        )
    diagram = MakeQuadrotorClosedLoop(scenario, gains=gains)
    context = diagram.CreateDefaultContext()
    wind_source = diagram.GetSubsystemByName("wind")
    wind_context = wind_source.GetMyMutableContextFromRoot(context)
    wind = np.array(scenario.wind_force_N, dtype=float)

    def set_wind(value):
        # A fresh mutable access each time: that is what invalidates the caches.
        wind_source.get_mutable_source_value(wind_context).set_value(value)

    # Continuation in the wind: from the level hover (no wind) to the full wind,
    # each Newton solve starting from the last equilibrium.
    x, fraction, increment = _hover_guess(scenario), 0.0, 1.0
    while fraction < 1.0:
        target = min(1.0, fraction + increment)
        set_wind(target * wind)
        solution = _newton(diagram, context, x)
        if solution is None:
            increment /= 2
            if increment < 1.0 / 1024:
                set_wind(wind)
                if _is_singular(diagram, context, x):
                    raise _no_hover(
                        scenario, "the closed loop has no isolated equilibrium (singular Jacobian)"
                    )
                raise _no_hover(scenario, "Newton's method found no equilibrium")
            continue
        x, fraction, increment = solution, target, min(1.0, 2 * increment)
    _closed_loop_derivatives(diagram, context, x)  # leaves the context at x
    controller = diagram.GetSubsystemByName("cascade_controller")
    u = controller.get_thrust_and_torques_output_port().Eval(
        controller.GetMyContextFromRoot(context)
    )
    cos_tilt = math.cos(x[0]) * math.cos(x[1])
    if not cos_tilt > gains.min_cos_tilt or not u[0] > 0:
        raise _no_hover(
            scenario,
            f"the only equilibrium has cos(phi) cos(theta) = {cos_tilt:.4f} and thrust "
            f"{u[0]:.4g} N, on the controller's guards",
        )
    return QuadrotorOperatingPoint(
        state=x,
        thrust_and_torques=np.array(u),
        desired_state=scenario_desired_state(scenario),
        wind_force_N=np.array(scenario.wind_force_N, dtype=float),
    )


def quadrotor_open_loop(
    scenario: Scenario, operating_point: QuadrotorOperatingPoint
) -> LinearModel:
    """The quadrotor plant linearised at the operating point, input u = [F tau].

    Without wind this is the hover at the rally point with ``F = m g``.
    """
    quadrotor = Quadrotor(parameters=scenario.quadrotor, horizontal_model=scenario.horizontal_model)
    context = quadrotor.CreateDefaultContext()
    context.SetContinuousState(operating_point.state)
    quadrotor.get_thrust_and_torques_input_port().FixValue(
        context, operating_point.thrust_and_torques
    )
    quadrotor.get_external_force_input_port().FixValue(context, operating_point.wind_force_N)
    linear = linearize(
        quadrotor,
        context,
        input_port_index=quadrotor.get_thrust_and_torques_input_port().get_index(),
        what="the quadrotor plant",
    )
    return LinearModel(linear.A(), linear.B(), QUADROTOR_STATE_NAMES, QUADROTOR_INPUT_NAMES)


def cascade_controller_jacobian(
    scenario: Scenario,
    operating_point: QuadrotorOperatingPoint,
    *,
    gains: CascadeGains | None = None,
) -> np.ndarray:
    """``D = du/dx`` (4 x 12) of the cascade controller at the operating point."""
    gains = scenario.cascade_gains if gains is None else gains
    controller = CascadeController(
        gains=gains, mass_kg=scenario.quadrotor.mass_kg, horizontal_model=scenario.horizontal_model
    )
    context = controller.CreateDefaultContext()
    controller.get_quadrotor_state_input_port().FixValue(context, operating_point.state)
    controller.get_desired_state_input_port().FixValue(context, operating_point.desired_state)
    linear = linearize(
        controller,
        context,
        input_port_index=controller.get_quadrotor_state_input_port().get_index(),
        output_port_index=controller.get_thrust_and_torques_output_port().get_index(),
        what="the cascade controller",
    )
    return linear.D()


def quadrotor_closed_loop(
    scenario: Scenario,
    operating_point: QuadrotorOperatingPoint,
    *,
    gains: CascadeGains | None = None,
) -> LinearModel:
    """The quadrotor + cascade controller closed loop, linearised (A only)."""
    diagram = MakeQuadrotorClosedLoop(scenario, gains=gains)
    context = diagram.CreateDefaultContext()
    residual = _closed_loop_derivatives(diagram, context, operating_point.state)
    if np.max(np.abs(residual)) > 1e3 * EQUILIBRIUM_TOLERANCE:
        worst = int(np.argmax(np.abs(residual)))
        raise AnalysisError(
            "the quadrotor operating point is not an equilibrium of the closed loop: "
            f"d{QUADROTOR_STATE_NAMES[worst]}/dt = {residual[worst]:.3g}"
        )
    linear = linearize(diagram, context, what="the quadrotor closed loop")
    return LinearModel(linear.A(), None, QUADROTOR_STATE_NAMES)


# ---- the arm ----------------------------------------------------------------


def MakeArmClosedLoop(
    scenario: Scenario, target_positions, *, gains: ArmGains | None = None
) -> Diagram:
    """The arm plant under eq (11) (JointStiffnessController), the target held fixed.

    Subsystems ``arm_plant`` (MakeArmPlant at the scenario's mount),
    ``pd_gravity_controller`` (Kp, Kd of the scenario) and
    ``desired_joint_state`` (a constant ``[q_d, 0]``).

    Returns:
        The Diagram, named ``arm_closed_loop``, with no ports.
    """
    gains = scenario.arm_gains if gains is None else gains
    builder = DiagramBuilder()
    plant = builder.AddNamedSystem(
        "arm_plant", MakeArmPlant(scenario.arm_mount.GetDeterministicValue())
    )
    controller = builder.AddNamedSystem(
        "pd_gravity_controller",
        JointStiffnessController(plant, np.array(gains.kp), np.array(gains.kd)),
    )
    desired = builder.AddNamedSystem(
        "desired_joint_state",
        ConstantVectorSource(np.concatenate([np.asarray(target_positions, float), np.zeros(3)])),
    )
    builder.Connect(desired.get_output_port(), controller.get_input_port_desired_state())
    builder.Connect(plant.get_state_output_port(), controller.get_input_port_estimated_state())
    builder.Connect(controller.get_output_port_actuation(), plant.get_actuation_input_port())
    diagram = builder.Build()
    diagram.set_name(ARM_CLOSED_LOOP_NAME)
    return diagram


def arm_equilibrium(scenario: Scenario, target_p_NQ=None) -> ArmOperatingPoint:
    """The arm at rest with its tip on the target (default: the rally point).

    The joint angles come from the package's corrected Appendix 3 IK with the
    scenario's elbow branch; the torques are the PD + gravity controller's
    output there (its gravity compensation).

    Raises:
        AnalysisError: the target is outside the arm's reach, or holding it
            needs more than the actuators' effort limit.
    """
    target = np.asarray(scenario.rally_point_m if target_p_NQ is None else target_p_NQ, float)
    X_NA = scenario.arm_mount.GetDeterministicValue()
    plant = MakeArmPlant(X_NA)
    kinematics = ArmKinematics(link_lengths_from_plant(plant))
    distance = kinematics.distance_from_shoulder(X_NA, target)
    if distance > kinematics.reach:
        raise AnalysisError(
            f"no arm equilibrium reaches the hover point {np.round(target, 6).tolist()}: it is "
            f"{distance:.3f} m from the shoulder, outside the reach {kinematics.reach:.3f} m"
        )
    q_star = kinematics.inverse(
        frames.ArmMount(X_NA).p_AQ(target),
        ELBOW_SIGN[scenario.elbow_branch],
        scenario.arm_initial_positions_rad[0],
    )
    diagram = MakeArmClosedLoop(scenario, q_star)
    context = diagram.CreateDefaultContext()
    arm = diagram.GetSubsystemByName("arm_plant")
    arm_context = arm.GetMyMutableContextFromRoot(context)
    arm.SetPositions(arm_context, q_star)
    controller = diagram.GetSubsystemByName("pd_gravity_controller")
    torques = controller.get_output_port_actuation().Eval(controller.GetMyContextFromRoot(context))
    limits = np.array(
        [arm.get_joint_actuator(index).effort_limit() for index in arm.GetJointActuatorIndices()]
    )
    if np.any(np.abs(torques) >= limits):
        raise AnalysisError(
            "the arm configuration that reaches the hover point is not an equilibrium: "
            f"holding it needs {np.round(torques, 3).tolist()} N m, beyond the effort limits "
            f"{limits.tolist()} N m"
        )
    return ArmOperatingPoint(
        target_p_NQ=target,
        positions=np.asarray(q_star, float),
        torques=np.asarray(torques, float),
        effort_limits=limits,
        mass_matrix=arm.CalcMassMatrix(arm_context),
    )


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
    gains = scenario.arm_gains if gains is None else gains
    plant = MakeArmPlant(scenario.arm_mount.GetDeterministicValue())
    controller = JointStiffnessController(plant, np.array(gains.kp), np.array(gains.kd))
    context = controller.CreateDefaultContext()
    state = np.concatenate([operating_point.positions, np.zeros(3)])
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
    arm = diagram.GetSubsystemByName("arm_plant")
    arm.SetPositions(arm.GetMyMutableContextFromRoot(context), operating_point.positions)
    residual = diagram.EvalTimeDerivatives(context).CopyToVector()
    if np.max(np.abs(residual)) > 1e3 * EQUILIBRIUM_TOLERANCE:
        raise AnalysisError(
            "the arm configuration that reaches the hover point is not an equilibrium of "
            f"eq (11): |qddot| = {np.max(np.abs(residual)):.3g}"
        )
    linear = linearize(diagram, context, what="the arm closed loop")
    return LinearModel(linear.A(), None, ARM_STATE_NAMES)


# ---- symbolic ---------------------------------------------------------------


@dataclass
class SymbolicLinearization:
    """A and B of the quadrotor at hover as Expressions in its parameters."""

    A: np.ndarray  # 12 x 12 of Expression
    B: np.ndarray  # 12 x 4 of Expression
    parameters: dict  # PARAMETER_NAMES entry -> Variable
    state_names: tuple = QUADROTOR_STATE_NAMES
    input_names: tuple = QUADROTOR_INPUT_NAMES

    def evaluate(self, parameter_values: dict) -> tuple:
        """(A, B) as floats for ``{parameter name: value}`` (PARAMETER_NAMES keys)."""
        environment = {
            self.parameters[name]: float(value) for name, value in parameter_values.items()
        }

        def numeric(matrix):
            return np.array([[entry.Evaluate(environment) for entry in row] for row in matrix])

        return numeric(self.A), numeric(self.B)

    def nonzero_entries(self) -> list:
        """``[(matrix, row name, column name, formula text)]`` for every nonzero entry."""
        entries = []
        for label, matrix, columns in (
            ("A", self.A, self.state_names),
            ("B", self.B, self.input_names),
        ):
            for i, row in enumerate(matrix):
                for j, entry in enumerate(row):
                    if not entry.EqualTo(Expression(0.0)):
                        entries.append(
                            (label, self.state_names[i], columns[j], formula_text(entry))
                        )
        return entries


def symbolic_hover_linearization(scenario: Scenario) -> SymbolicLinearization:
    """The quadrotor's A and B at hover (thrust m g, level, at rest), as formulas.

    The Quadrotor of the scenario's horizontal model is converted to the
    ``Expression`` scalar type; its numeric parameters (PARAMETER_NAMES) are
    set to symbolic variables (mass as ``m``, gravity as ``g``); its state and
    input to variables; the Jacobians of the time derivatives it evaluates are
    taken symbolically and the hover is substituted, ``F = m g``.  Rotor speed
    is zero, as in the plant (quadrotor_dynamics).
    """
    quadrotor = Quadrotor(
        parameters=scenario.quadrotor, horizontal_model=scenario.horizontal_model
    ).ToSymbolic()
    context = quadrotor.CreateDefaultContext()
    parameters = {name: Variable(PARAMETER_SYMBOLS.get(name, name)) for name in PARAMETER_NAMES}
    context.get_mutable_numeric_parameter(0).SetFromVector(
        np.array([Expression(parameters[name]) for name in PARAMETER_NAMES])
    )
    x = [Variable(name) for name in QUADROTOR_STATE_NAMES]
    u = [Variable(name) for name in QUADROTOR_INPUT_NAMES]
    context.SetContinuousState(np.array([Expression(v) for v in x]))
    quadrotor.get_thrust_and_torques_input_port().FixValue(
        context, np.array([Expression(v) for v in u])
    )
    quadrotor.get_external_force_input_port().FixValue(context, np.array([Expression(0.0)] * 3))
    xdot = quadrotor.EvalTimeDerivatives(context).CopyToVector()
    hover = {v: Expression(0.0) for v in x}
    for i, value in enumerate(scenario.rally_point_m):
        hover[x[6 + i]] = Expression(float(value))
    hover[u[0]] = parameters["mass"] * parameters["gravity"]
    for v in u[1:]:
        hover[v] = Expression(0.0)

    def at_hover(matrix):
        return np.array([[simplify(entry.Substitute(hover)) for entry in row] for row in matrix])

    return SymbolicLinearization(
        A=at_hover(Jacobian(xdot, x)), B=at_hover(Jacobian(xdot, u)), parameters=parameters
    )


def simplify(expression: Expression) -> Expression:
    """Cancels common factors of a rational monomial expression.

    Drake keeps ``a / b`` as a division node, so ``(m g) / m`` stays as it is;
    rewritten as ``a * b^-1`` the product's factory merges the powers of equal
    bases and ``Expand`` collects the sum.
    """
    return _division_as_power(expression).Expand()


def _division_as_power(expression: Expression) -> Expression:
    kind = expression.get_kind()
    if kind in (ExpressionKind.Constant, ExpressionKind.Var):
        return expression
    function, arguments = expression.Unapply()
    arguments = [_division_as_power(a) if isinstance(a, Expression) else a for a in arguments]
    if kind == ExpressionKind.Div:
        numerator, denominator = arguments
        return numerator * denominator**-1
    return function(*arguments)


def formula_text(expression: Expression) -> str:
    """``-1/m``, ``g``, ``1/Ixx``: a product of powers written as a fraction."""
    kind = expression.get_kind()
    if kind == ExpressionKind.Constant:
        return f"{expression.Evaluate():g}"
    if kind == ExpressionKind.Var:
        return str(expression)
    coefficient, factors = 1.0, [expression]
    if kind == ExpressionKind.Mul:
        _, arguments = expression.Unapply()
        coefficient, factors = float(arguments[0]), arguments[1:]
    numerator, denominator = [], []
    for factor in factors:
        factor_kind = factor.get_kind()
        if factor_kind == ExpressionKind.Var:
            numerator.append(str(factor))
            continue
        if factor_kind != ExpressionKind.Pow:
            return str(expression)
        base, exponent = factor.Unapply()[1]
        if base.get_kind() != ExpressionKind.Var or exponent.get_kind() != ExpressionKind.Constant:
            return str(expression)
        power = exponent.Evaluate()
        text = str(base) if abs(power) == 1 else f"{base}^{abs(power):g}"
        (numerator if power > 0 else denominator).append(text)
    sign = "-" if coefficient < 0 else ""
    magnitude = abs(coefficient)
    top = " ".join(([f"{magnitude:g}"] if magnitude != 1 or not numerator else []) + numerator)
    if not denominator:
        return sign + top
    bottom = denominator[0] if len(denominator) == 1 else "(" + " ".join(denominator) + ")"
    return f"{sign}{top}/{bottom}"


def scaled_scenario(scenario: Scenario, gain_set: str, scale: float) -> Scenario:
    """A copy of the scenario with one of GAIN_SETS scaled (P and D alike)."""
    if gain_set not in GAIN_SETS:
        raise ValueError(f"gain_set must be one of {list(GAIN_SETS)}, got {gain_set!r}")
    if gain_set == "K_arm":
        arm = scenario.arm_gains
        gains = ArmGains(kp=[scale * k for k in arm.kp], kd=[scale * k for k in arm.kd])
        return dataclasses.replace(scenario, arm_gains=gains)
    cascade = scenario.cascade_gains
    scaled = [scale * k for k in getattr(cascade, gain_set)]
    return dataclasses.replace(
        scenario, cascade_gains=dataclasses.replace(cascade, **{gain_set: scaled})
    )
