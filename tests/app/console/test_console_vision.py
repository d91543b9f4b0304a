"""The console with vision in the loop: the snapshot carries the camera frame with its detections."""

from __future__ import annotations

import dataclasses

import numpy as np

from pushlab.app.config import load_app_config
from pushlab.app.console.runner import LabRunner
from pushlab.app.vision_loop import world_source
from pushlab.core.config import ASSETS
from pushlab.robots.scenario import known_scenarios, load_scenario
from pushlab.vision.profile import VisionConfig


def runner_for(config) -> LabRunner:
    return LabRunner(
        config, load_scenario("paper-8b"), scenario_name="paper-8b", scenarios=tuple(known_scenarios()), world_source=world_source(config)
    )


def test_the_snapshot_shows_what_the_camera_sees():
    base = load_app_config(ASSETS / "configs" / "tiny.yaml")
    runner = runner_for(dataclasses.replace(base, vision=VisionConfig(in_loop=True)))
    for _ in range(3):
        runner.live.step()
    snap = runner.live.build_snapshot()
    assert snap.camera is not None and snap.camera.shape == (350, 475, 3) and snap.camera.dtype == np.uint8
    assert snap.vision == "ok"
    assert snap.step == 2  # every step ran on a fresh camera view (the third is recorded when the next begins)
    # The box marker (green) is in the picture near where the box is (half size, y down).
    x, y, _ = snap.box
    u, v = int(x / 2), int((700 - y) / 2)
    r, g, b = snap.camera[v - 3 : v + 4, u - 3 : u + 4].reshape(-1, 3).mean(axis=0)
    assert g > r + 40 and g > b + 40


def test_without_vision_there_is_no_camera():
    runner = runner_for(load_app_config(ASSETS / "configs" / "tiny.yaml"))
    runner.live.step()
    snap = runner.live.build_snapshot()
    assert snap.camera is None and snap.vision is None
