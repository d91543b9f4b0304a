"""Random draws for the learners: uniform numbers in blocks, and Boltzmann selection.

All randomness comes from an explicit ``np.random.Generator``; drawing in blocks keeps
the per-decision cost low and leaves the sequence a pure function of the seed.
"""

from __future__ import annotations

import bisect
import itertools
import math

import numpy as np


class UniformStream:
    """Uniform numbers in [0, 1) taken one at a time from blocks drawn from ``rng``."""

    def __init__(self, rng: np.random.Generator, block: int = 4096):
        self._rng = rng
        self._block = block
        self._buffer = rng.random(block).tolist()
        self._next = 0

    def next(self) -> float:
        if self._next == self._block:
            self._buffer = self._rng.random(self._block).tolist()
            self._next = 0
        u = self._buffer[self._next]
        self._next += 1
        return u


def boltzmann_weights(q: list[float], tau: float) -> list[float]:
    """exp(Q(a) / tau) for each action, up to a common factor: the numerator of

    P(a) = exp(Q(a) / tau) / sum over available a' of exp(Q(a') / tau)    (paper section 4.1)

    Unavailable actions carry Q = -inf and get weight 0. The maximum is subtracted before
    exp so that a small tau cannot overflow.
    """
    top = max(q)
    inv_tau = 1.0 / tau
    return [math.exp((x - top) * inv_tau) for x in q]


def boltzmann_probabilities(q: list[float], tau: float) -> list[float]:
    weights = boltzmann_weights(q, tau)
    total = sum(weights)
    return [w / total for w in weights]


def boltzmann_draw(q: list[float], tau: float, u: float) -> int:
    """The action whose cumulative Boltzmann probability first exceeds ``u`` in [0, 1)."""
    cumulative = list(itertools.accumulate(boltzmann_weights(q, tau)))
    k = bisect.bisect_right(cumulative, u * cumulative[-1])
    # Rounding can leave u * total at the very top: take the last action with weight.
    return k if k < len(q) else bisect.bisect_left(cumulative, cumulative[-1])


class StepStreams:
    """One reproducible random stream per decision step, independent of every other step.

    Counter-based (Philox): the numbers for step t depend only on the seed and t, so a
    mechanism may run on some steps and not on others (or be run again, to show it)
    without changing what it draws on any other step.
    """

    def __init__(self, seed_sequence: np.random.SeedSequence):
        self._key = seed_sequence.generate_state(2, np.uint64)
        self._bits = np.random.Philox(key=self._key)
        self._rng = np.random.Generator(self._bits)

    def at(self, step: int) -> np.random.Generator:
        """The generator positioned at the start of step ``step``'s stream."""
        self._bits.state = {
            "bit_generator": "Philox",
            "state": {"counter": np.array([0, 0, step, 0], dtype=np.uint64), "key": self._key},
            "buffer": np.zeros(4, dtype=np.uint64),
            "buffer_pos": 4,
            "has_uint32": 0,
            "uinteger": 0,
        }
        return self._rng
