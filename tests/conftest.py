"""Shared fixtures: the shipped configs and a two-robot team; and ``--alone-tests``, which
splits the suite for a parallel run (scripts/test): the tests marked ``alone`` measure time or
CPU and must not share the machine with other tests."""

from __future__ import annotations

import pytest

from pushlab.core.config import ASSETS
from pushlab.core.team import RobotSpec
from pushlab.robots.config import load_lab_config

TWO_MOBILES = (RobotSpec("r1", "mobile", True), RobotSpec("r2", "mobile", True))
ALONE_TESTS = ("run", "skip", "only")


def pytest_addoption(parser):
    parser.addoption(
        "--alone-tests", choices=ALONE_TESTS, default="run",
        help="the tests marked alone: run them with the others (the default), skip them (a parallel run), or run only them",
    )  # fmt: skip


def pytest_collection_modifyitems(config, items):
    which = config.getoption("--alone-tests")
    if which == "run":
        return
    kept, left_out = [], []
    for item in items:
        alone = item.get_closest_marker("alone") is not None
        (kept if alone == (which == "only") else left_out).append(item)
    if left_out:
        config.hook.pytest_deselected(items=left_out)
        items[:] = kept


@pytest.fixture(scope="session")
def paper_config():
    return load_lab_config(ASSETS / "configs" / "paper.yaml")


@pytest.fixture(scope="session")
def tiny_config():
    return load_lab_config(ASSETS / "configs" / "tiny.yaml")
