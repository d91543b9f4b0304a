"""The console on robots over the network (``pushlab serve --robots``), in a real Chromium: the
robots' links on the page, and the E-STOP reaching every robot within 0.2 s."""

from __future__ import annotations

import time
from pathlib import Path

import pytest

from pushlab.app.config import load_app_config
from pushlab.app.console.runner import LabRunner
from pushlab.app.console.server import Console
from pushlab.app.networked import connect_robots
from pushlab.app.plant import Plant, PlantServer
from pushlab.robots.scenario import known_scenarios, load_scenario
from pushlab.vision.profile import load_profile
from tests.app.console.test_console_browser import CHROMIUM, DEADLINE, FLAGS, TINY, VIEW, playwright_api, pytestmark, wait_for  # noqa: F401

ESTOP_WITHIN_S = 0.2


@pytest.fixture
def networked_console(tmp_path: Path):
    config, scenario = load_app_config(TINY), load_scenario("open")
    plant = PlantServer(Plant(config, scenario, load_profile(config.vision_profile)))
    plant.start()
    robots_file = tmp_path / "robots.yaml"
    robots_file.write_text(plant.robots_yaml().replace(f"source: {plant.url('/camera.mjpg')}", "ground_truth: true"))
    robots = connect_robots(str(robots_file), scenario)
    runner = LabRunner(
        config, scenario, scenario_name="open", scenarios=tuple(known_scenarios()), knowledge_dir=tmp_path / "knowledge", robots=robots,
    )  # fmt: skip
    console = Console(runner, port=0)
    console.start()
    yield console, plant
    console.stop()
    robots.close()
    plant.close()


def latched_after(plant: PlantServer, clicked: float, timeout_s: float = 10.0) -> float:
    """Seconds from ``clicked`` (wall clock) until every robot's e-stop is latched, polled every 2 ms."""
    end = time.monotonic() + timeout_s
    while time.monotonic() < end:
        if all(s.status().estop for s in plant.plant.servers):
            return time.time() - clicked
        time.sleep(0.002)
    raise AssertionError(f"no e-stop latched {timeout_s:g} s after the click")


@pytest.mark.alone  # its deadline is wall time
def test_the_links_are_shown_and_the_e_stop_stops_every_robot_within_0_2_s(networked_console):
    console, plant = networked_console
    with playwright_api.sync_playwright() as p:
        browser = p.chromium.launch(executable_path=CHROMIUM, args=FLAGS, headless=True)
        try:
            page = browser.new_context(viewport=VIEW).new_page()
            page.set_default_timeout(DEADLINE * 1000)
            page.goto(console.url)
            for name in ("r1", "r2"):
                page.get_by_text(f"{name}: connected", exact=False).wait_for()
            page.get_by_text("camera: the ground truth of http://", exact=False).wait_for()
            page.get_by_role("button", name="Run", exact=True).click()
            wait_for(lambda: plant.plant.periods >= 5, "the lab running on the plant's robots")
            assert all(s.status().controller is not None for s in plant.plant.servers)
            estop = page.get_by_role("button", name="E-STOP", exact=True)
            estop.wait_for()
            # Clicked in the page, timed by the page's clock (the machine's wall clock): software
            # WebGL keeps the page's thread busy for seconds here, which a browser on a GPU does
            # not, and Playwright's own click waits for it.
            clicked = estop.evaluate("button => { const t = Date.now(); button.click(); return t; }") / 1000.0
            latency = latched_after(plant, clicked)
            assert latency < ESTOP_WITHIN_S, f"the e-stop took {latency:.3f} s"
            wait_for(lambda: not console.runner.snapshot().running, "the lab paused")
            assert all(str(s.status().phase) == "hold" for s in plant.plant.servers)
            page.get_by_text("e-stop latched", exact=False).first.wait_for()
            page.get_by_role("button", name="Clear E-STOP").click()
            wait_for(lambda: not any(s.status().estop for s in plant.plant.servers), "the e-stop cleared")
        finally:
            browser.close()
