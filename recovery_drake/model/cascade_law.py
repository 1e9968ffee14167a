"""The quadrotor's cascade control law, eqs (13)-(15), as a pure function.

Generic in the scalar type (float, AutoDiffXd, Expression); the only place
eqs (13)-(15) are written.  Its constants (the mass the controller assumes,
gravity, the gains of section 4.1 and the thrust guard) come in one vector laid
out by ``CascadeParameters``, which the CascadeController declares as a numeric
parameter of its Context.

Guards (the paper has none):
    - eq (13b) divides by ``cos(phi) cos(theta)`` (``tilt_cosine``); the
      divisor is floored at ``min_cos_tilt``, so past that tilt the thrust
      stops growing and altitude is no longer held.  F is also floored at 0:
      a rotor cannot pull.
    - the asin arguments of eqs (15a) and (15b) are clipped to [-1, 1], so a
      large horizontal command saturates the desired tilt at 90 deg.
    - eq (15b) divides by ``cos(phi_d)``, which is 0 once (15a) saturates at
      90 deg: theta_d then jumps between -90 and +90 deg as its numerator
      changes sign, and the pitch torque chattered at +-20 N m (a 30 m/s gust
      on a released quadrotor took the integrator to 2e-6 s steps).  The
      divisor is floored at ``min_cos_tilt`` too, so theta_d is continuous; a
      run whose desired roll stays within acos(min_cos_tilt) (84 deg; the paper
      run's stays within 0.5 rad) is unchanged.
"""

from collections.abc import Sequence

import numpy as np
import pydrake.math as drake_math
from pydrake.common.containers import namedview

from recovery_drake.model.scalar import clip
from recovery_drake.model.state import QuadrotorState, QuadrotorTarget

# The controller's numeric parameter vector: the mass and gravity it assumes
# (eq 13b), the [P, D] pairs of K_z (eq 13a), K_xy (eq 14a) and the roll, pitch
# and yaw rows of K_tau (eq 15c), and the thrust guard of eq (13b).
CascadeParameters = namedview(
    "CascadeParameters",
    (
        "mass",
        "gravity",
        "K_z_p",
        "K_z_d",
        "K_xy_p",
        "K_xy_d",
        "K_roll_p",
        "K_roll_d",
        "K_pitch_p",
        "K_pitch_d",
        "K_yaw_p",
        "K_yaw_d",
        "min_cos_tilt",
    ),
)
# The gain sets of section 4.1, each a [P, D] pair of CascadeParameters.
CASCADE_GAIN_SETS = {
    "K_z": ("K_z_p", "K_z_d"),
    "K_xy": ("K_xy_p", "K_xy_d"),
    "K_tau_roll": ("K_roll_p", "K_roll_d"),
    "K_tau_pitch": ("K_pitch_p", "K_pitch_d"),
    "K_tau_yaw": ("K_yaw_p", "K_yaw_d"),
}


def tilt_cosine(phi, theta):
    """``cos(phi) cos(theta)``, the divisor of eq (13b): 1 level, 0 on its side."""
    return drake_math.cos(phi) * drake_math.cos(theta)


def cascade_control_law(
    x: Sequence,
    x_desired: Sequence,
    parameters: Sequence,
    horizontal_sign: float,
    outer_bias: Sequence = (0.0, 0.0, 0.0),
) -> np.ndarray:
    """Eqs (13)-(15): thrust and body torques for a desired position/velocity.

    Any scalar type.  Desired yaw and all desired angular rates are zero
    (section 3: "the desired yaw is constantly zero").

    Args:
        x: the quadrotor 12-state (QuadrotorState layout).
        x_desired: the target, QuadrotorTarget layout, in N.
        parameters: the controller's constants, CascadeParameters layout.
        horizontal_sign: +1 for the printed model, -1 for the rigid body
            (quadrotor_dynamics.HORIZONTAL_SIGN).
        outer_bias: ``[b_x, b_y, b_z]`` added to the PD terms of eqs (14a)
            and (13a), in their units (the paper: zero).  An integral action
            enters here (model/integral_law.py), so eqs (13)-(15) stay
            written once.

    Returns:
        ``u = [F tau_x tau_y tau_z]`` (QuadrotorInput layout).
    """
    s = QuadrotorState(x)
    d = QuadrotorTarget(x_desired)
    k = CascadeParameters(parameters)
    # eq (13a)
    u_z = k.K_z_p * (d.z - s.z) + k.K_z_d * (d.vz - s.vz) + outer_bias[2]
    # eq (13b), guarded.
    # cos(phi) cos(theta) never exceeds 1, so only the floor is applied: an
    # upper clip at 1 would tie at hover, where a symbolic min has no
    # derivative (the compiled controller's Linearize would give NaN).
    cos_tilt = clip(tilt_cosine(s.phi, s.theta), k.min_cos_tilt, np.inf)
    thrust = clip(k.mass * (k.gravity - u_z) / cos_tilt, 0.0, np.inf)
    # eq (14a).  With the rigid-body model the horizontal accelerations carry
    # the opposite sign (quadrotor_dynamics), so the commanded u_xd, u_yd of
    # eqs (14b-c) flip sign to keep the loop's feedback negative.
    u_xd = horizontal_sign * (k.K_xy_p * (d.x - s.x) + k.K_xy_d * (d.vx - s.vx) + outer_bias[0])
    u_yd = horizontal_sign * (k.K_xy_p * (d.y - s.y) + k.K_xy_d * (d.vy - s.vy) + outer_bias[1])
    # eqs (15a), (15b): the attitude that realises eqs (14b), (14c).
    s_psi, c_psi = drake_math.sin(s.psi), drake_math.cos(s.psi)
    phi_d = drake_math.asin(clip(s_psi * u_xd - c_psi * u_yd, -1.0, 1.0))
    theta_d = drake_math.asin(
        clip(
            (c_psi * u_xd + s_psi * u_yd) / drake_math.max(drake_math.cos(phi_d), k.min_cos_tilt),
            -1.0,
            1.0,
        )
    )
    psi_d = 0.0
    # eq (15c): PD on each Euler angle with the body rates as its derivative
    # and zero desired rates (the paper leaves xdot_ad unspecified; at hover the
    # body rates equal the Euler rates).
    tau_x = k.K_roll_p * (phi_d - s.phi) - k.K_roll_d * s.p
    tau_y = k.K_pitch_p * (theta_d - s.theta) - k.K_pitch_d * s.q
    tau_z = k.K_yaw_p * (psi_d - s.psi) - k.K_yaw_d * s.r
    return np.array([thrust, tau_x, tau_y, tau_z])
