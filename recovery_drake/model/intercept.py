"""The predictive planner's forecast of the quadrotor's path; not in the paper.

The forecast is the quadrotor's known closed loop: Appendix 1 (eq 10) closed
by the cascade law (eqs 13-15, with the outer gains the controller uses),
with the rotor drag and a constant force, linearised at hover on the target
(Drake's forward-mode AutoDiffXd through the very model functions):

    x' = A (x - x_h) + c,

``x_h`` the 12-state at rest on the target, level, yaw zero, and ``c`` the
derivative there (the constant force the loop has not balanced).  An
integral controller balances it at rest, so its forecast takes ``c = 0``:
its integral state is taken to hold the steady force, and its deviation
dynamics are those of the PD law (the integral term is slow).  The exact
transitions of this affine model at the forecast times (the matrix
exponential of the augmented ``[[A, c], [0, 0]]``) make a forecast one matrix
product per sample time.
"""

import numpy as np
import scipy.linalg
from pydrake.forwarddiff import jacobian

from recovery_drake.model.cascade_law import cascade_control_law
from recovery_drake.model.quadrotor_dynamics import quadrotor_state_derivative_of
from recovery_drake.model.state import POSITION, QUADROTOR_STATE_SIZE, VELOCITY


def hover_state(p_N) -> np.ndarray:
    """The 12-state at rest at ``p_N``: level, yaw zero."""
    x = np.zeros(QUADROTOR_STATE_SIZE)
    x[POSITION] = p_N
    return x


def closed_loop_model(
    x_desired, controller_parameters, quadrotor_constants, horizontal_sign, external_force
):
    """``(A, c, x_h)`` of the forecast model above.

    Args:
        x_desired: the target ``[p_d, v_d]`` in N (QuadrotorTarget).
        controller_parameters: the cascade law's CascadeParameters.
        quadrotor_constants: QuadrotorConstants.
        horizontal_sign: quadrotor_dynamics.HORIZONTAL_SIGN's.
        external_force: ``f(x) -> f_N``, any scalar type (drag and wind).
    """
    x_h = hover_state(np.asarray(x_desired, float)[:3])

    def closed_loop(x):
        u = cascade_control_law(x, x_desired, controller_parameters, horizontal_sign)
        return quadrotor_state_derivative_of(
            x, u, external_force(x), quadrotor_constants, horizontal_sign
        )

    A = jacobian(closed_loop, x_h)
    c = np.asarray(closed_loop(x_h), float)
    return np.asarray(A, float), c, x_h


def forecast_transitions(A, c, times_s):
    """``(Phi, gamma)``: ``x(t_k) = x_h + Phi[k] (x(0) - x_h) + gamma[k]``."""
    n = A.shape[0]
    augmented = np.zeros((n + 1, n + 1))
    augmented[:n, :n] = A
    augmented[:n, n] = c
    exponentials = np.array([scipy.linalg.expm(augmented * t) for t in times_s])
    return exponentials[:, :n, :n], exponentials[:, :n, n]


def forecast_path(transitions, x_h, x):
    """The forecast positions and velocities in N at the transitions' times.

    Returns:
        (positions (K, 3), velocities (K, 3)).
    """
    Phi, gamma = transitions
    states = x_h + np.einsum("kij,j->ki", Phi, np.asarray(x, float) - x_h) + gamma
    return states[:, POSITION], states[:, VELOCITY]
