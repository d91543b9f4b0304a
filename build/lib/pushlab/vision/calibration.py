"""Pixels -> world units through a homography (docs/vision.md).

Pixel (u, v): column and row of a pixel's centre, v growing downwards. World (x, y): units,
y up, origin at the arena's bottom-left corner (docs/scenarios.md). The default maps the whole frame onto
the arena: the frame's outer edges (u = -0.5 and u = W - 0.5, likewise v) are the walls.
"""

from __future__ import annotations

import math

import cv2
import numpy as np


class CalibrationError(ValueError):
    """Calibration points or a homography that cannot map pixels to the floor."""


class Calibration:
    """A homography H: world ~ H (u, v, 1)."""

    def __init__(self, homography):
        h = np.asarray(homography, dtype=float)
        if h.shape != (3, 3) or not np.all(np.isfinite(h)):
            raise CalibrationError(f"a homography is 3 x 3 finite numbers, got shape {h.shape}")
        if abs(np.linalg.det(h)) < 1e-12 * max(1.0, float(np.abs(h).max()) ** 3):
            raise CalibrationError("the homography is singular: it does not map the frame onto a floor")
        self.homography = h / h[2, 2] if abs(h[2, 2]) > 1e-12 else h
        self.inverse = np.linalg.inv(self.homography)
        h = self.homography
        self._affine = h[:2, :2].copy() if h[2, 0] == 0 and h[2, 1] == 0 else None  # no perspective: one Jacobian everywhere

    @classmethod
    def whole_frame(cls, frame_width: int, frame_height: int, arena_width: float, arena_height: float) -> Calibration:
        """The default: the frame is the arena, y flipped."""
        sx, sy = arena_width / frame_width, arena_height / frame_height
        # x = (u + 0.5) sx;  y = H_arena - (v + 0.5) sy
        return cls([[sx, 0.0, 0.5 * sx], [0.0, -sy, arena_height - 0.5 * sy], [0.0, 0.0, 1.0]])

    @classmethod
    def from_points(cls, pixels, world) -> Calibration:
        """The homography taking four marked pixels onto their four measured world points."""
        p, w = np.asarray(pixels, dtype=np.float32), np.asarray(world, dtype=np.float32)
        if p.shape != (4, 2) or w.shape != (4, 2):
            raise CalibrationError(f"calibration needs 4 pixel points and 4 world points, got {len(p)} and {len(w)}")
        for name, points in (("pixel", p), ("world", w)):
            if not np.all(np.isfinite(points)):
                raise CalibrationError(f"the {name} points must be finite numbers")
            _check_spread(name, points)
        return cls(cv2.getPerspectiveTransform(p, w))

    def to_world(self, pixels) -> np.ndarray:
        """N x 2 pixels -> N x 2 world points."""
        return _apply(self.homography, pixels)

    def to_pixels(self, world) -> np.ndarray:
        return _apply(self.inverse, world)

    def jacobian(self, u: float, v: float) -> np.ndarray:
        """d(world) / d(pixel) at (u, v), 2 x 2: how a small patch of the frame maps onto the floor."""
        if self._affine is not None:
            return self._affine
        h = self.homography
        w = h[2, 0] * u + h[2, 1] * v + h[2, 2]
        x, y = (h[0, 0] * u + h[0, 1] * v + h[0, 2]) / w, (h[1, 0] * u + h[1, 1] * v + h[1, 2]) / w
        # d(x)/d(u) = (h00 - x h20) / w, and likewise for the others.
        return np.array([[h[0, 0] - x * h[2, 0], h[0, 1] - x * h[2, 1]], [h[1, 0] - y * h[2, 0], h[1, 1] - y * h[2, 1]]]) / w

    def scale_at(self, u: float, v: float) -> float:
        """World units per pixel near (u, v): the square root of the local area ratio."""
        return math.sqrt(abs(np.linalg.det(self.jacobian(u, v))))

    def to_plain(self) -> list[list[float]]:
        """The homography as nested lists, to 10 digits; rounding noise (and -0) written as 0."""
        tiny = 1e-12 * float(np.abs(self.homography).max())
        return [[float(f"{v:.10g}") if abs(v) > tiny else 0.0 for v in row] for row in self.homography]


def _apply(h: np.ndarray, points) -> np.ndarray:
    pts = np.asarray(points, dtype=np.float64).reshape(-1, 1, 2)
    return cv2.perspectiveTransform(pts, h).reshape(-1, 2)


def _check_spread(name: str, points: np.ndarray) -> None:
    """Four points, no three on one line: else the homography is not determined."""
    scale = float(np.ptp(points, axis=0).max()) or 1.0
    for skip in range(4):
        a, b, c = (points[i].astype(float) for i in range(4) if i != skip)
        area = abs((b[0] - a[0]) * (c[1] - a[1]) - (b[1] - a[1]) * (c[0] - a[0]))
        if area < 1e-3 * scale * scale:
            raise CalibrationError(f"three of the {name} points lie on one line; mark four corners of a quadrilateral")
