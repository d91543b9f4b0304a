"""Vision in the loop: camera frames -> the world state the vision agent broadcasts (paper sections 3 and 7).

``VisionLoop`` is a world-state source: called once per decision step, it returns a
``WorldView`` built from the newest fresh frame, or None when there is no current one:

- stale: no fresh frame (by timestamp or content, see ``vision.cameras``) for longer than
  ``camera.stale_after_s``; pushing stops until frames return;
- not detected: the newest fresh frame shows no box, or two, or is unusable (the detector's
  ``problem``);
- after ``camera.give_up_after_s`` without a world state (stale or not detected all along)
  it raises ``CameraError``: a camera that is gone, or a box that is gone, ends the run.

The goal is not seen: it comes from the task. The box angle is kept continuous between frames
(the detector gives it modulo 180 degrees; of the candidates the one nearest the last frame's
is taken), so the box frame does not flip when the box turns past 90 degrees.

``frame``, ``detections`` and ``status`` hold what the last call saw, for the console to draw.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable

import numpy as np

from ..core.world import Box, Obstacle, WorldView
from .cameras import CameraError, Frame, Freshness
from .detector import BlobDetector, Detections
from .profile import CameraConfig
from .tracking import ObstacleTracker

OK, STALE, NOT_DETECTED = "ok", "stale", "not detected"


class VisionLoop:
    def __init__(
        self,
        camera,
        detector: BlobDetector,
        tracker: ObstacleTracker,
        *,
        arena: tuple[float, float],
        goal: tuple[float, float],
        timing: CameraConfig,
        clock: Callable[[], float] = time.monotonic,
    ):
        """``camera``: anything with ``read() -> Frame | None`` and a ``name``; ``clock``: seconds
        (simulated time for the virtual camera)."""
        self.camera = camera
        self.detector = detector
        self.tracker = tracker
        self.arena = arena
        self.goal = goal
        self.timing = timing
        self.clock = clock
        self.freshness = Freshness()
        self.frame: np.ndarray | None = None
        self.detections: Detections | None = None
        self.view: WorldView | None = None
        self.status = STALE
        self.reason = "no frame yet"
        self._last_fresh = self._last_view = clock()
        self._angle: float | None = None

    def __call__(self) -> WorldView | None:
        now = self.clock()
        frame: Frame | None = self.camera.read()
        if self.freshness.is_fresh(frame):
            self._last_fresh = now
            self.frame = frame.image
            self.detections = self.detector.detect(frame.image)
            self.view = self._world_view(self.detections) if self.detections.ok else None
        age = now - self._last_fresh
        if age > self.timing.stale_after_s:
            self.status, self.reason = STALE, f"no fresh frame for {age:.1f} s"
        elif self.view is None:
            self.status, self.reason = NOT_DETECTED, self.detections.problem if self.detections else "no frame yet"
        else:
            self.status, self.reason, self._last_view = OK, "", now
            return self.view
        if now - self._last_view > self.timing.give_up_after_s:
            raise CameraError(f"{self.camera.name}: no world state for {now - self._last_view:.0f} s ({self.reason})")
        return None

    def _world_view(self, detections: Detections) -> WorldView:
        b = detections.box
        angle = b.angle
        if self._angle is not None:
            angle += math.pi * round((self._angle - angle) / math.pi)
        self._angle = angle
        obstacles = tuple(
            Obstacle(oid, o.kind, o.shape, o.x, o.y, o.size, o.angle) for oid, o in self.tracker.update(detections.obstacles)
        )
        return WorldView(self.arena[0], self.arena[1], Box(b.x, b.y, angle, b.width, b.height), self.goal[0], self.goal[1], obstacles)
