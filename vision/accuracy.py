"""How well the detector reads virtual-camera frames: random scenes, known truth, measured errors.

``random_scene`` draws a box, robots touching it and non-overlapping posts and blocks;
``score`` compares one frame's detections with the scene; ``sweep`` runs a grid of lighting
gains and noise levels and reports, per condition, the worst errors and whether it passed
(box within ``POSITION_TOLERANCE`` units and ``ANGLE_TOLERANCE_DEG`` degrees, every
obstacle's kind right, no missed or phantom blob). Used by the tests and ``bench/bench_vision.py``.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import numpy as np

from ..core.world import FIXED, REMOVABLE, Box, Obstacle, Shape, WorldView
from .detector import BlobDetector, Detections
from .profile import VisionProfile
from .virtual_camera import Scene, VirtualCamera

POSITION_TOLERANCE = 1.0
ANGLE_TOLERANCE_DEG = 1.0
ROBOT_RADIUS = 5.0
MATCH_DISTANCE = 10.0  # a detection this close to a true blob's centre is that blob


def random_scene(rng: np.random.Generator, arena: tuple[float, float] = (950.0, 700.0), *, robots: int = 2, obstacles: int = 5) -> Scene:
    """A box at a random pose with ``robots`` robots touching its sides, and posts and blocks around it."""
    w, h = arena
    angle = float(rng.uniform(-math.pi, math.pi))
    bx, by = float(rng.uniform(110, w - 110)), float(rng.uniform(110, h - 110))
    box = Box(bx, by, angle, 120.0, 80.0)
    bodies = [(bx, by, box.half_diagonal)]
    robot_discs = []
    c, s = math.cos(angle), math.sin(angle)
    for side in rng.permutation(4)[:robots]:
        # The middle of a side, a robot's radius out: a robot pushing there.
        nx, ny = [(1, 0), (0, 1), (-1, 0), (0, -1)][side]
        reach = (60.0 if nx else 40.0) + ROBOT_RADIUS
        x, y = bx + reach * (c * nx - s * ny), by + reach * (s * nx + c * ny)
        robot_discs.append((x, y, ROBOT_RADIUS))
    found: list[Obstacle] = []
    while len(found) < obstacles:
        kind = FIXED if len(found) % 2 == 0 else REMOVABLE
        size = float(rng.uniform(10, 30)) if kind == FIXED else float(rng.uniform(16, 36))
        extent = size if kind == FIXED else size / math.sqrt(2)
        x, y = float(rng.uniform(extent + 5, w - extent - 5)), float(rng.uniform(extent + 5, h - extent - 5))
        if all(math.hypot(x - ox, y - oy) > extent + r + 10 for ox, oy, r in bodies):
            shape = Shape.CIRCLE if kind == FIXED else Shape.SQUARE
            found.append(Obstacle(len(found), kind, shape, x, y, size, float(rng.uniform(-math.pi / 4, math.pi / 4)) if shape == Shape.SQUARE else 0.0))
            bodies.append((x, y, extent))
    return Scene(WorldView(w, h, box, 0.5 * w, 0.5 * h, tuple(found)), tuple(robot_discs))


@dataclass(frozen=True)
class Score:
    position_error: float  # box centre, units (inf: no box)
    angle_error_deg: float  # box orientation, modulo 180 degrees
    kinds_right: bool  # every true obstacle found with its kind
    missed: int  # true blobs (robots, obstacles) not found
    phantoms: int  # detections matching no true blob

    @property
    def passed(self) -> bool:
        return (
            self.position_error <= POSITION_TOLERANCE and self.angle_error_deg <= ANGLE_TOLERANCE_DEG
            and self.kinds_right and self.missed == 0 and self.phantoms == 0
        )


def score(scene: Scene, detections: Detections) -> Score:
    truth = scene.view
    if detections.box is None:
        position, angle = math.inf, math.inf
    else:
        b = detections.box
        position = math.hypot(b.x - truth.box.x, b.y - truth.box.y)
        angle = abs((math.degrees(b.angle - truth.box.angle) + 90.0) % 180.0 - 90.0)
    true_blobs = [(x, y, "robot") for x, y, _ in scene.robots] + [(o.x, o.y, o.kind) for o in truth.obstacles]
    seen = [(r.x, r.y, "robot") for r in detections.robots] + [(o.x, o.y, o.kind) for o in detections.obstacles]
    unmatched = list(range(len(seen)))
    missed, kinds_right = 0, True
    for tx, ty, kind in true_blobs:
        near = [i for i in unmatched if math.hypot(seen[i][0] - tx, seen[i][1] - ty) <= MATCH_DISTANCE]
        if not near:
            missed += 1
            kinds_right = kinds_right and kind == "robot"
            continue
        best = min(near, key=lambda i: math.hypot(seen[i][0] - tx, seen[i][1] - ty))
        unmatched.remove(best)
        kinds_right = kinds_right and seen[best][2] == kind
    return Score(position, angle, kinds_right, missed, len(unmatched))


def sweep(profile: VisionProfile, *, gains, noises, scenes: int, seed: int, blur_sigma: float = 1.0) -> list[dict]:
    """For every (gain, noise): ``scenes`` random scenes rendered and detected; the worst errors."""
    rows = []
    for gain in gains:
        for noise in noises:
            camera_config = dataclasses.replace(profile.virtual_camera, gain=gain, noise_sigma=noise, blur_sigma=blur_sigma)
            rng = np.random.default_rng(seed)
            camera = VirtualCamera(lambda: None, profile.markers, camera_config, rng, clock=lambda: 0.0)
            detector = BlobDetector(profile, roi_tracking=False)
            results = []
            for _ in range(scenes):
                scene = random_scene(rng)
                results.append(score(scene, detector.detect(camera.render(scene))))
            rows.append({
                "gain": gain,
                "noise_sigma": noise,
                "passed": sum(r.passed for r in results),
                "scenes": scenes,
                "worst_position_error": max(r.position_error for r in results),
                "worst_angle_error_deg": max(r.angle_error_deg for r in results),
                "kinds_right": all(r.kinds_right for r in results),
                "missed": sum(r.missed for r in results),
                "phantoms": sum(r.phantoms for r in results),
            })
    return rows
