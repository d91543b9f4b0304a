"""The PushLab configuration file: YAML, read with ``yaml.safe_load`` only, into frozen dataclasses.

The default is ``assets/configs/paper.yaml``, which holds every parameter of the paper.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import yaml

from core.actions import ActionConfig
from core.arbitration import ArbitrationConfig
from core.ga import GAConfig
from core.qlearning import LearningConfig
from core.schema import ConfigError, build, to_plain
from core.state import StateConfig

ASSETS = Path(__file__).resolve().parent.parent / "assets"
DEFAULT_CONFIG = ASSETS / "configs" / "paper.yaml"
MAX_CONFIG_BYTES = 1 << 20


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
    try:
        data = yaml.safe_load(text)
    except yaml.YAMLError as err:
        mark = getattr(err, "problem_mark", None)
        where = f" at line {mark.line + 1}, column {mark.column + 1}" if mark else ""
        problem = getattr(err, "problem", None) or str(err).splitlines()[0]
        raise ConfigError("", f"not valid YAML{where}: {problem}", source) from None
    except RecursionError:
        raise ConfigError("", "not a config file: nested too deeply", source) from None
    if data is None:
        raise ConfigError("", "the file is empty", source)
    if not isinstance(data, dict):
        raise ConfigError("", f"the top level must be a mapping of sections, got {type(data).__name__}", source)
    try:
        return build(Config, data)
    except ConfigError as err:
        raise err.in_file(source) from None


def load_config(path: str | Path = DEFAULT_CONFIG) -> Config:
    """Read and validate a config file."""
    path = Path(path)
    try:
        if path.stat().st_size > MAX_CONFIG_BYTES:
            raise ConfigError("", f"larger than {MAX_CONFIG_BYTES} bytes, not a config file", str(path))
        raw = path.read_bytes()
    except FileNotFoundError:
        raise ConfigError("", "no such file", str(path)) from None
    except IsADirectoryError:
        raise ConfigError("", "is a folder, not a file", str(path)) from None
    except OSError as err:
        raise ConfigError("", f"cannot be read ({err.strerror})", str(path)) from None
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError:
        raise ConfigError("", "not UTF-8 text", str(path)) from None
    return parse_config(text, str(path))
