"""The PushLab configuration file: YAML, read with ``yaml.safe_load`` only, into frozen dataclasses.

The default is ``assets/configs/paper.yaml``, which holds every parameter of the paper.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from core.actions import ActionConfig
from core.arbitration import ArbitrationConfig
from core.ga import GAConfig
from core.qlearning import LearningConfig
from core.schema import build_from_yaml, read_text, to_plain
from core.state import StateConfig

ASSETS = Path(__file__).resolve().parent.parent / "assets"
DEFAULT_CONFIG = ASSETS / "configs" / "paper.yaml"


@dataclass(frozen=True)
class Config:
    """Every section of a PushLab config file."""

    state: StateConfig
    actions: ActionConfig
    learning: LearningConfig
    ga: GAConfig
    arbitration: ArbitrationConfig

    def to_dict(self) -> dict:
        return to_plain(self)


def parse_config(text: str, source: str = "") -> Config:
    """A ``Config`` from YAML text; every problem is a one-line ``ConfigError``."""
    return build_from_yaml(Config, text, source, "config file")


def load_config(path: str | Path = DEFAULT_CONFIG) -> Config:
    """Read and validate a config file."""
    return parse_config(read_text(path, "config file"), str(path))
