"""The sensors: satellite positioning, the shoulder camera and the inertial unit.

Each is Drake's primitives only: the true signal and the time (a clock) are
sampled at the sensor's rate with Gaussian noise from a ``RandomSource`` and
delayed by its latency, a whole number of samples, in a ``DiscreteTimeDelay``
(a ``ZeroOrderHold`` without latency).  Each output is ``[measurement, sample
time, valid]``: the time the value was taken, for the estimator to apply it
there (systems/estimator.py), and 1 once a real sample has come through (the
delay starts full of zeros) and, for the camera, while the quadrotor was in its
range.  All noise is seeded from scenario.random_seed (systems/randomness.py).
"""

import numpy as np
from pydrake.common import RandomDistribution
from pydrake.symbolic import Expression, MakeVectorVariable, Variable, if_then_else
from pydrake.systems.primitives import (
    Adder,
    ConstantVectorSource,
    DiscreteTimeDelay,
    MatrixGain,
    Multiplexer,
    RandomSource,
    SymbolicVectorSystem,
    ZeroOrderHold,
)

from recovery_drake.model.state import (
    BODY_RATES,
    EULER_ANGLES,
    POSITION,
    QUADROTOR_STATE_SIZE,
    SatelliteMeasurement,
    VisionMeasurement,
    size,
)
from recovery_drake.scenario import SATELLITE_GRADES, Scenario
from recovery_drake.systems.names import (
    INERTIAL_SENSOR,
    SATELLITE_SENSOR,
    SENSOR_CLOCK,
    VISION_SENSOR,
)

# The measurement ports' layouts: value, sample time, valid.
SATELLITE_SIZE = size(SatelliteMeasurement)
VISION_SIZE = size(VisionMeasurement)
INERTIAL_SIZE = 6 + 2


def satellite_sigmas(scenario: Scenario) -> np.ndarray:
    """The satellite fix's standard deviations along N (m): horizontal, horizontal, vertical."""
    horizontal, vertical = SATELLITE_GRADES[scenario.sensing.satellite.grade]
    return np.array([horizontal, horizontal, vertical])


def _selector(indices) -> np.ndarray:
    """A matrix that picks these entries of the 12-state."""
    rows = np.zeros((len(indices), QUADROTOR_STATE_SIZE))
    for row, index in enumerate(indices):
        rows[row, index] = 1.0
    return rows


def _clock(builder):
    """One ``sensor_clock`` per diagram: its output is the time."""
    t = Variable("t")
    return builder.AddNamedSystem(
        SENSOR_CLOCK,
        SymbolicVectorSystem(time=t, dynamics=[Expression(0.0)], output=[Expression(t)]),
    ).get_output_port()


def _add_sensor(builder, name, signal, valid, clock, sigmas, rate_hz, latency_s):
    """signal (n) + N(0, sigma^2) noise, with [time, valid], sampled and delayed.

    Subsystems ``{name}``: the sampler (ZeroOrderHold or DiscreteTimeDelay);
    ``{name}_noise``: the RandomSource; ``{name}_inputs``, ``{name}_noise_gain``
    and ``{name}_sum`` assemble [signal + noise, time, valid].

    Returns:
        The sensor's output port, ``[measurement (n), sample time, valid]``.
    """
    n = len(sigmas)
    period = 1.0 / rate_hz
    inputs = builder.AddNamedSystem(f"{name}_inputs", Multiplexer([n, 1, 1]))
    builder.Connect(signal, inputs.get_input_port(0))
    builder.Connect(clock, inputs.get_input_port(1))
    builder.Connect(valid, inputs.get_input_port(2))
    noise = builder.AddNamedSystem(
        f"{name}_noise", RandomSource(RandomDistribution.kGaussian, n, period)
    )
    gain = builder.AddNamedSystem(
        f"{name}_noise_gain", MatrixGain(np.vstack([np.diag(sigmas), np.zeros((2, n))]))
    )
    total = builder.AddNamedSystem(f"{name}_sum", Adder(2, n + 2))
    builder.Connect(noise.get_output_port(), gain.get_input_port())
    builder.Connect(inputs.get_output_port(), total.get_input_port(0))
    builder.Connect(gain.get_output_port(), total.get_input_port(1))
    steps = int(round(latency_s * rate_hz))
    if steps == 0:
        sampler = ZeroOrderHold(period, n + 2)
    else:
        sampler = DiscreteTimeDelay(period, steps, n + 2)
    sampler = builder.AddNamedSystem(name, sampler)
    builder.Connect(total.get_output_port(), sampler.get_input_port())
    return sampler.get_output_port()


def AddSensors(builder, scenario: Scenario, quadrotor_state, p_NS) -> dict:
    """Adds the satellite, vision and inertial sensors of scenario.sensing.

    Args:
        builder: the diagram's builder.
        scenario: its ``sensing`` (model ``estimated``).
        quadrotor_state: the quadrotor's true 12-state output port.
        p_NS: the shoulder's position in N (the camera's place).

    Returns:
        {"satellite": port, "vision": port, "inertial": port}.
    """
    sensing = scenario.sensing
    clock = _clock(builder)
    position = builder.AddNamedSystem(
        "quadrotor_position", MatrixGain(_selector(range(POSITION.start, POSITION.stop)))
    )
    builder.Connect(quadrotor_state, position.get_input_port())
    attitude = builder.AddNamedSystem(
        "quadrotor_attitude_and_rates",
        MatrixGain(
            _selector(
                [
                    *range(EULER_ANGLES.start, EULER_ANGLES.stop),
                    *range(BODY_RATES.start, BODY_RATES.stop),
                ]
            )
        ),
    )
    builder.Connect(quadrotor_state, attitude.get_input_port())
    always = builder.AddNamedSystem("sensor_always_valid", ConstantVectorSource([1.0]))
    # The camera sees the quadrotor within range_m of the shoulder.
    p = MakeVectorVariable(3, "p")
    offset = [Expression(p[i]) - float(p_NS[i]) for i in range(3)]
    distance_squared = sum(e * e for e in offset)
    in_range = builder.AddNamedSystem(
        "vision_in_range",
        SymbolicVectorSystem(
            input=p,
            dynamics=[Expression(0.0)],
            output=[if_then_else(distance_squared <= sensing.vision.range_m**2, 1.0, 0.0)],
        ),
    )
    builder.Connect(position.get_output_port(), in_range.get_input_port())
    satellite, vision, inertial = sensing.satellite, sensing.vision, sensing.inertial
    return {
        "satellite": _add_sensor(
            builder,
            SATELLITE_SENSOR,
            position.get_output_port(),
            always.get_output_port(),
            clock,
            satellite_sigmas(scenario),
            satellite.rate_hz,
            satellite.latency_s,
        ),
        "vision": _add_sensor(
            builder,
            VISION_SENSOR,
            position.get_output_port(),
            in_range.get_output_port(),
            clock,
            np.full(3, vision.sigma_m),
            vision.rate_hz,
            vision.latency_s,
        ),
        "inertial": _add_sensor(
            builder,
            INERTIAL_SENSOR,
            attitude.get_output_port(),
            always.get_output_port(),
            clock,
            np.concatenate(
                [np.full(3, inertial.sigma_attitude_rad), np.full(3, inertial.sigma_rate_rad_per_s)]
            ),
            inertial.rate_hz,
            inertial.latency_s,
        ),
    }
