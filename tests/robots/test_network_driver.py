"""The coordinator's side of the wire (robots/network_driver.py): a real robot server, a fault
proxy between them, and scripted robots that misbehave."""

from __future__ import annotations

import json
import socket
import threading
import time

import pytest
from fault_proxy import FaultProxy
from kinematic_robot import CAPS, KinematicRobot
from wire_client import wait_until

from pushlab.robots.drivers import HoldCommand, Phase, PushCommand
from pushlab.robots.network_driver import NetworkDriver, RobotLinkError
from pushlab.robots.protocol import PROTO, Caps
from pushlab.robots.robot_server import RobotServer

PUSH = PushCommand((-20.0, 0.0), (1.0, 0.0), (1.0, 0.0), 90.0)


@pytest.fixture
def robot():
    return KinematicRobot(period_s=0.05)


@pytest.fixture
def server(robot):
    server = RobotServer(robot, watchdog_s=0.3)
    server.start()
    yield server
    server.close()


@pytest.fixture
def drivers():
    opened = []

    def make(address, **options) -> NetworkDriver:
        opened.append(NetworkDriver("r1", "mobile", *address, **options))
        return opened[-1]

    yield make
    for driver in opened:
        driver.close()



class ScriptedRobot:
    """A robot that says what its script says: ``script(connection, hello)`` for each connection."""

    def __init__(self, script):
        self.script = script
        self.listener = socket.create_server(("127.0.0.1", 0))
        self.listener.settimeout(0.05)
        self.closed = False
        self.connections = 0
        self.thread = threading.Thread(target=self._serve, daemon=True)
        self.thread.start()

    @property
    def address(self):
        return self.listener.getsockname()[:2]

    def _serve(self):
        while not self.closed:
            try:
                sock, _ = self.listener.accept()
            except TimeoutError:
                continue
            except OSError:
                return
            self.connections += 1
            with sock:
                sock.settimeout(2.0)
                try:
                    hello = json.loads(sock.makefile("rb").readline())
                    self.script(sock, hello)
                except (OSError, ValueError):
                    pass

    def close(self):
        self.closed = True
        self.thread.join(timeout=5.0)
        self.listener.close()


def welcome(seq=0, **changes) -> bytes:
    message = {"op": "welcome", "seq": seq, "t": 1.0, "re": 0, "proto": PROTO, "robot": "r1", "kind": "mobile", "caps": CAPS.to_wire(),
               "watchdog_s": 0.5, "period_s": 0.3, "state_hz": 10, "session": "abcd1234"}  # fmt: skip
    message.update(changes)
    return json.dumps(message).encode() + b"\n"


def state(seq) -> bytes:
    return json.dumps({"op": "state", "seq": seq, "t": 1.0, "seq_exec": None, "phase": "hold", "force_on_box": [0, 0], "position": [5, 6],
                       "faults": [], "clamped": 0, "estop": False, "trips": 0}).encode() + b"\n"  # fmt: skip


@pytest.fixture
def scripted():
    opened = []

    def make(script) -> ScriptedRobot:
        opened.append(ScriptedRobot(script))
        return opened[-1]

    yield make
    for robot in opened:
        robot.close()


@pytest.mark.alone  # its deadline is wall time
def test_act_and_done_round_trip_with_feedback(server, robot, drivers):
    driver = drivers(server.address)
    driver.connect()
    assert driver.can_sweep and driver.link.connected and driver.describe().startswith("connected")
    assert driver.feedback().phase == Phase.HOLD
    driver.send(PUSH)
    start = time.monotonic()
    driver.start_act(max_s=5.0)
    assert driver.wait_done(time.monotonic() + 5.0)
    took = time.monotonic() - start
    assert 0.04 <= took <= 1.0  # one to two periods of 0.05 s, and the wire
    feedback = driver.feedback()
    assert (feedback.name, feedback.position, feedback.force_on_box, feedback.phase) == ("r1", (100.0, 200.0), (60.0, 0.0), Phase.PUSH)
    assert robot.command == PushCommand(PUSH.contact, PUSH.normal, PUSH.direction, 60.0)  # clamped on the robot
    wait_until(lambda: driver.link.round_trip_s is not None)
    link = driver.link
    assert 0 < link.round_trip_s < 0.5 and link.telemetry_age_s < 0.5 and not link.degraded
    assert (link.reconnects, link.trips, link.estop, link.gone) == (0, 0, False, False)
    assert driver.describe().endswith(" ms")
    # the robot keeps pushing after done, while the driver pings
    time.sleep(0.6)
    assert robot.moving() and server.status().trips == 0
    driver.estop()
    wait_until(lambda: driver.link.estop)
    driver.start_act(max_s=5.0)
    assert not driver.wait_done(time.monotonic() + 5.0) and "estop" in driver.link.last_error
    driver.clear()
    wait_until(lambda: not driver.link.estop)
    driver.send(HoldCommand((10.0, 20.0)))
    driver.start_act(max_s=5.0)
    assert driver.wait_done(time.monotonic() + 5.0) and driver.feedback().position == (10.0, 20.0)
    driver.close()
    wait_until(lambda: server.status().controller is None)


def test_can_sweep_comes_from_the_welcome(drivers):
    robot = KinematicRobot(caps=Caps(60.0, 40.0, (0.0, 0.0, 800.0, 400.0), can_sweep=False))
    server = RobotServer(robot)
    server.start()
    try:
        driver = drivers(server.address)
        assert driver.can_sweep  # a mobile robot's default, before the welcome
        driver.connect()
        assert not driver.can_sweep
    finally:
        server.close()


def test_connect_failures_are_one_line_naming_the_robot(server, drivers, scripted):
    free = socket.create_server(("127.0.0.1", 0))
    port = free.getsockname()[1]
    free.close()
    cases = [
        (("127.0.0.1", port), "cannot connect"),
        (scripted(lambda sock, hello: sock.sendall(b'{"op":"error","seq":0,"t":1,"re":0,"code":"version","reason":"this robot speaks pushlab-robot/9"}\n')).address, "version"),
        (scripted(lambda sock, hello: sock.sendall(welcome(robot="r7"))).address, "is the mobile r7, not the mobile r1"),
        (scripted(lambda sock, hello: sock.sendall(welcome(proto="pushlab-robot/2"))).address, "version"),
        (scripted(lambda sock, hello: sock.sendall(b"\xff\xfe garbage\n")).address, "a bad message: frame"),
        (scripted(lambda sock, hello: time.sleep(1.0)).address, "no answer within 0.5 s"),
    ]
    first = drivers(server.address)
    first.connect()
    cases.append((server.address, "busy: another controller (pushlab)"))
    for address, words in cases:
        driver = drivers(address, connect_timeout_s=0.5)
        with pytest.raises(RobotLinkError) as error:
            driver.connect()
        message = str(error.value)
        assert words in message and "\n" not in message and f"robot r1 at {address[0]}:{address[1]}" in message


def test_a_two_second_cut_reconnects_and_the_next_act_works(server, robot, drivers):
    proxy = FaultProxy(*server.address, delay_s=0.002, jitter_s=0.002)
    try:
        driver = drivers(proxy.address)
        driver.connect()
        driver.send(PUSH)
        driver.start_act(max_s=5.0)
        assert driver.wait_done(time.monotonic() + 5.0) and robot.moving()
        proxy.cut(2.0)
        driver.start_act(max_s=5.0)  # pending as the link drops: never done
        start = time.monotonic()
        assert not driver.wait_done(time.monotonic() + 0.5)
        assert time.monotonic() - start >= 0.45
        assert not robot.moving()  # the robot stopped on the closed connection
        wait_until(lambda: driver.link.reconnecting, 2.0)
        assert driver.describe().startswith("reconnecting")
        assert wait_until(lambda: driver.link.connected, 10.0) >= 1.0
        link = driver.link
        assert link.reconnects >= 1 and link.trips == 1 and not link.gone
        assert not robot.moving()  # it holds until the next act
        driver.start_act(max_s=5.0)
        assert driver.wait_done(time.monotonic() + 5.0) and robot.moving()
    finally:
        driver.close()
        proxy.close()


def test_degraded_when_telemetry_stops(drivers, scripted):
    def quiet(sock, hello):  # a welcome, one state, then answers nothing but holds the line
        sock.sendall(welcome() + state(1))
        time.sleep(1.5)

    robot = scripted(quiet)
    driver = drivers(robot.address, degraded_after_s=0.3)
    driver.connect()
    assert not driver.link.degraded
    assert 0.2 <= wait_until(lambda: driver.link.degraded, 1.5) <= 1.0
    assert driver.describe().startswith("degraded: no telemetry for")
    assert driver.feedback().position == (5.0, 6.0)  # from the last state


def test_gone_past_give_up_after_s(server, drivers):
    driver = drivers(server.address, give_up_after_s=0.5, connect_timeout_s=0.2)
    driver.connect()
    server.close()
    wait_until(lambda: driver.link.reconnecting, 2.0)
    assert not driver.link.gone
    took = wait_until(lambda: driver.link.gone, 5.0)
    assert took >= 0.3
    assert driver.describe().startswith("gone:") and "\n" not in driver.describe()


@pytest.mark.parametrize(
    "reply, words",
    [
        (b"\x00\x01 not json\n", "frame"),
        (b'{"op":"done","seq":5,"t":1,"re":1,"ok":true,"reason":"","executed":{"primitive":"push","params":{}},"feedback":{}}\n', "params.contact"),
        (b'{"op":"done","seq":5,"t":1,"re":1,"ok":true,"reason":"","executed":{"primitive":"hold","params":{"position":null}},"feedback":{"position":["a",1],"force_on_box":[0,0],"mean_force_on_box":[0,0],"phase":"hold","sweep_done":false}}\n', "feedback.position"),
        (b'{"op":"state","seq":1,"t":1}\n', "order"),
        (b'{"op":"welcome","seq":9,"t":1}\n', "order"),
        (b"[" * 70_000 + b"\n", "frame"),
    ],
    ids=["garbage", "done without params", "done with a bad position", "seq not increasing", "a second welcome", "70 KB line"],
)
def test_a_robot_that_replies_garbage_is_a_link_fault(drivers, scripted, reply, words):
    def liar(sock, hello):
        sock.sendall(welcome() + state(1))
        sock.makefile("rb").readline()  # the act, or a ping
        sock.sendall(reply)
        time.sleep(0.5)

    robot = scripted(liar)
    driver = drivers(robot.address)
    driver.connect()
    driver.send(HoldCommand(None))
    driver.start_act(max_s=1.0)
    assert not driver.wait_done(time.monotonic() + 1.0)
    wait_until(lambda: words in driver.link.last_error, 3.0)
    error = driver.link.last_error
    assert error.startswith("robot r1 at ") and "\n" not in error and len(error) < 400
    wait_until(lambda: robot.connections >= 2, 5.0)  # the link was reset and tried again
