"""`pushlab replay FILE --gif/--mp4`: one frame per recorded step, the box where the recording
has it, the same bytes every time, and bad input refused in one line with no file left."""

from __future__ import annotations

import errno
import json
from pathlib import Path

import cv2
import numpy as np
import pytest
from PIL import Image

from pushlab.app.config import AppConfig, load_app_config
from pushlab.app.console.scene import GOAL, WALL
from pushlab.app.replay_video import Replay, write_videos
from pushlab.core.errors import InputError
from pushlab.core.schema import build, to_plain
from pushlab.robots.recording import load_recording
from pushlab.robots.scenario import Scenario, load_scenario
from pushlab.vision.calibration import Calibration
from pushlab.vision.profile import load_profile
from tests.app.cli.test_cli import TINY, assert_usage_error, run

STEPS = 40
BOX = load_profile().markers.box


@pytest.fixture(scope="module")
def recording(tmp_path_factory) -> Path:
    """40 steps of paper-8b from the shipped trained tables: the box moves from the first step."""
    folder = tmp_path_factory.mktemp("recording")
    path = folder / "R.npz"
    result = run(
        "run", "--scenario", "paper-8b", "--rounds", "1", "--seed", "1", "--kb", "paper-8b-sequential",
        "--set", f"rounds.step_cap={STEPS}", "--record", str(path), "--out", str(folder / "out"),
    )  # fmt: skip
    assert result.returncode == 0, result.stderr
    return path


def box_centre(rgb: np.ndarray) -> np.ndarray:
    """The pixel centroid of the box's colour in an RGB frame."""
    hsv = cv2.cvtColor(np.ascontiguousarray(rgb[..., ::-1]), cv2.COLOR_BGR2HSV)
    mask = cv2.inRange(hsv, np.array(BOX.hsv_low), np.array(BOX.hsv_high))
    m = cv2.moments(mask, binaryImage=True)
    assert m["m00"] > 5000, "no box in the frame"  # the 120 x 80 box covers 9600 pixels
    return np.array([m["m10"] / m["m00"], m["m01"] / m["m00"]])


def gif_frames(path: Path) -> list[np.ndarray]:
    with Image.open(path) as gif:
        frames = []
        for k in range(gif.n_frames):
            gif.seek(k)
            assert gif.info["duration"] == 100  # 10 fps
            frames.append(np.asarray(gif.convert("RGB")))
    return frames


def mp4_frames(path: Path) -> list[np.ndarray]:
    capture = cv2.VideoCapture(str(path))
    frames = []
    while True:
        ok, frame = capture.read()
        if not ok:
            break
        frames.append(frame[..., ::-1])
    capture.release()
    return frames


def recorded_pixels(recording: Path, rows: list[int]) -> np.ndarray:
    _, arrays, _ = load_recording(recording)
    return Calibration.whole_frame(950, 700, 950, 700).to_pixels(arrays["box"][rows, :2].astype(float))


def test_a_gif_has_a_frame_per_step_with_the_box_where_it_was(recording, tmp_path):
    out = tmp_path / "first.gif"
    result = run("replay", str(recording), "--gif", str(out), "--from", "0", "--to", "19")
    assert (result.returncode, result.stderr) == (0, "")
    assert result.stdout == f"20 frames at 10 fps, rows 0 to 19 (round 0 step 0 to round 0 step 19): {out}\n"
    frames = gif_frames(out)
    assert len(frames) == 20 and frames[0].shape == (700, 950, 3)
    seen = np.array([box_centre(frames[0]), box_centre(frames[-1])])
    expected = recorded_pixels(recording, [0, 19])
    assert np.linalg.norm(expected[1] - expected[0]) > 50  # the box travels
    np.testing.assert_allclose(seen, expected, atol=2.0)


def test_an_mp4_has_a_frame_per_step(recording, tmp_path):
    out = tmp_path / "later.mp4"
    result = run("replay", str(recording), "--mp4", str(out), "--from", "15", "--fps", "25")
    assert (result.returncode, result.stderr) == (0, "")
    assert result.stdout == f"25 frames at 25 fps, rows 15 to 39 (round 0 step 15 to round 0 step 39): {out}\n"
    frames = mp4_frames(out)
    assert len(frames) == STEPS - 15 and frames[0].shape == (700, 950, 3)
    assert cv2.VideoCapture(str(out)).get(cv2.CAP_PROP_FPS) == 25
    np.testing.assert_allclose([box_centre(frames[0]), box_centre(frames[-1])], recorded_pixels(recording, [15, 39]), atol=3.0)


def test_the_same_recording_gives_the_same_bytes(recording, tmp_path):
    made = []
    for name in ("a", "b"):
        result = run("replay", str(recording), "--gif", str(tmp_path / f"{name}.gif"), "--mp4", str(tmp_path / f"{name}.mp4"))
        assert result.returncode == 0, result.stderr
        assert result.stdout.startswith(f"{STEPS} frames at 10 fps, rows 0 to {STEPS - 1} ")
        made.append([(tmp_path / f"{name}.{kind}").read_bytes() for kind in ("gif", "mp4")])
    assert made[0] == made[1]
    assert len(gif_frames(tmp_path / "a.gif")) == len(mp4_frames(tmp_path / "a.mp4")) == STEPS


def test_steps_are_counted_within_their_round(tmp_path):
    """In training the learner's step count goes on from round to round; the recording, the
    caption and the summary count from 0 in each round."""
    record = tmp_path / "T.npz"
    result = run(
        "train", "--config", str(TINY), "--scenario", "paper-8b", "--rounds", "2", "--set", "rounds.step_cap=15",
        "--record", str(record), "--out", str(tmp_path / "out"),
    )  # fmt: skip
    assert result.returncode == 0, result.stderr
    _, arrays, _ = load_recording(record)
    assert list(arrays["round"]) == [0] * 15 + [1] * 15 and list(arrays["step"]) == [*range(15), *range(15)]
    result = run("replay", str(record), "--gif", str(tmp_path / "t.gif"), "--from", "10", "--to", "20")
    assert result.stdout == f"11 frames at 10 fps, rows 10 to 20 (round 0 step 10 to round 1 step 5): {tmp_path / 't.gif'}\n"
    assert Replay(record).where(15) == "round 1 step 0"


def test_the_camera_renders_the_recorded_scene_clean(recording):
    """Without degradations the camera's frame holds the box exactly where the recording has it
    (the overlay is drawn on each frame after the camera made it), and two renders are the same."""
    replay = Replay(recording)
    scene = replay.scene(30)
    frame = replay.camera.render(scene)
    np.testing.assert_array_equal(frame, replay.camera.render(scene))
    np.testing.assert_allclose(box_centre(frame[..., ::-1]), recorded_pixels(recording, [30])[0], atol=0.5)
    _, arrays, _ = load_recording(recording)
    assert [(o.x, o.y) for o in scene.view.obstacles] == [tuple(map(float, row[3:5])) for row in arrays["obstacles"][arrays["obstacle_start"][30] : arrays["obstacle_start"][31]]]
    assert scene.robots == tuple((float(x), float(y), 5.0) for x, y, _ in arrays["robots"][30])


@pytest.mark.parametrize("scenario", ["paper-8b", "testbed"])
def test_a_header_rebuilds_to_the_config_and_scenario_that_ran(scenario):
    """What ``to_plain`` writes into the header, ``from_plain`` reads back as it was (an arm's
    reach and a circle's missing size included)."""
    config, shipped = load_app_config(TINY), load_scenario(scenario)
    assert build(AppConfig, to_plain(config)) == config
    assert build(Scenario, to_plain(shipped)) == shipped


def damaged(recording: Path, folder: Path, **replaced) -> Path:
    """A copy of ``recording`` with some arrays replaced (``header`` as a dict)."""
    with np.load(recording) as archive:
        arrays = {name: archive[name] for name in archive.files}
    for name, value in replaced.items():
        arrays[name] = np.frombuffer(json.dumps(value).encode(), np.uint8) if name == "header" else value
    path = folder / "damaged.npz"
    np.savez_compressed(path, **arrays)
    return path


def truncated(recording: Path, folder: Path) -> Path:
    path = folder / "half.npz"
    path.write_bytes(recording.read_bytes()[:2000])
    return path


def foreign(recording: Path, folder: Path) -> Path:
    path = folder / "weights.npz"
    np.savez(path, weights=np.zeros(3))
    return path


def bad_scenario(recording: Path, folder: Path) -> Path:
    header, _, _ = load_recording(recording)
    header["scenario"]["box"]["width"] = -1
    return damaged(recording, folder, header=header)


def three_robots(recording: Path, folder: Path) -> Path:
    return damaged(recording, folder, robots=np.zeros((STEPS, 3, 3), np.float32))


def same(recording: Path, folder: Path) -> Path:
    return recording


BAD = {
    "truncated": (truncated, [], "half.npz: corrupt or truncated recording"),
    "foreign": (foreign, [], "weights.npz is not a PushLab recording: make one with pushlab run --record FILE or the console's Record button"),
    "damaged header": (bad_scenario, [], "damaged.npz (its scenario): box.width: must be > 0, got -1"),
    "arrays unlike the scenario": (three_robots, [], f"damaged.npz: corrupt recording (its array robots is float32 of shape ({STEPS}, 3, 3), where its {STEPS} steps of 2 robots need"),
    "--to beyond": (same, ["--to", str(STEPS)], f"--to {STEPS}: beyond the recording, whose last step is row {STEPS - 1} ({{recording}} holds {STEPS} steps, from row 0)"),
    "--from beyond": (same, ["--from", "1000"], f"--from 1000: beyond the recording, whose last step is row {STEPS - 1}"),
    "--from after --to": (same, ["--from", "30", "--to", "10"], "--from 30 is after --to 10"),
    "negative --from": (same, ["--from", "-1"], "--from: must be at least 0, got -1"),
    "zero fps": (same, ["--fps", "0"], "--fps: must be in [0.1, 50], got 0"),
    "absurd fps": (same, ["--fps", "1e6"], "--fps: must be in [0.1, 50], got 1e+06"),
    "nan fps": (same, ["--fps", "nan"], "--fps: must be in [0.1, 50], got nan"),
}


@pytest.mark.parametrize("case", BAD, ids=list(BAD))
def test_bad_input_is_one_line_and_leaves_no_file(recording, tmp_path, case):
    make, options, fragment = BAD[case]
    source = make(recording, tmp_path)
    before = sorted(tmp_path.iterdir())
    line = assert_usage_error(run("replay", str(source), "--gif", str(tmp_path / "o.gif"), "--mp4", str(tmp_path / "o.mp4"), *options))
    assert fragment.format(recording=recording) in line
    assert sorted(tmp_path.iterdir()) == before


@pytest.mark.parametrize(
    ("option", "target", "fragment"),
    [
        ("--gif", "missing/o.gif", "missing/o.gif: its folder"),
        ("--mp4", "missing/o.mp4", "does not exist"),
        ("--gif", "folder.gif", "folder.gif: is a folder, not a file"),
        ("--gif", "o.png", "--gif {tmp}/o.png: must end in .gif"),
        ("--mp4", "o.avi", "must end in .mp4"),
    ],
)
def test_a_bad_output_is_one_line_and_leaves_no_file(recording, tmp_path, option, target, fragment):
    (tmp_path / "folder.gif").mkdir()
    before = sorted(tmp_path.iterdir())
    line = assert_usage_error(run("replay", str(recording), option, str(tmp_path / target)))
    assert fragment.format(tmp=tmp_path) in line
    assert sorted(tmp_path.iterdir()) == before


def test_the_range_and_rate_are_for_a_film(recording):
    for option in (["--from", "3"], ["--to", "9"], ["--fps", "5"]):
        assert_usage_error(run("replay", str(recording), *option), f"{option[0]}: is for --gif and --mp4")


def test_an_mp4_writer_that_cannot_open_leaves_neither_file(recording, tmp_path, monkeypatch):
    class Closed:
        def __init__(self, *args):
            pass

        def isOpened(self):
            return False

    monkeypatch.setattr(cv2, "VideoWriter", Closed)
    with pytest.raises(InputError, match=r"o\.mp4: OpenCV cannot write an MP4 video here"):
        write_videos(Replay(recording), range(5), 10.0, gif=tmp_path / "o.gif", mp4=tmp_path / "o.mp4")
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize(
    ("failure", "raised"), [(KeyboardInterrupt(), KeyboardInterrupt), (OSError(errno.ENOSPC, "No space left on device"), InputError)], ids=["ctrl-c", "disk-full"]
)
def test_a_render_that_fails_half_way_leaves_no_file_and_no_scratch(recording, tmp_path, monkeypatch, failure, raised):
    scratch = tmp_path / "scratch"
    scratch.mkdir()
    monkeypatch.setattr("tempfile.tempdir", str(scratch))
    replay = Replay(recording)
    real = replay.frame

    def frame(row):
        if row == 7:
            raise failure
        return real(row)

    replay.frame = frame
    with pytest.raises(raised) as caught:
        write_videos(replay, range(20), 10.0, gif=tmp_path / "o.gif", mp4=tmp_path / "o.mp4")
    if raised is InputError:
        assert str(caught.value).startswith(f"cannot write the films in {scratch}/") and str(caught.value).endswith("(No space left on device)")
    assert list(tmp_path.iterdir()) == [scratch] and list(scratch.iterdir()) == []


def colour_mask(frame_bgr: np.ndarray, rgb: tuple[int, int, int], tolerance: int = 20) -> np.ndarray:
    return np.all(np.abs(frame_bgr.astype(int) - np.array(rgb[::-1])) <= tolerance, axis=-1)


def test_the_film_draws_the_goal_in_the_consoles_colour_and_the_arenas_walls(recording):
    replay = Replay(recording)
    frame = replay.frame(0)
    w = frame.shape[1]
    goal = replay.scenario.goal
    gx, gy = Calibration.whole_frame(950, 700, 950, 700).to_pixels([[goal.x, goal.y]])[0]
    ys, xs = np.nonzero(colour_mask(frame, GOAL))
    assert xs.size > 200  # the ring, the cross and the word
    near = np.hypot(xs - gx, ys - gy) < goal.tolerance + 60  # the ring's radius, and the word beside it
    assert near.all(), (xs[~near], ys[~near])
    assert not colour_mask(frame, (210, 40, 40)).any()  # the old red goal is gone
    walls = colour_mask(frame, WALL, tolerance=10)
    top = walls[:3, w // 2 :]  # right of the caption's banner, which is see-through
    for edge in (top, walls[-3:, :], walls[:, :3], walls[:, -3:]):
        assert edge.mean() > 0.9, edge.mean()  # each wall along its edge (a robot or the box may cover a little)
    assert walls[10:-10, 10:-10].mean() < 0.01  # and the inside is floor
