"""`pushlab replay`: a recording's steps as the console's snapshots, the same box poses, tables
and rounds as the run that made it; playback commands move one shared cursor, anything else
is refused; a file that is not a recording is one line and exit 2."""

from __future__ import annotations

import csv
import json
import time

import numpy as np
import pytest

from pushlab.app.console import commands as cmd
from pushlab.app.console.replay import Recording, ReplayRunner
from pushlab.core.arbitration import GA, RL
from pushlab.core.errors import InputError
from pushlab.robots.recording import RecordingError
from tests.app.cli.test_cli import TINY, assert_usage_error, run


@pytest.fixture(scope="module")
def recorded(tmp_path_factory):
    """A 3-round `pushlab train` recording on paper-8b with short rounds, and its run folder."""
    folder = tmp_path_factory.mktemp("replay")
    done = run(
        "train", "--config", str(TINY), "--set", "rounds.step_cap=60", "--scenario", "paper-8b", "--rounds", "3", "--seed", "2",
        "--record", str(folder / "r.npz"), "--out", str(folder / "out"),
    )  # fmt: skip
    assert done.returncode == 0, done.stderr
    return folder


def test_a_recording_replays_to_the_run_that_made_it(recorded):
    recording = Recording(recorded / "r.npz")
    rounds = list(csv.DictReader((recorded / "out" / "rounds.csv").open()))
    assert recording.rows == sum(int(r["steps"]) for r in rounds)
    arrays = recording.arrays
    for row in range(recording.rows):
        snap = recording.snapshot(row, row, playing=False, speed=10.0, pace=0.0)
        np.testing.assert_allclose(snap.box, arrays["box"][row], atol=1e-4)
        assert (snap.round, snap.step, snap.state) == (arrays["round"][row], arrays["step"][row], arrays["state"][row])
        assert [(r.x, r.y) for r in snap.robots] == [tuple(p[:2]) for p in arrays["robots"][row]]
        assert snap.mechanism == (GA if arrays["mechanism"][row] else RL)
    # At the end, the rounds before the last are finished, as rounds.csv has them; the tables are the saved knowledge base's.
    last = recording.snapshot(recording.rows - 1, 0, playing=False, speed=10.0, pace=0.0)
    assert list(last.rounds.steps) == [int(r["steps"]) for r in rounds[:-1]]
    np.testing.assert_allclose(last.rounds.rewards, [float(r["total_reward"]) for r in rounds[:-1]], atol=1e-2)
    assert last.rounds.untrained == (True, False) and sum(last.counts.values()) == recording.rows
    assert last.q[1].values.shape == (recording.learner.actions.size,) * 2 and last.q[0].chosen == (int(arrays["chosen"][-1][0]),)
    assert int(last.visited.sum()) == len(np.unique(arrays["state"]))


def test_playback_moves_one_cursor_and_refuses_the_rest(recorded):
    runner = ReplayRunner(Recording(recorded / "r.npz"))
    end = runner.recording.rows - 1
    runner.apply(cmd.SingleStep(1))
    runner.apply(cmd.SingleStep(1))
    runner.apply(cmd.StepBack(1))
    assert runner.snapshot().replay_row == 1
    runner.apply(cmd.Seek(1, 10**6))
    assert runner.snapshot().replay_row == end and runner.snapshot().replay.startswith(f"r.npz (step {end:,} of 0-{end:,}")
    runner.apply(cmd.SeekRound(1, 1))
    second = int(runner.recording.round_first[1])
    assert runner.snapshot().replay_row == second and runner.snapshot().step == 0 and runner.snapshot().round == 1
    for refused in (cmd.AddObstacle(1, "removable", 400.0, 300.0, 20.0), cmd.SetSeed(1, 3), cmd.SetRecording(1, True)):
        reply = runner.apply(refused)
        assert not reply.ok and "replay" in reply.text
    assert runner.snapshot().replay_row == second and runner.snapshot().obstacles == runner.recording.snapshot(second, 0, playing=False, speed=1, pace=0).obstacles


def test_play_runs_to_the_end_at_its_speed_and_stops_there(recorded):
    runner = ReplayRunner(Recording(recorded / "r.npz"))
    runner.apply(cmd.SetSpeed(1, 200.0))
    runner.apply(cmd.Seek(1, runner.recording.rows - 40))
    runner.start()
    try:
        runner.submit(cmd.Run(1))
        for _ in range(100):
            if runner.snapshot().replay_row == runner.recording.rows - 1 and not runner.snapshot().running:
                break
            time.sleep(0.05)
        assert runner.snapshot().replay_row == runner.recording.rows - 1 and not runner.snapshot().running
        runner.submit(cmd.Run(1))  # at the end: from the start again
        for _ in range(100):
            if runner.snapshot().running or runner.snapshot().replay_row < runner.recording.rows - 1:
                break
            time.sleep(0.05)
        assert runner.snapshot().replay_row < runner.recording.rows - 1
    finally:
        runner.stop()


def test_what_is_not_a_recording_is_one_line(recorded, tmp_path):
    good = (recorded / "r.npz").read_bytes()
    (tmp_path / "half.npz").write_bytes(good[: len(good) // 3])
    (tmp_path / "notes.txt").write_text("not a recording\n")
    np.savez(tmp_path / "weights.npz", weights=np.zeros(3))
    not_one = "is not a PushLab recording: make one with pushlab run --record FILE or the console's Record button"
    cases = {"half.npz": "corrupt or truncated recording", "notes.txt": not_one, "weights.npz": not_one, "none.npz": "no such file"}
    for name, reason in cases.items():
        line = assert_usage_error(run("replay", str(tmp_path / name), "--port", "0"))
        assert str(tmp_path / name) in line and reason in line
    with np.load(recorded / "r.npz") as archive:
        arrays = dict(archive)
    header = json.loads(arrays["header"].tobytes())
    header["config"]["learning"]["epsilon"] = 7
    np.savez(tmp_path / "edited.npz", **{**arrays, "header": np.frombuffer(json.dumps(header).encode(), np.uint8)})
    with pytest.raises(InputError, match=r"edited.npz \(its config\): learning.epsilon: must be"):
        Recording(tmp_path / "edited.npz")
    np.savez(tmp_path / "cut.npz", **{**arrays, "robots": arrays["robots"][:, :1], "forces": arrays["forces"][:, :1]})
    with pytest.raises(RecordingError, match=r"cut.npz: corrupt recording \(its array robots is float32 of shape \(180, 1, 3\), where its 180 steps of 2 robots need"):
        Recording(tmp_path / "cut.npz")
