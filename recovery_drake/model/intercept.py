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


def forecast_transitions(A, c, step_s: float, count: int):
    """``(Phi, gamma, Gamma)`` at the times ``k step_s``, ``k = 0 .. count - 1``:

    ``x(t_k) = x_h + Phi[k] (x(0) - x_h) + gamma[k] + Gamma[k] d`` for
    ``x' = A (x - x_h) + c + d`` with a constant ``d``; ``Gamma[k]`` is the
    integral of ``expm(A s)`` over ``[0, t_k]``.  All three are blocks of the
    exponential of the augmented ``[[A, c, I], [0, 0, 0]]``, whose value at
    ``k step_s`` is its value at ``step_s`` to the k-th power (one ``expm``).
    """
    n = A.shape[0]
    augmented = np.zeros((2 * n + 1, 2 * n + 1))
    augmented[:n, :n] = A
    augmented[:n, n] = c
    augmented[:n, n + 1 :] = np.eye(n)
    one_step = scipy.linalg.expm(augmented * step_s)
    exponentials = np.empty((count, 2 * n + 1, 2 * n + 1))
    exponentials[0] = np.eye(2 * n + 1)
    for k in range(1, count):
        exponentials[k] = exponentials[k - 1] @ one_step
    return exponentials[:, :n, :n], exponentials[:, :n, n], exponentials[:, :n, n + 1 :]


def forecast_states(transitions, x_h, x, acceleration=None):
    """The forecast 12-states at the transitions' times, shape (K, 12).

    ``acceleration``: a constant extra acceleration along N (the planner's
    estimate of what the model leaves out: gusts, turbulence, an integral
    state not yet settled), or None.
    """
    Phi, gamma, Gamma = transitions
    states = x_h + np.einsum("kij,j->ki", Phi, np.asarray(x, float) - x_h) + gamma
    if acceleration is not None:
        d = np.zeros(x_h.size)
        d[VELOCITY] = acceleration
        states = states + np.einsum("kij,j->ki", Gamma, d)
    return states
