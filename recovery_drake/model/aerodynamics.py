"""Air and drag: the air's velocity in the carrier frame and the rotor drag.

Not in the paper (its assumption 7 admits wind but models none).

Air velocity.  The carrier frame N translates with the carrier at its velocity
v_C over the ground (assumption 1: constant, so N is inertial).  Air moving
over the ground with the wind w therefore moves through N at ``w - v_C``: a
carrier flying at 8 m/s through still air gives the quadrotor, held still in
N, an 8 m/s headwind.  Both vectors are given along N's axes.

Rotor drag.  Faessler, Franchi and Scaramuzza, "Differential flatness of
quadrotor dynamics subject to rotor drag for accurate tracking of high-speed
trajectories", IEEE Robotics and Automation Letters 3(2), 2018: the blade
flapping and induced drag of the rotors, summed over the four rotors and
linearised, act on the body as ``f = -m R_NB D R_NB^T v_rel``, with
``D = diag(d_x, d_y, d_z)`` mass-normalised coefficients (1/s) along the body
axes and v_rel the body's velocity relative to the air.  Linear in v_rel, it
is smooth at zero airspeed (so a Linearize at hover has a derivative).  The
drag uses the physical attitude R_NB; with ``horizontal_model: as_printed``
the paper's thrust tilts the other way (quadrotor_dynamics), so the small
vertical part of the drag of a tilted body then has the opposite sign to the
rigid body's.
"""

from collections.abc import Sequence

import numpy as np
import pydrake.math as drake_math
from pydrake.common.containers import namedview

from recovery_drake.model import frames
from recovery_drake.model.scalar import select
from recovery_drake.model.state import QuadrotorState

# The drag system's numeric parameter: the quadrotor's mass (kg) and the
# mass-normalised rotor drag coefficients along the body axes (1/s).
DragParameters = namedview("DragParameters", ("mass", "d_x", "d_y", "d_z"))
# One row of a gust table: MIL-F-8785C's discrete gust, its start (s), length
# d_m (m) and amplitude V_m (m/s), and the unit direction its air moves in N.
GustRow = namedview("GustRow", ("start", "length", "amplitude", "x", "y", "z"))


def air_velocity_in_carrier_frame(wind_N: Sequence, carrier_velocity_N: Sequence) -> np.ndarray:
    """The air's velocity through the carrier frame N, ``w - v_C`` (m/s, N axes)."""
    return np.asarray(wind_N, dtype=float) - np.asarray(carrier_velocity_N, dtype=float)


def rotor_drag_force(x: Sequence, v_air_N: Sequence, parameters: Sequence) -> np.ndarray:
    """``f_N = -m R_NB D R_NB^T (v_NQ - v_air)`` (Faessler et al. 2018), any scalar type.

    Args:
        x: the quadrotor 12-state (its attitude and velocity in N).
        v_air_N: the air's velocity through N (air_velocity_in_carrier_frame).
        parameters: DragParameters layout.

    Returns:
        The drag force on the centre of mass along N's axes (N).
    """
    s = QuadrotorState(x)
    k = DragParameters(parameters)
    R_NB = frames.R_NB_matrix(s.phi, s.theta, s.psi)
    # Element by element rather than numpy's object-array matmul, which
    # reports floating-point flags that Drake's scalar types leave set.
    v_rel_N = [s.vx - v_air_N[0], s.vy - v_air_N[1], s.vz - v_air_N[2]]
    v_rel_B = [sum(R_NB[j, i] * v_rel_N[j] for j in range(3)) for i in range(3)]
    drag_B = [k.d_x * v_rel_B[0], k.d_y * v_rel_B[1], k.d_z * v_rel_B[2]]
    return np.array([-k.mass * sum(R_NB[i, j] * drag_B[j] for j in range(3)) for i in range(3)])


def gust_build_up_s(length_m: float, airspeed_m_per_s: float) -> float:
    """The time a discrete gust takes to build up: its length flown at the
    carrier's airspeed (discrete_gust_speed holds V_m from then on)."""
    return length_m / airspeed_m_per_s


def discrete_gust_speed(t, start_s, length_m, amplitude_m_per_s, airspeed_m_per_s):
    """The 1-cosine discrete gust of MIL-F-8785C (section 3.7.3), any scalar type.

    ``V = 0`` for ``x < 0``, ``V = V_m / 2 (1 - cos(pi x / d_m))`` for
    ``0 <= x <= d_m``, ``V = V_m`` beyond, where x is the distance flown into
    the gust: the carrier's airspeed times ``t - start``.
    """
    x = airspeed_m_per_s * (t - start_s)
    rising = 0.5 * amplitude_m_per_s * (1.0 - drake_math.cos(np.pi * x / length_m))
    return select(x < 0.0, 0.0 * x, select(x > length_m, amplitude_m_per_s + 0.0 * x, rising))


def gust_velocity(t, gusts: Sequence, airspeed_m_per_s: float) -> np.ndarray:
    """The sum of the gusts' air velocities through N at time t (m/s, N axes).

    Args:
        t: the time (any scalar type).
        gusts: rows in GustRow layout (unit directions).
        airspeed_m_per_s: the carrier's airspeed, at which it flies into them.
    """
    total = [0.0 * t, 0.0 * t, 0.0 * t]
    for row in gusts:
        g = GustRow(np.asarray(row, dtype=float))
        speed = discrete_gust_speed(t, g.start, g.length, g.amplitude, airspeed_m_per_s)
        total = [total[0] + speed * g.x, total[1] + speed * g.y, total[2] + speed * g.z]
    return np.array(total)
