"""The simulator's overhead camera: a scene rendered with the marker convention, then degraded.

The scene is plain data (a ``core.world.WorldView`` and the robots' discs), so the camera knows
nothing of the physics. The frame maps the arena onto the whole image, y flipped (the default
calibration), unless the lens is tilted. Degradations, in the order a real camera adds them:
lens tilt, uneven lighting, defocus blur, sensor noise. Noise is drawn from the
``np.random.Generator`` given: the same generator state gives the same frame.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import cv2
import numpy as np

from ..core.world import FIXED, Shape, WorldView
from .calibration import Calibration
from .cameras import Frame
from .profile import MarkerSet, VirtualCameraConfig

SHIFT = 4  # OpenCV's fixed-point drawing: coordinates in 1/16 pixel, so poses are not rounded to pixels
# Each marker is drawn sharp on its patch of the frame at SUPERSAMPLE times the resolution and
# shrunk back by area: a pixel then holds the share of its area each colour covers, as a
# camera's pixel integrates light. (OpenCV's anti-aliased fill is not area-true: it grows
# shapes by up to a pixel towards the lower right.)
SUPERSAMPLE = 8
OFF_FLOOR_BGR = (70, 70, 70)  # what a tilted camera sees beyond the arena: dark, unsaturated


@dataclass(frozen=True)
class Scene:
    """What the camera sees: the world state and the robots as discs (x, y, radius)."""

    view: WorldView
    robots: tuple[tuple[float, float, float], ...] = ()


class VirtualCamera:
    """Renders ``scene()`` on every ``read``; frames are stamped with ``clock()`` (e.g. simulated time)."""

    def __init__(
        self,
        scene: Callable[[], Scene],
        markers: MarkerSet,
        config: VirtualCameraConfig,
        rng: np.random.Generator,
        *,
        clock: Callable[[], float],
    ):
        self.scene = scene
        self.markers = markers
        self.config = config
        self.rng = rng
        self.clock = clock
        self.name = "virtual camera"
        self._bank: np.ndarray | None = None

    def read(self) -> Frame:
        return Frame(self.render(self.scene()), self.clock())

    def tilt_homography(self) -> np.ndarray:
        """Image of the untilted camera -> image of the tilted one: K R K^-1 for a camera turned by
        ``tilt_deg`` about its horizontal axis (focal length = frame width, a 53 degree view)."""
        w, h = self.config.width, self.config.height
        k = np.array([[w, 0.0, 0.5 * (w - 1)], [0.0, w, 0.5 * (h - 1)], [0.0, 0.0, 1.0]])
        t = math.radians(self.config.tilt_deg)
        r = np.array([[1.0, 0.0, 0.0], [0.0, math.cos(t), -math.sin(t)], [0.0, math.sin(t), math.cos(t)]])
        return k @ r @ np.linalg.inv(k)

    def calibration(self, arena_width: float, arena_height: float) -> Calibration:
        """The true pixel -> world mapping of this camera (what a perfect calibration finds)."""
        flat = Calibration.whole_frame(self.config.width, self.config.height, arena_width, arena_height)
        return Calibration(flat.homography @ np.linalg.inv(self.tilt_homography()))

    def render(self, scene: Scene) -> np.ndarray:
        """The BGR uint8 frame of ``scene``."""
        c, m = self.config, self.markers
        view = scene.view
        flat = Calibration.whole_frame(c.width, c.height, view.arena_width, view.arena_height)
        image = np.empty((c.height, c.width, 3), np.uint8)
        image[:] = m.floor_bgr
        box = view.box
        _paint(image, flat.to_pixels(_rectangle(box.x, box.y, box.width, box.height, box.angle)), m.box.paint_bgr)
        for o in view.obstacles:
            paint = (m.fixed if o.kind == FIXED else m.removable).paint_bgr
            corners = _disc_polygon(o.x, o.y, o.size) if o.shape == Shape.CIRCLE else _rectangle(o.x, o.y, o.size, o.size, o.angle)
            _paint(image, flat.to_pixels(corners), paint)
        for x, y, radius in scene.robots:
            _paint(image, flat.to_pixels(_disc_polygon(x, y, radius)), m.robot.paint_bgr)
        if c.tilt_deg > 0:
            image = cv2.warpPerspective(image, self.tilt_homography(), (c.width, c.height), flags=cv2.INTER_LINEAR, borderValue=OFF_FLOOR_BGR)
        return self._degrade(image)

    def _degrade(self, image: np.ndarray) -> np.ndarray:
        c = self.config
        if c.gain != 1.0 or c.gradient > 0:
            light = c.gain * (1.0 - c.gradient * np.linspace(0.0, 1.0, c.width, dtype=np.float32))
            image = np.clip(image * light[None, :, None] + 0.5, 0, 255).astype(np.uint8)
        if c.blur_sigma > 0:
            image = cv2.GaussianBlur(image, (0, 0), c.blur_sigma)
        if c.noise_sigma > 0:
            image = np.clip(image + self._noise(image.shape), 0, 255).astype(np.uint8)
        return image

    def _noise(self, shape: tuple[int, ...]) -> np.ndarray:
        """Gaussian noise for one frame: a window at a random offset into a bank of four frames'
        worth, drawn once (drawing 2 million normals per frame would cost more than the rest)."""
        h, w, _ = shape
        if self._bank is None or self._bank.shape[0] < 2 * h or self._bank.shape[1] < 2 * w:
            self._bank = np.round(self.config.noise_sigma * self.rng.standard_normal((2 * h, 2 * w, 3), dtype=np.float32)).astype(np.int16)
        dy, dx = (int(v) for v in self.rng.integers(0, (h + 1, w + 1)))
        return self._bank[dy:dy + h, dx:dx + w]


def _rectangle(x: float, y: float, width: float, height: float, angle: float) -> np.ndarray:
    c, s = math.cos(angle), math.sin(angle)
    local = np.array([[-0.5, -0.5], [0.5, -0.5], [0.5, 0.5], [-0.5, 0.5]]) * (width, height)
    return local @ np.array([[c, s], [-s, c]]) + (x, y)


def _disc_polygon(x: float, y: float, radius: float) -> np.ndarray:
    """A disc as a polygon fine enough that it is round to well under a pixel (and maps through a homography)."""
    n = max(24, min(720, int(8 * radius)))
    t = np.linspace(0.0, 2 * math.pi, n, endpoint=False)
    # Vertices on a slightly larger circle give the polygon the disc's area.
    r = radius * math.sqrt(2 * math.pi / (n * math.sin(2 * math.pi / n)))
    return np.stack([x + r * np.cos(t), y + r * np.sin(t)], axis=1)


def _inset(polygon: np.ndarray, d: float) -> np.ndarray:
    """A convex polygon with every edge moved ``d`` inwards: each vertex goes along the sum of
    its two edges' inward normals n1, n2, by d / (1 + n1 . n2), to where the moved edges meet."""
    edges = np.roll(polygon, -1, axis=0) - polygon
    normals = np.stack([-edges[:, 1], edges[:, 0]], axis=1) / np.linalg.norm(edges, axis=1, keepdims=True)
    x, y = polygon[:, 0], polygon[:, 1]
    if np.dot(x, np.roll(y, -1)) - np.dot(y, np.roll(x, -1)) < 0:  # clockwise: the left normals point out
        normals = -normals
    before, after = np.roll(normals, 1, axis=0), normals
    return polygon + d * (before + after) / (1.0 + np.sum(before * after, axis=1, keepdims=True))


def _paint(image: np.ndarray, polygon_px: np.ndarray, bgr) -> None:
    """Paint a polygon (pixel coordinates) with area-true edges, on its patch of the frame only."""
    k = SUPERSAMPLE
    height, width = image.shape[:2]
    x0, y0 = (max(0, int(math.floor(v)) - 1) for v in polygon_px.min(axis=0))
    x1, y1 = (int(math.ceil(v)) + 2 for v in polygon_px.max(axis=0))
    x1, y1 = min(width, x1), min(height, y1)
    if x0 >= x1 or y0 >= y1:
        return
    patch = cv2.resize(image[y0:y1, x0:x1], None, fx=k, fy=k, interpolation=cv2.INTER_NEAREST)
    # Pixel centre u of the frame is at k (u - x0 + 0.5) - 0.5 in the patch. fillPoly fills the
    # pixels from round(left) to round(right) inclusive, one more than the width: an outline
    # moved half a fine pixel inwards fills exactly the pixels whose centres are inside.
    fine = _inset(k * (polygon_px - (x0, y0) + 0.5) - 0.5, 0.5)
    cv2.fillPoly(patch, [np.round(fine * (1 << SHIFT)).astype(np.int32)], tuple(map(int, bgr)), cv2.LINE_8, SHIFT)
    image[y0:y1, x0:x1] = cv2.resize(patch, (x1 - x0, y1 - y0), interpolation=cv2.INTER_AREA)
