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
with the thrust commanded to the motors (the flight controller's own setpoints,
after its allocation's limits; the motors' lag, which it does not measure,
reaches the filter as acceleration error, for the bias b to take up) and the external force the
vehicle measures (the gripper's, once caught; none before).  ``w_a`` and ``w_b`` are white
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


# The three axes of N do not couple: F, Q and H act on each axis's
# [p, v, b] alike (the 9-state's matrices are kron(axis matrix, I_3)), and the
# measurement covariances are diagonal along N, so P is block diagonal by axis
# for ever.  The filter therefore runs on the axes side by side: ``X`` is
# (3 axes, 3: p, v, b) and ``P`` is (3 axes, 3, 3), the same numbers as the
# 9-state's, without its 9 x 9 products.
AXIS_STATE_SIZE = 3


# The filter re-runs its history at every step, over the same few intervals
# (its period and the pieces the measurements' sample times cut it into), so
# the matrices of an interval are computed once (read-only, shared).
@functools.lru_cache(maxsize=4096)
def axis_transition(dt: float):
    """(F, g) of one axis: ``[p, v, b]+ = F [p, v, b] + g a_u`` over dt (3 x 3, 3)."""
    F = np.array([[1.0, dt, dt**2 / 2], [0.0, 1.0, dt], [0.0, 0.0, 1.0]])
    g = np.array([dt**2 / 2, dt, 0.0])
    return _read_only(F, g)


@functools.lru_cache(maxsize=4096)
def axis_process_noise(dt: float, q_a: float, q_b: float) -> np.ndarray:
    """Q of one axis over dt: white acceleration noise q_a, random-walk bias q_b (3 x 3)."""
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
    return _read_only(acceleration + bias)


def transition(dt: float):
    """(F, G) of the 9-state [p, v, b]: ``x+ = F x + G a_u`` (9 x 9, 9 x 3)."""
    F, g = axis_transition(dt)
    return np.kron(F, np.eye(3)), np.kron(g.reshape(3, 1), np.eye(3))


def process_noise(dt: float, q_a: float, q_b: float) -> np.ndarray:
    """Q of the 9-state over dt (9 x 9)."""
    return np.kron(axis_process_noise(dt, q_a, q_b), np.eye(3))


def axes_of(x, P):
    """The 9-state's x (9) and P (9 x 9) as the axes' X (3, 3) and P (3, 3, 3)."""
    x = np.asarray(x, dtype=float)
    P = np.asarray(P, dtype=float)
    return x.reshape(3, 3).T.copy(), np.einsum("iaja->aij", P.reshape(3, 3, 3, 3)).copy()


def state_of(X, P_axes):
    """The axes' X and P as the 9-state's x (9) and P (9 x 9) (zero between axes)."""
    P = np.zeros((3, 3, 3, 3))
    for axis in range(3):
        P[:, axis, :, axis] = P_axes[axis]
    return np.asarray(X).T.reshape(ESTIMATE_SIZE), P.reshape(ESTIMATE_SIZE, ESTIMATE_SIZE)


def predict(X, P, a_u, dt: float, q_a: float, q_b: float):
    """The prediction over dt with the thrust's acceleration a_u (3) held, on the axes."""
    if dt <= 0.0:
        return X, P
    F, g = axis_transition(dt)
    return X @ F.T + np.multiply.outer(a_u, g), F @ P @ F.T + axis_process_noise(dt, q_a, q_b)


def update_position(X, P, z, r):
    """The Joseph-form update of the axes with a position measurement z (3).

    r (3): the measurement's variance along each axis of N (R's diagonal).
    Per axis, H = [1, 0, 0], S = P_pp + r, K = P H^T / S and
    P+ = (I - K H) P (I - K H)^T + K r K^T.
    """
    S = P[:, 0, 0] + r
    K = P[:, :, 0] / S[:, np.newaxis]
    innovation = np.asarray(z, dtype=float) - X[:, 0]
    I_KH = np.eye(AXIS_STATE_SIZE) - K[:, :, np.newaxis] * _H_AXIS
    P_new = I_KH @ P @ np.swapaxes(I_KH, 1, 2) + r[:, np.newaxis, np.newaxis] * (
        K[:, :, np.newaxis] * K[:, np.newaxis, :]
    )
    return X + K * innovation[:, np.newaxis], 0.5 * (P_new + np.swapaxes(P_new, 1, 2))


# The measurement of position, one axis: H picks p from [p, v, b].
_H_AXIS = np.array([1.0, 0.0, 0.0])
# The same for the 9-state.
H_POSITION = np.hstack([np.eye(3), np.zeros((3, 6))])
