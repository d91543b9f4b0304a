"""The console's Record button: a recording from the next step on, across rounds, saved into
the session's folder when the operator stops it, the run restarts, the cap is reached or the
console stops; and it holds what the lab did, tables included. A folder that cannot take it
(not made, removed, full, read-only) does not lose it: a temporary folder takes it, or it is
kept in memory and saved with the next."""

from __future__ import annotations

import errno
import logging
import shutil
import tempfile
from collections import deque

import numpy as np
import pytest

from pushlab.app.console import commands as cmd
from pushlab.app.console import live as live_module
from pushlab.app.console import session as session_module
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


# -- a folder that cannot take the recording ----------------------------------------------------------


@pytest.fixture
def temporary(tmp_path, monkeypatch):
    """Where ``tempfile`` makes its folders in these tests."""
    folder = tmp_path / "tmp"
    folder.mkdir()
    monkeypatch.setattr(tempfile, "tempdir", str(folder))
    return folder


def test_a_session_folder_that_cannot_be_made_sends_the_recording_to_a_temporary_folder(config, tmp_path, temporary):
    (tmp_path / "a-file").write_text("not a folder")
    runner = make_runner(config, tmp_path, session=tmp_path / "a-file" / "session")
    runner.apply(cmd.SetRecording(1, True))
    step_watching(runner, 5)
    reply = runner.apply(cmd.SetRecording(1, False))
    assert reply.ok and reply.text.startswith(f"the recording could not be saved in {tmp_path / 'a-file' / 'session'} (Not a directory); saved instead")
    path = saved_path(reply)
    assert path.startswith(str(temporary / "pushlab-recording-")) and path.endswith("/recording.npz")
    assert len(load_recording(path)[1]["step"]) == 4
    assert runner.live.build_snapshot().recording_saved == f"{path} (4 steps)"  # the rows in the file


def test_a_recording_at_its_cap_in_a_removed_folder_is_saved_elsewhere_and_the_run_goes_on(config, tmp_path, temporary, monkeypatch):
    monkeypatch.setattr(live_module, "MAX_RECORDED_STEPS", 2 * CAP)
    runner = make_runner(config, tmp_path, session=tmp_path / "session")
    runner.apply(cmd.SetRecording(1, True))
    step_watching(runner, CAP + 1)  # a round finished: its row made the folder
    shutil.rmtree(tmp_path / "session")
    step_watching(runner, CAP)
    assert runner.live.recording is None and runner.live.round >= 1
    (told,) = [r for r in runner.replies if r.client is None]
    assert "could not be saved in" in told.text and "saved instead in a temporary folder" in told.text
    assert len(load_recording(saved_path(told))[1]["step"]) == 2 * CAP - 1
    step_watching(runner, 3)  # the lab steps on


def test_a_recording_no_folder_takes_is_kept_and_saved_with_the_next(config, tmp_path, temporary, monkeypatch):
    def disk_full(files):
        raise OSError(errno.ENOSPC, "No space left on device")

    runner = make_runner(config, tmp_path)
    runner.apply(cmd.SetRecording(1, True))
    step_watching(runner, 6)
    with monkeypatch.context() as full:
        full.setattr(session_module, "write_atomically", disk_full)
        reply = runner.apply(cmd.SetRecording(1, False))
        assert reply.ok and reply.text.startswith("a recording of 5 steps could not be saved in ")
        assert reply.text.endswith(
            "nor in a temporary folder (No space left on device): it is kept in memory and saved with the next recording, or when the console stops"
        )
        assert runner.live.build_snapshot().recording_saved == "not saved yet, kept in memory (5 steps)"
        runner.apply(cmd.SetRecording(1, True))
        step_watching(runner, 3)
        reply = runner.apply(cmd.SetRecording(1, False))  # still full: both kept
        assert len(runner.live.recordings.unsaved) == 2 and "kept in memory" in reply.text
    retried = runner.apply(cmd.SetRecording(1, False))  # Stop again, the disk freed: both saved, oldest first
    assert retried.ok and retried.text.count("recording saved: ") == 2 and not runner.live.recordings.unsaved
    folder = next((tmp_path / "kb" / "sessions").iterdir())
    assert [len(load_recording(folder / f"recording-{k}.npz")[1]["step"]) for k in (1, 2)] == [5, 2]
    assert list(temporary.iterdir()) == []  # the session's folder took them: no temporary one


def test_the_console_stopping_retries_a_recording_kept_and_logs_what_became_of_it(config, tmp_path, temporary, monkeypatch, caplog):
    caplog.set_level(logging.WARNING, "pushlab.console")
    runner = make_runner(config, tmp_path)
    runner.apply(cmd.SetRecording(1, True))
    step_watching(runner, 4)
    def read_only(files):
        raise OSError(errno.EROFS, "Read-only file system")

    monkeypatch.setattr(session_module, "write_atomically", read_only)
    runner.apply(cmd.SetRecording(1, False))
    runner.stop()  # still read-only: the last chance, and the log says it is lost
    assert runner.live.recordings.unsaved == deque()
    (line,) = [r.getMessage() for r in caplog.records if "recording" in r.getMessage()]
    assert line.startswith("console: a recording of 3 steps could not be saved in ") and line.endswith("(Read-only file system): it is lost")


def test_at_most_max_unsaved_recordings_are_kept_in_memory_and_the_operator_is_told(config, tmp_path, temporary, monkeypatch):
    def disk_full(files):
        raise OSError(errno.ENOSPC, "No space left on device")

    monkeypatch.setattr(session_module, "write_atomically", disk_full)
    monkeypatch.setattr(session_module, "MAX_UNSAVED", 2)
    runner = make_runner(config, tmp_path)
    told = []
    for steps in (3, 4, 5):
        runner.apply(cmd.SetRecording(1, True))
        step_watching(runner, steps)
        told.append(runner.apply(cmd.SetRecording(1, False)).text)
    assert [e.steps for e in runner.live.recordings.unsaved] == [3, 4]
    assert "is lost" not in told[1] and told[2].endswith("; the oldest recording kept in memory (2 steps) is lost: at most 2 are kept")
