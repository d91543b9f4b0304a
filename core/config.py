"""The PushLab configuration file: YAML, read with ``yaml.safe_load`` only, into frozen dataclasses.

The learning core's sections are ``Config``; the simulated lab extends it with its own
sections (``robots.config.LabConfig``), and the lab's files hold both.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from importlib import resources
from pathlib import Path

from .actions import ActionConfig
from .arbitration import ArbitrationConfig
from .ga import GAConfig
from .qlearning import LearningConfig
from .schema import ConfigError, build_from_yaml, read_text, to_plain
from .state import StateConfig

# The shipped configs, scenarios and vision profiles: package data, where the package is
# installed (a wheel unpacks them as files; a checkout's assets/ folder is the same package).
ASSETS = Path(str(resources.files("pushlab.assets")))


def shipped_path(folder: Path, name_or_file: str | Path) -> Path:
    """A YAML file shipped in ``folder`` by name (``paper-8b``), or a file path: what ends in
    .yaml or .yml, or exists."""
    path = Path(name_or_file)
    if path.suffix in (".yaml", ".yml") or path.exists():
        return path
    return folder / f"{name_or_file}.yaml"


def shipped_names(folder: Path) -> list[str]:
    return sorted(p.stem for p in folder.glob("*.yaml"))


def read_shipped(folder: Path, name_or_file: str | Path, what: str) -> tuple[str, Path]:
    """The text and path of ``what`` (a scenario, a schedule) shipped in ``folder`` by name, or
    of a file; an unknown name, like every problem reading it, is a one-line ``ConfigError``."""
    path = shipped_path(folder, name_or_file)
    if not path.exists() and path.parent == folder:
        raise ConfigError("", f"unknown {what} {str(name_or_file)!r} (shipped: {', '.join(shipped_names(folder))})")
    return read_text(path, what), path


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
