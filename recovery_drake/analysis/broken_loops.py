"""Loops cut open, one at a time, for their margins.

Each loop is broken at its plant input with every other loop closed ("loop at a
time"): ``L(s) = c (sI - A)^-1 b``, and closed again ``x' = (A - b c) x``.
"""

from dataclasses import dataclass

import control
import numpy as np

from recovery_drake.analysis.linearize import LinearModel
from recovery_drake.analysis.loops import (
    ARM_INPUT_NAMES,
    ARM_LOOP_STATES,
    ARM_STATE_NAMES,
    QUADROTOR_CHANNEL_LOOPS,
    QUADROTOR_INPUT_NAMES,
    QUADROTOR_LOOP_STATES,
    QUADROTOR_STATE_NAMES,
    TRANSLATIONAL_STATES,
    outer_loop_channel,
    state_index,
)


@dataclass
class BrokenLoop:
    """A loop cut open: ``L(s) = c (sI - A)^-1 b``; closed, ``x' = (A - b c) x``."""

    name: str
    broken_at: str
    A: np.ndarray  # the system with the cut path removed
    b: np.ndarray  # where the cut signal enters
    c: np.ndarray  # the cut feedback path (its sign makes it negative feedback)

    def state_space(self) -> control.StateSpace:
        """``L`` as a python-control state space (closed by negative unit feedback)."""
        return control.ss(self.A, self.b.reshape(-1, 1), self.c.reshape(1, -1), 0.0)

    def frequency_response(self, frequencies_rad_s) -> np.ndarray:
        """``L(j w)`` at each frequency."""
        w = np.atleast_1d(np.asarray(frequencies_rad_s, float))
        n = len(self.b)
        matrices = 1j * w[:, None, None] * np.eye(n) - self.A
        columns = np.linalg.solve(matrices, np.broadcast_to(self.b, (len(w), n))[..., None])
        return columns[..., 0] @ self.c

    def closed_loop_matrix(self, gain: float = 1.0) -> np.ndarray:
        """The closed loop with the loop gain multiplied by ``gain``."""
        return self.A - gain * np.outer(self.b, self.c)


def break_loop(
    open_loop: LinearModel,
    D: np.ndarray,
    channel: int,
    columns,
    name: str,
    broken_at: str,
    closed: np.ndarray = None,
) -> BrokenLoop:
    """Cuts the feedback ``D[channel, columns]`` out of the closed loop.

    Args:
        open_loop: the plant (A, B) at the operating point.
        D: the controller's Jacobian ``du/dx``: of a static controller over the
            plant's states, or of one with states of its own over the closed
            loop's (the plant's, then the controller's).
        channel: the plant input the cut path drives.
        columns: the state indices of the cut path (all, for the whole channel).
        name: the loop's name.
        broken_at: where it is cut, in words.
        closed: the closed loop's A (its linearisation), for a controller
            with states; None: ``A + B D`` of the static controller.
    """
    n = D.shape[1]
    B = np.zeros((n, open_loop.B.shape[1]))
    B[: open_loop.B.shape[0]] = open_loop.B  # a controller's own states have no input
    path = np.zeros(n)
    path[list(columns)] = D[channel, list(columns)]
    b = B[:, channel]
    if closed is None:
        closed = open_loop.A + open_loop.B @ D
    return BrokenLoop(name, broken_at, closed - np.outer(b, path), b.copy(), -path)


def quadrotor_broken_loops(
    open_loop: LinearModel, D: np.ndarray, closed_loop: LinearModel = None
) -> list:
    """The six quadrotor loops, each broken with the others closed.

    ``closed_loop``: the closed loop's linearisation, for a controller with
    states of its own (the integral controller: ``D`` then spans its
    integrated errors too, which the outer loops' cut paths include).

    Altitude, roll, pitch and yaw are broken at their plant input (F,
    tau_x, tau_y, tau_z: the whole channel, so roll and pitch include the
    position path through them).  x and y are broken where the outer
    (position) law's command enters the torque channel, with the attitude
    loop closed: that is the input of the outer loop's plant, the
    attitude-stabilised vehicle.
    """
    every_state = range(D.shape[1])
    translational = [state_index(QUADROTOR_STATE_NAMES, s) for s in TRANSLATIONAL_STATES]
    translational += list(range(len(QUADROTOR_STATE_NAMES), D.shape[1]))
    closed = None if closed_loop is None else closed_loop.A
    loops = []
    for loop in QUADROTOR_LOOP_STATES:
        if loop in QUADROTOR_CHANNEL_LOOPS:
            input_name = QUADROTOR_CHANNEL_LOOPS[loop]
            channel = state_index(QUADROTOR_INPUT_NAMES, input_name)
            loops.append(
                break_loop(
                    open_loop, D, channel, every_state, loop, f"plant input {input_name}", closed
                )
            )
        else:
            channel = outer_loop_channel(D, QUADROTOR_LOOP_STATES[loop][0])
            broken_at = (
                f"the position command into {QUADROTOR_INPUT_NAMES[channel]} "
                "(outer-loop plant input), attitude loop closed"
            )
            loops.append(break_loop(open_loop, D, channel, translational, loop, broken_at, closed))
    return loops


def arm_broken_loops(open_loop: LinearModel, D: np.ndarray) -> list:
    """Each arm joint's loop broken at its torque, the other joints closed."""
    every_state = range(len(ARM_STATE_NAMES))
    return [
        break_loop(open_loop, D, i, every_state, loop, f"plant input {ARM_INPUT_NAMES[i]}")
        for i, loop in enumerate(ARM_LOOP_STATES)
    ]
