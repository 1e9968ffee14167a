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
within the limits.  The command is ``f_cmd = M^-1 [F, tau_x, tau_y, tau_z]``.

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

from recovery_drake.model.scalar import clip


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
