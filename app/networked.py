"""The coordinator on real inputs: ``--robots robots.yaml`` as the rounds' plant.

The robots of the file are reached by ``NetworkDriver``s (robots/network_driver.py), the only
code here that knows the wire; the vision agent reads the file's camera (its frames through the
blob detector, vision/loop.py), or, on a plant that offers it, the plant's ground truth (tests
and benchmarks). Nothing here touches a simulator. Only the application sees both the robots
and the camera, so the two are joined here.
"""

from __future__ import annotations

import time
from pathlib import Path

from ..robots.network_driver import NetworkDriver
from ..robots.network_plant import NetworkRobots
from ..robots.plant_control import PlantControl
from ..robots.robots_file import RobotsFile, load_robots_file
from ..robots.scenario import Scenario
from ..vision.cameras import VideoCaptureCamera
from ..vision.detector import BlobDetector
from ..vision.loop import VisionLoop
from ..vision.profile import DEFAULT_PROFILE, load_profile
from ..vision.tracking import ObstacleTracker

CLIENT = "pushlab coordinator"


def connect_robots(path: str, scenario: Scenario) -> NetworkRobots:
    """The robots and camera of the robots file at ``path``, connected, checked against the
    scenario; an ``InputError`` (one line) when any cannot be reached, and nothing left open."""
    robots = load_robots_file(path)
    robots.check_against(scenario, path)
    control = PlantControl(robots.plant, token=robots.plant_token, timeout_s=robots.network.connect_timeout_s + 3.0) if robots.plant else None
    drivers: list[NetworkDriver] = []
    try:
        for entry in robots.robots:
            net = robots.network
            driver = NetworkDriver(
                entry.name, entry.kind, *entry.host_port, client=CLIENT, connect_timeout_s=net.connect_timeout_s, give_up_after_s=net.give_up_after_s,
            )  # fmt: skip
            driver.connect()
            drivers.append(driver)
        camera_for_round, settle, close_camera, describe_camera = _camera(robots, path, scenario, control)
    except BaseException:
        for driver in drivers:
            driver.close()
        raise
    return NetworkRobots(
        drivers, camera_for_round, settle, act_max_s=robots.network.act_max_s, control=control, close_camera=close_camera,
        describe_camera=describe_camera,
    )  # fmt: skip


def _camera(robots: RobotsFile, path: str, scenario: Scenario, control: PlantControl | None):
    """(a round's world-state source, settle, close, describe) for the file's camera."""
    if robots.camera.ground_truth:
        control.world()  # reachable, and a world state: or one line now
        return (lambda: control.world), lambda t: None, lambda: None, lambda: f"the ground truth of {control.url}"
    profile_path = Path(path).parent / robots.camera.profile if robots.camera.profile is not None else DEFAULT_PROFILE
    profile = load_profile(profile_path)
    camera = VideoCaptureCamera(robots.camera.source, open_timeout_s=profile.camera.open_timeout_s)
    arena = (scenario.arena.width, scenario.arena.height)

    def for_round() -> VisionLoop:
        return VisionLoop(
            camera, BlobDetector(profile, arena=arena), ObstacleTracker(profile.tracking), arena=arena, goal=(scenario.goal.x, scenario.goal.y),
            timing=profile.camera,
        )  # fmt: skip

    def settle(after: float) -> None:
        """Wait for a frame that arrived after ``after``: the step's outcome, not the frame before it."""
        deadline = time.monotonic() + profile.camera.stale_after_s
        while time.monotonic() < deadline:
            age = camera.age_s
            if age is not None and time.monotonic() - age > after:
                return
            time.sleep(0.002)

    def describe() -> str:
        age = camera.age_s
        return f"{robots.camera.source}, " + ("no frame yet" if age is None else f"newest frame {age:.2f} s old")

    return for_round, settle, camera.close, describe

