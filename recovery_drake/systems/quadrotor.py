"""The quadrotor plant: a LeafSystem with the paper's 12-state (eq 10)."""

import sys

import numpy as np
from pydrake.systems.framework import BasicVector_, LeafSystem_
from pydrake.systems.scalar_conversion import TemplateSystem

from recovery_drake.model.frames import GRAVITY_M_PER_S2
from recovery_drake.model.quadrotor_dynamics import (
    HORIZONTAL_SIGN,
    QuadrotorConstants,
    quadrotor_state_derivative_of,
)
from recovery_drake.model.state import QUADROTOR_INPUT_SIZE, QUADROTOR_STATE_SIZE, VECTOR3_SIZE
from recovery_drake.scenario import QuadrotorParameters


def quadrotor_constant_vector(parameters: QuadrotorParameters) -> np.ndarray:
    """The QuadrotorConstants vector of a scenario's quadrotor parameters."""
    constants = QuadrotorConstants.Zero()
    constants.mass = parameters.mass_kg
    constants.Ixx = parameters.Ixx_kg_m2
    constants.Iyy = parameters.Iyy_kg_m2
    constants.Izz = parameters.Izz_kg_m2
    constants.Jr = parameters.Jr_kg_m2
    constants.gravity = GRAVITY_M_PER_S2
    return np.array(constants[:], dtype=float)


@TemplateSystem.define("Quadrotor_", scope=sys.modules[__name__])
def Quadrotor_(T):
    class Impl(LeafSystem_[T]):
        """Rigid quadrotor of Jiang et al. 2019, Appendix 1, in the NED frame N.

        .. pydrake_system::

            name: Quadrotor
            input_ports:
            - thrust_and_torques
            - external_force
            output_ports:
            - state

        ``thrust_and_torques`` is ``u = [F tau_x tau_y tau_z]`` (N, N m);
        ``external_force`` a force on the centre of mass in N (newtons, e.g.
        wind), zero when left unconnected; ``state`` the 12-state
        ``[phi theta psi p q r x y z xdot ydot zdot]``.

        The physical constants are a numeric parameter (``QuadrotorConstants``),
        so a Context can change them without rebuilding the system.  See
        quadrotor_dynamics for the horizontal sign and the rotor speed.
        """

        def _construct(
            self,
            parameters: QuadrotorParameters = None,
            horizontal_model: str = "as_printed",
            default_state=None,
            converter=None,
        ):
            LeafSystem_[T].__init__(self, converter)
            if parameters is None:
                parameters = QuadrotorParameters()
            if horizontal_model not in HORIZONTAL_SIGN:
                raise ValueError(
                    f"horizontal_model must be one of {sorted(HORIZONTAL_SIGN)}, "
                    f"got {horizontal_model!r}"
                )
            self._parameters = parameters
            self._horizontal_model = horizontal_model
            self._horizontal_sign = HORIZONTAL_SIGN[horizontal_model]
            if default_state is None:
                default_state = np.zeros(QUADROTOR_STATE_SIZE)
            self._default_state = np.array(default_state, dtype=float)
            self._parameter_index = self.DeclareNumericParameter(
                BasicVector_[T](quadrotor_constant_vector(parameters))
            )
            self._control_port = self.DeclareVectorInputPort(
                "thrust_and_torques", QUADROTOR_INPUT_SIZE
            )
            self._external_force_port = self.DeclareVectorInputPort("external_force", VECTOR3_SIZE)
            state_index = self.DeclareContinuousState(BasicVector_[T](self._default_state))
            self._state_port = self.DeclareStateOutputPort("state", state_index)

        def _construct_copy(self, other, converter=None):
            Impl._construct(
                self,
                parameters=other._parameters,
                horizontal_model=other._horizontal_model,
                default_state=other._default_state,
                converter=converter,
            )

        @property
        def horizontal_model(self) -> str:
            return self._horizontal_model

        def get_thrust_and_torques_input_port(self):
            return self._control_port

        def get_external_force_input_port(self):
            return self._external_force_port

        def get_state_output_port(self):
            return self._state_port

        def get_mutable_parameter_vector(self, context):
            return context.get_mutable_numeric_parameter(int(self._parameter_index))

        def DoCalcTimeDerivatives(self, context, derivatives):
            x = context.get_continuous_state_vector().CopyToVector()
            u = self._control_port.Eval(context)
            if self._external_force_port.HasValue(context):
                f_N = self._external_force_port.Eval(context)
            else:
                f_N = np.zeros(VECTOR3_SIZE)
            constants = context.get_numeric_parameter(int(self._parameter_index)).CopyToVector()
            xdot = quadrotor_state_derivative_of(x, u, f_N, constants, self._horizontal_sign)
            derivatives.get_mutable_vector().SetFromVector(xdot)

    return Impl


Quadrotor = Quadrotor_[None]
