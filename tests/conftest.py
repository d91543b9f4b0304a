"""Shared fixtures: the shipped configs and a two-robot team."""

from __future__ import annotations

import pytest

from pushlab.core.config import ASSETS
from pushlab.core.team import RobotSpec
from pushlab.robots.config import load_lab_config

TWO_MOBILES = (RobotSpec("r1", "mobile", True), RobotSpec("r2", "mobile", True))


@pytest.fixture(scope="session")
def paper_config():
    return load_lab_config(ASSETS / "configs" / "paper.yaml")


@pytest.fixture(scope="session")
def tiny_config():
    return load_lab_config(ASSETS / "configs" / "tiny.yaml")
