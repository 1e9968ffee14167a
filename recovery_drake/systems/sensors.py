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
    Demultiplexer,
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
    SENSOR_READINGS,
    SENSOR_SIGMAS,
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
    inputs = builder.AddNamedSystem(f"{name}_inputs", Multiplexer([n, 1, 1]))
    builder.Connect(signal, inputs.get_input_port(0))
    builder.Connect(clock, inputs.get_input_port(1))
    builder.Connect(valid, inputs.get_input_port(2))
    noise = _add_noise(builder, name, n, rate_hz)
    gain = builder.AddNamedSystem(
        f"{name}_noise_gain", MatrixGain(np.vstack([np.diag(sigmas), np.zeros((2, n))]))
    )
    total = builder.AddNamedSystem(f"{name}_sum", Adder(2, n + 2))
    builder.Connect(noise, gain.get_input_port())
    builder.Connect(inputs.get_output_port(), total.get_input_port(0))
    builder.Connect(gain.get_output_port(), total.get_input_port(1))
    sampler = _add_sampler(builder, name, n + 2, rate_hz, latency_s)
    builder.Connect(total.get_output_port(), sampler.get_input_port())
    return sampler.get_output_port()


def _add_noise(builder, name, n, rate_hz):
    """The sensor's standard normal noise, ``{name}_noise``, drawn at its rate."""
    return builder.AddNamedSystem(
        f"{name}_noise", RandomSource(RandomDistribution.kGaussian, n, 1.0 / rate_hz)
    ).get_output_port()


def _add_sampler(builder, name, size_n, rate_hz, latency_s):
    """The sensor's sampler ``{name}``: a ZeroOrderHold, or with latency (a
    whole number of samples) a DiscreteTimeDelay."""
    period = 1.0 / rate_hz
    steps = int(round(latency_s * rate_hz))
    if steps == 0:
        return builder.AddNamedSystem(name, ZeroOrderHold(period, size_n))
    return builder.AddNamedSystem(name, DiscreteTimeDelay(period, steps, size_n))


def _sensor_table(scenario: Scenario):
    """Each sensor's (name, signal rows of the 12-state, sigmas, rate, latency)."""
    sensing = scenario.sensing
    satellite, vision, inertial = sensing.satellite, sensing.vision, sensing.inertial
    position = list(range(POSITION.start, POSITION.stop))
    attitude = [
        *range(EULER_ANGLES.start, EULER_ANGLES.stop),
        *range(BODY_RATES.start, BODY_RATES.stop),
    ]
    return {
        "satellite": (
            SATELLITE_SENSOR,
            position,
            satellite_sigmas(scenario),
            satellite.rate_hz,
            satellite.latency_s,
        ),
        "vision": (
            VISION_SENSOR,
            position,
            np.full(3, vision.sigma_m),
            vision.rate_hz,
            vision.latency_s,
        ),
        "inertial": (
            INERTIAL_SENSOR,
            attitude,
            np.concatenate(
                [np.full(3, inertial.sigma_attitude_rad), np.full(3, inertial.sigma_rate_rad_per_s)]
            ),
            inertial.rate_hz,
            inertial.latency_s,
        ),
    }


def _in_camera_range(p, p_NS, range_m):
    """1 while p is within range_m of the shoulder p_NS (the camera), else 0."""
    offset = [p[i] - float(p_NS[i]) for i in range(3)]
    distance_squared = sum(e * e for e in offset)
    return if_then_else(distance_squared <= range_m**2, 1.0, 0.0)


def sensor_sigma_vector(scenario: Scenario) -> np.ndarray:
    """The sensors' noise standard deviations, satellite, vision, inertial, in
    the order of their measurements (AddFusedSensors' Context parameter)."""
    return np.concatenate([row[2] for row in _sensor_table(scenario).values()]).astype(float)


def AddFusedSensors(builder, scenario: Scenario, quadrotor_state, p_NS) -> dict:
    """AddSensors' sensors in fewer systems, for the fused build (systems/fused.py).

    The same noise sources (``{name}_noise``, their streams and rates) and
    samplers (``{name}``) as AddSensors; what goes into the samplers,
    ``[signal + sigma noise, time, valid]`` of all three sensors, is one
    SymbolicVectorSystem with time, ``sensor_readings`` (its inputs through
    ``sensor_readings_inputs``, its outputs split by
    ``sensor_readings_outputs``).  It is evaluated only when a sampler
    samples.

    Returns:
        {"satellite": port, "vision": port, "inertial": port}, as AddSensors.
    """
    table = _sensor_table(scenario)
    t = Variable("t")
    x = MakeVectorVariable(QUADROTOR_STATE_SIZE, "x")
    noises = {key: MakeVectorVariable(len(row[2]), f"{key}_noise") for key, row in table.items()}
    sigma_values = sensor_sigma_vector(scenario)
    sigmas = MakeVectorVariable(sigma_values.size, "sigma")
    readings, sizes, start = [], [], 0
    for key, (_, rows, _, _, _) in table.items():
        signal = [Expression(x[i]) for i in rows]
        valid = Expression(1.0)
        if key == "vision":
            valid = _in_camera_range(signal, p_NS, scenario.sensing.vision.range_m)
        noisy = [signal[i] + sigmas[start + i] * noises[key][i] for i in range(len(rows))]
        start += len(rows)
        readings += [*noisy, Expression(t), valid]
        sizes.append(len(rows) + 2)
    system = builder.AddNamedSystem(
        SENSOR_READINGS,
        SymbolicVectorSystem(
            time=t,
            input=np.concatenate([x, sigmas, *noises.values()]),
            dynamics=[Expression(0.0)],
            output=readings,
        ),
    )
    inputs = builder.AddNamedSystem(
        f"{SENSOR_READINGS}_inputs",
        Multiplexer([QUADROTOR_STATE_SIZE, sigma_values.size, *(len(v) for v in noises.values())]),
    )
    # The noises' standard deviations: a Context parameter, which
    # SetInitialConditions writes from the run's scenario.
    sigma_source = builder.AddNamedSystem(SENSOR_SIGMAS, ConstantVectorSource(sigma_values))
    builder.Connect(quadrotor_state, inputs.get_input_port(0))
    builder.Connect(sigma_source.get_output_port(), inputs.get_input_port(1))
    split = builder.AddNamedSystem(f"{SENSOR_READINGS}_outputs", Demultiplexer(sizes))
    builder.Connect(inputs.get_output_port(), system.get_input_port())
    builder.Connect(system.get_output_port(), split.get_input_port())
    ports = {}
    for i, (key, (name, rows, _, rate_hz, latency_s)) in enumerate(table.items()):
        noise = _add_noise(builder, name, len(rows), rate_hz)
        builder.Connect(noise, inputs.get_input_port(2 + i))
        sampler = _add_sampler(builder, name, len(rows) + 2, rate_hz, latency_s)
        builder.Connect(split.get_output_port(i), sampler.get_input_port())
        ports[key] = sampler.get_output_port()
    return ports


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
    table = _sensor_table(scenario)
    clock = _clock(builder)
    position = builder.AddNamedSystem(
        "quadrotor_position", MatrixGain(_selector(table["satellite"][1]))
    )
    builder.Connect(quadrotor_state, position.get_input_port())
    attitude = builder.AddNamedSystem(
        "quadrotor_attitude_and_rates", MatrixGain(_selector(table["inertial"][1]))
    )
    builder.Connect(quadrotor_state, attitude.get_input_port())
    always = builder.AddNamedSystem("sensor_always_valid", ConstantVectorSource([1.0]))
    # The camera sees the quadrotor within range_m of the shoulder.
    p = MakeVectorVariable(3, "p")
    in_range = builder.AddNamedSystem(
        "vision_in_range",
        SymbolicVectorSystem(
            input=p,
            dynamics=[Expression(0.0)],
            output=[_in_camera_range([Expression(v) for v in p], p_NS, sensing.vision.range_m)],
        ),
    )
    builder.Connect(position.get_output_port(), in_range.get_input_port())
    signals = {
        "satellite": (position.get_output_port(), always.get_output_port()),
        "vision": (position.get_output_port(), in_range.get_output_port()),
        "inertial": (attitude.get_output_port(), always.get_output_port()),
    }
    return {
        key: _add_sensor(builder, name, *signals[key], clock, sigmas, rate_hz, latency_s)
        for key, (name, _, sigmas, rate_hz, latency_s) in table.items()
    }
