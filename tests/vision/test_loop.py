"""Vision in the loop (vision/loop.py): frames -> world states, staleness by time, not detected, resuming."""

from __future__ import annotations

import math

import numpy as np
import pytest
from conftest import camera

from pushlab.core.world import Box, Obstacle, WorldView
from pushlab.vision.cameras import CameraError, Frame
from pushlab.vision.detector import BlobDetector
from pushlab.vision.loop import NOT_DETECTED, OK, STALE, VisionLoop
from pushlab.vision.profile import CameraConfig
from pushlab.vision.tracking import ObstacleTracker
from pushlab.vision.virtual_camera import Scene

TIMING = CameraConfig(stale_after_s=0.5, give_up_after_s=3.0, open_timeout_s=1.0)


class Clock:
    def __init__(self):
        self.now = 0.0

    def __call__(self):
        return self.now


class ScriptedCamera:
    """Hands out the frames it is given; ``hold`` repeats the last (a camera that froze)."""

    name = "scripted"

    def __init__(self):
        self.frame = None

    def read(self):
        return self.frame


def _view(angle=0.2, x=300.0):
    return WorldView(950, 700, Box(x, 250.0, angle, 120, 80), 800, 580, (Obstacle(5, "removable", "square", 600, 300, 30),))


def _loop(profile, cam, clock):
    return VisionLoop(cam, BlobDetector(profile), ObstacleTracker(profile.tracking), arena=(950, 700), goal=(800, 580), timing=TIMING, clock=clock)


@pytest.fixture
def setup(profile):
    clock, cam = Clock(), ScriptedCamera()
    render = camera(profile, seed=1)
    return clock, cam, render, _loop(profile, cam, clock)


def test_fresh_frames_give_world_views_with_the_goal_and_tracked_ids(setup):
    clock, cam, render, loop = setup
    cam.frame = Frame(render.render(Scene(_view())), 0.0)
    view = loop()
    assert loop.status == OK and view is not None
    assert (view.box.x, view.box.y, view.box.angle) == (pytest.approx(300, abs=0.3), pytest.approx(250, abs=0.3), pytest.approx(0.2, abs=0.01))
    assert (view.goal_x, view.goal_y, view.arena_width) == (800, 580, 950)
    assert [(o.id, o.kind, o.shape) for o in view.obstacles] == [(0, "removable", "square")]
    assert view.obstacles[0].x == pytest.approx(600, abs=0.3)


def test_a_frozen_camera_goes_stale_then_resumes(setup):
    clock, cam, render, loop = setup
    cam.frame = Frame(render.render(Scene(_view())), 1.0)
    first = loop()
    clock.now = 0.4  # the same frame again (read() would still say True): within stale_after_s
    assert loop() is first and loop.status == OK
    clock.now = 0.6
    assert loop() is None and loop.status == STALE and "no fresh frame for 0.6 s" in loop.reason
    cam.frame = Frame(cam.frame.image.copy(), 1.0)  # new bytes, old stamp: still not fresh
    assert loop() is None
    cam.frame = Frame(render.render(Scene(_view(x=310.0))), 1.7)
    clock.now = 1.7
    view = loop()
    assert loop.status == OK and view.box.x == pytest.approx(310, abs=0.3)
    clock.now = 4.8  # longer than give_up_after_s without a world state
    with pytest.raises(CameraError, match=r"scripted: no world state for 3 s \(no fresh frame for 3.1 s\)"):
        loop()


def test_no_box_is_not_detected_never_an_old_pose(setup, profile):
    clock, cam, render, loop = setup
    cam.frame = Frame(render.render(Scene(_view())), 0.0)
    assert loop() is not None
    cam.frame = Frame(np.full((700, 950, 3), 200, np.uint8), 0.1)
    clock.now = 0.1
    assert loop() is None and loop.status == NOT_DETECTED and loop.reason == "no box visible"
    cam.frame = Frame(np.zeros((700, 950, 3), np.uint8), 0.2)
    clock.now = 0.2
    assert loop() is None and "all black" in loop.reason
    assert loop.frame is cam.frame.image and not loop.detections.ok  # what the console shows
    # Fresh frames without a box, for longer than give_up_after_s: the box is gone, the run ends.
    for k in range(3, 31):
        clock.now = 0.1 * k
        cam.frame = Frame(cam.frame.image, clock.now)
        loop()
    clock.now = 3.2
    cam.frame = Frame(cam.frame.image, clock.now)
    with pytest.raises(CameraError, match=r"no world state for 3 s \(the frame is all black"):
        loop()


def test_no_frame_at_all_is_stale_after_the_timeout(setup):
    clock, cam, render, loop = setup
    assert loop() is None and loop.status == NOT_DETECTED and loop.reason == "no frame yet"
    clock.now = 0.6
    assert loop() is None and loop.status == STALE


def test_box_angle_stays_continuous_through_90_degrees(setup):
    clock, cam, render, loop = setup
    angles = []
    for k, degrees in enumerate(range(60, 200, 20)):
        cam.frame = Frame(render.render(Scene(_view(angle=math.radians(degrees)))), float(k))
        clock.now = float(k)
        angles.append(math.degrees(loop().box.angle))
    assert angles == [pytest.approx(d, abs=0.3) for d in range(60, 200, 20)]  # not folded into (-90, 90]
