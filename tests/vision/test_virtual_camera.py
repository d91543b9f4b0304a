"""The virtual camera (vision/virtual_camera.py): area-true markers, degradations, same seed same frame."""

from __future__ import annotations

import math

import cv2
import numpy as np
import pytest
from conftest import camera

from pushlab.core.world import Box, Obstacle, WorldView
from pushlab.vision.virtual_camera import Scene


def _scene(angle=0.0, x=300.0, y=200.0, robots=((365.0, 200.0, 5.0),)) -> Scene:
    view = WorldView(950, 700, Box(x, y, angle, 120, 80), 800, 580, (Obstacle(0, "fixed", "circle", 600, 400, 30), Obstacle(1, "removable", "square", 700, 200, 30)))
    return Scene(view, robots)


def _coverage(image, bgr, floor):
    """How much of each pixel a colour covers, from the mix image = a colour + (1 - a) floor."""
    c, f = np.array(bgr, float), np.array(floor, float)
    return np.clip(((image.astype(float) - f) @ (c - f)) / ((c - f) @ (c - f)), 0, 1)


def test_markers_are_painted_with_their_true_areas(profile):
    m = profile.markers
    image = camera(profile, noise_sigma=0, blur_sigma=0).render(_scene(angle=0.3, x=300.37, y=200.81, robots=((100.0, 100.0, 5.0),)))
    box = _coverage(image[400:600, 200:400], m.box.paint_bgr, m.floor_bgr).sum()
    robot = _coverage(image[590:610, 90:110], m.robot.paint_bgr, m.floor_bgr).sum()
    post = _coverage(image[230:370, 530:670], m.fixed.paint_bgr, m.floor_bgr).sum()
    block = _coverage(image[460:540, 660:740], m.removable.paint_bgr, m.floor_bgr).sum()
    assert box == pytest.approx(120 * 80, rel=2e-3)
    assert post == pytest.approx(math.pi * 30**2, rel=2e-3)
    assert block == pytest.approx(30 * 30, rel=2e-3)
    assert robot == pytest.approx(math.pi * 5**2, rel=1e-2)
    assert tuple(image[5, 5]) == tuple(m.floor_bgr)
    # y is flipped: the post at world y = 400 is at row 700 - 400 - 0.5
    assert tuple(image[299, 599]) == tuple(m.fixed.paint_bgr)


def test_same_generator_same_frame_other_seed_other_noise(profile):
    scene = _scene()
    a, b = camera(profile, seed=3).render(scene), camera(profile, seed=3).render(scene)
    c = camera(profile, seed=4).render(scene)
    assert np.array_equal(a, b)
    assert not np.array_equal(a, c)
    # The noise is what its sigma says, on the flat floor.
    floor = camera(profile, seed=3, noise_sigma=8, blur_sigma=0).render(scene)[600:690, 10:900].astype(float)
    assert floor.std() == pytest.approx(8, rel=0.05)
    # Consecutive frames of one camera differ by their noise only.
    cam = camera(profile, seed=3)
    first, second = cam.render(scene), cam.render(scene)
    assert not np.array_equal(first, second)
    assert np.abs(first.astype(int) - second.astype(int)).mean() < 10


def test_lighting_gain_and_gradient(profile):
    scene = _scene()
    dark = camera(profile, gain=0.5, noise_sigma=0, blur_sigma=0).render(scene)
    assert tuple(dark[5, 5]) == tuple(round(0.5 * v) for v in profile.markers.floor_bgr)
    ramp = camera(profile, gradient=0.5, noise_sigma=0, blur_sigma=0).render(scene)
    assert ramp[5, 0, 0] == 200 and ramp[5, 949, 0] == 100


def test_blur_softens_edges(profile):
    sharp = camera(profile, noise_sigma=0, blur_sigma=0).render(_scene())
    soft = camera(profile, noise_sigma=0, blur_sigma=2).render(_scene())
    edge = (slice(480, 520), slice(230, 250))  # the box's left side
    assert np.abs(np.diff(soft[edge].astype(int), axis=1)).max() < np.abs(np.diff(sharp[edge].astype(int), axis=1)).max() / 2


def test_tilted_camera_reports_its_true_calibration(profile):
    cam = camera(profile, tilt_deg=12, noise_sigma=0, blur_sigma=0)
    image = cam.render(_scene())
    cal = cam.calibration(950, 700)
    # The post's centre, as seen, is where the camera's calibration puts world (600, 400).
    u, v = cal.to_pixels([[600, 400]])[0]
    assert tuple(image[round(v), round(u)]) == tuple(profile.markers.fixed.paint_bgr)
    # ... which is not where the untilted camera had it.
    assert math.hypot(u - 599.5, v - 299.5) > 20
    # What the camera sees beyond the arena's edge is dark and unsaturated.
    corner = cv2.cvtColor(image[:3, :3], cv2.COLOR_BGR2HSV)
    assert corner[..., 1].max() < 30
