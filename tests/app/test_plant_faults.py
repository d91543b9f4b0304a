"""Networked robots when things go wrong: the plant (app/plant.py) driven by a coordinator that
is killed, a link that is cut, a robot that goes away, a second controller, bad robots files.

The plant runs in this process (its robot servers' own status gives the moment each robot
stopped to the millisecond, which the `pushlab plant status` a user runs cannot: its start-up
alone takes longer than a watchdog); the coordinator is the real `pushlab run` where the brief
of a fault is what a user sees, and `connect_robots` in this process where it is what the
coordinator's objects do. Every wait is bounded by a deadline.
"""

from __future__ import annotations

import json
import signal
import socket
import subprocess
import sys
import threading
import time
from collections.abc import Callable
from pathlib import Path

import pytest
import yaml

from pushlab.app.config import load_app_config
from pushlab.app.networked import CLIENT, connect_robots
from pushlab.app.plant import LOCKSTEP, Plant, PlantServer
from pushlab.robots.network_driver import RobotLinkError
from pushlab.robots.rounds import RoundsPlan, run_rounds
from pushlab.robots.scenario import load_scenario
from pushlab.vision.profile import load_profile

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "robots"))  # the robots tests' fault proxy, also when run alone
from fault_proxy import FaultProxy  # noqa: E402

ROOT = Path(__file__).resolve().parents[2]
PAPER = ROOT / "assets" / "configs" / "paper.yaml"
TINY = ROOT / "assets" / "configs" / "tiny.yaml"
WATCHDOG_S = 0.5  # the plant's robots' (Plant's default, as `pushlab plant serve` runs them)
STOP_MARGIN_S = 0.5  # over the watchdog: the servers' 10 Hz state refresh and this machine's load


def pushlab(*args: str) -> list[str]:
    return [sys.executable, "-m", "pushlab", *args]


def wait_for(condition: Callable[[], object], timeout_s: float, what: str, *, every_s: float = 0.02):
    """``condition()``'s first true value within ``timeout_s``; fails the test, saying ``what``, past it."""
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if value := condition():
            return value
        time.sleep(every_s)
    pytest.fail(f"not within {timeout_s} s: {what}")


def start_plant(config_path: Path, scenario: str, overrides: list[str] | None = None) -> PlantServer:
    config = load_app_config(config_path, overrides or [])
    server = PlantServer(Plant(config, load_scenario(scenario), load_profile(config.vision_profile), mode=LOCKSTEP, watchdog_s=WATCHDOG_S), fps=20.0)
    server.start()
    return server


def write_robots(server: PlantServer, path: Path, *, ground_truth: bool = True, network: dict | None = None,
                 address: Callable[[int, str], str] | None = None) -> Path:  # fmt: skip
    """The plant's robots file, on its ground truth (or its camera), with a ``network:`` section and
    robot ``i``'s address replaced by ``address(i, given)`` if given."""
    data = yaml.safe_load(server.robots_yaml())
    if ground_truth:
        data["camera"] = {"ground_truth": True}
    if network:
        data["network"] = network
    if address is not None:
        for i, robot in enumerate(data["robots"]):
            robot["address"] = address(i, robot["address"])
    path.write_text(yaml.safe_dump(data, sort_keys=False))
    return path


def plant_address(server: PlantServer) -> str:
    host, port = server.camera.address
    return f"{host}:{port}"


def one_error_line(stderr: str, *fragments: str) -> str:
    """The one line on stderr, which starts with "error: " and holds every fragment; no traceback."""
    assert "Traceback" not in stderr, stderr
    lines = stderr.splitlines()
    assert len(lines) == 1, stderr
    assert lines[0].startswith("error: "), lines[0]
    for fragment in fragments:
        assert fragment in lines[0], f"{fragment!r} not in {lines[0]!r}"
    return lines[0]


# -- 1. the coordinator killed mid-push -------------------------------------------------------


@pytest.mark.slow
def test_a_coordinator_killed_mid_push_leaves_every_robot_stopped_within_its_watchdog(tmp_path):
    server = start_plant(PAPER, "paper-8b")
    coordinator = None
    try:
        robots = write_robots(server, tmp_path / "robots.yaml", ground_truth=False)  # as --write-robots writes it: the camera
        with open(tmp_path / "coordinator.err", "w") as err:
            coordinator = subprocess.Popen(
                pushlab("run", "--robots", str(robots), "--scenario", "paper-8b", "--kb", "paper-8b-sequential", "--rounds", "1", "--out", str(tmp_path / "out")),
                cwd=ROOT, stdout=subprocess.DEVNULL, stderr=err,
            )  # fmt: skip
        names = [r.name for r in server.plant.robots]

        def pushing() -> dict | None:
            assert coordinator.poll() is None, (tmp_path / "coordinator.err").read_text()
            status = server.status()
            controlled = all(r["controller"] == CLIENT and r["last_act"] is not None for r in status["robots"])
            pushes = any(r["last_act"] == "push" for r in status["robots"])
            return status if controlled and pushes and status["periods"] >= 5 else None

        before = wait_for(pushing, 90.0, "the coordinator pushing with the plant's robots for 5 periods")
        coordinator.send_signal(signal.SIGKILL)
        killed = time.monotonic()
        stopped_after: dict[str, float] = {}

        def all_stopped() -> bool:
            for r in server.status()["robots"]:
                if r["name"] not in stopped_after and r["controller"] is None and r["phase"] == "hold":
                    stopped_after[r["name"]] = time.monotonic() - killed
            return len(stopped_after) == len(names)

        wait_for(all_stopped, 10.0, "every robot stopped after the kill", every_s=0.005)
        assert coordinator.wait(timeout=10.0) == -signal.SIGKILL
        for name in names:
            assert stopped_after[name] <= WATCHDOG_S + STOP_MARGIN_S, (name, stopped_after)

        def cli_status() -> dict | None:
            result = subprocess.run(pushlab("plant", "status", plant_address(server), "--json"), cwd=ROOT, capture_output=True, text=True, timeout=60)
            assert result.returncode == 0, result.stderr
            status = json.loads(result.stdout)
            return status if all(r["controller"] is None and r["phase"] == "hold" for r in status["robots"]) else None

        status = wait_for(cli_status, 60.0, "`pushlab plant status` showing every robot stopped", every_s=0.1)
        # A closed connection with an act in force is one watchdog trip (docs/robot-protocol.md, Safety).
        assert [(r["name"], r["trips"]) for r in status["robots"]] == [(name, 1) for name in names]
        assert status["periods"] >= before["periods"]
        print(f"stopped after the kill, s: {', '.join(f'{n} {t:.3f}' for n, t in stopped_after.items())}")
    finally:
        if coordinator is not None and coordinator.poll() is None:
            coordinator.kill()
            coordinator.wait(timeout=10.0)
        server.close()
