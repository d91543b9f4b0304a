"""`pushlab vision ...` and vision in the loop of `pushlab run`, in a subprocess."""

from __future__ import annotations

import csv
import dataclasses
import json
import math

import cv2
import numpy as np
import pytest
import yaml

from pushlab.core.world import Box, Obstacle, WorldView
from tests.app.cli.test_cli import TINY, assert_usage_error, run
from pushlab.vision.calibration import Calibration
from pushlab.vision.profile import DEFAULT_PROFILE, load_profile
from pushlab.vision.virtual_camera import Scene, VirtualCamera

VIEW = WorldView(950, 700, Box(420.5, 300.25, math.radians(33.0), 120, 80), 800, 580, (
    Obstacle(0, "fixed", "circle", 150, 550, 25), Obstacle(1, "removable", "square", 750, 200, 30, 0.3),
))
ROBOTS = ((480.0, 260.0, 5.0),)


def _camera(**options) -> VirtualCamera:
    profile = load_profile()
    config = dataclasses.replace(profile.virtual_camera, **options)
    return VirtualCamera(lambda: None, profile.markers, config, np.random.default_rng(0), clock=lambda: 0.0)


@pytest.fixture(scope="module")
def frame(tmp_path_factory):
    path = tmp_path_factory.mktemp("frames") / "frame.png"
    cv2.imwrite(str(path), _camera(noise_sigma=6, blur_sigma=1.0).render(Scene(VIEW, ROBOTS)))
    return path


def test_detect_json_in_world_units(frame):
    result = run("vision", "detect", str(frame), "--json")
    assert result.returncode == 0, result.stderr
    found = json.loads(result.stdout)
    box = found["box"]
    assert math.hypot(box["x"] - 420.5, box["y"] - 300.25) < 0.5 and abs(box["angle_deg"] - 33.0) < 0.5
    assert box["pixel"] == [pytest.approx(420.0, abs=0.5), pytest.approx(700 - 300.25 - 0.5, abs=0.5)]
    assert [(round(r["x"]), round(r["y"])) for r in found["robots"]] == [(480, 260)]
    kinds = sorted((o["kind"], o["shape"], round(o["size"])) for o in found["obstacles"])
    assert kinds == [("fixed", "circle", 25), ("removable", "square", 30)]
    assert result.stderr == ""


def test_detect_text_and_drawing(frame, tmp_path):
    out = tmp_path / "drawn.png"
    result = run("vision", "detect", str(frame), "--draw", str(out))
    assert result.returncode == 0, result.stderr
    lines = result.stdout.splitlines()
    assert lines[0].startswith("box") and "angle   33." in lines[0]
    assert sum(line.startswith("robot") for line in lines) == 1 and any(line.startswith("removable") for line in lines)
    drawn = cv2.imread(str(out))
    assert drawn.shape == (700, 950, 3) and not np.array_equal(drawn, cv2.imread(str(frame)))


def test_a_frame_without_a_box_exits_1_and_says_why(tmp_path):
    path = tmp_path / "floor.png"
    cv2.imwrite(str(path), np.full((700, 950, 3), 200, np.uint8))
    result = run("vision", "detect", str(path), "--json")
    assert result.returncode == 1
    assert json.loads(result.stdout)["detected"] is False
    assert result.stderr.strip() == f"not detected: {path}: no box visible"


@pytest.mark.parametrize("make, fragments", [
    (lambda d: d / "missing.png", ("missing.png: no such file",)),
    (lambda d: d, ("is a folder, not an image",)),
    (lambda d: (d / "notes.png").write_text("not an image") and d / "notes.png", ("notes.png: not an image OpenCV can read",)),
])
def test_unreadable_input_is_a_one_line_error(tmp_path, make, fragments):
    assert_usage_error(run("vision", "detect", str(make(tmp_path))), *fragments)


def test_bad_profile_and_options_are_one_line_errors(frame, tmp_path):
    bad = tmp_path / "profile.yaml"
    data = yaml.safe_load(DEFAULT_PROFILE.read_text())
    data["markers"]["box"]["hue"] = 3
    bad.write_text(yaml.safe_dump(data))
    assert_usage_error(run("vision", "detect", str(frame), "--config", str(bad)), "markers.box.hue: unknown key")
    assert_usage_error(run("vision", "detect", str(frame), "--draw", str(tmp_path / "x.gif")), "must end in .png")
    assert_usage_error(run("vision", "detect"), "the following arguments are required: IMAGE")
    assert_usage_error(run("vision"), "required: COMMAND")


def test_calibrate_from_four_points_then_detect_through_a_tilted_lens(tmp_path):
    cam = _camera(tilt_deg=10, noise_sigma=4, blur_sigma=0.8)
    tilted = tmp_path / "tilted.png"
    cv2.imwrite(str(tilted), cam.render(Scene(VIEW, ROBOTS)))
    # Without a calibration the tilted frame reads wrong ...
    plain = json.loads(run("vision", "detect", str(tilted), "--json").stdout)
    assert math.hypot(plain["box"]["x"] - 420.5, plain["box"]["y"] - 300.25) > 5
    # ... marking four points (here: where the camera sees four floor marks) fixes it.
    marks = [(100.0, 100.0), (850.0, 100.0), (850.0, 600.0), (100.0, 600.0)]
    pixels = Calibration(cam.calibration(950, 700).homography).to_pixels(marks)
    points = [f"--point={u:.3f},{v:.3f}={x:g},{y:g}" for (u, v), (x, y) in zip(pixels, marks)]
    printed = run("vision", "calibrate", *points)
    assert printed.returncode == 0, printed.stderr
    homography = yaml.safe_load(printed.stdout)["calibration"]["homography"]
    np.testing.assert_allclose(Calibration(homography).to_world(pixels), marks, atol=1e-3)
    profile = tmp_path / "calibrated.yaml"
    written = run("vision", "calibrate", *points, "--out", str(profile))
    assert written.returncode == 0 and f"calibration written to {profile}" in written.stdout
    fixed = json.loads(run("vision", "detect", str(tilted), "--json", "--config", str(profile)).stdout)
    assert math.hypot(fixed["box"]["x"] - 420.5, fixed["box"]["y"] - 300.25) < 1.0
    assert abs(fixed["box"]["angle_deg"] - 33.0) < 1.0
    assert_usage_error(run("vision", "calibrate", *points, "--out", str(profile)), "exists; use --force")


@pytest.mark.parametrize("points, fragments", [
    (["1,1=0,0", "9,1=9,0", "9,9=9,9"], ("give exactly four U,V=X,Y pairs, got 3",)),
    (["0,0=0,0", "5,0=5,0", "10,0=10,0", "3,8=3,8"], ("three of the pixel points lie on one line",)),
    (["0,0"], ("must be U,V=X,Y", "'0,0'")),
    (["0,0=nan,1"], ("must be finite numbers",)),
])
def test_calibrate_refuses_bad_points(points, fragments):
    assert_usage_error(run("vision", "calibrate", *[f"--point={p}" for p in points]), *fragments)


def test_watch_an_image_folder_and_a_camera_that_is_not_there(tmp_path, frame):
    folder = tmp_path / "frames"
    folder.mkdir()
    for name in ("1.png", "2.png"):
        (folder / name).write_bytes(frame.read_bytes())
    cv2.imwrite(str(folder / "3.png"), np.full((700, 950, 3), 200, np.uint8))
    result = run("vision", "watch", str(folder))  # to the end of the folder
    lines = [json.loads(line) for line in result.stdout.splitlines()]
    assert [(d["frame"], d["status"]) for d in lines] == [(1, "ok"), (2, "ok"), (3, "not detected")]
    assert lines[0]["box"]["angle_deg"] == pytest.approx(33.0, abs=0.5) and lines[2]["problem"] == "no box visible"
    assert result.returncode == 1  # the last frame had no box
    first = run("vision", "watch", str(folder), "--frames", "1")
    assert first.returncode == 0 and len(first.stdout.splitlines()) == 1
    assert_usage_error(run("vision", "watch", "7", "--frames", "1"), "camera '7': cannot be opened")
    assert_usage_error(run("vision", "watch", str(tmp_path / "none.mp4")), "no such device index, video file or stream URL")


# -- vision in the loop ---------------------------------------------------------------------------


def _config(tmp_path, vision: str, cap: int = 20):
    path = tmp_path / "vision.yaml"
    path.write_text(TINY.read_text().replace("step_cap: 5000", f"step_cap: {cap}") + vision)
    return path


def _run(config, out, seed="3"):
    return run("--config", str(config), "run", "--scenario", "paper-8b", "--rounds", "1", "--seed", seed, "--out", str(out))


def test_run_with_vision_in_the_loop_end_to_end(tmp_path):
    config = _config(tmp_path, "vision:\n  in_loop: true\n")
    assert run("check-config", str(config)).stdout == "ok\n"
    a = _run(config, tmp_path / "a")
    assert a.returncode == 0, a.stderr
    assert _run(config, tmp_path / "b").returncode == 0
    rows = list(csv.DictReader(open(tmp_path / "a" / "rounds.csv")))
    assert len(rows) == 1 and int(rows[0]["steps"]) == 20
    # same seed, same frames, same round
    assert (tmp_path / "a" / "rounds.csv").read_bytes() == (tmp_path / "b" / "rounds.csv").read_bytes()
    # the coordinator worked on what the camera saw: close to, not the same as, the ground truth
    truth = _run(_config(tmp_path, ""), tmp_path / "truth")
    assert truth.returncode == 0
    seen = float(rows[0]["total_reward"])
    exact = float(next(csv.DictReader(open(tmp_path / "truth" / "rounds.csv")))["total_reward"])
    assert seen != exact


def test_vision_section_errors_and_experiments(tmp_path):
    assert_usage_error(run("check-config", str(_config(tmp_path, "vision:\n  in_lop: true\n"))), "vision.in_lop: unknown key")
    assert_usage_error(run("check-config", str(_config(tmp_path, "vision:\n  profile: nowhere.yaml\n"))), "vision.profile", "no such file")
    config = _config(tmp_path, "vision:\n  in_loop: true\n")
    assert_usage_error(run("--config", str(config), "experiment", "paper", "--out", str(tmp_path / "x"), "--scale", "0.001"),
                       "vision.in_loop is for run and train")
    # a profile next to the config file is found from there
    (tmp_path / "mine.yaml").write_text(DEFAULT_PROFILE.read_text())
    assert run("check-config", str(_config(tmp_path, "vision:\n  in_loop: true\n  profile: mine.yaml\n"))).stdout == "ok\n"
