"""The blob detector (vision/detector.py): accuracy on virtual frames, ROIs, kinds, bad frames."""

from __future__ import annotations

import dataclasses
import math

import cv2
import numpy as np
import pytest
from conftest import camera

from pushlab.core.world import Box, Obstacle, WorldView
from pushlab.vision.accuracy import ANGLE_TOLERANCE_DEG, POSITION_TOLERANCE, random_scene, score
from pushlab.vision.detector import BlobDetector, merge_regions
from pushlab.vision.virtual_camera import Scene

SCENES = 12


def _view(*obstacles, box=Box(300.3, 222.7, math.radians(27.4), 120, 80)) -> WorldView:
    return WorldView(950, 700, box, 800, 580, tuple(obstacles))


def test_accuracy_on_noisy_blurred_frames_at_950_by_700(profile):
    """The accuracy aim (docs/vision.md): box within 1 unit and 1 degree, kinds always right, no missed or phantom blobs."""
    rng = np.random.default_rng(7)
    cam = camera(profile, seed=7, noise_sigma=8, blur_sigma=1.2)
    detector = BlobDetector(profile)
    worst_position = worst_angle = 0.0
    for _ in range(SCENES):
        scene = random_scene(rng)
        detections = detector.detect(cam.render(scene))
        s = score(scene, detections)
        assert detections.ok and s.kinds_right and s.missed == 0 and s.phantoms == 0, (s, detections.problem)
        worst_position, worst_angle = max(worst_position, s.position_error), max(worst_angle, s.angle_error_deg)
        b, t = detections.box, scene.view.box
        assert (b.width, b.height) == (pytest.approx(t.width, abs=1.0), pytest.approx(t.height, abs=1.0))
        for o in detections.obstacles:
            true = min(scene.view.obstacles, key=lambda q: math.hypot(q.x - o.x, q.y - o.y))
            assert o.shape == true.shape and o.confirmed
            assert o.size == pytest.approx(true.size, rel=0.06)
        for r in detections.robots:
            assert r.radius == pytest.approx(5.0, abs=0.6)
    assert worst_position <= POSITION_TOLERANCE and worst_angle <= ANGLE_TOLERANCE_DEG
    # far inside the budget: the coverage moments are exact to a small part of a pixel
    assert worst_position < 0.3 and worst_angle < 0.4


def test_box_angle_is_the_long_side_in_minus_90_to_90(profile):
    cam = camera(profile, noise_sigma=0, blur_sigma=0)
    for degrees, expected in ((0, 0), (45, 45), (90, 90), (135, -45), (-100, 80), (180, 0), (271, -89)):
        d = BlobDetector(profile).detect(cam.render(Scene(_view(box=Box(400, 350, math.radians(degrees), 120, 80)))))
        assert math.degrees(d.box.angle) == pytest.approx(expected, abs=0.15), degrees
        assert d.box.width > d.box.height


def test_roi_tracking_gives_the_whole_frame_result_and_finds_new_blobs(profile):
    rng = np.random.default_rng(3)
    cam = camera(profile, seed=3)
    tracked, full = BlobDetector(profile, roi_tracking=True), BlobDetector(profile, roi_tracking=False)
    scene = random_scene(rng)
    for step in range(5):
        view = scene.view
        # the box moves and turns a little, and at step 3 a new block appears
        box = dataclasses.replace(view.box, x=view.box.x + 4 * step, angle=view.box.angle + 0.02 * step)
        extra = (Obstacle(99, "removable", "square", 40.0, 40.0, 25.0),) if step >= 3 else ()
        moved = Scene(dataclasses.replace(view, box=box, obstacles=view.obstacles + extra), scene.robots)
        image = cam.render(moved)
        a, b = tracked.detect(image), full.detect(image)
        assert a == b  # same detections, to the last bit
        assert len(a.obstacles) == len(view.obstacles) + len(extra)
        area = sum((x1 - x0) * (y1 - y0) for x0, y0, x1, y1 in a.regions)
        assert area < 0.5 * 950 * 700  # it looked at well under half the frame


def test_colour_decides_the_kind_and_shape_confirms_it(profile):
    """A purple square and an orange disc contradict the convention: both reported unconfirmed,
    as fixed (nothing that might be a post is offered for sweeping)."""
    view = _view(
        Obstacle(0, "fixed", "circle", 600, 400, 25), Obstacle(1, "removable", "square", 700, 200, 30, 0.4),
        Obstacle(2, "fixed", "square", 150, 550, 30), Obstacle(3, "removable", "circle", 800, 600, 20),
    )
    d = BlobDetector(profile).detect(camera(profile).render(Scene(view)))
    found = {(round(o.x), round(o.y)): o for o in d.obstacles}
    assert (found[(600, 400)].kind, found[(600, 400)].shape, found[(600, 400)].confirmed) == ("fixed", "circle", True)
    assert (found[(700, 200)].kind, found[(700, 200)].shape, found[(700, 200)].confirmed) == ("removable", "square", True)
    assert found[(700, 200)].angle == pytest.approx(0.4, abs=0.03)
    assert (found[(150, 550)].kind, found[(150, 550)].shape, found[(150, 550)].confirmed) == ("fixed", "square", False)
    assert (found[(800, 600)].kind, found[(800, 600)].shape, found[(800, 600)].confirmed) == ("fixed", "circle", False)


def _two_boxes(profile):
    image = camera(profile).render(Scene(_view()))
    cv2.rectangle(image, (640, 160), (760, 240), profile.markers.box.paint_bgr, -1)
    return image


@pytest.mark.parametrize("make, problem", [
    (lambda p: np.zeros((0, 0, 3), np.uint8), "empty frame"),
    (lambda p: None, "not an image (got NoneType)"),
    (lambda p: [[1, 2, 3]], "not an image (got list)"),
    (lambda p: np.zeros((700, 950, 3), np.float32), "frames must be 8-bit (uint8), got float32"),
    (lambda p: np.zeros((700, 950), np.uint8) + 128, "frames must be colour (height x width x 3, BGR), got shape (700, 950)"),
    (lambda p: np.zeros((700, 950, 4), np.uint8) + 128, "got shape (700, 950, 4)"),
    (lambda p: np.full((700, 950, 3), 5, np.uint8), "all black"),
    (lambda p: np.full((700, 950, 3), 200, np.uint8), "no box visible"),
    (_two_boxes, "2 boxes visible, expected one"),
])
def test_bad_frames_give_a_problem_and_no_pose(profile, make, problem):
    for roi in (True, False):
        d = BlobDetector(profile, roi_tracking=roi).detect(make(profile))
        assert not d.ok and problem in d.problem and d.box is None
        assert d.to_json()["detected"] is False and d.to_json()["box"] is None


def test_hue_ranges_may_wrap_through_red(profile):
    red = dataclasses.replace(profile.markers.box, hsv_low=(170, 90, 40), hsv_high=(10, 255, 255), paint_bgr=(40, 40, 210))
    wrapped = dataclasses.replace(profile, markers=dataclasses.replace(profile.markers, box=red))
    cam = camera(wrapped)
    for bgr in ((40, 40, 210), (60, 20, 200), (20, 60, 200)):  # hue 0, just below 180, just above 0
        painted = dataclasses.replace(wrapped, markers=dataclasses.replace(wrapped.markers, box=dataclasses.replace(red, paint_bgr=bgr)))
        cam.markers = painted.markers
        d = BlobDetector(wrapped).detect(cam.render(Scene(_view())))
        assert d.ok and d.box.x == pytest.approx(300.3, abs=0.3), bgr


def test_json_reports_world_units_and_pixels(profile):
    d = BlobDetector(profile).detect(camera(profile).render(Scene(_view(Obstacle(0, "fixed", "circle", 600, 400, 25)), ((365.0, 240.0, 5.0),))))
    j = d.to_json()
    assert set(j) == {"detected", "problem", "box", "robots", "obstacles"}
    assert j["box"]["x"] == pytest.approx(300.3, abs=0.3) and j["box"]["angle_deg"] == pytest.approx(27.4, abs=0.3)
    assert j["box"]["pixel"] == [pytest.approx(299.8, abs=0.3), pytest.approx(700 - 222.7 - 0.5, abs=0.3)]
    assert j["robots"][0]["x"] == pytest.approx(365, abs=0.3)
    assert j["obstacles"][0]["kind"] == "fixed" and j["obstacles"][0]["size"] == pytest.approx(25, abs=0.5)


def test_merged_regions_do_not_overlap_and_keep_their_classes():
    a, b, c = frozenset({"box"}), frozenset({"robot"}), frozenset({"fixed"})
    regions = merge_regions([((0, 0, 10, 10), a), ((5, 5, 20, 20), b), ((30, 30, 40, 40), c), ((19, 0, 31, 2), a)])
    assert regions == [((0, 0, 31, 20), a | b), ((30, 30, 40, 40), c)]
    assert merge_regions(regions + [((25, 15, 35, 35), a)]) == [((0, 0, 40, 40), a | b | c)]
    touching = [((0, 0, 10, 10), a), ((10, 0, 20, 10), b)]
    assert merge_regions(touching) == touching  # touching is not overlapping
