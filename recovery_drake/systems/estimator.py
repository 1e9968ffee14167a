"""The translational Kalman filter as a discrete Drake system (model/estimation.py).

Its inputs are the sensors' delayed, tagged measurements (systems/sensors.py:
each ``[value, sample time, valid]``) and the thrust commanded to the motors;
its output, the
quadrotor state the controllers act on: the inertial sensor's latest
attitude and rates with the filter's position and velocity.

Delays.  A measurement arrives ``latency`` after it was taken; the filter keeps
a short history of its states, the thrust's accelerations and the
measurements it applied, goes back to the measurement's sample time, applies
it there, and re-runs the steps since, with every measurement in time order
(the re-filtering solution to out-of-sequence measurements; Bar-Shalom, Li,
Kirubarajan 2001, section 8.5).  So the estimate at a step is exactly the
Kalman filter's with every measurement applied at the time it was taken.

The inertial unit.  The filter takes from it only the attitude its thrust's
acceleration a_u needs, at each of its steps: the newest sample delivered
before the step.  A sample delivered at the step itself comes after it (Drake
updates the delay line and the filter at one instant from the same state), so
at 100 Hz on the 200 Hz, 5 ms unit the filter reads every other sample, 10 ms
old; a_u is held between its steps anyway.  The controllers read every sample
as it comes (systems/diagrams.py, seen_state).  Before t = 0 the unit had been
measuring: its delay line starts with samples of the initial attitude taken
at the periods before 0, valid (SetInitialConditions).

Speed.  The history is fixed-size numeric discrete state (``FilterHistory``:
the step times, the axes' states and covariances, the accelerations and the
measurement table, each a fixed-size block with a count), updated in place
by one periodic unrestricted update: no abstract state, nothing deep-copied.  The
three axes of N run side by side (model/estimation.py), so a step is a few
3 x 3 products per interval instead of 9 x 9 ones.  Its only loop is over the
intervals a late measurement makes it re-run (about ten a satellite fix at
0.1 s latency).  It matches the 9-state filter it replaced, kept as the test
oracle tests/oracles/kalman_reference.py, to rounding.

The outputs depend only on their own discrete state groups, so Drake caches
them between the filter's steps, and the controllers pay nothing for them on
the integrator's hot path.  Double only: the diagrams with sensors hold
RandomSources anyway.
"""

import math

import numpy as np
from pydrake.systems.framework import BasicVector, EventStatus, LeafSystem

from recovery_drake.model.estimation import (
    AXIS_STATE_SIZE,
    ESTIMATE_SIZE,
    POSITION_ROWS,
    VELOCITY_ROWS,
    axes_of,
    predict,
    update_position,
)
from recovery_drake.model.quadrotor_dynamics import translational_acceleration
from recovery_drake.model.state import (
    BODY_RATES,
    EULER_ANGLES,
    POSITION,
    QUADROTOR_STATE_SIZE,
    VELOCITY,
)

# How far back the filter keeps its history by default (s).
HISTORY_S = 0.5
# The output "estimate": the filter's state and its standard deviations.
ESTIMATE_OUTPUT_SIZE = 2 * ESTIMATE_SIZE
# The sensors the filter applies, by their index in the measurement table.
SENSORS = ("satellite", "vision")
# A measurement table row: [sample time, z (3), sensor index].
_MEASUREMENT_SIZE = 5
_AXES = 3


class FilterHistory:
    """Named views into the filter's history vector (one discrete state group).

    ``initial`` (12): the state the run starts from; ``counts`` [n, m]: the
    steps and measurements held; ``last`` (2): each sensor's newest sample
    time applied; ``t`` (n): the step times; ``X`` (n, 3, 3) and ``P``
    (n, 3, 3, 3): the axes' states and covariances at each step, after the
    measurements taken before it; ``a`` (n, 3): the thrust's acceleration held
    from that step on; ``table`` (m, 5): the measurements [sample time, z (3),
    sensor index] in time order.  Each block has a fixed capacity; the views
    share the vector's memory: writing them writes the state.
    """

    def __init__(self, steps: int, measurements: int):
        self.steps, self.measurements = steps, measurements
        blocks = (
            # The 12-state the run starts from: the attitude and rates the
            # output holds until the inertial unit's first sample.
            ("initial", (QUADROTOR_STATE_SIZE,)),
            ("counts", (2,)),
            ("last", (len(SENSORS),)),
            ("t", (steps,)),
            ("X", (steps, _AXES, AXIS_STATE_SIZE)),
            ("P", (steps, _AXES, AXIS_STATE_SIZE, AXIS_STATE_SIZE)),
            ("a", (steps, _AXES)),
            ("table", (measurements, _MEASUREMENT_SIZE)),
        )
        self._blocks, start = [], 0
        for name, shape in blocks:
            length = math.prod(shape)
            self._blocks.append((name, slice(start, start + length), shape))
            start += length
        self.size = start

    def views(self, vector: np.ndarray) -> dict:
        return {name: vector[span].reshape(shape) for name, span, shape in self._blocks}

    def initial(self, x0_quadrotor, X0, P0) -> np.ndarray:
        """The vector of a filter at t = 0 with state X0, P0 (axes), nothing
        measured, for a run that starts from the 12-state x0_quadrotor."""
        vector = np.zeros(self.size)
        h = self.views(vector)
        h["initial"][:] = x0_quadrotor
        h["counts"][:] = (1, 0)
        h["last"][:] = -np.inf
        h["X"][0], h["P"][0] = X0, P0
        return vector


class TranslationalEstimator(LeafSystem):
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
        satellite_covariance, vision_covariance: R of each (3 x 3, diagonal:
            a sensor's errors along the axes of N are independent).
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
        self._r = []
        for name, covariance in (
            ("satellite_covariance", satellite_covariance),
            ("vision_covariance", vision_covariance),
        ):
            R = np.asarray(covariance, dtype=float)
            if R.shape != (3, 3) or np.any(R != np.diag(np.diag(R))):
                raise ValueError(f"{name} must be a diagonal 3 x 3 matrix, got {R.tolist()}")
            self._r.append(np.diag(R).copy())
        self._q = (float(acceleration_noise), float(bias_noise))
        self._initial_state = np.asarray(initial_state, dtype=float)
        sigma_p, sigma_v, sigma_b = (float(v) for v in initial_sigma)
        self._P0 = np.diag([sigma_p**2] * 3 + [sigma_v**2] * 3 + [sigma_b**2] * 3)
        self._constants = np.asarray(quadrotor_constants, dtype=float)
        self._sign = float(horizontal_sign)
        # The history holds the steps back to now - history_s and one before,
        # the current one, and a step of rounding; each step adds at most one
        # measurement of each sensor.
        steps = int(math.ceil(self._history_s / self._dt)) + 3
        self._history = FilterHistory(steps, len(SENSORS) * (steps + 1))
        self._ports = {
            name: self.DeclareVectorInputPort(name, size)
            for name, size in (("satellite", 5), ("vision", 5), ("inertial", 8))
        }
        self._thrust_port = self.DeclareVectorInputPort("thrust_and_torques", 4)
        self._force_port = self.DeclareVectorInputPort("known_external_force", 3)
        x0 = self._first_estimate(self._initial_state, np.zeros(ESTIMATE_SIZE))
        self._output_index = self.DeclareDiscreteState(self._initial_state)
        self._estimate_index = self.DeclareDiscreteState(
            np.concatenate([x0, np.sqrt(np.diag(self._P0))])
        )
        self._filter_index = self.DeclareDiscreteState(
            self._history.initial(self._initial_state, *axes_of(x0, self._P0))
        )
        # The measurements' variances along N's axes, satellite then vision: a
        # numeric parameter, so one diagram runs other sensors' noise
        # (set_measurement_covariances).
        self._r_index = self.DeclareNumericParameter(BasicVector(np.concatenate(self._r)))
        self.DeclareStateOutputPort("estimated_quadrotor_state", self._output_index)
        self.DeclareStateOutputPort("estimate", self._estimate_index)
        # An unrestricted update: the Simulator handles it before the step's
        # discrete updates, so the scope-entry latch that checks every step
        # (systems/event_latch.py) sees this step's estimate.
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

    def history_capacity(self) -> tuple:
        """(steps, measurements) the fixed-size history holds."""
        return self._history.steps, self._history.measurements

    def _first_estimate(self, initial_state, deviation) -> np.ndarray:
        x0 = np.zeros(ESTIMATE_SIZE)
        x0[POSITION_ROWS] = initial_state[POSITION]
        x0[VELOCITY_ROWS] = initial_state[VELOCITY]
        return x0 + deviation

    def set_initial_estimate(self, context, rng: np.random.Generator, initial_state=None) -> None:
        """Draws the first estimate from N(true initial state, P0) (a seeded stream).

        Args:
            context: this system's context.
            rng: the estimator's seeded stream.
            initial_state: the 12-state this run starts from (default: the
                one this system was built with), so one diagram runs many starts.
        """
        if initial_state is None:
            initial_state = self._initial_state
        initial_state = np.asarray(initial_state, dtype=float)
        x0 = self._first_estimate(
            initial_state, np.linalg.cholesky(self._P0) @ rng.standard_normal(ESTIMATE_SIZE)
        )
        context.SetDiscreteState(
            int(self._filter_index),
            self._history.initial(initial_state, *axes_of(x0, self._P0)),
        )
        output = initial_state.copy()
        output[POSITION] = x0[POSITION_ROWS]
        output[VELOCITY] = x0[VELOCITY_ROWS]
        context.SetDiscreteState(int(self._output_index), output)
        context.SetDiscreteState(
            int(self._estimate_index), np.concatenate([x0, np.sqrt(np.diag(self._P0))])
        )

    def set_measurement_covariances(self, context, satellite_covariance, vision_covariance):
        """Sets R of each sensor (3 x 3 diagonal) in this system's context."""
        variances = [
            np.diag(np.asarray(R, dtype=float)) for R in (satellite_covariance, vision_covariance)
        ]
        context.get_mutable_numeric_parameter(self._r_index).SetFromVector(
            np.concatenate(variances)
        )

    def _run(self, h, i, until, m, r):
        """The axes' state at ``until`` from step i, applying the measurements
        taken in [t_i, until) in time order (the first m rows of the table),
        with r the sensors' variances (3 each)."""
        X, P, t, a_u = h["X"][i], h["P"][i], h["t"][i], h["a"][i]
        q_a, q_b = self._q
        times = h["table"][:m, 0]
        first = int(np.searchsorted(times, t, side="left"))
        stop = int(np.searchsorted(times, until, side="left"))
        for row in h["table"][first:stop]:
            time = row[0]
            X, P = predict(X, P, a_u, time - t, q_a, q_b)
            sensor = int(row[4])
            X, P = update_position(X, P, row[1:4], r[3 * sensor : 3 * sensor + 3])
            t = time
        return predict(X, P, a_u, until - t, q_a, q_b)

    def _step(self, context, state):
        now = context.get_time()
        h = self._history.views(
            state.get_mutable_discrete_state(self._filter_index).get_mutable_value()
        )
        n, m = (int(count) for count in h["counts"])
        inertial = self._ports["inertial"].Eval(context)
        output = h["initial"].copy()
        if inertial[7] == 1.0:
            output[EULER_ANGLES] = inertial[0:3]
            output[BODY_RATES] = inertial[3:6]
        # New measurements go into the table in time order (after any of the
        # same time); the earliest step at or before one of them is where the
        # filter re-runs from.
        earliest = n
        table = h["table"]
        for index, sensor in enumerate(SENSORS):
            value = self._ports[sensor].Eval(context)
            sample_time = float(value[3])
            if value[4] != 1.0 or sample_time <= h["last"][index]:
                continue
            if m == self._history.measurements:
                raise RuntimeError(
                    f"the estimator's table of {m} measurements is full at t = {now:g} s: "
                    f"the {sensor} samples come faster than one a step or ahead of the clock "
                    f"(sample time {sample_time:g} s)"
                )
            h["last"][index] = sample_time
            row = int(np.searchsorted(table[:m, 0], sample_time, side="right"))
            table[row + 1 : m + 1] = table[row:m].copy()
            table[row] = (sample_time, value[0], value[1], value[2], index)
            m += 1
            step = max(0, int(np.searchsorted(h["t"][:n], sample_time, side="right")) - 1)
            earliest = min(earliest, step)
        r = context.get_numeric_parameter(self._r_index).value()
        for i in range(earliest, n - 1):
            h["X"][i + 1], h["P"][i + 1] = self._run(h, i, h["t"][i + 1], m, r)
        last = n - 1
        advanced = now > h["t"][last]
        X, P = self._run(h, last, now, m, r) if advanced else (h["X"][last], h["P"][last])
        force = (
            self._force_port.Eval(context) if self._force_port.HasValue(context) else np.zeros(3)
        )
        a_u = translational_acceleration(
            output[EULER_ANGLES],
            self._thrust_port.Eval(context)[0],
            force,
            self._constants,
            self._sign,
        )
        if advanced:
            if n == self._history.steps:
                raise RuntimeError(
                    f"the estimator's history of {n} steps is full at t = {now:g} s "
                    f"(history_s = {self._history_s:g} s)"
                )
            h["t"][n], h["X"][n], h["P"][n], h["a"][n] = now, X, P, a_u
            n += 1
        else:
            h["a"][last] = a_u
        # Keep what the longest latency can reach back to.
        keep = int(np.searchsorted(h["t"][:n], now - self._history_s, side="right")) - 1
        if keep > 0:
            for key in ("t", "X", "P", "a"):
                h[key][: n - keep] = h[key][keep:n].copy()
            n -= keep
            dropped = int(np.searchsorted(table[:m, 0], h["t"][0], side="left"))
            table[: m - dropped] = table[dropped:m].copy()
            m -= dropped
        h["counts"][:] = (n, m)
        x = X.T.reshape(ESTIMATE_SIZE)
        sigma = np.sqrt(np.maximum(np.diagonal(P, axis1=1, axis2=2).T.reshape(ESTIMATE_SIZE), 0.0))
        output[POSITION] = x[POSITION_ROWS]
        output[VELOCITY] = x[VELOCITY_ROWS]
        state.get_mutable_discrete_state(self._output_index).set_value(output)
        state.get_mutable_discrete_state(self._estimate_index).set_value(np.concatenate([x, sigma]))
        return EventStatus.Succeeded()
