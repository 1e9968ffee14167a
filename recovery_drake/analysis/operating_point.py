"""The operating points of the recovery system's two loops.

Quadrotor.  The operating point is the equilibrium of the closed loop (plant +
cascade controller, ``MakeQuadrotorControlDiagram``), found by Newton's method
on the closed loop's own time derivatives.  Without wind it is the hover at the
rally point (thrust ``m g``, level).  A constant wind (``wind_force_N``) needs a
tilt to hold against, and the paper's controller has no integral action, so the
quadrotor then hovers tilted and *offset* from the rally point; that offset
hover is what a run converges to, so it is the point we linearise about (and the
arm's target).  A wind "leaves no hover" when no such equilibrium exists inside
the controller's guards: the thrust would have to pull (the wind lifts more than
the weight), or the tilt needed passes the thrust guard of eq (13b)
(``tilt_cosine <= min_cos_tilt``; the asin clips of eq 15 lie beyond it), or the
closed loop has no isolated equilibrium (a zero gain against the wind).  Then,
as for a hover point outside the arm's reach, an ``AnalysisError`` says so in
one line.

The equilibrium is solved in a given diagram Context
(``solve_quadrotor_equilibrium``), so a gain sweep that changes the
controller's gains in that Context (``CascadeController.SetGains``) finds each
scale's equilibrium on one diagram.

Arm.  At rest with its tip on the hover point, held by eq (11)
(``MakeArmClosedLoop``, the target fixed).
"""

import dataclasses
import math
from dataclasses import dataclass

import numpy as np
from pydrake.systems.framework import Context, Diagram, DiagramBuilder
from pydrake.systems.primitives import ConstantVectorSource

from recovery_drake.analysis.linearize import AnalysisError, linearize
from recovery_drake.model import frames
from recovery_drake.model.aerodynamics import air_velocity_in_carrier_frame
from recovery_drake.model.arm_kinematics import ELBOW_SIGN, ArmKinematics
from recovery_drake.model.cascade_law import tilt_cosine
from recovery_drake.model.state import (
    JOINT_ANGLES,
    POSITION,
    TARGET_POSITION,
    ArmState,
    JointAngles,
    QuadrotorInput,
    QuadrotorState,
    Vector3,
)
from recovery_drake.scenario import ArmGains, Scenario, SensingParameters, scenario_to_yaml
from recovery_drake.systems.arm_plant import MakeArmPlant, link_lengths_from_plant
from recovery_drake.systems.diagrams import (
    AddPdGravityController,
    MakeQuadrotorControlDiagram,
    scenario_desired_state,
)
from recovery_drake.systems.names import (
    AIR_VELOCITY,
    ARM_CLOSED_LOOP_DIAGRAM,
    ARM_PLANT,
    CASCADE_CONTROLLER,
    INTEGRAL_CONTROLLER,
    PD_GRAVITY_CONTROLLER,
    QUADROTOR,
    WIND,
)

# The constant target of the arm closed loop (the analysis's own subsystem).
DESIRED_JOINT_STATE = "desired_joint_state"

# |xdot| below which a point counts as an equilibrium (m/s^2, rad/s^2).
EQUILIBRIUM_TOLERANCE = 1e-9
_NEWTON_ITERATIONS = 50
_SINGULAR_CONDITION = 1e12


@dataclass
class QuadrotorOperatingPoint:
    """The closed-loop equilibrium of the quadrotor (see the module doc)."""

    state: np.ndarray  # the 12-state (QuadrotorState), in N
    thrust_and_torques: np.ndarray  # u = [F tau_x tau_y tau_z] the controller gives there
    desired_state: np.ndarray  # [rally point, rally velocity] (QuadrotorTarget)
    wind_force_N: np.ndarray
    # The controller's own continuous state there (the integral controller's
    # integrated error), after the 12-state in MakeQuadrotorControlDiagram's
    # order; empty for the cascade.
    controller_state: np.ndarray = None

    def full_state(self) -> np.ndarray:
        """The closed loop's continuous state: the 12-state, then the controller's."""
        extra = np.zeros(0) if self.controller_state is None else self.controller_state
        return np.concatenate([self.state, extra])

    @property
    def position(self) -> np.ndarray:
        return self.state[POSITION]

    def offset_from_rally_point(self) -> np.ndarray:
        """Hover position minus rally point (zero without wind), m."""
        return self.position - self.desired_state[TARGET_POSITION]


@dataclass
class ArmOperatingPoint:
    """The arm at rest with its tip on a target, held by eq (11)."""

    target_p_NQ: np.ndarray  # the target in N (the quadrotor's hover point)
    positions: np.ndarray  # q*, rad
    torques: np.ndarray  # the actuation there (the gravity compensation), N m
    effort_limits: np.ndarray  # the plant's actuator limits, N m
    mass_matrix: np.ndarray  # M(q*)


# ---- the quadrotor ----------------------------------------------------------


def set_quadrotor_state(diagram: Diagram, context: Context, x) -> None:
    """Puts the quadrotor of a MakeQuadrotorControlDiagram context at the 12-state x."""
    diagram.GetSubsystemByName(QUADROTOR).GetMyMutableContextFromRoot(context).SetContinuousState(x)


def quadrotor_state_of(diagram: Diagram, context: Context) -> np.ndarray:
    """The quadrotor's 12-state in a MakeQuadrotorControlDiagram context."""
    quadrotor = diagram.GetSubsystemByName(QUADROTOR)
    return quadrotor.GetMyContextFromRoot(context).get_continuous_state_vector().CopyToVector()


def closed_loop_derivatives(diagram: Diagram, context: Context, x) -> np.ndarray:
    """The closed loop's xdot at its continuous state x (the context is left at x).

    ``x`` is the whole diagram's continuous state: the quadrotor's 12-state and
    a controller's own (the integral controller's integrated error), in the
    diagram's order.
    """
    context.SetContinuousState(x)
    return diagram.EvalTimeDerivatives(context).CopyToVector()


def _hover_guess(diagram: Diagram, context: Context, scenario: Scenario) -> np.ndarray:
    """The level hover at the rally point, the controller's own state zero."""
    context.SetContinuousState(np.zeros(context.num_continuous_states()))
    x = QuadrotorState.Zero()
    x[POSITION] = scenario.rally_point_m
    set_quadrotor_state(diagram, context, np.array(x[:], dtype=float))
    return context.get_continuous_state_vector().CopyToVector()


def _required_tilt_cosine(scenario: Scenario) -> float:
    """cos of the tilt at which thrust balances weight and wind (force balance in N)."""
    weight_and_wind = scenario.quadrotor.mass_kg * frames.gravity_in_ned() + np.array(
        scenario.wind_force_N
    )
    return weight_and_wind[2] / np.linalg.norm(weight_and_wind)


def _no_hover(scenario: Scenario, reason: str) -> AnalysisError:
    wind = list(scenario.wind_force_N)
    return AnalysisError(f"wind_force_N {wind} leaves no hover for the quadrotor: {reason}")


def _closed_loop_jacobian(diagram: Diagram, context: Context) -> np.ndarray:
    return linearize(
        diagram, context, what="the quadrotor closed loop", equilibrium_check_tolerance=math.inf
    ).A()


def _newton(diagram: Diagram, context: Context, x: np.ndarray):
    """Newton's method with backtracking on the closed loop's xdot; None on failure."""
    residual = closed_loop_derivatives(diagram, context, x)
    for _ in range(_NEWTON_ITERATIONS):
        if np.max(np.abs(residual)) < EQUILIBRIUM_TOLERANCE:
            return x
        jacobian = _closed_loop_jacobian(diagram, context)
        if np.linalg.cond(jacobian) > _SINGULAR_CONDITION:
            return None
        step = np.linalg.solve(jacobian, -residual)
        for _ in range(20):  # halve the step until the residual decreases
            trial = closed_loop_derivatives(diagram, context, x + step)
            if np.all(np.isfinite(trial)) and np.linalg.norm(trial) < np.linalg.norm(residual):
                break
            step = step / 2
        else:
            return None
        x, residual = x + step, trial
    return None


def _is_singular(diagram: Diagram, context: Context, x: np.ndarray) -> bool:
    closed_loop_derivatives(diagram, context, x)
    return np.linalg.cond(_closed_loop_jacobian(diagram, context)) > _SINGULAR_CONDITION


def quadrotor_controller(diagram: Diagram):
    """The quadrotor controller of a MakeQuadrotorControlDiagram: the cascade or the
    integral one (a user's own has no parameters the equilibrium can read)."""
    for name in (CASCADE_CONTROLLER, INTEGRAL_CONTROLLER):
        if diagram.HasSubsystemNamed(name):
            return diagram.GetSubsystemByName(name)
    raise AnalysisError(
        "the quadrotor's equilibrium is found for the cascade and the integral controllers "
        "only (quadrotor_controller: cascade or integral)"
    )


# The quadrotor control diagrams find_quadrotor_equilibrium keeps, by their
# structure: a sweep's summaries solve one equilibrium a sample, and in
# pydrake 1.51 a diagram of Python systems (the compiled ones are Python
# Diagrams) is never freed, so a diagram a sample grew a worker by a megabyte.
_CONTROL_DIAGRAMS = {}
_CONTROL_DIAGRAMS_KEPT = 8


def _control_structure(scenario: Scenario) -> str:
    """The scenario with what the control diagram holds as Context values (the
    air's velocity, a ConstantVectorSource) or does not hold (the sensing, the
    seed) at fixed values."""
    air = dataclasses.replace(
        scenario.air, mean_wind_m_per_s=[0.0, 0.0, 0.0], carrier_velocity_m_per_s=[0.0, 0.0, 0.0]
    )
    fixed = dataclasses.replace(
        scenario, air=air, sensing=SensingParameters(), random_seed=Scenario().random_seed
    )
    return scenario_to_yaml(fixed)


def find_quadrotor_equilibrium(scenario: Scenario) -> QuadrotorOperatingPoint:
    """The closed-loop equilibrium of the quadrotor: hover, offset by any wind.

    Solves (solve_quadrotor_equilibrium) in a fresh context of
    MakeQuadrotorControlDiagram(scenario), a diagram kept for scenarios of
    the same structure (the air's velocity set in the context).

    Raises:
        AnalysisError: the wind leaves no hover (module doc).
    """
    key = _control_structure(scenario)
    diagram = _CONTROL_DIAGRAMS.pop(key, None)
    if diagram is None:
        diagram = MakeQuadrotorControlDiagram(scenario)
    _CONTROL_DIAGRAMS[key] = diagram
    while len(_CONTROL_DIAGRAMS) > _CONTROL_DIAGRAMS_KEPT:
        _CONTROL_DIAGRAMS.pop(next(iter(_CONTROL_DIAGRAMS)))
    context = diagram.CreateDefaultContext()
    if diagram.HasSubsystemNamed(AIR_VELOCITY):
        source = diagram.GetSubsystemByName(AIR_VELOCITY)
        source.get_mutable_source_value(source.GetMyMutableContextFromRoot(context)).set_value(
            air_velocity_in_carrier_frame(
                scenario.air.mean_wind_m_per_s, scenario.air.carrier_velocity_m_per_s
            )
        )
    return solve_quadrotor_equilibrium(diagram, context, scenario)


def solve_quadrotor_equilibrium(
    diagram: Diagram, context: Context, scenario: Scenario
) -> QuadrotorOperatingPoint:
    """The closed-loop equilibrium for the controller parameters held in ``context``.

    Newton's method on the closed loop's time derivatives, with Jacobians from
    Linearize, continued in the wind from the level hover at the rally point
    (no wind) to the scenario's wind.  The context is left at the equilibrium,
    with the scenario's wind.

    Args:
        diagram: a MakeQuadrotorControlDiagram of the scenario.
        context: its context; the cascade controller's gains and thrust guard
            are read from it.
        scenario: the scenario (the plant's mass, the rally point, the wind).

    Returns:
        The operating point.

    Raises:
        AnalysisError: the wind leaves no hover (module doc).
    """
    controller = quadrotor_controller(diagram)
    parameters = controller.get_parameters(controller.GetMyContextFromRoot(context))
    if isinstance(parameters, tuple):  # the integral controller's (cascade, integral)
        parameters = parameters[0]
    min_cos_tilt = float(parameters.min_cos_tilt)
    weight = scenario.quadrotor.mass_kg * frames.GRAVITY_M_PER_S2
    wind = Vector3(np.array(scenario.wind_force_N, float))
    if weight + wind.z <= 0:  # z is down in N: a negative z lifts
        raise _no_hover(
            scenario,
            f"it lifts more than the weight ({-wind.z:.3g} N up against "
            f"{weight:.3g} N), so the thrust would have to pull",
        )
    cos_needed = _required_tilt_cosine(scenario)
    if cos_needed <= min_cos_tilt:
        raise _no_hover(
            scenario,
            f"holding against it needs cos(tilt) = {cos_needed:.4f}, past the thrust guard "
            f"min_cos_tilt = {min_cos_tilt}",
        )
    wind_source = diagram.GetSubsystemByName(WIND)
    wind_context = wind_source.GetMyMutableContextFromRoot(context)
    wind = np.array(scenario.wind_force_N, dtype=float)

    def set_wind(value):
        # A fresh mutable access each time: that is what invalidates the caches.
        wind_source.get_mutable_source_value(wind_context).set_value(value)

    # Continuation in the wind: from the level hover (no wind) to the full wind,
    # each Newton solve starting from the last equilibrium.
    x, fraction, increment = _hover_guess(diagram, context, scenario), 0.0, 1.0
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
    closed_loop_derivatives(diagram, context, x)  # leaves the context at x
    u = controller.GetOutputPort("thrust_and_torques").Eval(
        controller.GetMyContextFromRoot(context)
    )
    full = x
    x = quadrotor_state_of(diagram, context)
    state = QuadrotorState(x)
    cos_tilt = float(tilt_cosine(state.phi, state.theta))
    thrust = QuadrotorInput(u).F
    if not cos_tilt > min_cos_tilt or not thrust > 0:
        raise _no_hover(
            scenario,
            f"the only equilibrium has cos(phi) cos(theta) = {cos_tilt:.4f} and thrust "
            f"{thrust:.4g} N, on the controller's guards",
        )
    return QuadrotorOperatingPoint(
        state=x,
        thrust_and_torques=np.array(u),
        desired_state=scenario_desired_state(scenario),
        wind_force_N=wind,
        controller_state=full[len(x) :],
    )


# ---- the arm ----------------------------------------------------------------


def MakeArmClosedLoop(
    scenario: Scenario, target_positions, *, gains: ArmGains | None = None
) -> Diagram:
    """The arm plant under eq (11) (AddPdGravityController), the target held fixed.

    Subsystems ``arm_plant`` (MakeArmPlant at the scenario's mount),
    ``pd_gravity_controller`` (AddPdGravityController, the one place eq 11 is
    wired, with Kp, Kd of the scenario or ``gains``) and
    ``desired_joint_state`` (a constant ``[q_d, 0]``).

    Returns:
        The Diagram, named ``arm_closed_loop``, with no ports.
    """
    gains = scenario.arm_gains if gains is None else gains
    builder = DiagramBuilder()
    plant = builder.AddNamedSystem(
        ARM_PLANT, MakeArmPlant(scenario.arm_mount.GetDeterministicValue())
    )
    pd_gravity = AddPdGravityController(builder, plant, gains)
    desired = ArmState.Zero()
    desired[JOINT_ANGLES] = np.asarray(target_positions, float)
    source = builder.AddNamedSystem(
        DESIRED_JOINT_STATE, ConstantVectorSource(np.array(desired[:], dtype=float))
    )
    builder.Connect(source.get_output_port(), pd_gravity.get_input_port_desired_state())
    diagram = builder.Build()
    diagram.set_name(ARM_CLOSED_LOOP_DIAGRAM)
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
    kinematics = ArmKinematics(link_lengths_from_plant(MakeArmPlant(X_NA)))
    distance = kinematics.distance_from_shoulder(X_NA, target)
    if distance > kinematics.reach:
        raise AnalysisError(
            f"no arm equilibrium reaches the hover point {np.round(target, 6).tolist()}: it is "
            f"{distance:.3f} m from the shoulder, outside the reach {kinematics.reach:.3f} m"
        )
    q_star = kinematics.inverse(
        frames.ArmMount(X_NA).p_AQ(target),
        ELBOW_SIGN[scenario.elbow_branch],
        JointAngles(scenario.arm_initial_positions_rad).q1,
    )
    diagram = MakeArmClosedLoop(scenario, q_star)
    context = diagram.CreateDefaultContext()
    arm = diagram.GetSubsystemByName(ARM_PLANT)
    arm_context = arm.GetMyMutableContextFromRoot(context)
    arm.SetPositions(arm_context, q_star)
    controller = diagram.GetSubsystemByName(PD_GRAVITY_CONTROLLER)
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
