"""The config file as the application reads it: the lab's sections plus the optional ``vision:``.

``vision`` is defined by the vision package and joined to the lab's config here, the one place
that sees both. Absent, the vision agent reads the simulator's ground truth.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

from ..core.config import load_config
from ..core.schema import ConfigError
from ..robots.config import DEFAULT_CONFIG, LabConfig
from ..vision.profile import DEFAULT_PROFILE, VisionConfig, load_profile


@dataclass(frozen=True)
class AppConfig(LabConfig):
    vision: VisionConfig = VisionConfig()

    @property
    def vision_profile(self) -> Path:
        return Path(self.vision.profile) if self.vision.profile is not None else DEFAULT_PROFILE


def load_app_config(path: str | Path = DEFAULT_CONFIG, overrides: Sequence[str] = ()) -> AppConfig:
    """Read and validate a config file with the ``KEY=VALUE`` ``overrides`` (``--set``); a
    ``vision.profile`` is read relative to the file, also when set by an override, and checked
    now, so that a bad profile fails before anything runs."""
    config = load_config(path, AppConfig, overrides)
    if config.vision.profile is not None:
        profile = Path(path).parent / config.vision.profile
        config = dataclasses.replace(config, vision=dataclasses.replace(config.vision, profile=str(profile)))
    try:
        load_profile(config.vision_profile)
    except ConfigError as err:
        raise ConfigError("vision.profile", str(err), str(path)) from None
    return config
