"""The cascade controller with integral action (model/integral_law.py); not in the paper.

Its outer-loop gains are derived, not typed: LQR (Drake's
``LinearQuadraticRegulator``) on each axis's augmented model
``augmented_axis_model`` with the scenario's weights
(``Scenario.integral_controller``, R = 1).  The attitude gains are the
paper's K_tau.  ``recovery-drake analyze`` reports the closed loop's
eigenvalues and margins with these gains (analysis/analyze.py).
"""

import sys
from dataclasses import dataclass

import numpy as np
from pydrake.systems.controllers import LinearQuadraticRegulator
from pydrake.systems.framework import BasicVector_, LeafSystem_
from pydrake.systems.scalar_conversion import TemplateSystem

from recovery_drake.model.cascade_law import CascadeParameters, cascade_control_law
from recovery_drake.model.frames import GRAVITY_M_PER_S2
from recovery_drake.model.integral_law import (
    IntegralParameters,
    IntegralState,
    augmented_axis_model,
    carrot_target,
    integral_bias,
    integral_rate,
    outer_gains_from_lqr,
)
from recovery_drake.model.quadrotor_dynamics import HORIZONTAL_SIGN
from recovery_drake.model.state import (
    QUADROTOR_INPUT_SIZE,
    QUADROTOR_STATE_SIZE,
    QUADROTOR_TARGET_SIZE,
    size,
)
from recovery_drake.scenario import CascadeGains, IntegralControllerDesign, QuadrotorParameters
from recovery_drake.systems.cascade_controller import cascade_parameter_vector

INTEGRAL_STATE_SIZE = size(IntegralState)


@dataclass
class IntegralGains:
    """The derived gains: K_i, K_p, K_d of each outer loop, and the LQR weights used."""

    K_xy: tuple  # (K_i, K_p, K_d) of eq (14a) with integral action
    K_z: tuple  # (K_i, K_p, K_d) of eq (13a) with integral action
    Q_xy: tuple
    Q_z: tuple
    closed_loop_poles_xy: np.ndarray  # of the design model, A - B K
    closed_loop_poles_z: np.ndarray


def derive_integral_gains(design: IntegralControllerDesign) -> IntegralGains:
    """LQR gains of the augmented outer loops (model/integral_law.py), R = 1."""
    gains, poles = {}, {}
    for axis, weights, input_gain in (
        ("xy", design.Q_xy, GRAVITY_M_PER_S2),
        ("z", design.Q_z, 1.0),
    ):
        A, B = augmented_axis_model(input_gain)
        K, _ = LinearQuadraticRegulator(A, B, np.diag(np.asarray(weights, float)), np.eye(1))
        gains[axis] = tuple(float(k) for k in outer_gains_from_lqr(K))
        poles[axis] = np.linalg.eigvals(A - B @ K)
    return IntegralGains(
        K_xy=gains["xy"],
        K_z=gains["z"],
        Q_xy=tuple(design.Q_xy),
        Q_z=tuple(design.Q_z),
        closed_loop_poles_xy=poles["xy"],
        closed_loop_poles_z=poles["z"],
    )


def integral_controller_vectors(
    design: IntegralControllerDesign, attitude_gains: CascadeGains, mass_kg: float
):
    """(CascadeParameters, IntegralParameters) vectors of the derived gains.

    The outer PD gains are the LQR's; the attitude gains and the thrust guard
    are ``attitude_gains``' (the scenario's cascade_gains, the paper's K_tau).
    """
    gains = derive_integral_gains(design)
    cascade = CascadeGains(
        K_z=list(gains.K_z[1:]),
        K_xy=list(gains.K_xy[1:]),
        K_tau_roll=list(attitude_gains.K_tau_roll),
        K_tau_pitch=list(attitude_gains.K_tau_pitch),
        K_tau_yaw=list(attitude_gains.K_tau_yaw),
        min_cos_tilt=attitude_gains.min_cos_tilt,
    )
    integral = IntegralParameters.Zero()
    integral.K_xy_i = gains.K_xy[0]
    integral.K_z_i = gains.K_z[0]
    integral.band_m = float(design.anti_windup_band_m)
    integral.speed_band_m_per_s = float(design.anti_windup_speed_m_per_s)
    integral.approach_limit_m = float(design.approach_limit_m)
    return cascade_parameter_vector(cascade, mass_kg), np.array(integral[:], float)


@TemplateSystem.define("IntegralController_", scope=sys.modules[__name__])
def IntegralController_(T):
    class Impl(LeafSystem_[T]):
        """The cascade law (eqs 13-15) with integral action on the position error.

        .. pydrake_system::

            name: IntegralController
            input_ports:
            - quadrotor_state
            - desired_state
            output_ports:
            - thrust_and_torques

        Ports as CascadeController's.  Its continuous state is the integrated
        position error xi (IntegralState, zero at the start); its numeric
        parameters are the cascade law's (CascadeParameters, the LQR's outer
        gains) and the integral gains and anti-windup band
        (IntegralParameters).
        """

        def _construct(
            self,
            design: IntegralControllerDesign = None,
            attitude_gains: CascadeGains = None,
            mass_kg: float = QuadrotorParameters.mass_kg,
            horizontal_model: str = "as_printed",
            *,
            parameter_vectors=None,
            converter=None,
        ):
            LeafSystem_[T].__init__(self, converter)
            if horizontal_model not in HORIZONTAL_SIGN:
                raise ValueError(
                    f"horizontal_model must be one of {list(HORIZONTAL_SIGN)}, "
                    f"got {horizontal_model!r}"
                )
            if parameter_vectors is None:
                parameter_vectors = integral_controller_vectors(
                    design if design is not None else IntegralControllerDesign(),
                    attitude_gains if attitude_gains is not None else CascadeGains(),
                    mass_kg,
                )
            self._defaults = tuple(np.array(v, float) for v in parameter_vectors)
            self._horizontal_model = horizontal_model
            self._horizontal_sign = HORIZONTAL_SIGN[horizontal_model]
            self._cascade_index = self.DeclareNumericParameter(BasicVector_[T](self._defaults[0]))
            self._integral_index = self.DeclareNumericParameter(BasicVector_[T](self._defaults[1]))
            self.DeclareContinuousState(INTEGRAL_STATE_SIZE)
            self._state_port = self.DeclareVectorInputPort("quadrotor_state", QUADROTOR_STATE_SIZE)
            self._desired_port = self.DeclareVectorInputPort("desired_state", QUADROTOR_TARGET_SIZE)
            self._control_port = self.DeclareVectorOutputPort(
                "thrust_and_torques", QUADROTOR_INPUT_SIZE, self._calc_control
            )

        def _construct_copy(self, other, converter=None):
            Impl._construct(
                self,
                horizontal_model=other._horizontal_model,
                parameter_vectors=other._defaults,
                converter=converter,
            )

        @property
        def horizontal_model(self) -> str:
            return self._horizontal_model

        def default_parameters(self):
            """(CascadeParameters, IntegralParameters) this system was built with (copies)."""
            return (
                CascadeParameters(self._defaults[0].copy()),
                IntegralParameters(self._defaults[1].copy()),
            )

        def get_parameters(self, context):
            """Named views (CascadeParameters, IntegralParameters) of the context's."""
            return (
                CascadeParameters(
                    context.get_numeric_parameter(int(self._cascade_index)).CopyToVector()
                ),
                IntegralParameters(
                    context.get_numeric_parameter(int(self._integral_index)).CopyToVector()
                ),
            )

        def get_integral_state(self, context):
            """A named view (IntegralState) of xi in a context of this system."""
            return IntegralState(context.get_continuous_state_vector().CopyToVector())

        def get_quadrotor_state_input_port(self):
            return self._state_port

        def get_desired_state_input_port(self):
            return self._desired_port

        def get_thrust_and_torques_output_port(self):
            return self._control_port

        def DoCalcTimeDerivatives(self, context, derivatives):
            gains = IntegralParameters(
                context.get_numeric_parameter(int(self._integral_index)).CopyToVector()
            )
            rate = integral_rate(
                self._state_port.Eval(context),
                self._desired_port.Eval(context),
                gains.band_m,
                gains.speed_band_m_per_s,
            )
            derivatives.get_mutable_vector().SetFromVector(rate)

        def _calc_control(self, context, output):
            xi = context.get_continuous_state_vector().CopyToVector()
            integral = context.get_numeric_parameter(int(self._integral_index)).CopyToVector()
            x = self._state_port.Eval(context)
            output.SetFromVector(
                cascade_control_law(
                    x,
                    carrot_target(
                        x,
                        self._desired_port.Eval(context),
                        IntegralParameters(integral).approach_limit_m,
                    ),
                    context.get_numeric_parameter(int(self._cascade_index)).CopyToVector(),
                    self._horizontal_sign,
                    outer_bias=integral_bias(xi, integral),
                )
            )

    return Impl


IntegralController = IntegralController_[None]
