"""The loops the analysis talks about: their states, inputs and gain sets, by name.

State and input names come from the named views of ``model/state.py``; the
gain sets are those of section 4.1 (their scenario field names).
"""

import numpy as np

from recovery_drake.model.cascade_law import CASCADE_GAIN_SETS
from recovery_drake.model.state import ArmState, JointTorque, QuadrotorInput, QuadrotorState

QUADROTOR_STATE_NAMES = QuadrotorState.get_fields()
QUADROTOR_INPUT_NAMES = QuadrotorInput.get_fields()
ARM_STATE_NAMES = ArmState.get_fields()
ARM_INPUT_NAMES = JointTorque.get_fields()

# The paper's gain sets (section 4.1): the cascade controller's, then the arm's.
CASCADE_GAIN_SET_NAMES = tuple(CASCADE_GAIN_SETS)
GAIN_SETS = (*CASCADE_GAIN_SET_NAMES, "K_arm")

# The states of each loop of the quadrotor, and of each arm joint.
QUADROTOR_LOOP_STATES = {
    "altitude": ("z", "vz"),
    "x": ("x", "vx"),
    "y": ("y", "vy"),
    "roll": ("phi", "p"),
    "pitch": ("theta", "q"),
    "yaw": ("psi", "r"),
}
# With the integral controller, each outer loop also holds its integrated error
# (model/integral_law.py's IntegralState).
INTEGRAL_LOOP_STATES = {
    **QUADROTOR_LOOP_STATES,
    "altitude": ("z", "vz", "xi_z"),
    "x": ("x", "vx", "xi_x"),
    "y": ("y", "vy", "xi_y"),
}
ARM_LOOP_STATES = {
    "joint1": ("q1", "w1"),
    "joint2": ("q2", "w2"),
    "joint3": ("q3", "w3"),
}
# The loops broken at a physical plant input, and that input.
QUADROTOR_CHANNEL_LOOPS = {"altitude": "F", "roll": "tau_x", "pitch": "tau_y", "yaw": "tau_z"}
# The outer (position) loops: their law reads these states (and, with the
# integral controller, its integrated errors).
TRANSLATIONAL_STATES = ("x", "y", "z", "vx", "vy", "vz")
INTEGRAL_STATES = ("xi_x", "xi_y", "xi_z")
ANGLE_STATES = ("phi", "theta", "psi")
# The quadrotor loop that each cascade gain set drives.
GAIN_SET_LOOPS = {
    "K_z": "altitude",
    "K_xy": "x",
    "K_tau_roll": "roll",
    "K_tau_pitch": "pitch",
    "K_tau_yaw": "yaw",
}


def state_index(names, name: str) -> int:
    """The position of ``name`` in a tuple of state or input names."""
    return tuple(names).index(name)


def outer_loop_channel(D: np.ndarray, state: str) -> int:
    """The torque channel through which the position ``state`` is fed back."""
    column = state_index(QUADROTOR_STATE_NAMES, state)
    torques = [state_index(QUADROTOR_INPUT_NAMES, name) for name in ("tau_x", "tau_y", "tau_z")]
    return max(torques, key=lambda channel: abs(D[channel, column]))
