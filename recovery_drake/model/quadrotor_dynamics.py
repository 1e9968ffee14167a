"""The quadrotor's equations of motion, Appendix 1 (eq 10), as a pure function.

One function, generic in the scalar type (float, AutoDiffXd, Expression), is
the only place Appendix 1 is written.  The Quadrotor LeafSystem evaluates it,
and so does the scipy reference integrator of the benchmark, so both integrate
the very same equations.

State ``x = [phi theta psi p q r x y z xdot ydot zdot]`` in the carrier's NED
frame N (ZYX Euler angles, body rates, position, velocity); input
``u = [F tau_x tau_y tau_z]``.

Horizontal sign (``horizontal_sign``):
    Appendix 1 prints rows 10-11 as ``+(c phi s theta c psi + s phi s psi) F/m``
    and ``+(c phi s theta s psi - s phi c psi) F/m``.  For a rigid body whose
    thrust F acts along -z_B in NED with ``R_NB = Rz(psi) Ry(theta) Rx(phi)``,
    the acceleration is ``R_NB (0, 0, -F)/m + g z_N``, whose x and y rows are the
    *negatives* of the printed ones (row 12, ``g - c phi c theta F/m``, has the
    physical sign).  ``horizontal_sign = +1`` integrates the equations as
    printed (the paper reproduction; eqs 14-15 are designed for these signs);
    ``-1`` is the physically consistent rigid body, which needs the matching
    sign in the horizontal controller (CascadeController).

Rotor speed:
    Rows 4-6 carry gyroscopic terms ``Omega Jr`` and ``Omega_dot Jr`` of the net
    rotor speed Omega.  The paper gives no rotor model (no thrust or drag
    coefficient, no motor dynamics), so Omega is not defined by its data.  We
    keep ``Omega = Omega_dot = 0``: with Jr = 90e-6 kg m^2 and the body rates of
    the paper run (below 3 rad/s) the neglected torque ``Jr Omega q`` would be
    under 0.03 N m even at a plausible 100 rad/s net rotor speed, against
    control torques of several N m.  Jr is kept as a parameter so a rotor model
    can be added later.
"""

import math
from collections.abc import Sequence

import numpy as np
import pydrake.math as drake_math
from pydrake.common.containers import namedview

from recovery_drake.model.state import QuadrotorInput, QuadrotorState, Vector3

# The choices of the scenario's horizontal_model and the sign each gives.
HORIZONTAL_SIGN = {"as_printed": 1.0, "rigid_body": -1.0}
# The Quadrotor's numeric parameter vector (section 4.1's m, I, Jr and gravity).
QuadrotorConstants = namedview("QuadrotorConstants", ("mass", "Ixx", "Iyy", "Izz", "Jr", "gravity"))


def quadrotor_state_derivative(
    x: Sequence,
    u: Sequence,
    f_N_external: Sequence,
    *,
    mass,
    Ixx,
    Iyy,
    Izz,
    Jr,
    gravity,
    horizontal_sign: float,
    Omega=0.0,
    Omega_dot=0.0,
) -> np.ndarray:
    """Returns xdot of Appendix 1 (eq 10), any scalar type.

    Args:
        x: the 12-state.
        u: ``[F tau_x tau_y tau_z]``, N and N m.
        f_N_external: an external force on the centre of mass (wind,
            assumption 7), expressed in N, in newtons.  Not in the paper; it
            enters rows 10-12 as ``f / m``.
        mass, Ixx, Iyy, Izz, Jr, gravity: physical parameters (SI units).
        horizontal_sign: +1 as printed, -1 rigid body (see the module doc).
        Omega, Omega_dot: net rotor speed and its rate (kept 0, module doc).

    Returns:
        A length-12 numpy array of the scalar type of ``x``.
    """
    s = QuadrotorState(x)
    phi, theta, psi = s.phi, s.theta, s.psi
    p, q, r = s.p, s.q, s.r
    inputs = QuadrotorInput(u)
    f = Vector3(f_N_external)
    F, tau_x, tau_y, tau_z = inputs.F, inputs.tau_x, inputs.tau_y, inputs.tau_z
    s_phi, c_phi = drake_math.sin(phi), drake_math.cos(phi)
    s_theta, c_theta = drake_math.sin(theta), drake_math.cos(theta)
    s_psi, c_psi = drake_math.sin(psi), drake_math.cos(psi)
    t_theta = s_theta / c_theta
    # Appendix 1, rows 1-3: ZYX Euler-angle rates from body rates.
    phi_dot = p + q * s_phi * t_theta + r * c_phi * t_theta
    theta_dot = q * c_phi - r * s_phi
    psi_dot = (q * s_phi + r * c_phi) / c_theta
    # Appendix 1, rows 4-6: Euler's equations of a symmetric body (eq 9).
    p_dot = ((Iyy - Izz) * q * r - q * Omega * Jr + tau_x) / Ixx
    q_dot = ((Izz - Ixx) * p * r + p * Omega * Jr + tau_y) / Iyy
    r_dot = ((Ixx - Iyy) * p * q - Omega_dot * Jr + tau_z) / Izz
    a_x, a_y, a_z = _thrust_acceleration(
        s_phi, c_phi, s_theta, c_theta, s_psi, c_psi, F, mass, gravity, horizontal_sign
    )
    return np.array(
        [
            phi_dot,
            theta_dot,
            psi_dot,
            p_dot,
            q_dot,
            r_dot,
            s.vx,
            s.vy,
            s.vz,
            a_x + f.x / mass,
            a_y + f.y / mass,
            a_z + f.z / mass,
        ]
    )


def _thrust_acceleration(s_phi, c_phi, s_theta, c_theta, s_psi, c_psi, F, mass, gravity, sign):
    """Appendix 1, rows 10-12 without the external force (rows 7-9 are the velocities)."""
    a_x = sign * (c_phi * s_theta * c_psi + s_phi * s_psi) * F / mass
    a_y = sign * (c_phi * s_theta * s_psi - s_phi * c_psi) * F / mass
    a_z = gravity - c_phi * c_theta * F / mass
    return a_x, a_y, a_z


def translational_acceleration(euler_angles, F, f_N_external, constants, horizontal_sign):
    """Rows 10-12 of Appendix 1 alone, on floats: the acceleration in N (m/s^2).

    What the estimator's a_u needs at every step (systems/estimator.py),
    without the other nine rows.  Args as quadrotor_state_derivative_of's:
    the attitude [phi, theta, psi], the thrust F, the external force in N and
    the QuadrotorConstants vector.
    """
    phi, theta, psi = (float(angle) for angle in euler_angles)
    c = QuadrotorConstants(constants)
    acceleration = _thrust_acceleration(
        math.sin(phi),
        math.cos(phi),
        math.sin(theta),
        math.cos(theta),
        math.sin(psi),
        math.cos(psi),
        float(F),
        float(c.mass),
        float(c.gravity),
        horizontal_sign,
    )
    return np.array(acceleration) + np.asarray(f_N_external, dtype=float) / float(c.mass)


def quadrotor_state_derivative_of(x, u, f_N_external, constants, horizontal_sign: float):
    """quadrotor_state_derivative with its constants as one QuadrotorConstants vector.

    The form the systems call: their constants are one numeric parameter (the
    Python Quadrotor) or one input (the compiled one).
    """
    c = QuadrotorConstants(constants)
    return quadrotor_state_derivative(
        x,
        u,
        f_N_external,
        mass=c.mass,
        Ixx=c.Ixx,
        Iyy=c.Iyy,
        Izz=c.Izz,
        Jr=c.Jr,
        gravity=c.gravity,
        horizontal_sign=horizontal_sign,
    )
