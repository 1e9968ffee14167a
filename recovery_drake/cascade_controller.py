"""The quadrotor's cascade controller, eqs (13)-(15)."""

import numpy as np
import pydrake.math as drake_math
from pydrake.systems.framework import LeafSystem_
from pydrake.systems.scalar_conversion import TemplateSystem

from recovery_drake.frames import GRAVITY_M_PER_S2
from recovery_drake.quadrotor_dynamics import HORIZONTAL_SIGN
from recovery_drake.scalar_math import clip
from recovery_drake.scenario import CascadeGains


def cascade_control_law(x, x_desired, gains: CascadeGains, mass, horizontal_sign):
    """Eqs (13)-(15): thrust and body torques for a desired position/velocity.

    Any scalar type.  Desired yaw and all desired angular rates are zero
    (section 3: "the desired yaw is constantly zero").

    Args:
        x: the quadrotor 12-state (quadrotor_dynamics).
        x_desired: ``[x_d y_d z_d xdot_d ydot_d zdot_d]`` in N.
        gains: section 4.1's K_z, K_xy, K_tau.
        mass: the mass the controller assumes (kg).
        horizontal_sign: +1 for the printed model, -1 for the rigid body.

    Returns:
        ``u = [F tau_x tau_y tau_z]``.

    Guards (the paper has none):
        - eq (13b) divides by ``cos(phi) cos(theta)``; the divisor is floored at
          ``gains.min_cos_tilt``, so past that tilt the thrust stops growing
          and altitude is no longer held.  Simulations stop with a clear error
          when the attitude passes the guard (simulation.py), so a run never
          continues on the guarded law silently.  F is also floored at 0: a
          rotor cannot pull.
        - the asin arguments of eqs (15a) and (15b) are clipped to [-1, 1], so
          a large horizontal command saturates the desired tilt at 90 deg.
    """
    phi, theta, psi = x[0], x[1], x[2]
    rates = x[3:6]
    position, velocity = x[6:9], x[9:12]
    k_z, k_zd = gains.K_z
    k_xy, k_xyd = gains.K_xy
    g = GRAVITY_M_PER_S2
    # eq (13a)
    u_z = k_z * (x_desired[2] - position[2]) + k_zd * (x_desired[5] - velocity[2])
    # eq (13b), guarded.
    cos_tilt = clip(drake_math.cos(phi) * drake_math.cos(theta), gains.min_cos_tilt, 1.0)
    thrust = clip(mass * (g - u_z) / cos_tilt, 0.0, np.inf)
    # eq (14a).  With the rigid-body model the horizontal accelerations carry
    # the opposite sign (quadrotor_dynamics), so the commanded
    # u_xd, u_yd of eqs (14b-c) flip sign to keep the loop's feedback negative.
    u_xd = horizontal_sign * (
        k_xy * (x_desired[0] - position[0]) + k_xyd * (x_desired[3] - velocity[0])
    )
    u_yd = horizontal_sign * (
        k_xy * (x_desired[1] - position[1]) + k_xyd * (x_desired[4] - velocity[1])
    )
    # eqs (15a), (15b): the attitude that realises eqs (14b), (14c).
    s_psi, c_psi = drake_math.sin(psi), drake_math.cos(psi)
    phi_d = drake_math.asin(clip(s_psi * u_xd - c_psi * u_yd, -1.0, 1.0))
    theta_d = drake_math.asin(
        clip((c_psi * u_xd + s_psi * u_yd) / drake_math.cos(phi_d), -1.0, 1.0)
    )
    psi_d = 0.0
    # eq (15c): PD on each Euler angle with the body rates as its derivative
    # and zero desired rates (the paper leaves xdot_ad unspecified; at hover the
    # body rates equal the Euler rates).
    angle_errors = (phi_d - phi, theta_d - theta, psi_d - psi)
    tau = [
        k_p * error - k_d * rate
        for (k_p, k_d), error, rate in zip(
            (gains.K_tau_roll, gains.K_tau_pitch, gains.K_tau_yaw),
            angle_errors,
            rates,
            strict=True,
        )
    ]
    return np.array([thrust, tau[0], tau[1], tau[2]])


@TemplateSystem.define("CascadeController_")
def CascadeController_(T):
    class Impl(LeafSystem_[T]):
        """Cascade position/attitude controller of section 3, eqs (13)-(15).

        .. pydrake_system::

            name: CascadeController
            input_ports:
            - quadrotor_state
            - desired_state
            output_ports:
            - thrust_and_torques

        ``desired_state`` is ``[x_d y_d z_d xdot_d ydot_d zdot_d]`` in N.
        """

        def _construct(
            self,
            gains: CascadeGains = None,
            mass_kg: float = 1.64,
            horizontal_model: str = "as_printed",
            converter=None,
        ):
            LeafSystem_[T].__init__(self, converter)
            self._gains = gains if gains is not None else CascadeGains()
            self._mass = float(mass_kg)
            self._horizontal_model = horizontal_model
            self._horizontal_sign = HORIZONTAL_SIGN[horizontal_model]
            self._state_port = self.DeclareVectorInputPort("quadrotor_state", 12)
            self._desired_port = self.DeclareVectorInputPort("desired_state", 6)
            self._control_port = self.DeclareVectorOutputPort(
                "thrust_and_torques", 4, self._calc_control
            )

        def _construct_copy(self, other, converter=None):
            Impl._construct(
                self,
                gains=other._gains,
                mass_kg=other._mass,
                horizontal_model=other._horizontal_model,
                converter=converter,
            )

        @property
        def gains(self) -> CascadeGains:
            return self._gains

        def get_quadrotor_state_input_port(self):
            return self._state_port

        def get_desired_state_input_port(self):
            return self._desired_port

        def get_thrust_and_torques_output_port(self):
            return self._control_port

        def _calc_control(self, context, output):
            u = cascade_control_law(
                self._state_port.Eval(context),
                self._desired_port.Eval(context),
                self._gains,
                self._mass,
                self._horizontal_sign,
            )
            output.SetFromVector(u)

    return Impl


CascadeController = CascadeController_[None]
