"""Vision in the loop on the simulator (app/vision_loop.py): what the camera sees drives the round."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from pushlab.app.config import AppConfig, load_app_config
from pushlab.app.vision_loop import camera_frame, world_source
from pushlab.core.config import ASSETS
from pushlab.robots.lab import Lab, round_seed
from pushlab.robots.rounds import RoundsPlan, train_rounds
from pushlab.robots.scenario import load_scenario
from pushlab.vision.loop import OK, VisionLoop
from pushlab.vision.profile import VisionConfig


@pytest.fixture(scope="module")
def config() -> AppConfig:
    base = load_app_config(ASSETS / "configs" / "tiny.yaml")
    return dataclasses.replace(base, vision=VisionConfig(in_loop=True), rounds=dataclasses.replace(base.rounds, step_cap=8))


def test_shipped_configs_read_the_ground_truth():
    for name in ("paper", "tiny"):
        cfg = load_app_config(ASSETS / "configs" / f"{name}.yaml")
        assert cfg.vision == VisionConfig() and world_source(cfg) is None
        lab = Lab(cfg, load_scenario("open"), round_seed(0, 0), world_source=world_source(cfg))
        assert camera_frame(lab) is None


def test_the_camera_sees_the_simulated_world(config):
    scenario = load_scenario("paper-8b")
    lab = Lab(config, scenario, round_seed(2, 0), world_source=world_source(config))
    source = lab.vision.source
    assert isinstance(source, VisionLoop)
    for _ in range(4):
        truth = lab.plant.world.view()
        lab.step()
        seen = source.view
        assert source.status == OK
        assert math.hypot(seen.box.x - truth.box.x, seen.box.y - truth.box.y) < 0.5
        assert abs(seen.box.angle - truth.box.angle) < math.radians(0.5)
        # every obstacle seen, with the simulator's id (the sweeper finds blocks by id) and kind
        pairs = {o.id: o for o in truth.obstacles}
        assert sorted(o.id for o in seen.obstacles) == sorted(pairs)
        for o in seen.obstacles:
            t = pairs[o.id]
            assert (o.kind, o.shape) == (t.kind, t.shape) and math.hypot(o.x - t.x, o.y - t.y) < 0.5
    frame = camera_frame(lab)
    assert frame.shape == (700, 950, 3) and frame.dtype == np.uint8
    assert not np.array_equal(frame, source.frame)  # the detections are drawn on it


def test_same_seed_same_frames_and_the_simulation_draws_as_without_a_camera(config):
    scenario = load_scenario("open")
    a = Lab(config, scenario, round_seed(5, 0), world_source=world_source(config))
    b = Lab(config, scenario, round_seed(5, 0), world_source=world_source(config))
    plain = Lab(config, scenario, round_seed(5, 0))
    for lab in (a, b, plain):
        lab.step()
    assert np.array_equal(a.vision.source.frame, b.vision.source.frame)
    assert a.plant.rng.random() == b.plant.rng.random() == plain.plant.rng.random()


def test_training_with_vision_in_the_loop(config):
    results, learner = train_rounds(RoundsPlan(config, load_scenario("open"), rounds=2, seed=1, world_source=world_source(config)))
    assert [r.steps for r in results] == [8, 8] and learner.steps == 16


def test_a_frozen_camera_stops_the_pushing_until_frames_return(config):
    """The virtual camera freezes (it keeps handing out its last frame, as an unplugged camera's
    driver may): after stale_after_s of simulated time the robots hold; frames return, pushing resumes."""
    frozen = {"on": False, "last": None}
    make = world_source(config)

    def on(world):
        loop = make(world)
        read = loop.camera.read

        def read_or_repeat():
            if not frozen["on"] or frozen["last"] is None:
                frozen["last"] = read()
            return frozen["last"]

        loop.camera.read = read_or_repeat
        return loop

    cfg = dataclasses.replace(config, rounds=dataclasses.replace(config.rounds, step_cap=6))
    lab = Lab(cfg, load_scenario("open"), round_seed(3, 0), world_source=on)
    lab.step()
    lab.step()
    frozen["on"] = True
    statuses = []
    for _ in range(4):  # one push period is 0.25 s: the second frozen look is past stale_after_s = 0.5 s
        lab.step()
        statuses.append(lab.vision.source.status)
    assert statuses[:1] == ["ok"] and statuses[2:] == ["stale", "stale"]
    held = lab.held_periods
    assert held >= 2 and len(lab.learning.records) <= 3
    box = lab.plant.world.box_pose()
    lab.step()
    assert math.dist(lab.plant.world.box_pose()[:2], box[:2]) < 0.05  # held: the box stands still
    frozen["on"] = False
    result = lab.run()
    assert result.steps == 6 and lab.held_periods == held + 1
    assert lab.vision.source.status == OK
