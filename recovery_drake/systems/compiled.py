"""The compiled backend: the hot-path systems as Drake SymbolicVectorSystems.

Each class here stands in for the Python TemplateSystem of the same name
(quadrotor.py, cascade_controller.py, ik_planner.py, capture_monitor.py): the
same ports, the same accessors, the same numbers.  The equations are not
written again: each system calls the very model functions the Python system
calls (model/), once, with ``pydrake.symbolic`` Variables, and hands the
resulting expressions to Drake's C++ ``SymbolicVectorSystem``, which then
evaluates them without Python on the simulation's hot path.

Each compiled system is a small Diagram:

- constants and gains enter through a ``ConstantVectorSource`` whose value is a
  numeric parameter of the Context (a SymbolicVectorSystem's own parameters
  default to NaN, a trap for every new Context), so ``SetGains`` and a sweep
  edit a Context exactly as with the Python systems;
- state lives in an ``Integrator`` fed by a stateless SymbolicVectorSystem, so
  the default Context starts at the scenario's initial state; pydrake 1.51's
  SymbolicVectorSystem with no state aborts in DoCalcTimeDerivatives unless it
  is given a dummy ``dynamics=[0]`` (which declares no state);
- a once-only event (scope entry, capture) is an ``EventLatchSystem`` (Python:
  discrete state and a witness function, which a SymbolicVectorSystem cannot
  hold) on a signed distance computed here; its output port depends on
  discrete state alone, so Drake caches it between events;
- the IK planner is staged (target point, then joint angles, then the desired
  state), so that Drake's expression evaluation, which does not share
  repeated subexpressions, evaluates each stage's result once.

The diagrams convert to AutoDiffXd (a SymbolicVectorSystem differentiates its
expressions) and to Expression; converted, they are plain Diagrams with the
same subsystems and ports.
"""

import numpy as np
from pydrake.math import RigidTransform
from pydrake.symbolic import Expression, MakeVectorVariable, Variable
from pydrake.systems.framework import Diagram, DiagramBuilder
from pydrake.systems.primitives import (
    ConstantVectorSource,
    Demultiplexer,
    Integrator,
    Multiplexer,
    SymbolicVectorSystem,
)

from recovery_drake.model import frames
from recovery_drake.model.actuators import speed_limited_joint_torques
from recovery_drake.model.aerodynamics import DragParameters, gust_velocity, rotor_drag_force
from recovery_drake.model.arm_kinematics import (
    ELBOW_SIGN,
    JOINT_VELOCITY_REFERENCES,
    ArmKinematics,
    damped_solve,
)
from recovery_drake.model.cascade_law import CascadeParameters, cascade_control_law
from recovery_drake.model.grasp import soft_catch_margin, tip_velocity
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
from recovery_drake.model.scalar import norm
from recovery_drake.model.state import (
    ARM_JOINT_COUNT,
    ARM_STATE_SIZE,
    JOINT_ANGLES,
    JOINT_RATES,
    POSITION,
    QUADROTOR_INPUT_SIZE,
    QUADROTOR_STATE_SIZE,
    QUADROTOR_TARGET_SIZE,
    VECTOR3_SIZE,
    VELOCITY,
    ArmState,
    EventState,
    QuadrotorState,
    QuadrotorTarget,
    TipPosition,
    size,
)
from recovery_drake.scenario import (
    AirParameters,
    CascadeGains,
    IntegralControllerDesign,
    QuadrotorParameters,
    Scenario,
)
from recovery_drake.systems.aerodynamics import GUST_ROW_SIZE, drag_parameter_vector
from recovery_drake.systems.cascade_controller import (
    cascade_parameter_vector,
    set_assumed_mass,
    set_gains,
)
from recovery_drake.systems.event_latch import EventLatchSystem
from recovery_drake.systems.integral_controller import integral_controller_vectors
from recovery_drake.systems.quadrotor import quadrotor_constant_vector

# The size of EventState ([fired, time]).
_EVENT_SIZE = size(EventState)


def _expressions(values) -> np.ndarray:
    return np.array([v if isinstance(v, Expression) else Expression(v) for v in values])


def _stateless_system(inputs, outputs, time: Variable = None) -> SymbolicVectorSystem:
    """A SymbolicVectorSystem with no state: ``output = f(input)`` (or ``f(time, input)``).

    ``dynamics=[0]`` with no state variables declares no state; without it
    pydrake 1.51 aborts in DoCalcTimeDerivatives.
    """
    if time is None:
        return SymbolicVectorSystem(
            input=np.asarray(inputs), dynamics=_expressions([0.0]), output=_expressions(outputs)
        )
    return SymbolicVectorSystem(
        time=time,
        input=np.asarray(inputs),
        dynamics=_expressions([0.0]),
        output=_expressions(outputs),
    )


def _variables(name, view_or_size):
    """Symbolic Variables for an input, and the same as Expressions.

    The model functions get the Expressions: numpy's matmul on an object array
    of bare Variables warns of invalid values.
    """
    n = view_or_size if isinstance(view_or_size, int) else size(view_or_size)
    variables = MakeVectorVariable(n, name)
    return variables, _expressions(variables)


def _tracing():
    """Suppresses numpy's "invalid value" warning while expressions are built.

    numpy reports the processor's floating-point flags after an operation on
    object arrays, and Drake's symbolic arithmetic can leave the invalid flag
    set without any number being computed; building expressions computes no
    number, so the flag means nothing here.
    """
    return np.errstate(invalid="ignore")


def _blend(fired, after, before):
    """``after`` once fired (1), ``before`` until then (0), bit for bit.

    ``fired after + (1 - fired) before`` is exactly one of the two (a finite
    number times 0 is 0), unlike ``before + fired (after - before)``, whose
    rounding the IK's acos amplifies at the edge of the reach; and unlike an
    if-then-else it has a derivative for AutoDiffXd.
    """
    return fired * np.asarray(after) + (1.0 - fired) * np.asarray(before)


def _check_choice(name, value, choices):
    if value not in choices:
        raise ValueError(f"{name} must be one of {sorted(choices)}, got {value!r}")


def trace_reach(mount: frames.ArmMount, kinematics: ArmKinematics, p_NQ) -> list:
    """The IK planner's first stage: ``[p_A_target (3), distance outside the reach]``.

    The target is the point of the reachable ball nearest the quadrotor's
    centre of mass p_NQ, in the arm's base frame A (Appendix 3).
    """
    p_AQ = mount.p_AQ(p_NQ)
    return [*kinematics.nearest_reachable(p_AQ), kinematics.distance_outside_reach(p_AQ)]


def trace_joint_angles(kinematics: ArmKinematics, elbow_branch, p_A_target, arm, fired):
    """The IK planner's second stage: the joint angles of the target (q1 on the base axis).

    Before entry (``fired`` 0) the IK's result is not used, and the target
    lies on the edge of the reach, where acos' is infinite: an AutoDiffXd
    evaluation there fails on NaN.  So before entry the IK solves for a
    regular point instead (the elbow at 90 deg), and after entry for the
    target: p_regular + fired (target - p_regular).
    """
    p_regular = kinematics.forward(np.array([0.0, 0.0, np.pi / 2]))
    gated = _blend(fired, p_A_target, p_regular)
    return kinematics.inverse(gated, ELBOW_SIGN[elbow_branch], ArmState(arm).q1)


def trace_capture(
    mount: frames.ArmMount,
    kinematics: ArmKinematics,
    x,
    arm,
    capture_radius_m: float,
    max_capture_speed_m_per_s=None,
) -> list:
    """The capture monitor's kinematics: ``[p_NT (3), |p_NT - p_NQ|, capture margin]``.

    The margin (model/grasp.soft_catch_margin) falls to zero at the capture:
    the tip within the capture radius (assumption 8) and, for a gripper, slow
    enough relative to the quadrotor.
    """
    p_NT = mount.p_NQ(kinematics.forward(arm[JOINT_ANGLES]))
    distance = norm(p_NT - x[POSITION])
    speed = None
    if max_capture_speed_m_per_s is not None:
        v_NT = tip_velocity(arm, kinematics, mount.X_NA.rotation().matrix())
        speed = norm(v_NT - x[VELOCITY])
    margin = soft_catch_margin(distance, speed, capture_radius_m, max_capture_speed_m_per_s)
    return [*p_NT, distance, margin]


class _ParameterisedDiagram(Diagram):
    """A compiled system whose constants are its ``parameters`` source's value."""

    def get_mutable_parameter_vector(self, context):
        """The parameter BasicVector of this system's context (the Python twin's layout)."""
        return self._parameters.get_mutable_source_value(
            self.GetMutableSubsystemContext(self._parameters, context)
        )


class CompiledQuadrotor(_ParameterisedDiagram):
    """The Quadrotor (Appendix 1, eq 10) evaluated in C++.

    Ports as Quadrotor's: inputs ``thrust_and_torques`` and ``external_force``
    (which, unlike the Python system's, must be connected or fixed: a C++
    input has no default), output ``state``.  Subsystems: ``constants``
    (QuadrotorConstants, a Context parameter), ``inputs`` (a Multiplexer),
    ``equations`` (the SymbolicVectorSystem of quadrotor_state_derivative) and
    ``integrator`` (the 12-state).
    """

    def __init__(
        self,
        parameters: QuadrotorParameters = None,
        horizontal_model: str = "as_printed",
        default_state=None,
    ):
        Diagram.__init__(self)
        _check_choice("horizontal_model", horizontal_model, HORIZONTAL_SIGN)
        self._horizontal_model = horizontal_model
        parameters = QuadrotorParameters() if parameters is None else parameters
        with _tracing():
            x, x_e = _variables("x", QuadrotorState)
            u, u_e = _variables("u", QUADROTOR_INPUT_SIZE)
            f_N, f_N_e = _variables("f_N", VECTOR3_SIZE)
            c, c_e = _variables("c", QuadrotorConstants)
            xdot = quadrotor_state_derivative_of(
                x_e, u_e, f_N_e, c_e, HORIZONTAL_SIGN[horizontal_model]
            )

        builder = DiagramBuilder()
        self._parameters = builder.AddNamedSystem(
            "constants", ConstantVectorSource(quadrotor_constant_vector(parameters))
        )
        inputs = builder.AddNamedSystem(
            "inputs",
            Multiplexer([QUADROTOR_STATE_SIZE, QUADROTOR_INPUT_SIZE, VECTOR3_SIZE, c.size]),
        )
        equations = builder.AddNamedSystem(
            "equations", _stateless_system(np.concatenate([x, u, f_N, c]), xdot)
        )
        self._integrator = builder.AddNamedSystem("integrator", Integrator(QUADROTOR_STATE_SIZE))
        if default_state is not None:
            self._integrator.set_default_integral_value(np.asarray(default_state, dtype=float))
        builder.Connect(self._integrator.get_output_port(), inputs.get_input_port(0))
        builder.Connect(self._parameters.get_output_port(), inputs.get_input_port(3))
        builder.Connect(inputs.get_output_port(), equations.get_input_port())
        builder.Connect(equations.get_output_port(), self._integrator.get_input_port())
        self._control_port_index = builder.ExportInput(
            inputs.get_input_port(1), "thrust_and_torques"
        )
        self._external_force_port_index = builder.ExportInput(
            inputs.get_input_port(2), "external_force"
        )
        self._state_port_index = builder.ExportOutput(self._integrator.get_output_port(), "state")
        builder.BuildInto(self)

    @property
    def horizontal_model(self) -> str:
        return self._horizontal_model

    def get_thrust_and_torques_input_port(self):
        return self.get_input_port(self._control_port_index)

    def get_external_force_input_port(self):
        return self.get_input_port(self._external_force_port_index)

    def get_state_output_port(self):
        return self.get_output_port(self._state_port_index)


class CompiledCascadeController(_ParameterisedDiagram):
    """The CascadeController (eqs 13-15) evaluated in C++.

    Ports and accessors as CascadeController's (``SetGains``,
    ``SetAssumedMass``, ``get_parameters``, ...).  Subsystems: ``parameters``
    (CascadeParameters, a Context parameter), ``inputs`` (a Multiplexer) and
    ``law`` (the SymbolicVectorSystem of cascade_control_law).
    """

    def __init__(
        self,
        gains: CascadeGains = None,
        mass_kg: float = QuadrotorParameters.mass_kg,
        horizontal_model: str = "as_printed",
        *,
        parameter_vector=None,
    ):
        Diagram.__init__(self)
        _check_choice("horizontal_model", horizontal_model, HORIZONTAL_SIGN)
        self._horizontal_model = horizontal_model
        if parameter_vector is None:
            parameter_vector = cascade_parameter_vector(
                gains if gains is not None else CascadeGains(), mass_kg
            )
        self._default_parameters = np.array(parameter_vector, dtype=float)
        with _tracing():
            x, x_e = _variables("x", QuadrotorState)
            d, d_e = _variables("x_d", QuadrotorTarget)
            k, k_e = _variables("k", CascadeParameters)
            u = cascade_control_law(x_e, d_e, k_e, HORIZONTAL_SIGN[horizontal_model])
        builder = DiagramBuilder()
        self._parameters = builder.AddNamedSystem(
            "parameters", ConstantVectorSource(self._default_parameters)
        )
        inputs = builder.AddNamedSystem(
            "inputs", Multiplexer([QUADROTOR_STATE_SIZE, QUADROTOR_TARGET_SIZE, k.size])
        )
        law = builder.AddNamedSystem("law", _stateless_system(np.concatenate([x, d, k]), u))
        builder.Connect(self._parameters.get_output_port(), inputs.get_input_port(2))
        builder.Connect(inputs.get_output_port(), law.get_input_port())
        self._state_port_index = builder.ExportInput(inputs.get_input_port(0), "quadrotor_state")
        self._desired_port_index = builder.ExportInput(inputs.get_input_port(1), "desired_state")
        self._control_port_index = builder.ExportOutput(law.get_output_port(), "thrust_and_torques")
        builder.BuildInto(self)

    @property
    def horizontal_model(self) -> str:
        return self._horizontal_model

    def default_parameters(self):
        """The CascadeParameters this system was built with (a copy)."""
        return CascadeParameters(self._default_parameters.copy())

    def get_parameters(self, context):
        """A named view (CascadeParameters) of the context's parameters."""
        source_context = self.GetSubsystemContext(self._parameters, context)
        return CascadeParameters(self._parameters.get_source_value(source_context).CopyToVector())

    def SetGains(self, context, gain_set: str, gains) -> None:
        """Sets one gain set to [P, D] in a context of this system (as CascadeController)."""
        set_gains(self.get_mutable_parameter_vector(context), gain_set, gains)

    def SetAssumedMass(self, context, mass_kg) -> None:
        """Sets the mass the controller assumes (eq 13b) in a context."""
        set_assumed_mass(self.get_mutable_parameter_vector(context), mass_kg)

    def get_quadrotor_state_input_port(self):
        return self.get_input_port(self._state_port_index)

    def get_desired_state_input_port(self):
        return self.get_input_port(self._desired_port_index)

    def get_thrust_and_torques_output_port(self):
        return self.get_output_port(self._control_port_index)


class CompiledIntegralController(_ParameterisedDiagram):
    """The IntegralController (eqs 13-15 with integral action) evaluated in C++.

    Ports and accessors as IntegralController's.  Subsystems: ``parameters``
    (CascadeParameters then IntegralParameters, one Context parameter),
    ``inputs`` (a Multiplexer) and ``law`` (a SymbolicVectorSystem whose state
    is the integrated error xi: integral_rate, and cascade_control_law with
    the carrot target and the integral bias).
    """

    def __init__(
        self,
        design=None,
        attitude_gains: CascadeGains = None,
        mass_kg: float = QuadrotorParameters.mass_kg,
        horizontal_model: str = "as_printed",
    ):
        Diagram.__init__(self)
        _check_choice("horizontal_model", horizontal_model, HORIZONTAL_SIGN)
        self._horizontal_model = horizontal_model
        cascade, integral = integral_controller_vectors(
            design if design is not None else IntegralControllerDesign(),
            attitude_gains if attitude_gains is not None else CascadeGains(),
            mass_kg,
        )
        self._sizes = (cascade.size, integral.size)
        with _tracing():
            x, x_e = _variables("x", QuadrotorState)
            d, d_e = _variables("x_d", QuadrotorTarget)
            k, k_e = _variables("k", CascadeParameters)
            j, j_e = _variables("k_i", IntegralParameters)
            xi = MakeVectorVariable(size(IntegralState), "xi")
            xi_e = _expressions(xi)
            gains = IntegralParameters(j_e)
            rate = integral_rate(x_e, d_e, gains.band_m, gains.speed_band_m_per_s)
            u = cascade_control_law(
                x_e,
                carrot_target(x_e, d_e, gains.approach_limit_m),
                k_e,
                HORIZONTAL_SIGN[horizontal_model],
                outer_bias=integral_bias(xi_e, j_e),
            )
        builder = DiagramBuilder()
        self._parameters = builder.AddNamedSystem(
            "parameters", ConstantVectorSource(np.concatenate([cascade, integral]))
        )
        inputs = builder.AddNamedSystem(
            "inputs",
            Multiplexer([QUADROTOR_STATE_SIZE, QUADROTOR_TARGET_SIZE, k.size + j.size]),
        )
        law = builder.AddNamedSystem(
            "law",
            SymbolicVectorSystem(
                state=xi,
                input=np.concatenate([x, d, k, j]),
                dynamics=_expressions(rate),
                output=_expressions(u),
            ),
        )
        builder.Connect(self._parameters.get_output_port(), inputs.get_input_port(2))
        builder.Connect(inputs.get_output_port(), law.get_input_port())
        self._state_port_index = builder.ExportInput(inputs.get_input_port(0), "quadrotor_state")
        self._desired_port_index = builder.ExportInput(inputs.get_input_port(1), "desired_state")
        self._control_port_index = builder.ExportOutput(law.get_output_port(), "thrust_and_torques")
        builder.BuildInto(self)
        self._law = law

    @property
    def horizontal_model(self) -> str:
        return self._horizontal_model

    def get_parameters(self, context):
        """Named views (CascadeParameters, IntegralParameters) of the context's."""
        source_context = self.GetSubsystemContext(self._parameters, context)
        values = self._parameters.get_source_value(source_context).CopyToVector()
        return (
            CascadeParameters(values[: self._sizes[0]]),
            IntegralParameters(values[self._sizes[0] :]),
        )

    def get_integral_state(self, context):
        """A named view (IntegralState) of xi in a context of this system."""
        law_context = self.GetSubsystemContext(self._law, context)
        return IntegralState(law_context.get_continuous_state_vector().CopyToVector())

    def get_quadrotor_state_input_port(self):
        return self.get_input_port(self._state_port_index)

    def get_desired_state_input_port(self):
        return self.get_input_port(self._desired_port_index)

    def get_thrust_and_torques_output_port(self):
        return self.get_output_port(self._control_port_index)


class CompiledIkPlanner(Diagram):
    """The IkPlanner (Appendix 3) evaluated in C++, its latch in Python.

    Ports as IkPlanner's: inputs ``quadrotor_state`` and ``arm_state``,
    outputs ``desired_state`` and ``scope_entry``.  Subsystems: ``reach``
    (p_AQ mapped to the reachable ball, and the signed distance outside the
    reach), ``engagement`` (EventLatchSystem: the witness of scope entry),
    ``inverse`` (the corrected Appendix 3 IK, and with zero desired rates the
    desired state: the held configuration before entry, the IK after) and,
    with the Jacobian's rates, ``desired`` (the desired state), with
    Multiplexers and a Demultiplexer between them.
    """

    def __init__(
        self,
        X_NA: RigidTransform = None,
        hold_positions=(0.0, 0.0, 0.0),
        elbow_branch: str = "positive",
        joint_velocity_reference: str = "zero",
        link_lengths_m=None,
        check_every_step: bool = False,
    ):
        Diagram.__init__(self)
        _check_choice("elbow_branch", elbow_branch, ELBOW_SIGN)
        _check_choice(
            "joint_velocity_reference", joint_velocity_reference, JOINT_VELOCITY_REFERENCES
        )
        mount = frames.ArmMount(X_NA)
        self._kinematics = ArmKinematics(link_lengths_m) if link_lengths_m else ArmKinematics()
        kinematics = self._kinematics
        hold_state = np.concatenate([np.array(hold_positions, float), np.zeros(ARM_JOINT_COUNT)])

        with _tracing():
            # Stage 1: the target point and the signed distance outside the reach.
            x, x_e = _variables("x", QuadrotorState)
            reach_outputs = list(trace_reach(mount, kinematics, x_e[POSITION]))
            # Stage 2: joint angles of the target (trace_joint_angles).
            target, target_e = _variables("p_A_target", VECTOR3_SIZE)
            arm, arm_e = _variables("arm", ArmState)
            entered, entered_e = _variables("scope_entry", EventState)
            fired = EventState(entered_e).fired
            q_d = trace_joint_angles(kinematics, elbow_branch, target_e, arm_e, fired)
            # Stage 3: the desired state: the hold before entry, the IK after
            # (_blend).  With zero desired rates this is part of stage 2.  With
            # the Jacobian's (damped least squares, ArmKinematics.joint_velocities)
            # it takes three stages of its own whose inputs are the previous
            # stage's results, J and v_A, then w = (J J^T + lambda^2 I)^-1 v_A,
            # then J^T w, since substituting one stage's expressions into the
            # next multiplies their size (Drake's evaluation shares nothing).
            jacobian = joint_velocity_reference == "jacobian"
            if jacobian:
                q, q_e = _variables("q_d", ARM_JOINT_COUNT)
                x3, x3_e = _variables("x", QuadrotorState)
                J, J_e = _variables("J", 9)
                v_A, v_A_e = _variables("v_A", VECTOR3_SIZE)
                w, w_e = _variables("w", VECTOR3_SIZE)
                jacobian_outputs = [
                    *kinematics.jacobian(q_e).ravel(),
                    *mount.v_A(x3_e[VELOCITY]),
                ]
                solve_outputs = damped_solve(J_e.reshape(3, 3), v_A_e)
                angles = q_e
                v_d = J_e.reshape(3, 3).T @ w_e
            else:
                angles = q_d
                v_d = [0.0] * ARM_JOINT_COUNT
            desired = _blend(fired, np.array([*angles, *v_d]), hold_state)

        builder = DiagramBuilder()
        reach = builder.AddNamedSystem("reach", _stateless_system(x, reach_outputs))
        split = builder.AddNamedSystem("reach_outputs", Demultiplexer([VECTOR3_SIZE, 1]))
        self._latch = builder.AddNamedSystem(
            "engagement",
            EventLatchSystem(
                description="quadrotor enters the arm's reach",
                output_port_name="scope_entry",
                check_every_step=check_every_step,
            ),
        )
        inverse_inputs = builder.AddNamedSystem(
            "inverse_inputs", Multiplexer([VECTOR3_SIZE, ARM_STATE_SIZE, _EVENT_SIZE])
        )
        inverse = builder.AddNamedSystem(
            "inverse",
            _stateless_system(np.concatenate([target, arm, entered]), q_d if jacobian else desired),
        )
        builder.Connect(reach.get_output_port(), split.get_input_port())
        builder.Connect(split.get_output_port(1), self._latch.get_input_port())
        builder.Connect(split.get_output_port(0), inverse_inputs.get_input_port(0))
        builder.Connect(inverse_inputs.get_output_port(), inverse.get_input_port())
        builder.Connect(self._latch.get_output_port(), inverse_inputs.get_input_port(2))
        self._quadrotor_state_index = builder.ExportInput(reach.get_input_port(), "quadrotor_state")
        self._arm_state_index = builder.ExportInput(inverse_inputs.get_input_port(1), "arm_state")
        desired_port = inverse.get_output_port()
        if jacobian:
            jacobian_inputs = builder.AddNamedSystem(
                "jacobian_inputs", Multiplexer([ARM_JOINT_COUNT, QUADROTOR_STATE_SIZE])
            )
            jacobian_system = builder.AddNamedSystem(
                "jacobian", _stateless_system(np.concatenate([q, x3]), jacobian_outputs)
            )
            solve = builder.AddNamedSystem(
                "damped_solve", _stateless_system(np.concatenate([J, v_A]), solve_outputs)
            )
            jacobian_split = builder.AddNamedSystem(
                "jacobian_outputs", Demultiplexer([9, VECTOR3_SIZE])
            )
            desired_inputs = builder.AddNamedSystem(
                "desired_inputs",
                Multiplexer([ARM_JOINT_COUNT, 9, VECTOR3_SIZE, _EVENT_SIZE]),
            )
            desired_system = builder.AddNamedSystem(
                "desired", _stateless_system(np.concatenate([q, J, w, entered]), desired)
            )
            builder.Connect(inverse.get_output_port(), jacobian_inputs.get_input_port(0))
            builder.ConnectInput("quadrotor_state", jacobian_inputs.get_input_port(1))
            builder.Connect(jacobian_inputs.get_output_port(), jacobian_system.get_input_port())
            builder.Connect(jacobian_system.get_output_port(), solve.get_input_port())
            builder.Connect(jacobian_system.get_output_port(), jacobian_split.get_input_port())
            builder.Connect(inverse.get_output_port(), desired_inputs.get_input_port(0))
            builder.Connect(jacobian_split.get_output_port(0), desired_inputs.get_input_port(1))
            builder.Connect(solve.get_output_port(), desired_inputs.get_input_port(2))
            builder.Connect(self._latch.get_output_port(), desired_inputs.get_input_port(3))
            builder.Connect(desired_inputs.get_output_port(), desired_system.get_input_port())
            desired_port = desired_system.get_output_port()
        # The outputs in the Python IkPlanner's order (its latch declares first).
        self._scope_entry_index = builder.ExportOutput(self._latch.get_output_port(), "scope_entry")
        self._desired_index = builder.ExportOutput(desired_port, "desired_state")
        builder.BuildInto(self)

    @property
    def kinematics(self) -> ArmKinematics:
        return self._kinematics

    def get_quadrotor_state_input_port(self):
        return self.get_input_port(self._quadrotor_state_index)

    def get_arm_state_input_port(self):
        return self.get_input_port(self._arm_state_index)

    def get_desired_state_output_port(self):
        return self.get_output_port(self._desired_index)

    def get_scope_entry_output_port(self):
        """``[engaged, scope_entry_time_s]`` (EventState; time NaN before)."""
        return self.get_output_port(self._scope_entry_index)

    def engagement(self, context):
        """Returns (engaged, scope_entry_time_s) from a context of this system."""
        return self._latch.latch.read(self.GetSubsystemContext(self._latch, context))


class CompiledCaptureMonitor(Diagram):
    """The CaptureMonitor (assumption 8) evaluated in C++, its latch in Python.

    Ports as CaptureMonitor's: inputs ``quadrotor_state`` and ``arm_state``,
    outputs ``tip_position`` (p_NT), ``tip_to_quadrotor_distance`` and
    ``capture``.  Subsystems: ``kinematics`` (the tip, its distance to the
    centre of mass and that distance less the radius), ``kinematics_outputs``
    (a Demultiplexer) and ``capture_latch`` (EventLatchSystem).
    """

    def __init__(
        self,
        X_NA: RigidTransform = None,
        capture_radius_m: float = Scenario.capture_radius_m,
        link_lengths_m=None,
        max_capture_speed_m_per_s=None,
    ):
        Diagram.__init__(self)
        mount = frames.ArmMount(X_NA)
        self._capture_radius = float(capture_radius_m)
        kinematics = ArmKinematics(link_lengths_m) if link_lengths_m else ArmKinematics()
        with _tracing():
            x, x_e = _variables("x", QuadrotorState)
            arm, arm_e = _variables("arm", ArmState)
            outputs = trace_capture(
                mount, kinematics, x_e, arm_e, self._capture_radius, max_capture_speed_m_per_s
            )
        builder = DiagramBuilder()
        inputs = builder.AddNamedSystem(
            "inputs", Multiplexer([QUADROTOR_STATE_SIZE, ARM_STATE_SIZE])
        )
        geometry = builder.AddNamedSystem(
            "kinematics", _stateless_system(np.concatenate([x, arm]), outputs)
        )
        split = builder.AddNamedSystem(
            "kinematics_outputs", Demultiplexer([size(TipPosition), 1, 1])
        )
        self._latch = builder.AddNamedSystem(
            "capture_latch",
            EventLatchSystem(
                description="arm tip within the capture radius", output_port_name="capture"
            ),
        )
        builder.Connect(inputs.get_output_port(), geometry.get_input_port())
        builder.Connect(geometry.get_output_port(), split.get_input_port())
        builder.Connect(split.get_output_port(2), self._latch.get_input_port())
        self._quadrotor_state_index = builder.ExportInput(
            inputs.get_input_port(0), "quadrotor_state"
        )
        self._arm_state_index = builder.ExportInput(inputs.get_input_port(1), "arm_state")
        # The outputs in the Python CaptureMonitor's order (its latch declares first).
        self._capture_index = builder.ExportOutput(self._latch.get_output_port(), "capture")
        self._tip_index = builder.ExportOutput(split.get_output_port(0), "tip_position")
        self._distance_index = builder.ExportOutput(
            split.get_output_port(1), "tip_to_quadrotor_distance"
        )
        builder.BuildInto(self)

    @property
    def capture_radius(self) -> float:
        return self._capture_radius

    def get_quadrotor_state_input_port(self):
        return self.get_input_port(self._quadrotor_state_index)

    def get_arm_state_input_port(self):
        return self.get_input_port(self._arm_state_index)

    def get_tip_position_output_port(self):
        return self.get_output_port(self._tip_index)

    def get_tip_to_quadrotor_distance_output_port(self):
        return self.get_output_port(self._distance_index)

    def get_capture_output_port(self):
        """``[captured, capture_time_s]`` (EventState; time NaN before)."""
        return self.get_output_port(self._capture_index)

    def capture(self, context):
        """Returns (captured, capture_time_s) from a context of this system."""
        return self._latch.latch.read(self.GetSubsystemContext(self._latch, context))


class CompiledAerodynamicDrag(_ParameterisedDiagram):
    """The AerodynamicDrag (model/aerodynamics.py) evaluated in C++.

    Ports and accessors as AerodynamicDrag's.  Subsystems: ``parameters``
    (DragParameters, a Context parameter), ``inputs`` (a Multiplexer) and
    ``drag`` (the SymbolicVectorSystem of rotor_drag_force).
    """

    def __init__(
        self,
        air: AirParameters = None,
        mass_kg: float = QuadrotorParameters.mass_kg,
        *,
        parameter_vector=None,
    ):
        Diagram.__init__(self)
        if parameter_vector is None:
            parameter_vector = drag_parameter_vector(air or AirParameters(), mass_kg)
        with _tracing():
            x, x_e = _variables("x", QuadrotorState)
            v_air, v_air_e = _variables("v_air", VECTOR3_SIZE)
            k, k_e = _variables("k", DragParameters)
            force = rotor_drag_force(x_e, v_air_e, k_e)
        builder = DiagramBuilder()
        self._parameters = builder.AddNamedSystem(
            "parameters", ConstantVectorSource(np.array(parameter_vector, dtype=float))
        )
        inputs = builder.AddNamedSystem(
            "inputs", Multiplexer([QUADROTOR_STATE_SIZE, VECTOR3_SIZE, k.size])
        )
        drag = builder.AddNamedSystem(
            "drag", _stateless_system(np.concatenate([x, v_air, k]), force)
        )
        builder.Connect(self._parameters.get_output_port(), inputs.get_input_port(2))
        builder.Connect(inputs.get_output_port(), drag.get_input_port())
        self._state_index = builder.ExportInput(inputs.get_input_port(0), "quadrotor_state")
        self._air_index = builder.ExportInput(inputs.get_input_port(1), "air_velocity")
        self._force_index = builder.ExportOutput(drag.get_output_port(), "drag_force")
        builder.BuildInto(self)

    def get_quadrotor_state_input_port(self):
        return self.get_input_port(self._state_index)

    def get_air_velocity_input_port(self):
        return self.get_input_port(self._air_index)

    def get_drag_force_output_port(self):
        return self.get_output_port(self._force_index)


class CompiledWindGusts(Diagram):
    """The WindGusts (MIL-F-8785C discrete gusts) evaluated in C++.

    Output as WindGusts': ``gust_velocity``.  Subsystem ``gusts``: a
    SymbolicVectorSystem of gust_velocity in the time variable.
    """

    def __init__(self, gusts=None, airspeed_m_per_s: float = 0.0):
        Diagram.__init__(self)
        table = np.array(
            gusts if gusts is not None else np.zeros((0, GUST_ROW_SIZE)), dtype=float
        ).reshape(-1, GUST_ROW_SIZE)
        with _tracing():
            t = Variable("t")
            velocity = gust_velocity(Expression(t), table, float(airspeed_m_per_s))
        builder = DiagramBuilder()
        system = builder.AddNamedSystem(
            "gusts",
            SymbolicVectorSystem(
                time=t, dynamics=_expressions([0.0]), output=_expressions(velocity)
            ),
        )
        self._port_index = builder.ExportOutput(system.get_output_port(), "gust_velocity")
        builder.BuildInto(self)

    def get_gust_velocity_output_port(self):
        return self.get_output_port(self._port_index)


class CompiledJointMotorLimits(_ParameterisedDiagram):
    """The JointMotorLimits (model/actuators.py's torque-speed curve) evaluated in C++.

    Ports and accessors as JointMotorLimits'.  Subsystems: ``parameters``
    ([tau_max, w_max], a Context parameter), ``inputs`` (a Multiplexer) and
    ``limits`` (the SymbolicVectorSystem of speed_limited_joint_torques).
    """

    def __init__(self, max_torques=(150.0,) * 3, max_speeds=(10.0,) * 3):
        Diagram.__init__(self)
        n = len(max_torques)
        with _tracing():
            command, command_e = _variables("tau_cmd", n)
            arm, arm_e = _variables("arm", ArmState)
            limits, limits_e = _variables("limits", 2 * n)
            torques = speed_limited_joint_torques(
                command_e, arm_e[JOINT_RATES], limits_e[:n], limits_e[n:]
            )
        builder = DiagramBuilder()
        self._parameters = builder.AddNamedSystem(
            "parameters",
            ConstantVectorSource(np.concatenate([max_torques, max_speeds]).astype(float)),
        )
        inputs = builder.AddNamedSystem("inputs", Multiplexer([n, ARM_STATE_SIZE, 2 * n]))
        system = builder.AddNamedSystem(
            "limits", _stateless_system(np.concatenate([command, arm, limits]), torques)
        )
        builder.Connect(self._parameters.get_output_port(), inputs.get_input_port(2))
        builder.Connect(inputs.get_output_port(), system.get_input_port())
        self._command_index = builder.ExportInput(inputs.get_input_port(0), "joint_torque_command")
        self._arm_index = builder.ExportInput(inputs.get_input_port(1), "arm_state")
        self._torque_index = builder.ExportOutput(system.get_output_port(), "joint_torque")
        builder.BuildInto(self)

    def get_joint_torque_command_input_port(self):
        return self.get_input_port(self._command_index)

    def get_arm_state_input_port(self):
        return self.get_input_port(self._arm_index)

    def get_joint_torque_output_port(self):
        return self.get_output_port(self._torque_index)
