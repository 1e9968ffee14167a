"""The run's random streams: one scenario.random_seed, one stream per random source.

Every random source of a run draws from its own stream, derived from the
scenario's ``random_seed`` and the source's fixed stream number by numpy's
SeedSequence, so one seed gives the same run bit for bit (whatever else runs
in the process, or on which worker), and adding a source never changes the
numbers of another.
"""

import numpy as np
from pydrake.common import RandomGenerator

# The stream number of each random source (never reuse or renumber one).
TURBULENCE_NOISE_STREAM = 0
TURBULENCE_INITIAL_STATE_STREAM = 1
SATELLITE_NOISE_STREAM = 2
VISION_NOISE_STREAM = 3
INERTIAL_NOISE_STREAM = 4
ESTIMATOR_INITIAL_STREAM = 5


def drake_generator(seed: int, stream: int) -> RandomGenerator:
    """A Drake RandomGenerator for a source's stream (RandomSource.SetRandomContext)."""
    state = np.random.SeedSequence([int(seed), int(stream)]).generate_state(1, dtype=np.uint32)
    return RandomGenerator(int(state[0]))


def numpy_generator(seed: int, stream: int) -> np.random.Generator:
    """A numpy Generator for a source's stream (initial draws made in Python)."""
    return np.random.default_rng(np.random.SeedSequence([int(seed), int(stream)]))
