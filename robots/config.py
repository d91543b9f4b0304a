"""The lab's config file: the learning core's sections plus the simulated world's.

The default, ``assets/configs/paper.yaml``, holds every parameter of the paper and the
physics and control settings the simulation needs.
"""

from __future__ import annotations

from dataclasses import dataclass
from enum import StrEnum
from pathlib import Path

from ..core.config import ASSETS, Config, load_config
from ..core.schema import bounded
from .control import ControlConfig
from .world import PhysicsConfig

DEFAULT_CONFIG = ASSETS / "configs" / "paper.yaml"


class Approach(StrEnum):
    """Step one of a period: how the pushers get to their contact points (config ``rounds.approach``)."""

    DRIVEN = "driven"  # they drive there around the box
    PLACED = "placed"  # they are put there at rest; one whose spot is taken drives


@dataclass(frozen=True)
class RoundConfig:
    """How rounds run."""

    step_cap: int = bounded(ge=1, le=10_000_000, doc="a round that has not reached the goal after this many steps fails")
    approach: Approach = bounded(doc="robots drive around the box to their contact points, or are put there")
    approach_max_frames: int = bounded(ge=0, le=1_000_000, doc="longest the robots may take to reach their contact points")
    sweep_max_frames: int = bounded(ge=1, le=1_000_000, doc="longest a sweep may take, in physics frames")
    message_log: int = bounded(ge=10, le=1_000_000, doc="messages kept in the bus's log, where one is kept (the console)")


@dataclass(frozen=True)
class LabConfig(Config):
    physics: PhysicsConfig
    control: ControlConfig
    rounds: RoundConfig


def load_lab_config(path: str | Path = DEFAULT_CONFIG) -> LabConfig:
    return load_config(path, LabConfig)
