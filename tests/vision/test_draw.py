"""Detections drawn for the console (vision/draw.py)."""

from __future__ import annotations

import math

import numpy as np
from conftest import camera

from pushlab.core.world import Box, Obstacle, WorldView
from pushlab.vision.detector import BlobDetector, Detections
from pushlab.vision.draw import BOX_BGR, REMOVABLE_BGR, UNCONFIRMED_BGR, draw_detections
from pushlab.vision.virtual_camera import Scene


def test_outlines_are_drawn_on_a_copy(profile):
    view = WorldView(950, 700, Box(300, 250, math.radians(20), 120, 80), 800, 580, (Obstacle(0, "removable", "square", 600, 300, 30),))
    frame = camera(profile, noise_sigma=0, blur_sigma=0).render(Scene(view, ((370.0, 275.0, 5.0),)))
    before = frame.copy()
    detections = BlobDetector(profile).detect(frame)
    out = draw_detections(frame, detections)
    assert np.array_equal(frame, before) and out.shape == frame.shape and out.dtype == np.uint8
    # the box's outline runs through its corners' pixels, in the box colour
    u, v = detections.box.outline_px[0]
    patch = out[round(v) - 2 : round(v) + 3, round(u) - 2 : round(u) + 3].reshape(-1, 3)
    assert any(tuple(p) == BOX_BGR for p in patch)
    # the block's outline in its colour; the floor far from everything untouched
    u, v = detections.obstacles[0].outline_px[0]
    patch = out[round(v) - 2 : round(v) + 3, round(u) - 2 : round(u) + 3].reshape(-1, 3)
    assert any(tuple(p) == REMOVABLE_BGR for p in patch)
    assert np.array_equal(out[650:700, 800:950], frame[650:700, 800:950])


def test_a_problem_is_written_on_the_frame_and_bad_frames_do_not_break_it():
    grey = np.full((120, 400, 3), 200, np.uint8)
    out = draw_detections(grey, Detections(None, problem="no box visible"))
    assert (out[5:30, :250] == UNCONFIRMED_BGR).all(axis=2).any()
    assert np.array_equal(draw_detections(grey, None), grey)
    assert draw_detections(np.zeros((0, 0, 3), np.uint8), Detections(None, problem="empty frame")).size == 0
    assert draw_detections(np.zeros((10, 10), np.uint8), Detections(None, problem="x")).shape == (10, 10, 3)
