"""Closed-loop modes: each eigenvalue with its damping, frequency, time constant and loop."""

import math
from dataclasses import dataclass

import numpy as np

from recovery_drake.analysis.loops import state_index

_COUPLING_TOLERANCE = 1e-12


@dataclass
class Mode:
    """One closed-loop eigenvalue and the loop it mostly belongs to."""

    eigenvalue: complex
    loop: str
    participation: dict  # loop -> share of the participation factor (sums to 1)

    @property
    def natural_frequency_rad_s(self) -> float:
        return abs(self.eigenvalue)

    @property
    def damping_ratio(self) -> float:
        """``-Re / |lambda|``: 1 for a real stable pole, NaN at the origin."""
        return damping_ratio(self.eigenvalue)

    @property
    def time_constant_s(self) -> float:
        """``-1 / Re``: how fast the mode decays (inf if it does not)."""
        return -1.0 / self.eigenvalue.real if self.eigenvalue.real < 0 else math.inf


def damping_ratio(eigenvalue: complex) -> float:
    """``-Re / |lambda|`` of an eigenvalue: 1 for a real stable pole, NaN at the origin."""
    magnitude = abs(eigenvalue)
    return -eigenvalue.real / magnitude if magnitude > 0 else math.nan


def _coupled_blocks(A: np.ndarray) -> list:
    """Index sets of the uncoupled diagonal blocks of A (after a permutation)."""
    n = len(A)
    coupled = np.abs(A) + np.abs(A.T) > _COUPLING_TOLERANCE * max(1.0, np.max(np.abs(A)))
    parent = list(range(n))

    def root(i):
        while parent[i] != i:
            parent[i] = parent[parent[i]]
            i = parent[i]
        return i

    for i, j in zip(*np.nonzero(coupled), strict=True):
        parent[root(i)] = root(j)
    blocks = {}
    for i in range(n):
        blocks.setdefault(root(i), []).append(i)
    return sorted(blocks.values())


def classify_modes(A: np.ndarray, state_names, loop_states: dict) -> list:
    """The eigenvalues of A, each assigned to a loop by participation factors.

    The participation of state i in mode k is ``|W[k, i] V[i, k]|`` (V the
    right eigenvectors, W = V^-1 the left ones).  A is first split into its
    uncoupled blocks, so that equal eigenvalues of two separate loops (x and
    y at hover) are not mixed by an arbitrary basis of their eigenspace.

    Args:
        A: a closed-loop matrix.
        state_names: the names of A's states.
        loop_states: loop name -> the names of its states (covering all).

    Returns:
        The modes, ordered by loop (as in loop_states) then by real part.
    """
    loop_of_state = {
        state_index(state_names, name): loop
        for loop, names in loop_states.items()
        for name in names
    }
    modes = []
    for block in _coupled_blocks(A):
        values, vectors = np.linalg.eig(A[np.ix_(block, block)])
        left = np.linalg.inv(vectors)
        for k, value in enumerate(values):
            weights = np.abs(left[k, :] * vectors[:, k])
            weights = weights / weights.sum()
            shares = {}
            for position, state in enumerate(block):
                loop = loop_of_state[state]
                shares[loop] = shares.get(loop, 0.0) + float(weights[position])
            modes.append(Mode(complex(value), max(shares, key=shares.get), shares))
    order = list(loop_states)
    return sorted(modes, key=lambda m: (order.index(m.loop), m.eigenvalue.real, m.eigenvalue.imag))
