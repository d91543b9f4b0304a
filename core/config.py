"""The PushLab configuration file: YAML, read with ``yaml.safe_load`` only, into frozen dataclasses.

The learning core's sections are ``Config``; the simulated lab extends it with its own
sections (``robots.config.LabConfig``), and the lab's files hold both.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

from core.actions import ActionConfig
from core.arbitration import ArbitrationConfig
from core.ga import GAConfig
from core.qlearning import LearningConfig
from core.schema import build_from_yaml, read_text, to_plain
from core.state import StateConfig

ASSETS = Path(__file__).resolve().parent.parent / "assets"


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


def parse_config(text: str, source: str = "", schema: type[Config] = Config, overrides: Sequence[str] = ()) -> Config:
    """A config (``schema``: ``Config`` or an extension of it) from YAML text, with the
    ``KEY=VALUE`` ``overrides`` (e.g. ``learning.tau0=0.5``) validated as if the text held them;
    every problem is a one-line ``ConfigError``."""
    return build_from_yaml(schema, text, source, "config file", overrides)


def load_config(path: str | Path, schema: type[Config] = Config, overrides: Sequence[str] = ()) -> Config:
    """Read and validate a config file, with ``overrides`` as in ``parse_config``."""
    return parse_config(read_text(path, "config file"), str(path), schema, overrides)
