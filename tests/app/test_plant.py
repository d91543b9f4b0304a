"""The plant (`pushlab plant serve`) driven over the network as the lab: the coordinator's
rounds on networked robots against the same rounds in one process."""

from __future__ import annotations

import json
import math
import time
import urllib.request
from pathlib import Path

import numpy as np
import pytest

from pushlab.app.config import load_app_config
from pushlab.app.networked import connect_robots
from pushlab.app.plant import Pace, Plant, PlantServer
from pushlab.robots.drivers import HoldCommand
from pushlab.robots.lab import Lab, round_seed
from pushlab.robots.plant_control import PlantControl, PlantError
from pushlab.robots.rounds import RoundsPlan, run_rounds
from pushlab.robots.scenario import load_scenario
from pushlab.robots.world import Refused
from pushlab.vision.profile import load_profile

TINY = Path(__file__).resolve().parents[2] / "assets" / "configs" / "tiny.yaml"


@pytest.fixture
def setup():
    config = load_app_config(TINY, ["rounds.step_cap=60"])
    return config, load_scenario("open")


@pytest.fixture
def plant_server(setup):
    config, scenario = setup
    server = PlantServer(Plant(config, scenario, load_profile(config.vision_profile), mode=Pace.LOCKSTEP), fps=20.0)
    server.start()
    yield server
    server.close()


def robots_file(server: PlantServer, tmp_path: Path, *, ground_truth: bool) -> Path:
    path = tmp_path / "robots.yaml"
    text = server.robots_yaml()
    if ground_truth:
        text = text.replace(f"source: {server.url('/camera.mjpg')}", "ground_truth: true")
    path.write_text(text)
    return path


def test_rounds_over_the_network_on_the_plants_ground_truth_are_the_rounds_in_one_process(setup, plant_server, tmp_path):
    config, scenario = setup
    robots = connect_robots(str(robots_file(plant_server, tmp_path, ground_truth=True)), scenario)
    try:
        networked = run_rounds(RoundsPlan(config, scenario, rounds=2, seed=3, plant=robots))
    finally:
        robots.close()
    here = run_rounds(RoundsPlan(config, scenario, rounds=2, seed=3))
    assert [r.steps for r in networked] == [r.steps for r in here]
    assert all(r.steps > 5 for r in here)
    for a, b in zip(networked, here):
        assert a.records == b.records  # every state, action, reward, box pose and force, to the last bit
    status = plant_server.status()
    assert status["periods"] >= sum(r.steps for r in here)
    assert [r["trips"] for r in status["robots"]] == [0, 0]


def test_the_plants_status_lists_its_robots(plant_server):
    with urllib.request.urlopen(plant_server.url("/status"), timeout=5) as reply:
        status = json.loads(reply.read())
    assert status["scenario"] == "open" and status["mode"] == "lockstep"
    assert [r["name"] for r in status["robots"]] == [r.name for r in plant_server.plant.scenario.robots]
    assert all(r["controller"] is None and r["phase"] == "hold" for r in status["robots"])


def test_floor_changes_reach_the_plant_and_bad_ones_are_refused(plant_server):
    control = PlantControl(plant_server.url("").rstrip("/"))
    oid = control.change_floor("add", kind="fixed", shape="circle", x=600.0, y=150.0, size=10.0)
    assert any(o.id == oid and math.dist((o.x, o.y), (600, 150)) < 1e-9 for o in control.world().obstacles)
    with pytest.raises(Refused, match="no obstacle with id 999"):
        control.change_floor("remove", id=999)
    with pytest.raises(PlantError, match="400"):
        control.change_floor("explode", id=1)


def test_a_new_round_starts_the_plants_floor_from_the_seeds_given(setup, plant_server):
    config, scenario = setup
    control = PlantControl(plant_server.url("").rstrip("/"))
    world_seed, _, claims_seed = round_seed(5, 2).spawn(3)
    control.new_round(2, world_seed, claims_seed)
    here = Lab(config, scenario, round_seed(5, 2))
    assert control.world() == here.plant.view()
    assert plant_server.status()["round"] == 2


def test_a_plant_that_is_not_there_is_one_line():
    control = PlantControl("http://127.0.0.1:9", timeout_s=1.0)
    with pytest.raises(PlantError, match=r"^plant http://127.0.0.1:9/world.json: cannot be reached"):
        control.world()


def test_a_floor_change_on_a_networked_lab_reaches_the_plant(setup, plant_server, tmp_path):
    config, scenario = setup
    robots = connect_robots(str(robots_file(plant_server, tmp_path, ground_truth=True)), scenario)
    try:
        lab = Lab(config, scenario, round_seed(0, 0), plant=robots)
        oid = lab.change_floor(None, "console", "add", kind="removable", shape="square", x=500.0, y=300.0, size=20.0)
        (block,) = [o for o in plant_server.plant.view().obstacles if o.id == oid]
        assert (block.kind, block.x, block.y, block.size) == ("removable", 500.0, 300.0, 20.0)
        with pytest.raises(Refused, match="no obstacle with id 4242"):
            lab.change_floor(None, "console", "remove", oid=4242)
        lab.step()  # the camera (here the ground truth) then shows it to the lab
        assert any(o.id == oid for o in lab.reading().obstacles)
    finally:
        robots.close()


@pytest.mark.slow
def test_rounds_over_the_network_on_camera_frames_reach_the_goal_in_about_the_steps_of_one_process(tmp_path):
    # The vision agent reads only the plant's MJPEG camera through the blob detector; the
    # camera's noise and the detector's errors make the rounds differ, not by much.
    from pushlab.core.knowledge import knowledge_path

    config, scenario = load_app_config(), load_scenario("paper-8b")
    knowledge = str(knowledge_path("paper-8b-sequential"))
    server = PlantServer(Plant(config, scenario, load_profile(config.vision_profile)), fps=20.0)
    server.start()
    try:
        robots = connect_robots(str(robots_file(server, tmp_path, ground_truth=False)), scenario)
        try:
            networked = run_rounds(RoundsPlan(config, scenario, rounds=4, seed=11, knowledge=knowledge, plant=robots))
        finally:
            robots.close()
    finally:
        server.close()
    here = run_rounds(RoundsPlan(config, scenario, rounds=4, seed=11, knowledge=knowledge))
    assert all(r.success for r in networked) and all(r.success for r in here)
    steps_networked, steps_here = np.array([r.steps for r in networked]), np.array([r.steps for r in here])
    # Rounds of one knowledge base spread by a quarter of their mean: the two means may differ by
    # chance, by up to three standard errors of their difference, and not by more.
    error = np.sqrt(steps_networked.var(ddof=1) / len(networked) + steps_here.var(ddof=1) / len(here))
    assert abs(steps_networked.mean() - steps_here.mean()) < 3 * error, (steps_networked, steps_here)


def test_a_plant_with_a_token_refuses_changes_without_it_and_its_robots_file_carries_it(setup, tmp_path):
    config, scenario = setup
    server = PlantServer(Plant(config, scenario, load_profile(config.vision_profile)), token="s3cret-of-the-plant")
    server.start()
    try:
        url = server.url("").rstrip("/")
        with pytest.raises(PlantError, match="401"):
            PlantControl(url).change_floor("add", kind="fixed", shape="circle", x=600.0, y=150.0, size=10.0)
        with pytest.raises(PlantError, match="401"):
            PlantControl(url, token="wrong-token-wrong-token").new_round(0, *round_seed(0, 0).spawn(3)[::2])
        assert PlantControl(url).world().box.x == scenario.box.x  # reading the floor needs no token
        path = tmp_path / "robots.yaml"
        path.write_text(server.robots_yaml())
        assert "plant_token: s3cret-of-the-plant" in path.read_text()
        robots = connect_robots(str(path), scenario)
        try:
            oid = robots.control.change_floor("add", kind="fixed", shape="circle", x=600.0, y=150.0, size=10.0)
            assert any(o.id == oid for o in server.plant.view().obstacles)
        finally:
            robots.close()
    finally:
        server.close()


@pytest.mark.alone  # its deadline is wall time
def test_a_realtime_plant_runs_its_periods_by_the_clock_and_acts_end_within_two(setup, tmp_path):
    config, scenario = setup
    server = PlantServer(Plant(config, scenario, load_profile(config.vision_profile), mode=Pace.REALTIME))
    period_s = config.physics.frames_per_step * config.physics.dt
    server.start()
    try:
        started = server.plant.periods
        time.sleep(4 * period_s)
        assert 2 <= server.plant.periods - started <= 6  # no act given: the floor's time goes on
        robots = connect_robots(str(robots_file(server, tmp_path, ground_truth=True)), scenario)
        try:
            driver = robots.drivers[0]
            driver.send(HoldCommand(None))
            sent = time.monotonic()
            driver.start_act(10.0)
            assert driver.wait_done(sent + 10.0)
            assert time.monotonic() - sent < 2 * period_s + 0.25  # the end of the first period that began after it
        finally:
            robots.close()
    finally:
        server.close()
