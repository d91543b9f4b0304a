"""Every reader of user files (config, scenario, vision profile, knowledge base) refuses what is
not a regular file at once, with one line, before reading anything: a named pipe without a
writer would hang an open, /dev/zero would grow until memory runs out."""

from __future__ import annotations

import os
from pathlib import Path

import pytest

from pushlab.core.config import load_config
from pushlab.core.knowledge import KnowledgeError, load_knowledge
from pushlab.core.schema import ConfigError
from pushlab.robots.scenario import load_scenario
from tests.core.test_files import within
from tests.core.test_knowledge import TINY, new_learner
from pushlab.vision.profile import load_profile

READERS = {
    "config": load_config,
    "scenario": load_scenario,
    "vision profile": load_profile,
    "knowledge base": lambda path: load_knowledge(path, new_learner("sequential"), TINY.state),
}


@pytest.mark.parametrize("reader", READERS)
@pytest.mark.parametrize(
    "make, reason",
    [(lambda d: (os.mkfifo(d / "pipe"), d / "pipe")[1], "is a named pipe, not a file"), (lambda d: Path("/dev/zero"), "is a device, not a file")],
    ids=["fifo", "dev-zero"],
)
def test_what_is_not_a_regular_file_is_refused_at_once(tmp_path, reader, make, reason):
    path = make(tmp_path)
    with within(5), pytest.raises((ConfigError, KnowledgeError)) as info:
        READERS[reader](path)
    assert str(info.value) == f"{path}: {reason}"
