"""A recording is checked once, in ``RecordedRun``: the console's replay (``Recording``) and the
films (``Replay``) refuse the same damaged contents in the same line, and `pushlab replay
--gif` says so with exit 2, writing nothing."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from pushlab.app.cli import main
from pushlab.app.console.replay import Recording
from pushlab.app.replay_video import Replay
from pushlab.robots.recording import RecordingError
from tests.app.test_replay_video import STEPS, recording  # noqa: F401 - the recording fixture, shared



@pytest.fixture(scope="module")
def arrays(recording) -> dict[str, np.ndarray]:
    with np.load(recording) as archive:
        return {name: archive[name] for name in archive.files}


def changed(arrays: dict[str, np.ndarray], name: str, edit) -> np.ndarray:
    array = arrays[name].copy()
    edit(array)
    return array


def swapped_steps(step: np.ndarray) -> None:
    step[[10, 11]] = step[[11, 10]]


# The damage, as (array, edit in place), and what the refusal says after "corrupt recording (".
DAMAGED = {
    "a chosen action out of range": ("chosen", lambda a: a.__setitem__((5, 0), 99), "an action outside the 26 its robots have (0 to 25)"),
    "a negative executed action": ("actions", lambda a: a.__setitem__((3, 1), -1), "an action outside the 26 its robots have"),
    "a state beyond the config's": ("state", lambda a: a.__setitem__(0, 10**9), "a state outside the config's"),
    "mechanism 2": ("mechanism", lambda a: a.__setitem__(7, 2), "a mechanism other than 0 RL, 1 GA"),
    "removable flag 5": ("removable", lambda a: a.__setitem__(7, 5), "or a removable flag other than 0 or 1"),
    "a negative obstacle size": ("obstacles", lambda a: a.__setitem__((0, 6), -5), "an obstacle whose id, kind"),
    "a NaN obstacle size": ("obstacles", lambda a: a.__setitem__((0, 6), np.nan), "that is not a finite number"),
    "an obstacle of kind 3": ("obstacles", lambda a: a.__setitem__((4, 1), 3), "an obstacle whose id, kind (0 fixed, 1 removable)"),
    "an infinite reward": ("reward", lambda a: a.__setitem__(2, np.inf), "that is not a finite number"),
    "obstacle rows beyond the obstacles": ("obstacle_start", lambda a: a.__setitem__(-1, a[-1] + 1), "obstacle rows that do not follow"),
    "a write beyond its segment's rows": ("q_row", lambda a: a.__setitem__(0, STEPS + 5), "a table write at a row outside its segment"),
    "a write to an entry outside its block": ("q_entry", lambda a: a.__setitem__(0, 10**6), "a table write to an entry outside"),
    "a write to table 9": ("q_table", lambda a: a.__setitem__(0, 9), "a table write to a segment, table or state that is not there"),
    "a write to segment 3": ("q_segment", lambda a: a.__setitem__(0, 3), "a table write to a segment, table or state"),
    "a write to a state beyond the config's": ("q_state", lambda a: a.__setitem__(0, -4), "a table write to a segment, table or state"),
    "steps going backwards": ("step", swapped_steps, "steps that are negative or do not go forwards within their round"),
    "rounds going backwards": ("round", lambda a: a.__setitem__(slice(0, 20), 1), "rounds that are negative or go backwards"),
    "a segment from a base not stored": ("segment_base", lambda a: a.__setitem__(0, 4), "a segment whose tables start from no stored base"),
    "a segment starting at row 3": ("segment_first_row", lambda a: a.__setitem__(0, 3), "segments that do not start at row 0"),
    "a base's state beyond the config's": ("base0_0_states", lambda a: a.__setitem__(-1, 10**9), "its base 0's table 0 has a state outside"),
}


@pytest.fixture(params=list(DAMAGED), ids=list(DAMAGED))
def damaged(request, arrays, tmp_path) -> tuple[Path, str]:
    name, edit, reason = DAMAGED[request.param]
    path = tmp_path / "damaged.npz"
    np.savez(path, **{**arrays, name: changed(arrays, name, edit)})
    return path, reason


def test_the_console_and_the_films_read_the_recording(recording):
    console, film = Recording(recording), Replay(recording)
    assert console.rows == film.rows == STEPS and console.learner.actions.size == 26
    assert list(console.round_first) == list(film.round_first) == [0]


def test_the_console_and_the_films_refuse_the_same_damage(damaged):
    path, reason = damaged
    lines = []
    for kind in (Recording, Replay):
        with pytest.raises(RecordingError) as refused:
            kind(path)
        lines.append(str(refused.value))
    assert lines[0] == lines[1]
    assert lines[0].startswith(f"{path}: corrupt recording (") and reason in lines[0], lines[0]


def test_a_block_of_another_shape_in_a_base_is_refused(arrays, tmp_path):
    path = tmp_path / "block.npz"
    np.savez(path, **{**arrays, "base0_0_values": np.ascontiguousarray(arrays["base0_0_values"][:, :1])})
    for kind in (Recording, Replay):
        with pytest.raises(RecordingError, match=r"block.npz: corrupt recording \(its base 0's table 0: shape \(\d+, 1\), expected \(\d+, 26\)\)"):
            kind(path)


def test_a_film_of_a_damaged_recording_is_exit_2_one_line_and_no_file(arrays, tmp_path, capsys):
    path = tmp_path / "bad.npz"
    np.savez(path, **{**arrays, "chosen": changed(arrays, "chosen", lambda a: a.__setitem__((5, 0), 99))})
    assert main(["replay", str(path), "--gif", str(tmp_path / "o.gif"), "--mp4", str(tmp_path / "o.mp4")]) == 2
    err = capsys.readouterr().err
    assert err == f"error: {path}: corrupt recording (an action outside the 26 its robots have (0 to 25))\n"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["bad.npz"]


@pytest.mark.parametrize("option", ["--to", "--from"])
def test_a_row_far_beyond_the_recording_names_its_last_step(recording, tmp_path, capsys, option):
    assert main(["replay", str(recording), "--gif", str(tmp_path / "o.gif"), option, "1000000000000"]) == 2
    err = capsys.readouterr().err
    expected = f"error: {option} 1000000000000: beyond the recording, whose last step is row {STEPS - 1} ({recording} holds {STEPS} steps, from row 0)\n"
    assert err == expected
    assert list(tmp_path.iterdir()) == []
