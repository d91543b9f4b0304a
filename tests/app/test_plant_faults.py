"""Networked robots when things go wrong: the plant (app/plant.py) driven by a coordinator that
is killed, a link that is cut, a robot that goes away, a second controller, bad robots files.

The plant runs in this process: its robot servers' own status gives the moment each robot
stopped to a few milliseconds, which `pushlab plant status` cannot (its start-up alone takes
longer than a watchdog; it is run too, for what a user sees). The coordinator is the real
`pushlab run` where the test is what a user sees of a fault, and `connect_robots` in this
process where it is what the coordinator's objects do. Every wait is bounded by a deadline.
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
from pushlab.app.plant import Pace, Plant, PlantServer
from pushlab.core.knowledge import knowledge_path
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


def start_plant(config_path: Path, scenario: str) -> PlantServer:
    """The plant of ``pushlab plant serve --config CONFIG --scenario SCENARIO``, in lockstep, started."""
    config = load_app_config(config_path, [])
    server = PlantServer(Plant(config, load_scenario(scenario), load_profile(config.vision_profile), mode=Pace.LOCKSTEP, watchdog_s=WATCHDOG_S), fps=20.0)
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
    """The one line on stderr besides the progress lines ("run [...] 1/3 rounds ..."), which is the
    last, starts with "error: " and holds every fragment; no traceback."""
    assert "Traceback" not in stderr, stderr
    lines = [line for line in stderr.splitlines() if not line.startswith("run [")]
    assert len(lines) == 1 and stderr.endswith(lines[0] + "\n"), stderr
    assert lines[0].startswith("error: "), lines[0]
    for fragment in fragments:
        assert fragment in lines[0], f"{fragment!r} not in {lines[0]!r}"
    return lines[0]


@pytest.fixture
def tiny_plant():
    server = start_plant(TINY, "open")
    yield server
    server.close()


# -- 1. the coordinator killed mid-push -------------------------------------------------------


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


# -- 2. a link cut for 2 s mid-round ---------------------------------------------------------

CUT_S = 2.0
ACT_MAX_S = 0.5  # a held period lasts this long: an act not done by then is not waited for
CUT_AFTER_PERIODS = 20
SEED = 1  # its round reaches the goal in 305 steps in one process
STEP_CAP = 2000  # far beyond it: the round ends at the goal


class PeriodCounter:
    """A round's recorder that counts what its lab did: the push periods run (one per step
    executed, ``after_step``), and those held for want of a world state (the lab's own count)."""

    def __init__(self):
        self.periods = 0
        self.held = 0
        self.hold_runs = 0  # runs of consecutive held periods
        self.last_held_at = -1  # the period (counted from 1) last held

    def after_step(self, lab) -> None:
        self.periods += 1
        if lab.held_periods > self.held:
            if self.last_held_at != self.periods - 1:
                self.hold_runs += 1
            self.held, self.last_held_at = lab.held_periods, self.periods

    def round_finished(self, round_index: int, records) -> None:
        """Nothing to keep: the records come back in the round's result."""


@pytest.fixture
def paper_plant():
    server = start_plant(PAPER, "paper-8b")
    yield server
    server.close()


@pytest.mark.slow
def test_a_link_cut_for_2_s_mid_round_holds_the_team_and_the_round_goes_on_to_the_goal(paper_plant, tmp_path):
    target = paper_plant.plant.servers[1].address
    proxy = FaultProxy(*target)
    try:
        proxy_address = "{}:{}".format(*proxy.address)
        path = write_robots(paper_plant, tmp_path / "robots.yaml", network={"act_max_s": ACT_MAX_S}, address=lambda i, given: proxy_address if i == 1 else given)
        config = load_app_config(PAPER, [f"rounds.step_cap={STEP_CAP}"])
        scenario = load_scenario("paper-8b")
        robots = connect_robots(str(path), scenario)
        cut_at_period: list[int] = []

        def cut_after_some_periods() -> None:
            deadline = time.monotonic() + 60.0
            while paper_plant.plant.periods < CUT_AFTER_PERIODS and time.monotonic() < deadline:
                time.sleep(0.005)
            cut_at_period.append(paper_plant.plant.periods)
            proxy.cut(CUT_S)

        counter = PeriodCounter()
        cutter = threading.Thread(target=cut_after_some_periods, daemon=True)
        try:
            cutter.start()
            started = time.monotonic()
            (result,) = run_rounds(RoundsPlan(config, scenario, rounds=1, seed=SEED, knowledge=str(knowledge_path("paper-8b-sequential")), plant=robots, recorder=counter))
            elapsed = time.monotonic() - started
            links = [d.link for d in robots.drivers]
        finally:
            robots.close()
            cutter.join(timeout=70.0)
        assert cut_at_period and CUT_AFTER_PERIODS <= cut_at_period[0] < result.steps, (cut_at_period, result.steps)
        (here,) = run_rounds(RoundsPlan(config, scenario, rounds=1, seed=SEED, knowledge=str(knowledge_path("paper-8b-sequential"))))
        assert here.success and result.success  # in one process this round reaches the goal, and so it does after the cut
        assert [link.reconnects for link in links] == [0, 1]
        assert proxy.accepted == 2  # the first connection and the one after the cut; those tried while cut were refused
        # While cut the team held: each held period waited out its act's ACT_MAX_S, and the link was
        # down for at least CUT_S, so at least CUT_S / ACT_MAX_S - 1 periods were held.
        assert counter.held >= CUT_S / ACT_MAX_S - 1, counter.held
        # None was learned from, nor the first period after each run of them (no decision to learn from):
        # the periods run are the steps learned from, plus those.
        assert counter.hold_runs >= 1
        assert counter.periods - len(result.records) == counter.held + counter.hold_runs, (counter.periods, result.steps, counter.held)
        assert elapsed >= CUT_S
        # only the cut robot saw its controller's connection close with an act in force: one trip
        assert [r["trips"] for r in paper_plant.status()["robots"]] == [0, 1]
        print(f"cut at period {cut_at_period[0]}: {result.steps} steps to the goal ({here.steps} in one process), "
              f"{counter.periods} periods, {counter.held} held in {counter.hold_runs} run(s), {elapsed:.1f} s")  # fmt: skip
    finally:
        proxy.close()


# -- 3. a robot gone for good ----------------------------------------------------------------

GIVE_UP_S = 1.0


def test_a_robot_gone_past_give_up_after_s_ends_the_run_with_one_line_and_keeps_the_finished_rounds(tiny_plant, tmp_path):
    path = write_robots(tiny_plant, tmp_path / "robots.yaml", network={"give_up_after_s": GIVE_UP_S, "act_max_s": ACT_MAX_S})
    out = tmp_path / "out"
    args = ("run", "--robots", str(path), "--config", str(TINY), "--set", "rounds.step_cap=20", "--scenario", "open", "--rounds", "3", "--seed", "3", "--out", str(out))
    with open(tmp_path / "coordinator.err", "w+") as err:
        coordinator = subprocess.Popen(pushlab(*args), cwd=ROOT, stdout=subprocess.PIPE, stderr=err, text=True)
        try:
            def a_later_round() -> int:
                assert coordinator.poll() is None, (tmp_path / "coordinator.err").read_text()
                return tiny_plant.status()["round"]  # the coordinator began round r: rounds 0 .. r - 1 are over

            finished = wait_for(a_later_round, 60.0, "the coordinator's second round", every_s=0.005)
            r2 = tiny_plant.plant.servers[1]
            host, port = r2.address
            r2.close()  # robot r2 is gone: its port refuses from now on
            gone = time.monotonic()
            stdout, _ = coordinator.communicate(timeout=60.0)
            ended_after = time.monotonic() - gone
        finally:
            if coordinator.poll() is None:
                coordinator.kill()
                coordinator.wait(timeout=10.0)
        err.seek(0)
        stderr = err.read()
    assert coordinator.returncode == 2, stderr
    line = one_error_line(stderr, f"error: robot r2 at {host}:{port}: ", f"down for over {GIVE_UP_S:g} s, giving up")
    # it gave up once the link had been down for give_up_after_s, not before, and not much after
    assert GIVE_UP_S <= ended_after < GIVE_UP_S + 5.0, ended_after
    rows = (out / "rounds.csv").read_text().splitlines()
    assert rows[0].split(",")[:2] == ["round", "steps"] and [row.split(",")[0] for row in rows[1:]] == [str(r) for r in range(finished)], rows
    assert json.loads((out / "summary.json").read_text())["complete"] is False
    assert "(interrupted, of 3)" in stdout
    print(line, f"({ended_after:.2f} s after the robot went)")


# -- 4. one controller at a time --------------------------------------------------------------


def test_a_second_coordinator_is_told_the_robots_are_busy_and_by_whom(tiny_plant, tmp_path):
    path = write_robots(tiny_plant, tmp_path / "robots.yaml")
    scenario = load_scenario("open")
    first = connect_robots(str(path), scenario)
    try:
        wait_for(lambda: all(r["controller"] == CLIENT for r in tiny_plant.status()["robots"]), 10.0, "the first coordinator in control")
        with pytest.raises(RobotLinkError) as refused:
            connect_robots(str(path), scenario)
        line = str(refused.value)
        host, port = tiny_plant.plant.servers[0].address
        assert line == f"robot r1 at {host}:{port}: busy: another controller ({CLIENT}) has it"
        assert "\n" not in line
        # the first keeps its robots: each still has one controller, and it is the first's
        assert all(d.link.connected for d in first.drivers)
        assert [r["controller"] for r in tiny_plant.status()["robots"]] == [CLIENT, CLIENT]
    finally:
        first.close()
    wait_for(lambda: all(r["controller"] is None for r in tiny_plant.status()["robots"]), 10.0, "the robots free once it said bye")
    connect_robots(str(path), scenario).close()  # and now a second one gets them


# -- 5. bad robots files ----------------------------------------------------------------------

CAMERA = {"source": "http://127.0.0.1:9/camera.mjpg"}  # never opened: the robots fail first
ROBOTS = [{"name": "r1", "kind": "mobile", "address": "127.0.0.1:{port}"}, {"name": "r2", "kind": "mobile", "address": "127.0.0.1:{port}"}]


@pytest.fixture
def silent_port():
    """A port that takes connections and never says a word (a robot that hangs)."""
    listener = socket.create_server(("127.0.0.1", 0))
    yield listener.getsockname()[1]
    listener.close()


@pytest.fixture
def closed_port() -> int:
    """A port nothing listens on (a robot that is off): bound, never listened on."""
    with socket.socket() as sock:
        sock.bind(("127.0.0.1", 0))
        yield sock.getsockname()[1]


def robots_data(port: int, **changes) -> dict:
    robots = [{**r, "address": r["address"].format(port=port)} for r in ROBOTS]
    return {"robots": robots, "camera": CAMERA, "network": {"connect_timeout_s": 0.5}, **changes}


def run_on(tmp_path: Path, data: dict) -> subprocess.CompletedProcess:
    path = tmp_path / "bad.yaml"
    path.write_text(yaml.safe_dump(data, sort_keys=False))
    args = ("run", "--robots", str(path), "--config", str(TINY), "--scenario", "open", "--out", str(tmp_path / "out"))
    return subprocess.run(pushlab(*args), cwd=ROOT, capture_output=True, text=True, timeout=60)


@pytest.mark.parametrize(
    "change, fragments",
    [
        (lambda d: d.pop("robots"), ["bad.yaml: robots: missing required key"]),
        (lambda d: d["robots"].reverse() or d["robots"][0].update(name="r9"), ["bad.yaml", "robots: must be the scenario's 'open' robots in its order", "r9"]),
        (lambda d: d["robots"][1].update(kind="arm"), ["robots: must be the scenario's", "('r2', 'arm')"]),
        (lambda d: d["robots"][0].update(address="127.0.0.1"), ["robots[0].address: must be HOST:PORT", "'127.0.0.1'"]),
        (lambda d: d["robots"][1].update(address="127.0.0.1:70000"), ["robots[1].address: must be HOST:PORT", "'127.0.0.1:70000'"]),
        (lambda d: d.update(network={"connect_timeout_s": -1}), ["network.connect_timeout_s: must be in (0, 60], got -1"]),
    ],
    ids=["missing-robots", "not-the-scenarios-robots", "wrong-kind", "address-without-port", "port-out-of-range", "bad-timeout"],
)
def test_a_bad_robots_file_is_one_line(tmp_path, closed_port, change, fragments):
    data = robots_data(closed_port)
    change(data)
    result = run_on(tmp_path, data)
    assert result.returncode == 2, result.stderr
    one_error_line(result.stderr, *fragments)
    assert not (tmp_path / "out" / "rounds.csv").exists()


def test_a_robot_that_is_off_is_one_line_naming_it(tmp_path, closed_port):
    result = run_on(tmp_path, robots_data(closed_port))
    assert result.returncode == 2
    one_error_line(result.stderr, f"robot r1 at 127.0.0.1:{closed_port}: cannot connect")


@pytest.mark.alone  # its deadline is wall time
def test_a_robot_that_does_not_answer_is_one_line_within_its_connect_timeout(tmp_path, silent_port):
    result = run_on(tmp_path, robots_data(silent_port))
    assert result.returncode == 2
    one_error_line(result.stderr, f"robot r1 at 127.0.0.1:{silent_port}: no answer within 0.5 s")
    path = tmp_path / "bad.yaml"  # the file run_on wrote; here the time it takes, without a process's start-up
    started = time.monotonic()
    with pytest.raises(RobotLinkError, match="no answer within 0.5 s"):
        connect_robots(str(path), load_scenario("open"))
    elapsed = time.monotonic() - started
    assert 0.5 <= elapsed < 0.5 + 1.0, elapsed
