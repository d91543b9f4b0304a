"""The probabilistic arbitrator between RL and GA (paper section 4.3, Fig. 5)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .sampling import UniformStream
from .schema import bounded

RL = "rl"
GA = "ga"


@dataclass(frozen=True)
class ArbitrationConfig:
    """Who gets to act: RL's proposal with this probability, GA's otherwise (paper: 0.7 / 0.3)."""

    rl_probability: float = bounded(ge=0, le=1, doc="probability that RL's proposal wins")


class Arbitrator:
    """Draws the winning mechanism of each step from its own random stream."""

    def __init__(self, rl_probability: float, rng: np.random.Generator):
        self.rl_probability = rl_probability
        self._uniform = UniformStream(rng)

    def choose(self) -> str:
        return RL if self._uniform.next() < self.rl_probability else GA
