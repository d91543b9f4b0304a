"""Vision in the loop on the simulator: the virtual camera watches each round's world, the blob
detector reads its frames, and the vision agent broadcasts what the camera saw.

Only the application sees both sides: ``world_source`` turns the ``vision:`` section of the
config into the ``world_source`` a ``robots.lab.Lab`` takes.

Removable blocks are named by id when the learning agent sends a robot to sweep them, and the
simulated sweeper finds a block by its id in the simulator. A new track therefore takes the id
of the simulator's obstacle of its kind nearest to where it was seen (the virtual camera knows
what it rendered); from then on it is followed from frame to frame like any track. With a real
camera and real robots, ids count up from 0 and the robots go by the positions in the world state.
"""

from __future__ import annotations

import math

import numpy as np

from .config import AppConfig
from ..robots.lab import Lab, WorldSource
from ..robots.scenario import ROBOT_RADIUS
from ..robots.world import SimWorld
from ..vision.detector import BlobDetector, ObstacleDetection
from ..vision.draw import draw_detections
from ..vision.loop import VisionLoop
from ..vision.profile import load_profile
from ..vision.tracking import ObstacleTracker
from ..vision.virtual_camera import Scene, VirtualCamera


def world_source(config: AppConfig) -> WorldSource | None:
    """What the vision agent reads in each round: None (the ground truth) unless ``vision.in_loop``."""
    if not config.vision.in_loop:
        return None
    profile = load_profile(config.vision_profile)

    def on(world: SimWorld) -> VisionLoop:
        def scene() -> Scene:
            return Scene(world.view(), tuple((*r.position, ROBOT_RADIUS) for r in world.robots))

        def simulator_id(seen: ObstacleDetection) -> int | None:
            same_kind = [o for o in world.obstacles() if o.kind == seen.kind]
            nearest = min(same_kind, key=lambda o: math.hypot(o.x - seen.x, o.y - seen.y), default=None)
            return nearest.id if nearest is not None else None

        def clock() -> float:
            return world.time

        # The camera's noise has a stream of its own, spawned from the world's: same seed, same
        # frames, and the simulation draws exactly what it draws without a camera.
        (rng,) = world.rng.spawn(1)
        camera = VirtualCamera(scene, profile.markers, profile.virtual_camera, rng, clock=clock)
        arena = (world.width, world.height)
        return VisionLoop(
            camera, BlobDetector(profile, arena=arena), ObstacleTracker(profile.tracking, name=simulator_id),
            arena=arena, goal=world.goal, timing=profile.camera, clock=clock,
        )

    return on


def camera_frame(lab: Lab) -> np.ndarray | None:
    """The last camera frame of ``lab`` with its detections drawn (BGR), or None when the vision
    agent reads the ground truth."""
    source = lab.view_source
    if not isinstance(source, VisionLoop) or source.frame is None:
        return None
    return draw_detections(source.frame, source.detections)
