"""The vision profile (``assets/vision/*.yaml``): marker colours, detection, calibration, cameras.

Frozen dataclasses read with ``core.schema``, like the lab's config: unknown keys are errors
naming the dotted path, bad values are quoted. Colours follow OpenCV: BGR channel order, and
HSV with hue in [0, 180) (degrees / 2), saturation and value in [0, 255].

``VisionConfig`` is the ``vision:`` section of a lab config file: whether the vision agent takes
the world state from camera frames, and which profile it uses.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from ..core.config import ASSETS
from ..core.schema import ConfigError, bounded, build_from_yaml, read_text

DEFAULT_PROFILE = ASSETS / "vision" / "default.yaml"
MARKER_CLASSES = ("box", "robot", "fixed", "removable")


def _check_triple(name: str, values: tuple[int, ...], high: tuple[int, int, int]) -> None:
    if len(values) != 3:
        raise ConfigError(name, f"must have 3 entries, got {len(values)}")
    for i, (value, top) in enumerate(zip(values, high)):
        if not 0 <= value <= top:
            raise ConfigError(f"{name}[{i}]", f"must be in [0, {top}], got {value}")


@dataclass(frozen=True)
class MarkerClass:
    """One marker class: the HSV box its pixels fall in, and the colour it is painted in."""

    hsv_low: tuple[int, ...] = bounded(doc="lower H, S, V; a lower H above the upper H wraps through red (0)")
    hsv_high: tuple[int, ...] = bounded(doc="upper H, S, V (inclusive)")
    paint_bgr: tuple[int, ...] = bounded(doc="the marker's colour, as the virtual camera paints it")
    min_area_px: float = bounded(gt=0, doc="smaller blobs of this colour are noise")

    def validate(self) -> None:
        _check_triple("hsv_low", self.hsv_low, (179, 255, 255))
        _check_triple("hsv_high", self.hsv_high, (179, 255, 255))
        _check_triple("paint_bgr", self.paint_bgr, (255, 255, 255))
        for i, channel in ((1, "saturation"), (2, "value")):
            if self.hsv_low[i] > self.hsv_high[i]:
                raise ConfigError("hsv_low", f"{channel} {self.hsv_low[i]} is above hsv_high's {self.hsv_high[i]}")


@dataclass(frozen=True)
class MarkerSet:
    """The marker convention (docs/vision.md)."""

    box: MarkerClass
    robot: MarkerClass
    fixed: MarkerClass = bounded(doc="fixed obstacles: round posts")
    removable: MarkerClass = bounded(doc="removable obstacles: square blocks")
    floor_bgr: tuple[int, ...] = bounded(doc="the floor, as the virtual camera paints it")

    def validate(self) -> None:
        _check_triple("floor_bgr", self.floor_bgr, (255, 255, 255))

    def classes(self) -> dict[str, MarkerClass]:
        return {name: getattr(self, name) for name in MARKER_CLASSES}


@dataclass(frozen=True)
class DetectionConfig:
    """How blobs are found and read."""

    square_fill_min: float = bounded(gt=0.785, lt=1, doc="blob area / its bounding rectangle's: a disc fills pi/4, a square 1")
    black_level: int = bounded(ge=0, le=255, doc="a frame whose brightest pixel is below this is all black")
    roi_tracking: bool = bounded(doc="look only where blobs were or a coarse scan sees colour, not at the whole frame")
    scan_scale: int = bounded(ge=1, le=16, doc="the coarse scan looks at every scan_scale-th pixel of every scan_scale-th row")
    roi_margin_px: int = bounded(ge=1, le=500, doc="regions of interest reach this far around a blob")


@dataclass(frozen=True)
class CalibrationConfig:
    """Pixels -> world units. Without a homography the whole frame is the arena, y flipped."""

    arena_width: float = bounded(gt=0, doc="the arena the default maps the frame onto (in the loop: the scenario's)")
    arena_height: float = bounded(gt=0)
    homography: tuple[tuple[float, ...], ...] | None = bounded(default=None, doc="3 x 3, pixel (u, v, 1) -> world (x, y, 1); `pushlab vision calibrate`")

    def validate(self) -> None:
        if self.homography is not None and (len(self.homography) != 3 or any(len(row) != 3 for row in self.homography)):
            raise ConfigError("homography", "must be 3 rows of 3 numbers")


@dataclass(frozen=True)
class CameraConfig:
    """When frames count as missing."""

    stale_after_s: float = bounded(gt=0, le=3600, doc="no fresh frame for this long: the world state is stale, pushing stops")
    give_up_after_s: float = bounded(gt=0, le=86400, doc="no fresh frame for this long: the run ends with an error")
    open_timeout_s: float = bounded(gt=0, le=600, doc="a camera that gives no frame this long after opening has failed")

    def validate(self) -> None:
        if self.give_up_after_s < self.stale_after_s:
            raise ConfigError("give_up_after_s", f"must be at least stale_after_s ({self.stale_after_s:g}), got {self.give_up_after_s:g}")


@dataclass(frozen=True)
class VirtualCameraConfig:
    """The simulator's overhead camera: the scene rendered with the marker colours, then degraded."""

    width: int = bounded(ge=16, le=8192, doc="frame width, pixels")
    height: int = bounded(ge=16, le=8192)
    noise_sigma: float = bounded(ge=0, le=128, doc="Gaussian sensor noise, grey levels")
    blur_sigma: float = bounded(ge=0, le=20, doc="Gaussian defocus, pixels")
    gain: float = bounded(gt=0, le=4, doc="lighting: every pixel's brightness times this")
    gradient: float = bounded(ge=0, lt=1, doc="lighting: brightness falls by this share from the left edge to the right")
    tilt_deg: float = bounded(ge=0, le=30, doc="lens tilt about the frame's horizontal axis (needs a calibration)")


@dataclass(frozen=True)
class TrackingConfig:
    """Stable obstacle ids between frames."""

    match_distance: float = bounded(gt=0, doc="world units: a blob this close to where a track was seen is that track")
    memory_frames: int = bounded(ge=0, le=10_000, doc="a track unseen for more frames than this is forgotten")


@dataclass(frozen=True)
class VisionProfile:
    markers: MarkerSet
    detection: DetectionConfig
    calibration: CalibrationConfig
    camera: CameraConfig
    virtual_camera: VirtualCameraConfig
    tracking: TrackingConfig


def load_profile(path: str | Path = DEFAULT_PROFILE) -> VisionProfile:
    """Read and validate a vision profile; every problem is a one-line ``ConfigError``."""
    return build_from_yaml(VisionProfile, read_text(path, "vision profile"), str(path), "vision profile")


@dataclass(frozen=True)
class VisionConfig:
    """The ``vision:`` section of a lab config file (optional; absent: ground truth)."""

    in_loop: bool = bounded(default=False, doc="the vision agent reads the world state from the virtual camera's frames")
    profile: str | None = bounded(default=None, doc="vision profile; relative to the config file (default: assets/vision/default.yaml)")
