"""The actuator systems: the quadrotor's rotors and the arm's joint motor limits.

The equations are model/actuators.py's.  ``Rotors`` is a small Diagram of Drake
primitives (Saturation, LinearSystem) and an allocation SymbolicVectorSystem, C++ for both backends;
``JointMotorLimits`` is a TemplateSystem, with its compiled twin in
systems/compiled.py.
"""

import sys

import numpy as np
from pydrake.multibody.plant import MultibodyPlant
from pydrake.systems.framework import BasicVector_, Diagram, DiagramBuilder, LeafSystem_
from pydrake.systems.primitives import (
    Demultiplexer,
    LinearSystem,
    MatrixGain,
    Multiplexer,
    Saturation,
)
from pydrake.systems.scalar_conversion import TemplateSystem

from recovery_drake.model.actuators import (
    ALLOCATION_TERMS,
    allocation_collective_and_yaw,
    allocation_terms,
    allocation_thrusts,
    mixing_matrix,
    motor_lag_matrices,
    speed_limited_joint_torques,
)
from recovery_drake.model.state import ARM_STATE_SIZE, JOINT_RATES, QUADROTOR_INPUT_SIZE
from recovery_drake.scenario import QuadrotorParameters, RotorParameters
from recovery_drake.systems.compiled import _stateless_system, _tracing, _variables
from recovery_drake.systems.names import MOTOR_COMMANDS

ROTOR_COUNT = 4


class Rotors(Diagram):
    """Four rotors: mixing, thrust limits and motor lag (model/actuators.py).

    .. pydrake_system::

        name: Rotors
        input_ports:
        - thrust_and_torques_command
        output_ports:
        - thrust_and_torques
        - rotor_thrusts
        - motor_commands

    Subsystems: ``allocation``, ``allocation_collective``,
    ``allocation_inputs`` and ``allocation_thrusts`` (SymbolicVectorSystems:
    each rotor's commanded thrust, M^-1 u or, past the limits, roll and pitch
    first and yaw last; model/actuators.prioritized_rotor_commands's three
    steps), ``thrust_limits``
    (Saturation to [0, f_max]) and ``motor_lag``
    (LinearSystem: the four thrusts' first-order lag, state f; output M f, the
    applied [F, tau_x, tau_y, tau_z]).  ``rotor_thrusts`` is f;
    ``motor_commands`` (a MatrixGain) is M sat(f_c), the thrust and torques the
    motors are commanded after the limits, which the flight controller knows
    (the estimator's thrust).  The default
    state is the hover thrust m g / 4 on each rotor (set_hover_thrusts).
    """

    def __init__(self, rotors: RotorParameters, quadrotor: QuadrotorParameters):
        Diagram.__init__(self)
        M = mixing_matrix(quadrotor.arm_length_m, rotors.yaw_torque_per_thrust_m)
        A, B = motor_lag_matrices(rotors.motor_time_constant_s, ROTOR_COUNT)
        builder = DiagramBuilder()
        l, k = quadrotor.arm_length_m, rotors.yaw_torque_per_thrust_m
        f_max = rotors.max_thrust_per_rotor_N
        # The allocation's three steps, a SymbolicVectorSystem each (one
        # expression for all would repeat its shared parts at every use).
        with _tracing():
            u, u_e = _variables("u", QUADROTOR_INPUT_SIZE)
            terms = allocation_terms(u_e, l, k, f_max)
            t, t_e = _variables("terms", ALLOCATION_TERMS)
            c_w = allocation_collective_and_yaw(t_e, l, k, f_max)
            both, both_e = _variables("terms_c_w", ALLOCATION_TERMS + 2)
            thrusts = allocation_thrusts(both_e[:ALLOCATION_TERMS], both_e[ALLOCATION_TERMS:], l, k)
        allocation = builder.AddNamedSystem("allocation", _stateless_system(u, terms))
        collective = builder.AddNamedSystem("allocation_collective", _stateless_system(t, c_w))
        joined = builder.AddNamedSystem("allocation_inputs", Multiplexer([ALLOCATION_TERMS, 2]))
        rotor_commands = builder.AddNamedSystem(
            "allocation_thrusts", _stateless_system(both, thrusts)
        )
        builder.Connect(allocation.get_output_port(), collective.get_input_port())
        builder.Connect(allocation.get_output_port(), joined.get_input_port(0))
        builder.Connect(collective.get_output_port(), joined.get_input_port(1))
        builder.Connect(joined.get_output_port(), rotor_commands.get_input_port())
        limits = builder.AddNamedSystem(
            "thrust_limits",
            Saturation(np.zeros(ROTOR_COUNT), np.full(ROTOR_COUNT, rotors.max_thrust_per_rotor_N)),
        )
        # Two outputs, [M f; f]: the applied thrust and torques, and the thrusts.
        C = np.vstack([M, np.eye(ROTOR_COUNT)])
        lag = builder.AddNamedSystem(
            "motor_lag", LinearSystem(A, B, C, np.zeros((C.shape[0], ROTOR_COUNT)))
        )
        builder.Connect(rotor_commands.get_output_port(), limits.get_input_port())
        builder.Connect(limits.get_output_port(), lag.get_input_port())
        # What the flight controller commands its motors, mixed: M sat(f_c).
        motor_commands = builder.AddNamedSystem(MOTOR_COMMANDS, MatrixGain(M))
        builder.Connect(limits.get_output_port(), motor_commands.get_input_port())
        split = builder.AddNamedSystem(
            "outputs", Demultiplexer([QUADROTOR_INPUT_SIZE, ROTOR_COUNT])
        )
        builder.Connect(lag.get_output_port(), split.get_input_port())
        self._command_index = builder.ExportInput(
            allocation.get_input_port(), "thrust_and_torques_command"
        )
        self._applied_index = builder.ExportOutput(split.get_output_port(0), "thrust_and_torques")
        self._thrusts_index = builder.ExportOutput(split.get_output_port(1), "rotor_thrusts")
        self._motor_commands_index = builder.ExportOutput(
            motor_commands.get_output_port(), MOTOR_COMMANDS
        )
        builder.BuildInto(self)
        self._lag = lag

    def get_thrust_and_torques_command_input_port(self):
        return self.get_input_port(self._command_index)

    def get_thrust_and_torques_output_port(self):
        return self.get_output_port(self._applied_index)

    def get_rotor_thrusts_output_port(self):
        return self.get_output_port(self._thrusts_index)

    def get_motor_commands_output_port(self):
        """M sat(f_c): the thrust and torques the rotors are commanded, after
        the thrust limits, before the motors' lag."""
        return self.get_output_port(self._motor_commands_index)

    def set_thrusts(self, context, thrusts) -> None:
        """Sets the four rotors' thrusts (the lag's state) in this system's context (N)."""
        self.GetMutableSubsystemContext(self._lag, context).SetContinuousState(
            np.asarray(thrusts, dtype=float)
        )


def hover_thrusts(quadrotor: QuadrotorParameters, gravity: float) -> np.ndarray:
    """Each rotor's thrust in hover, m g / 4 (N)."""
    return np.full(ROTOR_COUNT, quadrotor.mass_kg * gravity / ROTOR_COUNT)


def joint_motor_limits(plant: MultibodyPlant):
    """The URDF's effort (stall torque, N m) and velocity (no-load speed, rad/s) limits."""
    efforts, speeds = [], []
    for index in plant.GetJointActuatorIndices():
        actuator = plant.get_joint_actuator(index)
        efforts.append(actuator.effort_limit())
        speeds.append(float(actuator.joint().velocity_upper_limits()[0]))
    return np.array(efforts), np.array(speeds)


@TemplateSystem.define("JointMotorLimits_", scope=sys.modules[__name__])
def JointMotorLimits_(T):
    class Impl(LeafSystem_[T]):
        """The joint torques the arm's motors can apply: the torque-speed curve.

        .. pydrake_system::

            name: JointMotorLimits
            input_ports:
            - joint_torque_command
            - arm_state
            output_ports:
            - joint_torque

        The stall torques and no-load speeds (model/actuators.py) are a
        numeric parameter: [tau_max (3), w_max (3)].
        """

        def _construct(self, max_torques=(150.0,) * 3, max_speeds=(10.0,) * 3, converter=None):
            LeafSystem_[T].__init__(self, converter)
            self._defaults = np.concatenate([max_torques, max_speeds]).astype(float)
            self._n = len(max_torques)
            self._parameter_index = self.DeclareNumericParameter(BasicVector_[T](self._defaults))
            self._command_port = self.DeclareVectorInputPort("joint_torque_command", self._n)
            self._arm_port = self.DeclareVectorInputPort("arm_state", ARM_STATE_SIZE)
            self._torque_port = self.DeclareVectorOutputPort("joint_torque", self._n, self._calc)

        def _construct_copy(self, other, converter=None):
            n = other._n
            Impl._construct(self, other._defaults[:n], other._defaults[n:], converter=converter)

        def get_joint_torque_command_input_port(self):
            return self._command_port

        def get_arm_state_input_port(self):
            return self._arm_port

        def get_joint_torque_output_port(self):
            return self._torque_port

        def get_mutable_parameter_vector(self, context):
            return context.get_mutable_numeric_parameter(int(self._parameter_index))

        def _calc(self, context, output):
            limits = context.get_numeric_parameter(int(self._parameter_index)).CopyToVector()
            w = self._arm_port.Eval(context)[JOINT_RATES]
            output.SetFromVector(
                speed_limited_joint_torques(
                    self._command_port.Eval(context), w, limits[: self._n], limits[self._n :]
                )
            )

    return Impl


JointMotorLimits = JointMotorLimits_[None]
