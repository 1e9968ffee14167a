"""Actuator limits: the quadrotor's four rotors and the arm's joint motors.

Not in the paper, which applies [F, tau_x, tau_y, tau_z] and the joint
torques exactly as commanded (its arm's only limit is the URDF's effort).

Rotors.  Mahony, Kumar and Corke, "Multirotor aerial vehicles: modeling,
estimation, and control of quadrotor", IEEE Robotics & Automation Magazine
19(3), 2012: each rotor's thrust f_i = c_T w_i^2 and reaction torque
c_Q w_i^2, summed for the "+" configuration with rotor i at distance l from
the centre of mass (1 front
on +x_B, 2 right on +y_B, 3 back, 4 left; B is x forward, y right, z down,
thrust along -z_B) and a yaw reaction torque k f_i per rotor (k = c_Q / c_T,
m; rotors 1 and 3 spin the other way from 2 and 4)::

    F     = f1 + f2 + f3 + f4
    tau_x = l (f4 - f2)
    tau_y = l (f1 - f3)
    tau_z = k (f1 - f2 + f3 - f4)

Each rotor's thrust is limited to [0, f_max] and follows its command with a
first-order lag, ``f_i' = (sat(f_cmd_i) - f_i) / tau_m``, the usual model of
a brushless motor and propeller's speed response (its time constant, tens of
milliseconds on small multirotors, is an assumption of the scenario, not a
datasheet value).  The saturated command drives the lag, so the thrusts stay
within the limits.

Allocation.  The flight controller turns [F, tau_x, tau_y, tau_z] into the
rotors' commands with the priorities of Faessler, Falanga and Scaramuzza,
"Thrust mixing, saturation, and body-rate control for accurate aggressive
quadrotor flight", IEEE RA-L 2(2), 2017, section IV: roll and pitch first,
then the collective thrust, yaw last.  With ``f = M^-1 u`` split into its
collective part c = F/4, its roll-pitch part d and its yaw part y::

    d <- d f_max / max(f_max, max(d) - min(d))       (roll-pitch fits [0, f_max])
    c <- the nearest c with c + d + y s in [0, f_max] for some s in [0, 1]
    y <- y s, the largest s in [0, 1] with c + d + y s in [0, f_max]

so ``f_cmd = c + d + y`` (prioritized_rotor_commands has the closed form).  A
command ``M^-1 u`` within [0, f_max] is kept as it is, and the commands are
continuous in u.  A plain ``M^-1 u`` clipped rotor by rotor instead lets a large yaw command take
the whole range of the rotors and the roll and pitch loops lose their torque
(a realistic run with sensing, seed 8, flipped that way).

Joint motors.  A DC motor's torque falls linearly with its speed, from the
stall torque at rest to zero at the no-load speed (Spong, Hutchinson and
Vidyasagar, "Robot Modeling and Control", 2006, section 6.2, the motor's
torque-speed curve).  With the URDF's effort limit as the stall torque
tau_max and its velocity limit as the no-load speed w_max, the torque a joint
can apply at speed w lies between the lines::

    lower = -tau_max (1 + w / w_max),   upper = tau_max (1 - w / w_max)

each clipped to [-tau_max, tau_max]: a joint at rest has its full effort
either way, one at w_max can only brake, and one driven past it (by gravity)
is braked: this is the joint velocity limit.
"""

import numpy as np
import pydrake.math as drake_math

from recovery_drake.model.scalar import clip, select


def mixing_matrix(arm_length_m: float, yaw_torque_per_thrust_m: float) -> np.ndarray:
    """M with ``[F, tau_x, tau_y, tau_z] = M [f1, f2, f3, f4]`` ("+" configuration)."""
    l, k = float(arm_length_m), float(yaw_torque_per_thrust_m)
    return np.array(
        [
            [1.0, 1.0, 1.0, 1.0],
            [0.0, -l, 0.0, l],
            [l, 0.0, -l, 0.0],
            [k, -k, k, -k],
        ]
    )


def _minimum(values):
    result = values[0]
    for value in values[1:]:
        result = drake_math.min(result, value)
    return result


def _maximum(values):
    result = values[0]
    for value in values[1:]:
        result = drake_math.max(result, value)
    return result


# The allocation's three steps (prioritized_rotor_commands): each a function of
# the one before, so that a SymbolicVectorSystem per step stays small (one
# expression for all three repeats its shared parts at every use).
ALLOCATION_TERMS = 7  # d (4), the yaw's sign, the yaw asked for per rotor, F / 4


def allocation_terms(u, arm_length_m, yaw_torque_per_thrust_m, max_thrust_N):
    """Step 1: [d (4), sign(tau_z), |tau_z| / (4 k), F / 4] for u = [F, tau_x, tau_y, tau_z].

    d is the roll-pitch part of M^-1 u, scaled down only if its spread
    exceeds the rotors' range [0, f_max]; any scalar type.
    """
    M_inverse = np.linalg.inv(mixing_matrix(arm_length_m, yaw_torque_per_thrust_m))
    f_max = float(max_thrust_N)
    roll_pitch = M_inverse[:, 1] * u[1] + M_inverse[:, 2] * u[2]
    spread = _maximum(list(roll_pitch)) - _minimum(list(roll_pitch))
    d = roll_pitch * (f_max / drake_math.max(f_max, spread))
    sign = select(u[3] >= 0.0, 1.0, -1.0)
    asked = drake_math.max(u[3], -u[3]) * abs(M_inverse[0, 3])
    return np.array([*d, sign, asked, M_inverse[0, 0] * u[0]])


def _raised(arm_length_m, yaw_torque_per_thrust_m) -> np.ndarray:
    """Which rotors a positive tau_z raises (its column of M^-1 is positive)."""
    return np.linalg.inv(mixing_matrix(arm_length_m, yaw_torque_per_thrust_m))[:, 3] > 0


def allocation_collective_and_yaw(terms, arm_length_m, yaw_torque_per_thrust_m, max_thrust_N):
    """Step 2: [c, w], the collective per rotor and the yaw amount, from allocation_terms."""
    f_max = float(max_thrust_N)
    d, sign, asked, collective = terms[0:4], terms[4], terms[5], terms[6]
    up = _raised(arm_length_m, yaw_torque_per_thrust_m)
    positive = sign > 0.0
    d_up = [value for value, is_up in zip(d, up, strict=True) if is_up]
    d_down = [value for value, is_up in zip(d, up, strict=True) if not is_up]

    def raised_or_lowered(for_positive, for_negative):
        return select(positive, for_positive, for_negative)

    A = -raised_or_lowered(_minimum(d_up), _minimum(d_down))
    B = -raised_or_lowered(_minimum(d_down), _minimum(d_up))
    C = f_max - raised_or_lowered(_maximum(d_up), _maximum(d_down))
    D = f_max - raised_or_lowered(_maximum(d_down), _maximum(d_up))
    w_max = drake_math.max(0.0, drake_math.min(asked, (C - B) / 2.0))
    w_low = drake_math.min(drake_math.max((A - B) / 2.0, 0.0), w_max)
    w_high = drake_math.min(drake_math.max((C - D) / 2.0, 0.0), w_max)
    lowest = drake_math.max(A - w_low, B + w_low)
    highest = drake_math.min(C - w_high, D + w_high)
    c = drake_math.min(drake_math.max(collective, lowest), highest)
    w = drake_math.max(0.0, drake_math.min(w_max, drake_math.min(c - B, C - c)))
    return np.array([c, w])


def allocation_thrusts(terms, collective_and_yaw, arm_length_m, yaw_torque_per_thrust_m):
    """Step 3: each rotor's thrust c + d_i +- w (+ for the rotors the yaw raises)."""
    d, sign = terms[0:4], terms[4]
    c, w = collective_and_yaw[0], collective_and_yaw[1]
    up = _raised(arm_length_m, yaw_torque_per_thrust_m)
    return np.array(
        [c + d_i + (sign if is_up else -sign) * w for d_i, is_up in zip(d, up, strict=True)]
    )


def prioritized_rotor_commands(u, arm_length_m, yaw_torque_per_thrust_m, max_thrust_N):
    """The four rotors' thrust commands for u = [F, tau_x, tau_y, tau_z], any scalar type.

    Roll and pitch first, then the collective thrust, yaw last (the module's
    docstring, Faessler et al. 2017).  Each command lies in [0, max_thrust_N]
    up to rounding; the commands are ``M^-1 u`` whenever that is within the
    limits, and continuous in u (min and max only).

    With the roll-pitch part d (scaled to fit) and a yaw amount w >= 0 that
    raises the rotors R and lowers the others L, rotor i's thrust is
    ``c + d_i + w`` (R) or ``c + d_i - w`` (L).  All four lie in [0, f_max]
    for w in [0, w_max] and c in [max(A - w, B + w), min(C - w, D + w)], with
    A = -min_R d, B = -min_L d, C = f_max - max_R d, D = f_max - max_L d and
    w_max = min(W, (C - B) / 2) (W the yaw asked for).  The collective is the
    one asked for clipped to the widest range any such w allows (the lower
    bound is least at w = (A - B) / 2, the upper greatest at (C - D) / 2, each
    clipped to [0, w_max]); then w is the largest that this collective allows,
    ``min(w_max, c - B, C - c)``.  In three steps: allocation_terms,
    allocation_collective_and_yaw, allocation_thrusts.
    """
    terms = allocation_terms(u, arm_length_m, yaw_torque_per_thrust_m, max_thrust_N)
    collective_and_yaw = allocation_collective_and_yaw(
        terms, arm_length_m, yaw_torque_per_thrust_m, max_thrust_N
    )
    return allocation_thrusts(terms, collective_and_yaw, arm_length_m, yaw_torque_per_thrust_m)


def motor_lag_matrices(time_constant_s: float, rotors: int = 4):
    """(A, B) of ``f' = (f_cmd - f) / tau_m`` for each rotor."""
    identity = np.eye(rotors)
    return -identity / time_constant_s, identity / time_constant_s


def joint_torque_limits(w, max_torque, max_speed):
    """The torque-speed curve's (lower, upper) limits of one joint at speed w, any scalar type."""
    line = max_torque * w / max_speed
    upper = clip(max_torque - line, -max_torque, max_torque)
    lower = clip(-max_torque - line, -max_torque, max_torque)
    return lower, upper


def speed_limited_joint_torques(commands, speeds, max_torques, max_speeds) -> np.ndarray:
    """Each commanded joint torque clipped to its torque-speed limits, any scalar type."""
    torques = []
    for command, w, max_torque, max_speed in zip(
        commands, speeds, max_torques, max_speeds, strict=True
    ):
        lower, upper = joint_torque_limits(w, max_torque, max_speed)
        torques.append(clip(command, lower, upper))
    return np.array(torques)
