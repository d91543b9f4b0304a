"""Colour-blob detection (docs/vision.md): marker pixels by HSV thresholds, blobs by contours, poses by moments.

Each marker class (box, robot, fixed, removable) has an HSV box in the profile. A blob is an
outer contour of a class's mask. It is measured by the moments of its coverage (each edge
pixel counts with the share of it the marker covers, see ``_measure``), so a pose is not
rounded to the pixel grid; the moments are mapped to world units through the calibration:

- centre: the centroid;
- box orientation: the principal axis of the second central moments. For a w x h rectangle the
  covariance's eigenvalues are w^2 / 12 and h^2 / 12, so the larger one's axis is the long side
  and the sides are sqrt(12 lambda). The box frame's x is the long side (docs/scenarios.md); a rectangle
  looks the same turned by 180 degrees, so the angle is given in (-90, 90] degrees;
- obstacle kind: decided by colour (purple fixed, orange removable) and confirmed by shape: a
  blob filling more than ``square_fill_min`` of its smallest bounding rectangle is a square
  (a disc fills pi / 4 = 0.785). A blob whose shape contradicts its colour is reported
  unconfirmed, as a fixed obstacle: nothing that might be a post is ever offered for sweeping;
- sizes: from the area, a disc's radius sqrt(A / pi), a square's side sqrt(A).

With ``roi_tracking`` the full-resolution pipeline runs only in regions of interest, and in each
only for the marker classes seen there: around last frame's blobs, and wherever a coarse scan
sees a marker colour. The scan looks at every ``scan_scale``-th pixel of every ``scan_scale``-th
row, so it has a sample in any blob whose inscribed square is ``scan_scale`` pixels wide (a
robot of radius 5 at 1 pixel per unit: 7 pixels). Regions reach ``roi_margin_px`` beyond what
was seen and are merged until none overlap, so every blob lies wholly inside one region: the
result is the whole-frame result, and a new blob is found on the frame it appears in.

A frame that cannot give a world state (empty, not 8-bit colour, all black, no box, two boxes)
gives ``Detections`` with ``problem`` set and no box: never an exception, never a made-up pose.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import cv2
import numpy as np

from ..core.world import FIXED, REMOVABLE, Shape
from .calibration import Calibration
from .profile import MARKER_CLASSES, MarkerClass, VisionProfile

Rect = tuple[int, int, int, int]  # x0, y0, x1, y1 (exclusive), pixels
# A blob's edge band and the floor ring around it: pixels within 2, and from 3 to 4, of its mask.
KERNEL_3, KERNEL_5, KERNEL_9 = (np.ones((n, n), np.uint8) for n in (3, 5, 9))


@dataclass(frozen=True)
class BoxDetection:
    x: float
    y: float
    angle: float  # radians, in (-pi/2, pi/2]: the long side's direction
    width: float  # along the long side
    height: float
    pixel: tuple[float, float]
    outline_px: tuple[tuple[float, float], ...]  # the four corners, pixels


@dataclass(frozen=True)
class RobotDetection:
    x: float
    y: float
    radius: float
    pixel: tuple[float, float]
    radius_px: float


@dataclass(frozen=True)
class ObstacleDetection:
    x: float
    y: float
    kind: str  # fixed | removable
    shape: str  # circle | square
    size: float  # a disc's radius, a square's side (as core.world.Obstacle)
    angle: float  # a square's orientation, radians in [-pi/4, pi/4)
    confirmed: bool  # the shape agrees with the colour
    pixel: tuple[float, float]
    outline_px: tuple[tuple[float, float], ...]  # a square's corners, or a disc's bounding square


@dataclass(frozen=True)
class Detections:
    """What one frame shows. ``problem`` says why there is no world state in it (None: there is)."""

    box: BoxDetection | None
    robots: tuple[RobotDetection, ...] = ()
    obstacles: tuple[ObstacleDetection, ...] = ()
    problem: str | None = None
    regions: tuple[Rect, ...] = field(default=(), compare=False)  # where the detector looked

    @property
    def ok(self) -> bool:
        return self.problem is None

    def to_json(self) -> dict:
        """World units (angles in degrees), with each blob's pixel position."""
        def pixel(p):
            return [round(p[0], 2), round(p[1], 2)]

        box = None
        if self.box is not None:
            b = self.box
            box = {"x": _r(b.x), "y": _r(b.y), "angle_deg": _r(math.degrees(b.angle)), "width": _r(b.width), "height": _r(b.height), "pixel": pixel(b.pixel)}
        return {
            "detected": self.ok,
            "problem": self.problem,
            "box": box,
            "robots": [{"x": _r(r.x), "y": _r(r.y), "radius": _r(r.radius), "pixel": pixel(r.pixel)} for r in self.robots],
            "obstacles": [
                {"x": _r(o.x), "y": _r(o.y), "kind": o.kind, "shape": o.shape, "size": _r(o.size), "angle_deg": _r(math.degrees(o.angle)),
                 "confirmed": o.confirmed, "pixel": pixel(o.pixel)}
                for o in self.obstacles
            ],
        }


def _r(value: float) -> float:
    return round(float(value), 3)


def frame_problem(image, black_level: int) -> str | None:
    """Why ``image`` is not a frame to detect in, or None."""
    if not isinstance(image, np.ndarray):
        return f"not an image (got {type(image).__name__})"
    if image.size == 0:
        return "empty frame"
    if image.dtype != np.uint8:
        return f"frames must be 8-bit (uint8), got {image.dtype}"
    if image.ndim != 3 or image.shape[2] != 3:
        return f"frames must be colour (height x width x 3, BGR), got shape {image.shape}"
    if int(image.max()) < black_level:
        return "the frame is all black (camera covered, off or unplugged?)"
    return None


class BlobDetector:
    """Finds the box, robots and obstacles in BGR frames.

    ``arena``: (width, height) the default calibration maps the frame onto (default: the
    profile's); ignored when the profile has a homography.
    """

    def __init__(self, profile: VisionProfile, *, arena: tuple[float, float] | None = None, roi_tracking: bool | None = None):
        self.profile = profile
        self.classes = profile.markers.classes()
        self.config = profile.detection
        self.roi_tracking = profile.detection.roi_tracking if roi_tracking is None else roi_tracking
        cal = profile.calibration
        self.arena = arena or (cal.arena_width, cal.arena_height)
        self._fixed_calibration = Calibration(cal.homography) if cal.homography is not None else None
        self._calibrations: dict[tuple[int, int], Calibration] = {}
        self._last_blobs: list[tuple[Rect, str]] = []

    def calibration(self, width: int, height: int) -> Calibration:
        """Pixels -> world for a frame of this size."""
        if self._fixed_calibration is not None:
            return self._fixed_calibration
        key = (width, height)
        if key not in self._calibrations:
            self._calibrations[key] = Calibration.whole_frame(width, height, *self.arena)
        return self._calibrations[key]

    def reset(self) -> None:
        """Forget last frame's blobs (the next frame is searched from scratch)."""
        self._last_blobs = []

    def detect(self, image) -> Detections:
        problem = frame_problem(image, self.config.black_level)
        if problem is not None:
            self.reset()
            return Detections(None, problem=problem)
        height, width = image.shape[:2]
        cal = self.calibration(width, height)
        regions = self._regions(image) if self.roi_tracking else [((0, 0, width, height), frozenset(MARKER_CLASSES))]
        blobs: dict[str, list[np.ndarray]] = {name: [] for name in MARKER_CLASSES}
        for region, names in regions:
            x0, y0, x1, y1 = region
            hsv = cv2.cvtColor(image[y0:y1, x0:x1], cv2.COLOR_BGR2HSV)
            inner = (x0 > 0, y0 > 0, x1 < width, y1 < height)  # region sides that are not the frame's
            for name in names:
                marker = self.classes[name]
                contours, _ = cv2.findContours(in_range(hsv, marker), cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_SIMPLE, offset=(x0, y0))
                for contour in contours:
                    if cv2.contourArea(contour) >= marker.min_area_px and not _cut(contour, region, inner):
                        blobs[name].append(contour)
        self._last_blobs = [(_rect(c), name) for name, found in blobs.items() for c in found]
        # In reading order (top to bottom in the frame), whichever regions they were found in.
        robots = tuple(sorted((_robot(image, c, cal) for c in blobs["robot"]), key=_reading_order))
        obstacles = tuple(sorted((self._obstacle(image, c, cal, kind) for kind in (FIXED, REMOVABLE) for c in blobs[kind]), key=_reading_order))
        boxes = blobs["box"]
        problem = None if len(boxes) == 1 else "no box visible" if not boxes else f"{len(boxes)} boxes visible, expected one"
        box = _box(image, boxes[0], cal) if len(boxes) == 1 else None
        return Detections(box, robots, obstacles, problem, tuple(rect for rect, _ in regions))

    # -- regions of interest -----------------------------------------------------------------

    def _regions(self, image: np.ndarray) -> list[tuple[Rect, frozenset[str]]]:
        """Where to look, and for which marker classes: around last frame's blobs and the coarse
        scan's, each class only where it was seen."""
        height, width = image.shape[:2]
        k, margin = self.config.scan_scale, self.config.roi_margin_px
        proposals = list(self._last_blobs)
        samples = cv2.resize(image, (max(1, width // k), max(1, height // k)), interpolation=cv2.INTER_NEAREST)
        hsv = cv2.cvtColor(samples, cv2.COLOR_BGR2HSV)
        for name, marker in self.classes.items():
            contours, _ = cv2.findContours(in_range(hsv, marker), cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_SIMPLE)
            proposals += [(tuple(k * v for v in _rect(c)), name) for c in contours]
        grown = [((max(0, a - margin), max(0, b - margin), min(width, c + margin), min(height, d + margin)), frozenset((name,))) for (a, b, c, d), name in proposals]
        return merge_regions(grown)

    # -- measuring blobs ------------------------------------------------------------------------

    def _obstacle(self, image: np.ndarray, contour: np.ndarray, cal: Calibration, kind: str) -> ObstacleDetection:
        blob = _measure(image, contour, cal)
        outline = blob.outline.astype(np.float32)
        (_, _), (rw, rh), rect_angle = cv2.minAreaRect(outline)
        # The contour runs a little inside the blob's edge (through the centres of the edge pixels
        # that passed the threshold). The coverage area A counts every edge pixel's share, so the
        # contour's area is about A - P d for an inset d along its perimeter P: the rectangle grown
        # by d on every side bounds the blob itself, which a disc fills pi / 4, a square nearly 1.
        inset = max(0.0, (blob.area - abs(cv2.contourArea(outline))) / max(cv2.arcLength(outline, True), 1e-9))
        fill = blob.area / max((rw + 2 * inset) * (rh + 2 * inset), 1e-9)
        shape = Shape.SQUARE if fill >= self.config.square_fill_min else Shape.CIRCLE
        confirmed = shape == (Shape.CIRCLE if kind == FIXED else Shape.SQUARE)
        cx, cy = blob.x, blob.y
        if shape == Shape.SQUARE:
            size = math.sqrt(blob.area)
            angle = (math.radians(rect_angle) + math.pi / 4) % (math.pi / 2) - math.pi / 4
            c, s = math.cos(angle), math.sin(angle)
            corners = [(cx + 0.5 * size * (c * a - s * b), cy + 0.5 * size * (s * a + c * b)) for a, b in ((-1, -1), (1, -1), (1, 1), (-1, 1))]
        else:
            size = math.sqrt(blob.area / math.pi)
            angle = 0.0
            corners = [(cx - size, cy - size), (cx + size, cy - size), (cx + size, cy + size), (cx - size, cy + size)]
        outline = tuple(map(tuple, cal.to_pixels(corners).tolist()))
        return ObstacleDetection(cx, cy, kind if confirmed else FIXED, shape, size, angle, confirmed, blob.pixel, outline)


def _reading_order(blob) -> tuple[float, float]:
    return (blob.pixel[1], blob.pixel[0])


def in_range(hsv: np.ndarray, marker: MarkerClass) -> np.ndarray:
    """The pixels of ``hsv`` in the marker's HSV box (a lower hue above the upper one wraps through 0)."""
    (h0, s0, v0), (h1, s1, v1) = marker.hsv_low, marker.hsv_high
    if h0 <= h1:
        return cv2.inRange(hsv, (h0, s0, v0), (h1, s1, v1))
    return cv2.bitwise_or(cv2.inRange(hsv, (h0, s0, v0), (179, s1, v1)), cv2.inRange(hsv, (0, s0, v0), (h1, s1, v1)))


def merge_regions(regions: list[tuple[Rect, frozenset[str]]]) -> list[tuple[Rect, frozenset[str]]]:
    """Rectangles merged (with their classes) until none overlap: a blob inside one of the inputs
    lies wholly in one output."""
    merged = True
    while merged:
        merged = False
        out: list[tuple[Rect, frozenset[str]]] = []
        for r, names in regions:
            for i, (o, others) in enumerate(out):
                if r[0] < o[2] and o[0] < r[2] and r[1] < o[3] and o[1] < r[3]:
                    out[i] = ((min(r[0], o[0]), min(r[1], o[1]), max(r[2], o[2]), max(r[3], o[3])), names | others)
                    merged = True
                    break
            else:
                out.append((r, names))
        regions = out
    return sorted(regions, key=lambda region: region[0])


def _rect(contour: np.ndarray) -> Rect:
    x, y, w, h = cv2.boundingRect(contour)
    return (x, y, x + w, y + h)


def _cut(contour: np.ndarray, region: Rect, inner: tuple[bool, bool, bool, bool]) -> bool:
    """Does the blob touch a side of its region that is inside the frame (so part of it is outside)?"""
    a, b, c, d = _rect(contour)
    x0, y0, x1, y1 = region
    return (inner[0] and a <= x0) or (inner[1] and b <= y0) or (inner[2] and c >= x1) or (inner[3] and d >= y1)


@dataclass(frozen=True)
class _Blob:
    """A blob measured in world units: centroid, area, covariance, and where it is in the frame."""

    x: float
    y: float
    area: float
    covariance: np.ndarray  # 2 x 2, world units squared
    pixel: tuple[float, float]
    outline: np.ndarray  # the contour in world units, N x 2


def _measure(image: np.ndarray, contour: np.ndarray, cal: Calibration) -> _Blob:
    """Moments of the blob's coverage: 1 inside, and on its edge the share of each pixel the
    marker covers. A pixel's colour is a mix c = a m + (1 - a) f of marker m and floor f, and
    so is its chroma (the colour minus its grey mean), in which the floor is near 0 and other
    markers point elsewhere: a = (c - f) . (m - f) / |m - f|^2 on chroma, clipped to [0, 1],
    with m the mean chroma inside the blob and f the mean just outside. The moments are then
    exact to a small part of a pixel, where a thresholded mask's edge jumps by whole pixels."""
    height, width = image.shape[:2]
    x, y, w, h = cv2.boundingRect(contour)
    pad = 4
    x0, y0, x1, y1 = max(0, x - pad), max(0, y - pad), min(width, x + w + pad), min(height, y + h + pad)
    crop = image[y0:y1, x0:x1]
    mask = np.zeros(crop.shape[:2], np.uint8)
    cv2.drawContours(mask, [contour], -1, 255, -1, offset=(-x0, -y0))
    inner, near, outer = cv2.erode(mask, KERNEL_3), cv2.dilate(mask, KERNEL_5), cv2.dilate(mask, KERNEL_9)
    # Chroma is linear, so the chroma of a mean colour is the mean chroma.
    marker = _chroma(cv2.mean(crop, mask=inner if cv2.countNonZero(inner) else mask))
    ring = cv2.subtract(outer, near)
    floor = _chroma(cv2.mean(crop, mask=ring)) if cv2.countNonZero(ring) else (0.0, 0.0, 0.0)
    axis = [a - b for a, b in zip(marker, floor)]
    # chroma(c) . axis = c . (axis - mean(axis)), so a is one affine map of the BGR values.
    scale = 1.0 / max(sum(a * a for a in axis), 1e-6)
    mean_axis = sum(axis) / 3
    offset = -scale * sum(f * a for f, a in zip(floor, axis))
    coverage = cv2.transform(crop.astype(np.float32), np.array([[*((a - mean_axis) * scale for a in axis), offset]], np.float32))
    cv2.threshold(coverage, 1.0, 1.0, cv2.THRESH_TRUNC, dst=coverage)
    cv2.threshold(coverage, 0.0, 0.0, cv2.THRESH_TOZERO, dst=coverage)
    coverage[near == 0] = 0.0
    coverage[inner > 0] = 1.0
    m = cv2.moments(coverage)
    area_px = max(m["m00"], 1e-9)
    u, v = x0 + m["m10"] / area_px, y0 + m["m01"] / area_px
    cov_px = np.array([[m["mu20"], m["mu11"]], [m["mu11"], m["mu02"]]]) / area_px
    ((wx, wy),) = cal.to_world([[u, v]])
    jacobian = cal.jacobian(u, v)
    # Areas scale by |det J| and covariances by J C J^T (the blob is small against the perspective).
    (a, b), (c, d) = jacobian
    outline = cal.to_world(contour.reshape(-1, 2))
    return _Blob(float(wx), float(wy), area_px * abs(a * d - b * c), jacobian @ cov_px @ jacobian.T, (float(u), float(v)), outline)


def _chroma(bgr) -> tuple[float, float, float]:
    mean = (bgr[0] + bgr[1] + bgr[2]) / 3
    return (bgr[0] - mean, bgr[1] - mean, bgr[2] - mean)


def _box(image: np.ndarray, contour: np.ndarray, cal: Calibration) -> BoxDetection:
    blob = _measure(image, contour, cal)
    (cxx, cxy), (_, cyy) = blob.covariance
    # The eigenvalues of [[cxx, cxy], [cxy, cyy]] are w^2 / 12 and h^2 / 12; the larger one's axis is the long side.
    mean, diff = 0.5 * (cxx + cyy), math.hypot(0.5 * (cxx - cyy), cxy)
    width, height = math.sqrt(12 * (mean + diff)), math.sqrt(12 * max(mean - diff, 0.0))
    angle = 0.5 * math.atan2(2 * cxy, cxx - cyy)
    if angle <= -math.pi / 2:
        angle += math.pi
    c, s = math.cos(angle), math.sin(angle)
    cx, cy = blob.x, blob.y
    corners = [(cx + 0.5 * (c * p * width - s * q * height), cy + 0.5 * (s * p * width + c * q * height)) for p, q in ((-1, -1), (1, -1), (1, 1), (-1, 1))]
    return BoxDetection(cx, cy, angle, width, height, blob.pixel, tuple(map(tuple, cal.to_pixels(corners).tolist())))


def _robot(image: np.ndarray, contour: np.ndarray, cal: Calibration) -> RobotDetection:
    blob = _measure(image, contour, cal)
    radius = math.sqrt(blob.area / math.pi)
    return RobotDetection(blob.x, blob.y, radius, blob.pixel, radius / cal.scale_at(*blob.pixel))
