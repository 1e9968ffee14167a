"""The quadrotor's translational Kalman filter: its model, prediction and update.

Not in the paper, whose controllers see the exact state.

State, per axis of N: position p, velocity v and an acceleration bias b (the
forces the model does not know: the drag in a wind, the carrier's manoeuvres,
the gusts), ``x = [p (3), v (3), b (3)]``.  Continuous model (Bar-Shalom, Li,
Kirubarajan, "Estimation with Applications to Tracking and Navigation", 2001,
section 6.2: the white-noise acceleration model, with a random-walk bias as in
section 6.3's augmented states)::

    p' = v,   v' = a_u + b + w_a,   b' = w_b

``a_u`` is the acceleration the thrust gives at the measured attitude: Appendix
1's rows 10-12 (model/quadrotor_dynamics.py, the one place they are written)
with the applied thrust and the external force the vehicle measures (the
gripper's, once caught; none before).  ``w_a`` and ``w_b`` are white
with spectral densities ``q_a`` ((m/s^2)^2 / Hz) and ``q_b`` ((m/s^3)^2 / Hz).
Over a step dt the exact discretisation (Van Loan's method) of that
triple-integrator chain gives, per axis::

    F = [[1, dt, dt^2/2], [0, 1, dt], [0, 0, 1]],   x+ = F x + [dt^2/2, dt, 0] a_u

    Q = q_a [[dt^3/3, dt^2/2, 0], [dt^2/2, dt, 0], [0, 0, 0]]
      + q_b [[dt^5/20, dt^4/8, dt^3/6], [dt^4/8, dt^3/3, dt^2/2], [dt^3/6, dt^2/2, dt]]

A position measurement ``z = p + n`` (n ~ N(0, R)) updates with the Joseph
form (ibid., section 5.2), which keeps P symmetric and positive definite.
"""

import functools

import numpy as np

# The filter's state: position, velocity and acceleration bias in N.
ESTIMATE_SIZE = 9
POSITION_ROWS = slice(0, 3)
VELOCITY_ROWS = slice(3, 6)
BIAS_ROWS = slice(6, 9)


def _read_only(*arrays):
    for array in arrays:
        array.flags.writeable = False
    return arrays if len(arrays) > 1 else arrays[0]


# The filter re-runs its history at every step, over the same few intervals
# (its period and the pieces the measurements' sample times cut it into), so
# the matrices of an interval are computed once (read-only, shared).
@functools.lru_cache(maxsize=4096)
def transition(dt: float):
    """(F, G): ``x+ = F x + G a_u`` over dt for the [p, v, b] chain (9 x 9, 9 x 3)."""
    axis = np.array([[1.0, dt, dt**2 / 2], [0.0, 1.0, dt], [0.0, 0.0, 1.0]])
    F = np.kron(axis, np.eye(3))
    G = np.kron(np.array([[dt**2 / 2], [dt], [0.0]]), np.eye(3))
    return _read_only(F, G)


@functools.lru_cache(maxsize=4096)
def process_noise(dt: float, q_a: float, q_b: float) -> np.ndarray:
    """Q over dt of white acceleration noise q_a and a random-walk bias q_b (9 x 9)."""
    acceleration = q_a * np.array(
        [[dt**3 / 3, dt**2 / 2, 0.0], [dt**2 / 2, dt, 0.0], [0.0, 0.0, 0.0]]
    )
    bias = q_b * np.array(
        [
            [dt**5 / 20, dt**4 / 8, dt**3 / 6],
            [dt**4 / 8, dt**3 / 3, dt**2 / 2],
            [dt**3 / 6, dt**2 / 2, dt],
        ]
    )
    return _read_only(np.kron(acceleration + bias, np.eye(3)))


def predict(x, P, a_u, dt: float, q_a: float, q_b: float):
    """The prediction over dt with the thrust's acceleration a_u held."""
    if dt <= 0.0:
        return x, P
    F, G = transition(dt)
    return F @ x + G @ a_u, F @ P @ F.T + process_noise(dt, q_a, q_b)


# The measurement of position: H picks p from [p, v, b].
H_POSITION = np.hstack([np.eye(3), np.zeros((3, 6))])


def update_position(x, P, z, R):
    """The Joseph-form update with a position measurement z of covariance R."""
    innovation = np.asarray(z, dtype=float) - H_POSITION @ x
    S = H_POSITION @ P @ H_POSITION.T + R
    K = np.linalg.solve(S, H_POSITION @ P).T
    I_KH = np.eye(ESTIMATE_SIZE) - K @ H_POSITION
    P_new = I_KH @ P @ I_KH.T + K @ R @ K.T
    return x + K @ innovation, 0.5 * (P_new + P_new.T)
