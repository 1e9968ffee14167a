"""Integral action on the cascade law's outer loops, and the model its gains come from.

Not in the paper.  The cascade law of eqs (13)-(15) is PD on position, so a
constant force leaves a steady offset: ``f / (m g K_xy_p)`` horizontally (0.124 m
for 0.5 N on the paper's 1.64 kg quadrotor), ``f / (m K_z_p)`` vertically.  The
integral controller adds ``K_i * xi`` to the PD terms of eqs (13a) and (14a)
(``cascade_control_law``'s ``outer_bias``, so eqs 13-15 stay written once),
where ``xi`` integrates the position error.

Anti-windup (conditional integration, Astrom and Murray, *Feedback Systems*,
2nd ed., section 11.4): far from the target, or on the move, the error is
hardly integrated.  The rate is ``e / (1 + (e / band)^2 + |v|^2 / v_band^2)``:
smooth, equal to ``e`` to second order at rest on the target (so the
linearisation at hover is the plain integrator), about ``band^2 / e`` for a
large error and small while the quadrotor flies.  A steady offset (the
quadrotor at rest off its target, held there by the wind) is integrated at
nearly the full rate: with the error band alone, a 0.26 m offset (a 2.7 m/s
headwind) was integrated at an eighth of it and took some 30 s to remove.

The gains are LQR gains (systems/integral_controller.py) of each axis's
augmented outer-loop model, the state ``[xi, e, de/dt]`` with ``e`` the
position error: the attitude loop is taken to realise its command at once
(time-scale separation, as analysis/design_models.py's horizontal model), so
eq (13b) makes the vertical acceleration ``u_z`` exactly and eqs (14)-(15)
with Appendix 1 make the horizontal one ``g u_xd`` to first order at hover
(``F / m = g`` and ``sin theta_d = u_xd``).
"""

from collections.abc import Sequence

import numpy as np
from pydrake.common.containers import namedview
from pydrake.math import sqrt

from recovery_drake.model.state import QuadrotorState, QuadrotorTarget

# The integral controller's parameters beyond CascadeParameters: the integral
# gains of the horizontal and vertical loops and the anti-windup band (m).
IntegralParameters = namedview(
    "IntegralParameters",
    ("K_xy_i", "K_z_i", "band_m", "speed_band_m_per_s", "approach_limit_m"),
)
# The integral state xi: the integrated position error along N (m s).
IntegralState = namedview("IntegralState", ("xi_x", "xi_y", "xi_z"))


def position_error(x: Sequence, x_desired: Sequence) -> np.ndarray:
    """``e = p_d - p`` in N, the error eqs (13a) and (14a) act on."""
    s, d = QuadrotorState(x), QuadrotorTarget(x_desired)
    return np.array([d.x - s.x, d.y - s.y, d.z - s.z])


def integral_rate(x: Sequence, x_desired: Sequence, band_m, speed_band_m_per_s) -> np.ndarray:
    """``d xi / dt``: the position error, conditionally integrated (anti-windup above)."""
    e = position_error(x, x_desired)
    s = QuadrotorState(x)
    moving = (s.vx * s.vx + s.vy * s.vy + s.vz * s.vz) / speed_band_m_per_s**2
    return np.array([e_i / (1.0 + (e_i / band_m) ** 2 + moving) for e_i in e])


def carrot_target(x: Sequence, x_desired: Sequence, approach_limit_m) -> np.ndarray:
    """The target with its position brought within ``approach_limit_m`` of the quadrotor.

    ``p_d' = p + e / sqrt(1 + |e|^2 / L^2)``, ``e = p_d - p``: the error the PD
    terms see is ``e`` to second order near the target (the linearisation at
    hover is unchanged) and at most ``L`` far from it, so a distant target
    does not tilt the quadrotor to the guard and fling it into the arm's reach
    (a "carrot on a stick"; the cruise speed is about ``K_p L / K_d``).
    """
    e = position_error(x, x_desired)
    # Element by element: numpy's dot on object arrays warns of invalid values.
    squared = e[0] * e[0] + e[1] * e[1] + e[2] * e[2]
    scale = 1.0 / sqrt(1.0 + squared / approach_limit_m**2)
    s = QuadrotorState(x)
    d = QuadrotorTarget(x_desired)
    return np.array([s.x + scale * e[0], s.y + scale * e[1], s.z + scale * e[2], d.vx, d.vy, d.vz])


def integral_bias(xi: Sequence, parameters: Sequence) -> np.ndarray:
    """``outer_bias`` of cascade_control_law: ``[K_xy_i xi_x, K_xy_i xi_y, K_z_i xi_z]``."""
    k = IntegralParameters(parameters)
    return np.array([k.K_xy_i * xi[0], k.K_xy_i * xi[1], k.K_z_i * xi[2]])


def augmented_axis_model(input_gain: float):
    """One axis's outer loop with its integral state: ``(A, B)`` on ``[xi, e, de/dt]``.

    ``xi' = e`` and ``e'' = -input_gain * u``, with ``u`` the loop's command:
    ``u_z`` with ``input_gain = 1`` (eq 13b: the vertical acceleration is
    ``u_z``, and ``e = z_d - z``), or the PD terms of eq (14a) with
    ``input_gain = g`` (the horizontal acceleration ``g u_xd`` at hover; the
    horizontal sign cancels between eq 14a and Appendix 1 for either model).
    """
    A = np.array([[0.0, 1.0, 0.0], [0.0, 0.0, 1.0], [0.0, 0.0, 0.0]])
    B = np.array([[0.0], [0.0], [-float(input_gain)]])
    return A, B


def outer_gains_from_lqr(K) -> tuple:
    """``(K_i, K_p, K_d)`` of the law from the LQR row ``u = -K [xi, e, de/dt]``.

    The law is ``u = K_i xi + K_p e + K_d de/dt`` (``de/dt = v_d - v``), so each is
    the negated LQR entry.
    """
    K = np.asarray(K, float).reshape(-1)
    return -K[0], -K[1], -K[2]
