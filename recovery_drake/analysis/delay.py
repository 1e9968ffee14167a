"""A delay margin confirmed in the time domain, with Drake's DiscreteTimeDelay."""

import math
from dataclasses import dataclass

import numpy as np
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import DiscreteTimeDelay, LinearSystem, LogVectorOutput

from recovery_drake.analysis.broken_loops import BrokenLoop
from recovery_drake.analysis.margins import Margins


@dataclass
class DelayedResponse:
    """A simulated broken loop closed through an input delay."""

    delay_s: float
    times: np.ndarray
    output: np.ndarray  # the cut signal c x
    growth_ratio: float  # max |y| over the last quarter / over the third quarter

    @property
    def stable(self) -> bool:
        return self.growth_ratio < 1.0


def simulate_delayed_loop(
    loop: BrokenLoop, delay_s: float, duration_s: float, *, samples_per_delay: int = 100
) -> DelayedResponse:
    """Closes a broken loop through a delay and simulates it with Drake.

    The loop is a ``LinearSystem`` (A, b, -c) fed back through Drake's
    ``DiscreteTimeDelay``: it samples every ``h`` and holds, and delays by
    ``N = samples_per_delay`` samples; a sample-and-hold lags by ``h / 2`` on
    average, so ``h = delay / (N + 1/2)`` makes the mean delay ``delay_s``.
    The run starts from a unit kick in the cut channel's direction ``b``.
    """
    period = delay_s / (samples_per_delay + 0.5)
    builder = DiagramBuilder()
    plant = builder.AddNamedSystem(
        "broken_loop",
        LinearSystem(loop.A, loop.b.reshape(-1, 1), -loop.c.reshape(1, -1), np.zeros((1, 1))),
    )
    delay = builder.AddNamedSystem("delay", DiscreteTimeDelay(period, samples_per_delay, 1))
    builder.Connect(plant.get_output_port(), delay.get_input_port())
    builder.Connect(delay.get_output_port(), plant.get_input_port())
    logger = LogVectorOutput(plant.get_output_port(), builder, publish_period=period)
    diagram = builder.Build()
    diagram.set_name("delayed_loop")
    simulator = Simulator(diagram)
    context = simulator.get_mutable_context()
    plant.GetMyMutableContextFromRoot(context).SetContinuousState(loop.b / np.linalg.norm(loop.b))
    simulator.AdvanceTo(duration_s)
    log = logger.FindLog(context)
    output = log.data()[0]
    n = len(output)
    growth = float(
        np.max(np.abs(output[3 * n // 4 :])) / np.max(np.abs(output[n // 2 : 3 * n // 4]))
    )
    return DelayedResponse(delay_s, log.sample_times(), output, growth)


def confirm_delay_margin(
    loop: BrokenLoop, margins: Margins, *, fraction: float = 0.03, periods: float = 40.0
) -> tuple:
    """Simulates the loop with delays ``(1 -+ fraction)`` times its delay margin.

    Returns:
        (DelayedResponse just under, DelayedResponse just over); the first
        should decay and the second grow.
    """
    duration = periods * 2 * math.pi / margins.crossover_rad_s
    return tuple(
        simulate_delayed_loop(loop, factor * margins.delay_margin_s, duration)
        for factor in (1.0 - fraction, 1.0 + fraction)
    )
