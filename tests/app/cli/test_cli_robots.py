"""`pushlab robot serve`, `pushlab plant serve` and `pushlab plant status` from the command line."""

from __future__ import annotations

import json
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from pushlab.robots.drivers import HoldCommand
from pushlab.robots.network_driver import NetworkDriver
from tests.app.cli.test_cli import ROOT, TINY, assert_usage_error, run

ROBOTS_TESTS = ROOT / "tests" / "robots"  # kinematic_robot.py: a small back end of the wire's tests


def started(args: list[str], ready: str, cwd: Path = ROOT) -> tuple[subprocess.Popen, list[str]]:
    """A pushlab command running, once it printed a line starting with ``ready`` (its lines so far)."""
    process = subprocess.Popen([sys.executable, "-m", "pushlab", *args], cwd=cwd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    lines = []
    for line in process.stdout:
        lines.append(line)
        if line.startswith(ready):
            return process, lines
    process.kill()
    raise AssertionError(f"pushlab {' '.join(args)} ended before {ready!r}: {process.stderr.read()}")


def stopped(process: subprocess.Popen) -> tuple[int, str]:
    process.send_signal(signal.SIGINT)
    try:
        _, err = process.communicate(timeout=30)
    finally:
        process.kill()
    return process.returncode, err


def test_a_robot_of_ones_own_is_served_on_the_protocol():
    process, lines = started(
        ["robot", "serve", "--backend", "kinematic_robot:KinematicRobot", "--param", "name=arm-7", "--port", "0"], "robot arm-7", cwd=ROBOTS_TESTS
    )  # fmt: skip
    try:
        address = lines[-1].split(": ", 1)[1].split()[0]
        host, port = address.rsplit(":", 1)
        driver = NetworkDriver("arm-7", "mobile", host, int(port))
        driver.connect()
        try:
            driver.send(HoldCommand((300.0, 120.0)))
            driver.start_act(2.0)
            assert driver.wait_done(time.monotonic() + 5.0)
            assert driver.feedback().position == (300.0, 120.0)
        finally:
            driver.close()
    finally:
        code, err = stopped(process)
    assert code == 0 and "robot stopped" in err and "Traceback" not in err


@pytest.mark.parametrize(
    "args, fragment",
    [
        (["--backend", "nomodule"], "must be MODULE:CLASS"),
        (["--backend", "no_such_module_here:Robot"], "cannot import no_such_module_here"),
        (["--backend", "json:JSONDecoder"], "json has no MotorBackend subclass JSONDecoder"),
        (["--backend", "kinematic_robot:KinematicRobot", "--param", "wheels=4"], "unexpected keyword argument 'wheels'"),
        (["--backend", "kinematic_robot:KinematicRobot", "--param", "4wheels"], "must be KEY=VALUE"),
        (["--backend", "kinematic_robot:KinematicRobot", "--watchdog", "0"], "--watchdog"),
    ],
)
def test_a_bad_robot_is_one_line(args, fragment):
    result = subprocess.run(
        [sys.executable, "-m", "pushlab", "robot", "serve", *args], cwd=ROBOTS_TESTS, capture_output=True, text=True, timeout=60
    )  # fmt: skip
    assert_usage_error(result, fragment)


def test_plant_serve_writes_its_robots_file_and_status_lists_the_robots(tmp_path):
    robots_file = tmp_path / "robots.yaml"
    process, lines = started(
        ["plant", "serve", "--config", str(TINY), "--scenario", "open", "--write-robots", str(robots_file)], "PushLab plant: http://"
    )  # fmt: skip
    try:
        address = lines[-1].split("http://", 1)[1].split()[0]
        assert "(open, lockstep; robots file" in lines[-1]
        text = robots_file.read_text()
        assert "camera:" in text and "/camera.mjpg" in text and text.count("address:") == 2
        table = run("plant", "status", address)
        assert table.returncode == 0, table.stderr
        rows = table.stdout.splitlines()
        assert rows[0].startswith(f"plant {address}: open, lockstep, round 0")
        assert rows[1].split() == ["robot", "address", "link", "phase", "last", "act", "force", "trips"]
        assert [row.split()[0] for row in rows[2:]] == ["r1", "r2"] and all("no controller" in row for row in rows[2:])
        status = json.loads(run("plant", "status", address, "--json").stdout)
        assert [r["trips"] for r in status["robots"]] == [0, 0] and status["mode"] == "lockstep"
    finally:
        code, err = stopped(process)
    assert code == 0 and "plant stopped" in err


def test_plant_status_of_nothing_is_one_line():
    assert_usage_error(run("plant", "status", "127.0.0.1:9"), "plant 127.0.0.1:9: cannot be reached")
    assert_usage_error(run("plant", "status", "nowhere"), "must be HOST:PORT")
