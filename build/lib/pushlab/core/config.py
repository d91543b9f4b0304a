"""The PushLab configuration file: YAML, read with ``yaml.safe_load`` only, into frozen dataclasses.

The learning core's sections are ``Config``; the simulated lab extends it with its own
sections (``robots.config.LabConfig``), and the lab's files hold both.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from importlib import resources
from pathlib import Path

from pushlab.core.actions import ActionConfig
from pushlab.core.arbitration import ArbitrationConfig
from pushlab.core.ga import GAConfig
from pushlab.core.qlearning import LearningConfig
from pushlab.core.schema import build_from_yaml, read_text, to_plain
from pushlab.core.state import StateConfig

# The shipped configs, scenarios and vision profiles: package data, where the package is
# installed (a wheel unpacks them as files; a checkout's assets/ folder is the same package).
ASSETS = Path(str(resources.files("pushlab.assets")))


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
