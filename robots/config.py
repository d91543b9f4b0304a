"""The lab's config file: the learning core's sections plus the simulated world's.

The default, ``assets/configs/paper.yaml``, holds every parameter of the paper and the
physics and control settings the simulation needs.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from ..core.config import ASSETS, Config, load_config
from .control import ControlConfig
from .rounds import RoundConfig
from .world import PhysicsConfig

DEFAULT_CONFIG = ASSETS / "configs" / "paper.yaml"


@dataclass(frozen=True)
class LabConfig(Config):
    physics: PhysicsConfig
    control: ControlConfig
    rounds: RoundConfig


def load_lab_config(path: str | Path = DEFAULT_CONFIG) -> LabConfig:
    return load_config(path, LabConfig)
