"""The translational Kalman filter as it was first written: the independent
reference the package's fast filter (recovery_drake/systems/estimator.py) is
held to (tests/test_estimator.py).  Used only by tests.

It runs the 9-state with its 9 x 9 matrices (the package runs the three axes
side by side) and keeps its history as Python lists of arrays in an abstract
state, copied whole at every step (the package keeps it in fixed-size numeric
state).  Otherwise it is the filter below, unchanged:

Its inputs are the sensors' delayed, tagged measurements (systems/sensors.py:
each ``[value, sample time, valid]``) and the cascade controller's thrust
command; its output, the quadrotor state the controllers act on: the inertial
sensor's latest attitude and rates with the filter's position and velocity.

Delays.  A measurement arrives ``latency`` after it was taken; the filter keeps
a short history of its states, the thrust's accelerations and the
measurements it applied, goes back to the measurement's sample time, applies
it there, and re-runs the steps since, with every measurement in time order
(the re-filtering solution to out-of-sequence measurements; Bar-Shalom, Li,
Kirubarajan 2001, section 8.5).  So the estimate at a step is exactly the
Kalman filter's with every measurement applied at the time it was taken.

The output depends only on the discrete state, so Drake caches it between the
filter's steps, and the controllers pay nothing for it on the integrator's
hot path.  Double only: the diagrams with sensors hold RandomSources anyway.
"""

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.systems.framework import LeafSystem

from recovery_drake.model.estimation import (
    ESTIMATE_SIZE,
    H_POSITION,
    POSITION_ROWS,
    VELOCITY_ROWS,
    process_noise,
    transition,
)
from recovery_drake.model.quadrotor_dynamics import quadrotor_state_derivative_of
from recovery_drake.model.state import (
    BODY_RATES,
    EULER_ANGLES,
    POSITION,
    QUADROTOR_STATE_SIZE,
    VELOCITY,
)


def predict(x, P, a_u, dt: float, q_a: float, q_b: float):
    """The 9-state prediction over dt with the thrust's acceleration a_u held."""
    if dt <= 0.0:
        return x, P
    F, G = transition(dt)
    return F @ x + G @ a_u, F @ P @ F.T + process_noise(dt, q_a, q_b)


def update_position(x, P, z, R):
    """The 9-state Joseph-form update with a position measurement z of covariance R."""
    innovation = np.asarray(z, dtype=float) - H_POSITION @ x
    S = H_POSITION @ P @ H_POSITION.T + R
    K = np.linalg.solve(S, H_POSITION @ P).T
    I_KH = np.eye(ESTIMATE_SIZE) - K @ H_POSITION
    P_new = I_KH @ P @ I_KH.T + K @ R @ K.T
    return x + K @ innovation, 0.5 * (P_new + P_new.T)


# How far back the filter keeps its history by default (s).
HISTORY_S = 0.5
# The output "estimate": the filter's state and its standard deviations.
ESTIMATE_OUTPUT_SIZE = 2 * ESTIMATE_SIZE


# The sensors the filter applies, by their index in the measurement table.
SENSORS = ("satellite", "vision")


def _history(x0, P0) -> dict:
    """The filter's history in the Context (arrays: Drake copies the state often).

    ``t`` (n), ``x`` (n, 9), ``P`` (n, 9, 9): the state at each step, after
    the measurements taken before it; ``a`` (n, 3): the thrust's acceleration
    held from that step on; ``measurements`` (m, 5): [time, z (3), sensor]
    in time order; ``last`` (2): each sensor's newest sample time applied.
    """
    return {
        "t": np.zeros(1),
        "x": np.array([x0], dtype=float),
        "P": np.array([P0], dtype=float),
        "a": np.zeros((1, 3)),
        "measurements": np.zeros((0, 5)),
        "last": np.full(len(SENSORS), -np.inf),
    }


class ReferenceEstimator(LeafSystem):
    """The Kalman filter of model/estimation.py on tagged, delayed measurements.

    .. pydrake_system::

        name: TranslationalEstimator
        input_ports:
        - satellite
        - vision
        - inertial
        - thrust_and_torques
        - known_external_force
        output_ports:
        - estimated_quadrotor_state
        - estimate

    ``satellite`` and ``vision`` are ``[p_NQ (3), sample time, valid]`` with
    their covariances given here; ``inertial`` is ``[attitude (3), rates (3),
    sample time, valid]``.  ``known_external_force`` (N, along N; optional:
    zero while unconnected) is a force on the quadrotor the vehicle measures,
    the gripper's pull at the wrist's force sensor once caught; it adds to
    a_u.  ``estimated_quadrotor_state`` is the 12-state the
    controllers use; ``estimate`` is ``[p, v, b, sigma(p, v, b)]``.

    Args:
        rate_hz: the filter's step rate.
        satellite_covariance, vision_covariance: R of each (3 x 3).
        acceleration_noise, bias_noise: q_a and q_b (model/estimation.py).
        initial_state: the 12-state the filter's first estimate is drawn about.
        initial_sigma: [position, velocity, bias] standard deviations of it.
        quadrotor_constants, horizontal_sign: Appendix 1's constants and sign,
            for the thrust's acceleration a_u.
        history_s: how far back a measurement may have been taken (s): the
            longest latency and a sample period.
    """

    def __init__(
        self,
        *,
        rate_hz,
        satellite_covariance,
        vision_covariance,
        acceleration_noise,
        bias_noise,
        initial_state,
        initial_sigma,
        quadrotor_constants,
        horizontal_sign,
        history_s=HISTORY_S,
    ):
        super().__init__()
        self._history_s = float(history_s)
        self._dt = 1.0 / rate_hz
        self._R = {
            "satellite": np.asarray(satellite_covariance, float),
            "vision": np.asarray(vision_covariance, float),
        }
        self._q = (float(acceleration_noise), float(bias_noise))
        self._initial_state = np.asarray(initial_state, dtype=float)
        sigma_p, sigma_v, sigma_b = (float(v) for v in initial_sigma)
        self._P0 = np.diag([sigma_p**2] * 3 + [sigma_v**2] * 3 + [sigma_b**2] * 3)
        self._constants = np.asarray(quadrotor_constants, dtype=float)
        self._sign = float(horizontal_sign)
        self._ports = {
            name: self.DeclareVectorInputPort(name, size)
            for name, size in (("satellite", 5), ("vision", 5), ("inertial", 8))
        }
        self._thrust_port = self.DeclareVectorInputPort("thrust_and_torques", 4)
        self._force_port = self.DeclareVectorInputPort("known_external_force", 3)
        x0 = np.zeros(ESTIMATE_SIZE)
        x0[POSITION_ROWS] = self._initial_state[POSITION]
        x0[VELOCITY_ROWS] = self._initial_state[VELOCITY]
        self._output_index = self.DeclareDiscreteState(self._initial_state)
        self._estimate_index = self.DeclareDiscreteState(
            np.concatenate([x0, np.sqrt(np.diag(self._P0))])
        )
        self._filter_index = self.DeclareAbstractState(AbstractValue.Make(_history(x0, self._P0)))
        self.DeclareStateOutputPort("estimated_quadrotor_state", self._output_index)
        self.DeclareStateOutputPort("estimate", self._estimate_index)
        self.DeclarePeriodicUnrestrictedUpdateEvent(self._dt, 0.0, self._step)

    def get_input_port_of(self, sensor: str):
        return self._ports[sensor]

    def get_thrust_and_torques_input_port(self):
        return self._thrust_port

    def get_known_external_force_input_port(self):
        return self._force_port

    def get_estimated_quadrotor_state_output_port(self):
        return self.get_output_port(0)

    def get_estimate_output_port(self):
        return self.get_output_port(1)

    def set_measurement_covariances(self, context, satellite_covariance, vision_covariance):
        """As the package's filter's; this one holds R as constants, so it
        takes only the covariances it was built with."""
        del context
        for name, R in (("satellite", satellite_covariance), ("vision", vision_covariance)):
            if not np.array_equal(np.asarray(R, float), self._R[name]):
                raise ValueError(f"the reference filter was built with another {name} R")

    def set_initial_estimate(self, context, rng: np.random.Generator, initial_state=None) -> None:
        """Draws the first estimate from N(true initial state, P0) (a seeded stream).

        The reference runs only the start it was built with (``initial_state``,
        passed by SetInitialConditions, must be that one)."""
        if initial_state is not None and not np.array_equal(initial_state, self._initial_state):
            raise ValueError("the reference filter runs only the start it was built with")
        x0 = np.zeros(ESTIMATE_SIZE)
        x0[POSITION_ROWS] = self._initial_state[POSITION]
        x0[VELOCITY_ROWS] = self._initial_state[VELOCITY]
        x0 = x0 + np.linalg.cholesky(self._P0) @ rng.standard_normal(ESTIMATE_SIZE)
        state = context.get_mutable_abstract_state(int(self._filter_index))
        state.set_value(_history(x0, self._P0))
        output = self._initial_state.copy()
        output[POSITION] = x0[POSITION_ROWS]
        output[VELOCITY] = x0[VELOCITY_ROWS]
        context.SetDiscreteState(int(self._output_index), output)
        context.SetDiscreteState(
            int(self._estimate_index), np.concatenate([x0, np.sqrt(np.diag(self._P0))])
        )

    def _thrust_acceleration(self, attitude_rates, thrust_and_torques, force, x):
        """a_u: Appendix 1's rows 10-12 at the measured attitude, with the known force."""
        state = np.zeros(QUADROTOR_STATE_SIZE)
        state[EULER_ANGLES] = attitude_rates[0:3]
        state[BODY_RATES] = attitude_rates[3:6]
        state[POSITION] = x[POSITION_ROWS]
        state[VELOCITY] = x[VELOCITY_ROWS]
        derivative = quadrotor_state_derivative_of(
            state, thrust_and_torques, force, self._constants, self._sign
        )
        return np.asarray(derivative, dtype=float)[VELOCITY]

    def _run(self, history, i, until, measurements):
        """The state at ``until`` from step i, applying the measurements taken in
        [t_i, until) in time order."""
        x, P, t = history["x"][i], history["P"][i], history["t"][i]
        a_u = history["a"][i]
        q_a, q_b = self._q
        for time, z0, z1, z2, sensor in measurements:
            if time < t or time >= until:
                continue
            x, P = predict(x, P, a_u, time - t, q_a, q_b)
            x, P = update_position(x, P, (z0, z1, z2), self._R[SENSORS[int(sensor)]])
            t = time
        return predict(x, P, a_u, until - t, q_a, q_b)

    def _step(self, context, state):
        now = context.get_time()
        old = context.get_abstract_state(int(self._filter_index)).get_value()
        history = {key: value.copy() for key, value in old.items()}
        inertial = self._ports["inertial"].Eval(context)
        output = self._initial_state.copy()
        if inertial[7] == 1.0:
            output[EULER_ANGLES] = inertial[0:3]
            output[BODY_RATES] = inertial[3:6]
        # New measurements go into the table; the earliest step at or before
        # one of them is where the filter re-runs from.
        earliest = len(history["t"])
        for index, sensor in enumerate(SENSORS):
            value = self._ports[sensor].Eval(context)
            sample_time = float(value[3])
            if value[4] != 1.0 or sample_time <= history["last"][index]:
                continue
            history["last"][index] = sample_time
            row = np.array([[sample_time, *value[0:3], index]])
            table = np.vstack([history["measurements"], row])
            history["measurements"] = table[np.argsort(table[:, 0], kind="stable")]
            step = max(0, int(np.searchsorted(history["t"], sample_time, side="right")) - 1)
            earliest = min(earliest, step)
        measurements = history["measurements"]
        for i in range(earliest, len(history["t"]) - 1):
            history["x"][i + 1], history["P"][i + 1] = self._run(
                history, i, history["t"][i + 1], measurements
            )
        last = len(history["t"]) - 1
        x, P = (
            self._run(history, last, now, measurements)
            if now > history["t"][last]
            else (
                history["x"][last],
                history["P"][last],
            )
        )
        force = (
            self._force_port.Eval(context) if self._force_port.HasValue(context) else np.zeros(3)
        )
        a_u = self._thrust_acceleration(output[0:6], self._thrust_port.Eval(context), force, x)
        if now > history["t"][last]:
            history["t"] = np.append(history["t"], now)
            history["x"] = np.vstack([history["x"], [x]])
            history["P"] = np.concatenate([history["P"], [P]])
            history["a"] = np.vstack([history["a"], [a_u]])
        else:
            history["a"][last] = a_u
        # Keep what the longest latency can reach back to.
        keep = int(np.searchsorted(history["t"], now - self._history_s, side="right")) - 1
        if keep > 0:
            for key in ("t", "x", "P", "a"):
                history[key] = history[key][keep:]
            table = history["measurements"]
            history["measurements"] = table[table[:, 0] >= history["t"][0]]
        output[POSITION] = x[POSITION_ROWS]
        output[VELOCITY] = x[VELOCITY_ROWS]
        state.get_mutable_abstract_state(int(self._filter_index)).set_value(history)
        state.get_mutable_discrete_state(int(self._output_index)).SetFromVector(output)
        state.get_mutable_discrete_state(int(self._estimate_index)).SetFromVector(
            np.concatenate([x, np.sqrt(np.maximum(np.diag(P), 0.0))])
        )
