"""Shared fixtures: the shipped configs and a two-robot team."""

from __future__ import annotations

import pytest

from core.config import ASSETS, load_config
from core.team import RobotSpec

TWO_MOBILES = (RobotSpec("r1", "mobile", True), RobotSpec("r2", "mobile", True))


@pytest.fixture(scope="session")
def paper_config():
    return load_config(ASSETS / "configs" / "paper.yaml")


@pytest.fixture(scope="session")
def tiny_config():
    return load_config(ASSETS / "configs" / "tiny.yaml")
