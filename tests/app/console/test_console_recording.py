"""The console's Record button: a recording from the next step on, across rounds, saved into
the session's folder when the operator stops it, the run restarts, the cap is reached or the
console stops; and it holds what the lab did, tables included."""

from __future__ import annotations

import numpy as np
import pytest

from pushlab.app.console import commands as cmd
from pushlab.app.console import live as live_module
from pushlab.robots.recording import QHistory, load_recording
from tests.app.console.test_runner import CAP, make_runner
from tests.robots.simtools import with_rounds


@pytest.fixture(scope="module")
def config(tiny_config):
    return with_rounds(tiny_config, step_cap=CAP)


def step_watching(runner, steps: int) -> list[tuple]:
    """Step ``steps`` times; per step executed (not a round's last look), the state its decision
    saw, each table's block of it then, and the box's pose as the step ended."""
    seen = []
    for _ in range(steps):
        lab = runner.live.lab
        runner.live.step()
        if runner.live.lab is lab and lab.learning.decision is not None:
            state = lab.learning.decision.observation.index
            seen.append((state, [t.get(state).copy() for t in lab.maker.learner.tables], lab.plant.world.box_pose()))
    return seen


def saved_path(reply) -> str:
    assert reply.ok and "recording saved: " in reply.text, reply.text
    return reply.text.split("recording saved: ")[1].split(" (")[0]


def test_a_recording_holds_the_steps_from_record_to_stop_as_the_lab_made_them(config, tmp_path):
    runner = make_runner(config, tmp_path, scenario="paper-8b")
    step_watching(runner, 7)  # mid-round
    assert runner.apply(cmd.SetRecording(1, True)).text.startswith("recording from the next step on")
    assert runner.apply(cmd.SetRecording(1, True)).text.startswith("already recording")
    seen = step_watching(runner, 10)
    runner.apply(cmd.AddObstacle(1, "removable", 925.0, 30.0, 20.0))
    seen += step_watching(runner, 2 * CAP)  # into later rounds
    assert runner.live.build_snapshot().recording == len(seen)
    path = saved_path(runner.apply(cmd.SetRecording(1, False)))
    assert runner.live.recording is None and runner.live.build_snapshot().recording_saved.startswith(path)
    header, arrays, changes = load_recording(path)
    assert path.endswith("/recording-1.npz") and path.startswith(str(tmp_path / "kb" / "sessions"))
    assert header["what_ran"]["source"] == "console" and header["scenario"]["name"] == "paper-8b"
    # The last step's row is learned from only when the next one begins: it is not in the file.
    assert len(arrays["step"]) == len(seen) - 1 and arrays["round"][0] == 0 and arrays["step"][0] == 7
    assert arrays["round"][-1] >= 2
    np.testing.assert_allclose(arrays["box"], [pose for _, _, pose in seen[:-1]], atol=1e-3)
    history = QHistory(arrays, runner.live.lab.maker.learner)
    for row, (state, blocks, _) in enumerate(seen[:-1]):
        for i, block in enumerate(blocks):
            np.testing.assert_array_equal(history.block(i, state, row), block)
    assert [(r[3], r[4], r[6]) for r in changes["rows"]] == [("console", "add", "removable")]
    assert runner.apply(cmd.SetRecording(1, False)).text == "not recording"
    runner.apply(cmd.SetRecording(1, True))
    assert runner.apply(cmd.SetRecording(1, False)).text == "the recording ended before a step was learned from: no file written"


def test_a_restart_or_the_console_stopping_saves_the_recording(config, tmp_path):
    runner = make_runner(config, tmp_path)
    runner.apply(cmd.SetRecording(1, True))
    step_watching(runner, 5)
    reply = runner.apply(cmd.SetSeed(1, 11))
    assert reply.text.startswith("seed 11: empty tables, round 0; recording saved: ")
    assert len(load_recording(saved_path(reply))[1]["step"]) == 4
    runner.apply(cmd.SetRecording(1, True))
    step_watching(runner, 3)
    runner.stop()
    (second,) = [p for p in (tmp_path / "kb" / "sessions").glob("*/recording-2.npz")]
    assert len(load_recording(second)[1]["step"]) == 2


def test_a_recording_stops_at_its_cap_and_everyone_is_told(config, tmp_path, monkeypatch):
    monkeypatch.setattr(live_module, "MAX_RECORDED_STEPS", 6)
    runner = make_runner(config, tmp_path)
    runner.apply(cmd.SetRecording(1, True))
    step_watching(runner, 10)
    assert runner.live.recording is None
    (told,) = [r for r in runner.replies if r.client is None]
    assert told.text.startswith("6 steps recorded, the most a recording holds: recording saved: ")
