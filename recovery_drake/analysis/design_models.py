"""Each gain set's loop model ``(A, B)``, read from the linearisation, with K its gains.

Each gain set of section 4.1 acts as a PD on a two-state loop.  Its model
``(A, B)`` is read from the linearised plant, and its input scale from the
linearised controller, so that the controller's block of the closed loop is
exactly ``A - B K`` with K the printed gains.  The horizontal loop's model
assumes the attitude follows its command at once (time-scale separation): the
plant's tilt-to-acceleration gain (``A[vx, theta]`` = +-g) times the outer law's
command-to-tilt map from the controller's Jacobian.  Nothing here re-types an
equation of the paper.
"""

from dataclasses import dataclass

import numpy as np

from recovery_drake.analysis.broken_loops import BrokenLoop
from recovery_drake.analysis.linear_models import arm_controller_jacobian
from recovery_drake.analysis.linearize import LinearModel
from recovery_drake.analysis.loops import (
    ANGLE_STATES,
    ARM_LOOP_STATES,
    ARM_STATE_NAMES,
    GAIN_SET_LOOPS,
    QUADROTOR_CHANNEL_LOOPS,
    QUADROTOR_INPUT_NAMES,
    QUADROTOR_LOOP_STATES,
    QUADROTOR_STATE_NAMES,
    outer_loop_channel,
    state_index,
)
from recovery_drake.analysis.operating_point import ArmOperatingPoint
from recovery_drake.model.state import ARM_JOINT_COUNT
from recovery_drake.scenario import ArmGains, CascadeGains, Scenario


@dataclass
class LoopModel:
    """A loop's linear model ``x' = A x + B u`` with the paper's gains ``u = -K x``."""

    gain_set: str
    loop: str
    name: str  # which model, in words
    A: np.ndarray
    B: np.ndarray
    K: np.ndarray
    # How far the package's closed loop is from A - B K (0 for a model read
    # from the package; None for a comparison model not read from it).
    fit_residual: float | None = None

    def broken_loop(self) -> BrokenLoop:
        """The design model's loop, broken at its input u."""
        return BrokenLoop(
            name=self.loop,
            broken_at=f"the input of the {self.name} model",
            A=self.A,
            b=self.B[:, 0],
            c=self.K[0],
        )


def _pd_loop_model(gain_set, loop, name, A_loop, b_plant, feedback, gains) -> LoopModel:
    """The model whose ``A - B K`` equals ``A_loop + b_plant feedback``, K = gains.

    ``feedback`` is the package's feedback row on the loop's two states; it
    must be proportional to the printed gains, ``feedback = -scale K``; then
    ``B = scale b_plant``.
    """
    K = np.asarray(gains, float)
    scale = -float(feedback @ K) / float(K @ K)
    residual = float(np.linalg.norm(feedback + scale * K) / max(np.linalg.norm(feedback), 1e-300))
    return LoopModel(
        gain_set=gain_set,
        loop=loop,
        name=name,
        A=np.array(A_loop, float),
        B=(scale * np.asarray(b_plant, float)).reshape(2, 1),
        K=K.reshape(1, 2),
        fit_residual=residual,
    )


def _unit_input_model(model: LoopModel) -> LoopModel:
    return LoopModel(
        gain_set=model.gain_set,
        loop=model.loop,
        name="unit-input double integrator (B = [0, 1])",
        A=model.A,
        B=np.array([[0.0], [1.0]]),
        K=model.K,
    )


def quadrotor_design_models(open_loop: LinearModel, D: np.ndarray, gains: CascadeGains) -> dict:
    """Each cascade gain set's loop model: the package's, then a comparison model.

    Args:
        open_loop: the quadrotor plant linearised at the operating point.
        D: the cascade controller's Jacobian there (cascade_controller_jacobian).
        gains: the gains whose K the models carry.

    Returns:
        gain set -> [LoopModel, ...]; the first is read from the package, the
        second (where it differs) is the unit-input double integrator
        ``B = [0, 1]`` for comparison.
    """
    names = QUADROTOR_STATE_NAMES
    A, B = open_loop.A, open_loop.B
    models = {}
    for gain_set, loop in GAIN_SET_LOOPS.items():
        states = [state_index(names, s) for s in QUADROTOR_LOOP_STATES[loop]]
        K = getattr(gains, gain_set)
        if loop in QUADROTOR_CHANNEL_LOOPS:
            channel = state_index(QUADROTOR_INPUT_NAMES, QUADROTOR_CHANNEL_LOOPS[loop])
            if loop == "altitude":
                name = "linearised plant, input u_z (eq 13b makes it the vertical acceleration)"
            else:
                name = f"linearised plant, input {QUADROTOR_INPUT_NAMES[channel]}"
            model = _pd_loop_model(
                gain_set,
                loop,
                name,
                A[np.ix_(states, states)],
                B[states, channel],
                D[channel, states],
                K,
            )
        else:
            channel = outer_loop_channel(D, QUADROTOR_LOOP_STATES[loop][0])
            angles = [state_index(names, s) for s in ANGLE_STATES]
            angle = max(angles, key=lambda i: abs(D[channel, i]))
            inner_gain = -D[channel, angle]
            model = _pd_loop_model(
                gain_set,
                loop,
                f"attitude-instantaneous outer loop, input u_xd (A[vx, {names[angle]}] = "
                f"{A[states[1], angle]:.4g})",
                A[np.ix_(states, states)],
                A[states, angle],
                D[channel, states] / inner_gain,
                K,
            )
        alternative = _unit_input_model(model)
        same = np.allclose(alternative.B, model.B, rtol=1e-12, atol=1e-12)
        models[gain_set] = [model] if same else [model, alternative]
    return models


def arm_design_models(
    scenario: Scenario, open_loop: LinearModel, operating_point: ArmOperatingPoint
) -> dict:
    """The arm's loop models, with the gravity compensation closed.

    The joint-space model is the arm plant linearised at q* closed with the
    gravity compensation alone (eq 11 with Kp = Kd = 0), whose linearisation
    cancels the plant's gravity stiffness: ``A = [[0, I], [0, 0]]``,
    ``B = [0; M(q*)^-1]``.

    Returns:
        ``{"coupled": LoopModel (6 states, 3 inputs), "joint1".. "joint3":
        LoopModel (each joint alone, input its torque, B its diagonal entry
        of M^-1)}``.
    """
    zero = ArmGains(kp=[0.0] * ARM_JOINT_COUNT, kd=[0.0] * ARM_JOINT_COUNT)
    D_gravity = arm_controller_jacobian(scenario, operating_point, gains=zero)
    D = arm_controller_jacobian(scenario, operating_point)
    A = open_loop.A + open_loop.B @ D_gravity
    K = np.hstack([np.diag(scenario.arm_gains.kp), np.diag(scenario.arm_gains.kd)])
    models = {
        "coupled": LoopModel(
            gain_set="K_arm",
            loop="arm",
            name="coupled joint-space model, B = [0; M(q*)^-1]",
            A=A,
            B=open_loop.B,
            K=K,
            fit_residual=float(np.linalg.norm(-(D - D_gravity) - K) / np.linalg.norm(K)),
        )
    }
    for i, loop in enumerate(ARM_LOOP_STATES):
        states = [state_index(ARM_STATE_NAMES, s) for s in ARM_LOOP_STATES[loop]]
        models[loop] = LoopModel(
            gain_set="K_arm",
            loop=loop,
            name=f"joint {i + 1} alone, B = [0, (M^-1)_{i + 1}{i + 1}]",
            A=A[np.ix_(states, states)],
            B=open_loop.B[states, i].reshape(2, 1),
            K=np.array([[scenario.arm_gains.kp[i], scenario.arm_gains.kd[i]]]),
        )
    return models
