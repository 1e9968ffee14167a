"""The gripper: a stiff spring-damper between the arm's tip and the quadrotor.

Not in the paper, whose capture is a distance falling below 5 cm (assumption
8) after which nothing holds the quadrotor.  Once the gripper closes (at the
capture) it pulls the quadrotor's centre of mass Q towards the tip T::

    f_Q = k (p_NT - p_NQ) + c (v_NT - v_NQ)      (on the quadrotor, along N)

and, equal and opposite, ``-f_Q`` on the tip, a point of link 3, which the
arm feels as the generalized force ``tau = J_A(q)^T R_AN (-f_Q)`` (the
tip's Jacobian in A, model/arm_kinematics.py; the virtual work of a force at
a point).  The grasp breaks (is lost) once ``|f_Q|`` exceeds its limit.
"""

import numpy as np
import pydrake.math as drake_math

from recovery_drake.model.scalar import clip, select
from recovery_drake.model.state import ArmState, QuadrotorState


def grasp_forces(arm_state, quadrotor_state, closed, stiffness, damping, kinematics, R_NA, p_NA):
    """(f_Q along N, tau on the arm's joints) of the closed gripper, any scalar type.

    Args:
        arm_state: [q, w]; quadrotor_state: the 12-state in N.
        closed: 1 while the gripper holds, 0 otherwise (scales both).
        stiffness, damping: k (N/m) and c (N s/m).
        kinematics: the arm's ArmKinematics; R_NA, p_NA: its mount.
    """
    arm = ArmState(np.asarray(arm_state))
    quad = QuadrotorState(np.asarray(quadrotor_state))
    q = np.array([arm.q1, arm.q2, arm.q3])
    p_AT = kinematics.forward(q)
    J = kinematics.jacobian(q)
    p_NT = [sum(R_NA[i, j] * p_AT[j] for j in range(3)) + p_NA[i] for i in range(3)]
    v_NT = tip_velocity(arm_state, kinematics, R_NA)
    p_NQ = [quad.x, quad.y, quad.z]
    v_NQ = [quad.vx, quad.vy, quad.vz]
    f_Q = [
        closed * (stiffness * (p_NT[i] - p_NQ[i]) + damping * (v_NT[i] - v_NQ[i])) for i in range(3)
    ]
    # The force on the tip, -f_Q, re-expressed in A, through J^T.
    f_T_A = [-sum(R_NA[j, i] * f_Q[j] for j in range(3)) for i in range(3)]
    tau = [sum(J[j, i] * f_T_A[j] for j in range(3)) for i in range(3)]
    return np.array(f_Q), np.array(tau)


def grasp_margin(f_Q, max_force):
    """``max_force^2 - |f_Q|^2``: positive while the grasp holds (smooth, for a witness)."""
    return max_force * max_force - sum(f * f for f in f_Q)


# The time scale that turns the speed margin into metres for the witness (s).
SPEED_WITNESS_SCALE_S = 1.0


def soft_catch_margin(distance, relative_speed, capture_radius, max_capture_speed):
    """Positive until a soft catch: within the radius and slower than the limit.

    ``max(d - r, (|v_T - v_Q| - v_max) * 1 s)`` crosses zero, from above, when
    both hold; a smooth enough function of the state for a witness.  Without a
    speed limit (None) it is assumption 8's ``d - r`` alone.
    """
    if max_capture_speed is None:
        return distance - capture_radius
    return drake_math.max(
        distance - capture_radius,
        (relative_speed - max_capture_speed) * SPEED_WITNESS_SCALE_S,
    )


def tip_velocity(arm_state, kinematics, R_NA):
    """v_NT: the tip's velocity along N from the arm's [q, w], any scalar type."""
    arm = ArmState(np.asarray(arm_state))
    q = np.array([arm.q1, arm.q2, arm.q3])
    w = np.array([arm.w1, arm.w2, arm.w3])
    J = kinematics.jacobian(q)
    v_AT = [sum(J[i, j] * w[j] for j in range(3)) for i in range(3)]
    return np.array([sum(R_NA[i, j] * v_AT[j] for j in range(3)) for i in range(3)])


def handover_fraction(t, capture, lost, delay_s, duration_s):
    """0 until ``delay_s`` after a held capture, then a smooth rise to 1 over
    ``duration_s`` (3 s^2 - 2 s^3, no step in rate); 0 again once lost.

    Args:
        t: the time; capture, lost: EventState [fired, time] of the capture
            and of the grasp's loss; any scalar type (symbolic: if_then_else).
    """
    held = capture[0] * (1.0 - lost[0])
    s = clip((t - capture[1] - delay_s) / duration_s, 0.0, 1.0)
    # Before the capture its time is NaN: the fraction is 0 there, not NaN.
    return select(capture[0] > 0.5, held * s * s * (3.0 - 2.0 * s), 0.0 * t)
