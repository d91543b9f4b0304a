"""Pixels -> world (vision/calibration.py): the whole-frame default, four-point calibration."""

from __future__ import annotations

import math

import numpy as np
import pytest

from pushlab.vision.calibration import Calibration, CalibrationError


def test_whole_frame_maps_the_frame_edges_onto_the_walls_with_y_flipped():
    cal = Calibration.whole_frame(950, 700, 950, 700)
    corners = cal.to_world([[-0.5, -0.5], [949.5, -0.5], [949.5, 699.5], [-0.5, 699.5]])
    np.testing.assert_allclose(corners, [[0, 700], [950, 700], [950, 0], [0, 0]], atol=1e-9)
    np.testing.assert_allclose(cal.to_world([[0, 0]]), [[0.5, 699.5]])  # the top-left pixel's centre
    assert cal.scale_at(400, 300) == pytest.approx(1.0)
    assert cal.to_plain() == [[1.0, 0.0, 0.5], [0.0, -1.0, 699.5], [0.0, 0.0, 1.0]]


def test_whole_frame_of_a_smaller_camera_scales():
    cal = Calibration.whole_frame(475, 350, 950, 700)
    np.testing.assert_allclose(cal.to_world([[237, 174.5]]), [[475, 350]])  # the frame centre
    assert cal.scale_at(10, 10) == pytest.approx(2.0)
    np.testing.assert_allclose(cal.to_pixels(cal.to_world([[12.25, 300.75]])), [[12.25, 300.75]], atol=1e-9)


def test_four_points_recover_a_perspective():
    truth = np.array([[1.1, 0.05, -20.0], [0.02, -0.95, 690.0], [1e-5, 2e-4, 1.0]])
    pixels = np.array([[30.0, 20.0], [900.0, 35.0], [880.0, 660.0], [50.0, 640.0]])
    world = Calibration(truth).to_world(pixels)
    cal = Calibration.from_points(pixels, world)
    np.testing.assert_allclose(cal.homography, truth / truth[2, 2], rtol=1e-5, atol=1e-7)
    np.testing.assert_allclose(cal.to_world([[400.0, 300.0]]), Calibration(truth).to_world([[400.0, 300.0]]), atol=1e-6)


@pytest.mark.parametrize("pixels, world, message", [
    ([[0, 0], [10, 0], [20, 0], [5, 9]], [[0, 0], [1, 0], [1, 1], [0, 1]], "three of the pixel points lie on one line"),
    ([[0, 0], [10, 0], [10, 10], [0, 10]], [[0, 0], [1, 1], [2, 2], [0, 1]], "three of the world points lie on one line"),
    ([[0, 0], [10, 0], [10, 10]], [[0, 0], [1, 0], [1, 1]], "needs 4 pixel points and 4 world points, got 3 and 3"),
    ([[0, 0], [10, 0], [10, 10], [0, float("nan")]], [[0, 0], [1, 0], [1, 1], [0, 1]], "must be finite"),
])
def test_bad_calibration_points_are_refused(pixels, world, message):
    with pytest.raises(CalibrationError, match=message):
        Calibration.from_points(pixels, world)


def test_a_singular_homography_is_refused():
    with pytest.raises(CalibrationError, match="singular"):
        Calibration([[1, 2, 3], [2, 4, 6], [0, 0, 1]])
    with pytest.raises(CalibrationError, match="3 x 3"):
        Calibration([[1, 0], [0, 1]])


def test_jacobian_and_scale_match_finite_differences_under_perspective():
    cal = Calibration([[1.1, 0.05, -20.0], [0.02, -0.95, 690.0], [1e-4, 3e-4, 1.0]])
    for u, v in ((10.0, 20.0), (500.0, 350.0), (900.0, 650.0)):
        e = 1e-4
        numeric = np.column_stack([(cal.to_world([[u + e, v]]) - cal.to_world([[u - e, v]]))[0] / (2 * e),
                                   (cal.to_world([[u, v + e]]) - cal.to_world([[u, v - e]]))[0] / (2 * e)])
        np.testing.assert_allclose(cal.jacobian(u, v), numeric, rtol=1e-5)
        assert cal.scale_at(u, v) == pytest.approx(math.sqrt(abs(np.linalg.det(numeric))), rel=1e-5)
    flat = Calibration.whole_frame(475, 350, 950, 700)
    np.testing.assert_allclose(flat.jacobian(3.0, 4.0), [[2.0, 0.0], [0.0, -2.0]])
