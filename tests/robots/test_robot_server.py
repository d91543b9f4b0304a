"""The robot's side of the wire (robots/robot_server.py), over real sockets on 127.0.0.1."""

from __future__ import annotations

import dataclasses
import json
import time

import numpy as np
import pytest
from kinematic_robot import CAPS, KinematicRobot
from wire_client import WireClient, wait_until

from pushlab.robots.drivers import HoldCommand, Phase, PushCommand, RobotFeedback, SweepCommand
from pushlab.robots.protocol import MAX_LINE, PROTO, Code
from pushlab.robots.robot_server import RobotServer

PUSH = {"contact": [-20.0, 0.0], "normal": [1.0, 0.0], "direction": [1.0, 0.0], "force": 30.0}


@pytest.fixture
def robot():
    return KinematicRobot(manual=True)


@pytest.fixture
def server(robot):
    server = RobotServer(robot, watchdog_s=0.5)
    server.start()
    yield server
    server.close()


@pytest.fixture
def clients(server):
    opened = []

    def connect() -> WireClient:
        opened.append(WireClient(server.address))
        return opened[-1]

    yield connect
    for client in opened:
        client.close()



def test_welcome_states_the_robot_and_it_starts_stopped(server, robot, clients):
    client = clients()
    welcome = client.hello()
    assert welcome["op"] == "welcome" and welcome["re"] == 0
    assert (welcome["proto"], welcome["robot"], welcome["kind"]) == (PROTO, "r1", "mobile")
    assert welcome["caps"] == CAPS.to_wire()
    assert (welcome["watchdog_s"], welcome["period_s"], welcome["state_hz"]) == (0.5, 0.05, 10.0)
    assert len(welcome["session"]) == 8 and int(welcome["session"], 16) >= 0
    state = client.next()
    assert state["op"] == "state" and state["seq_exec"] is None and state["phase"] == "hold"
    assert (state["faults"], state["clamped"], state["estop"], state["trips"]) == ([], 0, False, 0)
    assert robot.commands == [HoldCommand(None)]  # stopped before anyone spoke
    # telemetry at state_hz: some 10 states a second (generous bounds: the machine is shared)
    start, count = time.monotonic(), 0
    while time.monotonic() - start < 1.0:
        count += client.next()["op"] == "state"
    assert 7 <= count <= 12
    # a restarted server is another session
    other = RobotServer(KinematicRobot())
    other.start()
    try:
        assert other.session != server.session
    finally:
        other.close()


def test_one_controller_busy_for_the_second_observers_let_in(server, clients):
    first = clients()
    assert first.hello(client="coordinator")["op"] == "welcome"
    second = clients()
    busy = second.hello(client="intruder")
    assert busy["op"] == "busy" and busy["holder"] == "coordinator"
    assert second.reply() is None  # then it closes
    observers = [clients() for _ in range(3)]
    for observer in observers:
        assert observer.hello(role="observe", client="screen")["op"] == "welcome"
        assert observer.next()["op"] == "state"
    wait_until(lambda: server.status().observers == 3)
    assert server.status().controller == "coordinator"
    first.send("bye")
    assert first.reply() is None
    wait_until(lambda: server.status().controller is None)
    assert server.status().trips == 0  # a goodbye is not a trip


def test_act_ends_with_the_period_after_it_and_is_clamped(server, robot, clients):
    client = clients()
    client.hello()
    seq = client.send("act", primitive="push", params={**PUSH, "force": 90.0}, max_s=30.0)
    wait_until(lambda: isinstance(robot.command, PushCommand))
    assert robot.command.force == 60.0  # caps.force_max
    time.sleep(0.1)
    assert all(m["op"] != "done" for m in client.seen)  # no period has run
    robot.advance()
    done = client.reply()
    assert done["op"] == "done" and done["re"] == seq and done["ok"] and done["reason"] == ""
    assert done["executed"] == {"primitive": "push", "params": {**PUSH, "force": 60.0}}
    assert done["feedback"] == {"position": [100.0, 200.0], "force_on_box": [60.0, 0.0], "mean_force_on_box": [60.0, 0.0], "phase": "push", "sweep_done": False}
    seq = client.send("act", primitive="hold", params={"position": [900.0, -5.0]}, max_s=30.0)
    robot.advance()
    done = client.reply()
    assert done["re"] == seq and done["executed"]["params"] == {"position": [800.0, 0.0]}
    state = client.wait_for(lambda m: m["op"] == "state" and m["seq_exec"] == seq)
    assert state["clamped"] == 2
    status = server.status()
    assert (status.clamped, status.last_act, status.phase, status.refused) == (2, "hold", Phase.HOLD, 0)
    # an act ends after max_s when no period does
    seq = client.send("act", primitive="approach", params={k: v for k, v in PUSH.items() if k != "force"}, max_s=0.2)
    start = time.monotonic()
    done = client.reply()
    assert done["re"] == seq and done["ok"] and 0.15 <= time.monotonic() - start <= 1.5


def test_watchdog_stops_the_robot_within_watchdog_s_of_the_last_message(server, robot, clients):
    client = clients()
    client.hello()
    client.send("act", primitive="push", params=PUSH, max_s=30.0)
    last = time.monotonic()  # nothing more from the controller
    wait_until(robot.moving)
    wait_until(lambda: not robot.moving())
    stopped_after = time.monotonic() - last
    assert 0.45 <= stopped_after <= 0.5 + 0.25
    done = client.reply()
    assert done["op"] == "done" and not done["ok"] and done["reason"].startswith("watchdog:")
    state = client.wait_for(lambda m: m["op"] == "state")
    assert (state["faults"], state["trips"]) == (["watchdog"], 1)
    # pings keep it alive; the next act clears the fault
    client.send("act", primitive="push", params=PUSH, max_s=30.0)
    for _ in range(8):
        time.sleep(0.1)
        client.send("ping")
    assert robot.moving()
    state = client.wait_for(lambda m: m["op"] == "state")
    assert (state["faults"], state["trips"]) == ([], 1)


@pytest.mark.parametrize("abrupt", [False, True], ids=["closed", "reset"])
@pytest.mark.alone  # its deadline is wall time
def test_a_closed_controller_socket_stops_the_robot_at_once(server, robot, clients, abrupt):
    client = clients()
    client.hello()
    client.send("act", primitive="push", params=PUSH, max_s=30.0)
    wait_until(robot.moving)
    client.close(abrupt=abrupt)
    assert wait_until(lambda: not robot.moving()) < 0.2  # well before the watchdog's 0.5 s
    wait_until(lambda: server.status().controller is None)
    assert server.status().trips == 1
    again = clients()
    assert again.hello()["op"] == "welcome"  # the place is free


def test_stale_act_refused_and_the_robot_holds(server, robot, clients):
    client = clients()
    client.hello()
    seq = client.seq
    client.seq += 1
    client.raw(json.dumps({"op": "act", "seq": seq, "t": time.monotonic() - 10.0, "primitive": "push", "params": PUSH, "max_s": 5.0}).encode() + b"\n")
    done = client.reply()
    assert done["re"] == seq and not done["ok"] and done["reason"].startswith("stale:")
    assert done["executed"] == {"primitive": "hold", "params": {"position": None}}
    assert not robot.moving() and server.status().refused == 1


def test_estop_is_latched_until_clear(server, robot, clients):
    client = clients()
    client.hello()
    client.send("act", primitive="push", params=PUSH, max_s=30.0)
    wait_until(robot.moving)
    estop = client.send("estop")
    cut = client.reply()
    assert not cut["ok"] and cut["reason"].startswith("estop:")  # the act in force, cut short
    assert client.reply()["re"] == estop and not robot.moving()
    for _ in range(3):
        seq = client.send("act", primitive="push", params=PUSH, max_s=30.0)
        done = client.reply()
        assert (done["re"], done["ok"]) == (seq, False) and done["reason"].startswith("estop:")
    assert not robot.moving() and server.status().estop
    assert client.wait_for(lambda m: m["op"] == "state")["estop"] is True
    client.send("clear")
    assert client.reply()["ok"] and not robot.moving()  # unlatched, still stopped
    client.send("act", primitive="push", params=PUSH, max_s=30.0)
    wait_until(robot.moving)
    assert not server.status().estop


# -- 1,000 hostile messages ----------------------------------------------------------------


def hostile_messages(rng: np.random.Generator, n: int):
    """(kind, who sends it, the line or a function of the next seq, the code expected)."""

    def line(**fields) -> bytes:
        return json.dumps(fields, allow_nan=True).encode() + b"\n"

    def act(seq, **changes):
        message = {"op": "act", "seq": seq, "t": time.monotonic(), "primitive": "push", "params": dict(PUSH), "max_s": 5.0}
        message.update({k: v for k, v in changes.items() if not k.startswith("p_")})
        message["params"].update({k[2:]: v for k, v in changes.items() if k.startswith("p_")})
        return line(**message)

    def garbage():
        data = rng.integers(0, 256, int(rng.integers(1, 400)), dtype=np.uint8).tobytes().replace(b"\n", b" ")
        return data + b"\n"

    kinds = [
        ("bad json", "control", lambda s: b'{"op": "act", "seq": ' + str(s).encode() + b", " + garbage(), Code.FRAME),
        ("not an object", "control", lambda s: [b"[1, 2]\n", b'"act"\n', b"42\n", b"null\n", b"\n"][int(rng.integers(5))], Code.FRAME),
        ("NaN literal", "control", lambda s: f'{{"op":"ping","seq":{s},"t":NaN}}\n'.encode(), Code.FRAME),
        ("Infinity force", "control", lambda s: act(s, p_force=float("inf")), Code.FRAME),
        ("-Infinity t", "control", lambda s: f'{{"op":"ping","seq":{s},"t":-Infinity}}\n'.encode(), Code.FRAME),
        ("1e400 t", "control", lambda s: f'{{"op":"ping","seq":{s},"t":1e400}}\n'.encode(), Code.FIELD),
        ("huge max_s", "control", lambda s: act(s, max_s=1e300), Code.FIELD),
        ("huge normal", "control", lambda s: act(s, p_normal=[1e300, 0.0]), Code.FIELD),
        ("seq a string", "control", lambda s: line(op="ping", seq=str(s), t=1.0), Code.FIELD),
        ("seq negative", "control", lambda s: line(op="ping", seq=-1 - s, t=1.0), Code.FIELD),
        ("seq fractional", "control", lambda s: line(op="ping", seq=s + 0.5, t=1.0), Code.FIELD),
        ("seq true", "control", lambda s: line(op="ping", seq=True, t=1.0), Code.FIELD),
        ("t missing", "control", lambda s: line(op="ping", seq=s), Code.FIELD),
        ("op unknown", "control", lambda s: line(op=["fly", "jump", "", "ACT"][int(rng.integers(4))], seq=s, t=1.0), Code.FIELD),
        ("op a number", "control", lambda s: line(op=7, seq=s, t=1.0), Code.FIELD),
        ("a robot's op", "control", lambda s: line(op=["welcome", "state", "done", "busy", "error"][int(rng.integers(5))], seq=s, t=time.monotonic()), Code.ORDER),
        ("a second hello", "control", lambda s: line(op="hello", seq=s, t=time.monotonic(), proto=PROTO, client="x", role="control"), Code.ORDER),
        ("primitive unknown", "control", lambda s: act(s, primitive="dance"), Code.FIELD),
        ("params a list", "control", lambda s: line(op="act", seq=s, t=time.monotonic(), primitive="push", params=[1, 2], max_s=1.0), Code.FIELD),
        ("contact short", "control", lambda s: act(s, p_contact=[1.0]), Code.FIELD),
        ("contact strings", "control", lambda s: act(s, p_contact=["a", "b"]), Code.FIELD),
        ("force negative", "control", lambda s: act(s, p_force=-float(rng.uniform(0.1, 1e6))), Code.FIELD),
        ("force true", "control", lambda s: act(s, p_force=True), Code.FIELD),
        ("normal not unit", "control", lambda s: act(s, p_normal=[float(rng.uniform(1.1, 5)), 0.0]), Code.FIELD),
        ("max_s zero", "control", lambda s: act(s, max_s=0), Code.FIELD),
        ("max_s missing", "control", lambda s: line(op="act", seq=s, t=time.monotonic(), primitive="push", params=PUSH), Code.FIELD),
        ("sweep no blocks", "control", lambda s: line(op="act", seq=s, t=time.monotonic(), primitive="sweep", params={"block_ids": [], "goal": [1, 1], "return_to": None}, max_s=1.0), Code.FIELD),
        ("sweep 65 blocks", "control", lambda s: line(op="act", seq=s, t=time.monotonic(), primitive="sweep", params={"block_ids": list(range(65)), "goal": [1, 1], "return_to": None}, max_s=1.0), Code.FIELD),
        ("hold position nested", "control", lambda s: line(op="act", seq=s, t=time.monotonic(), primitive="hold", params={"position": [[1], [2]]}, max_s=1.0), Code.FIELD),
        ("deep nesting", "control", lambda s: b"[" * int(rng.integers(20_000, 60_000)) + b"\n", Code.FRAME),
        ("deep params", "control", lambda s: act(s, p_contact=json.loads("[" * 300 + "]" * 300)), Code.FIELD),
        ("binary garbage", "control", lambda s: garbage(), Code.FRAME),
        ("stale act", "control", lambda s: act(s, t=time.monotonic() - 100.0, max_s=1.0), Code.STALE),
        ("decreasing seq", "control", lambda s: line(op="ping", seq=max(0, s - 1 - int(rng.integers(0, s + 1))), t=time.monotonic()), Code.ORDER),
        ("act from an observer", "observe", lambda s: act(s), Code.ORDER),
        ("estop from an observer", "observe", lambda s: line(op="estop", seq=s, t=time.monotonic()), Code.ORDER),
        ("70 KB line", "control", lambda s: act(s, p_pad="x" * 70_000), Code.FRAME),
        ("act before hello", "fresh", lambda s: act(0), Code.ORDER),
        ("hello of another version", "fresh", lambda s: line(op="hello", seq=0, t=1.0, proto="pushlab-robot/2", client="x", role="control"), Code.VERSION),
        ("hello of no role", "fresh", lambda s: line(op="hello", seq=0, t=1.0, proto=PROTO, client="x", role="boss"), Code.FIELD),
    ]
    for i in range(n):
        yield kinds[i % len(kinds)] if i < len(kinds) else kinds[int(rng.integers(len(kinds)))]


@pytest.mark.alone  # a connection silent for IDLE_S (5 s) is closed: another test's load can stall a connection that long between its messages
def test_a_thousand_hostile_messages_are_refused_and_the_robot_holds(server, robot, clients):
    rng = np.random.default_rng(23)
    connections = {}

    def connection(role: str) -> WireClient:
        if role == "fresh":
            return clients()
        if role not in connections:
            connections[role] = clients()
            assert connections[role].hello(role=role)["op"] == "welcome"
        return connections[role]

    seen_kinds, closed = set(), 0
    for kind, role, make, code in hostile_messages(rng, 1000):
        client = connection(role)
        data = make(client.seq)
        client.seq += 1
        client.raw(data)
        reply = client.reply()
        assert reply is not None, f"{kind}: closed without a word"
        if reply["op"] == "done":
            assert not reply["ok"] and reply["reason"].startswith(f"{code}:"), (kind, reply)
        else:
            assert reply["op"] == "error" and reply["code"] == code, (kind, reply)
            assert 0 < len(reply["reason"]) < 300 and "\n" not in reply["reason"]
        if role == "fresh" or kind == "70 KB line":
            assert client.reply() is None, f"{kind}: the connection should end"
            connections.pop(role, None)
            closed += 1
        assert not robot.moving(), kind
        seen_kinds.add(kind)
    assert len(seen_kinds) == 40 and closed > 50
    assert server.status().refused == 1000
    assert all(command == HoldCommand(None) for command in robot.commands)  # it never moved
    for client in connections.values():
        client.close()
    wait_until(lambda: server.status().controller is None)
    good = clients()
    assert good.hello()["op"] == "welcome"
    seq = good.send("act", primitive="push", params=PUSH, max_s=30.0)
    wait_until(robot.moving)
    robot.advance()
    done = good.reply()
    assert done["re"] == seq and done["ok"], done


def test_ten_megabytes_without_a_newline_are_cut_off(server, robot, clients):
    client = clients()
    client.hello()
    sent = 0
    try:
        while sent < 10_000_000:
            client.raw(b"x" * 65536)
            sent += 65536
    except OSError:
        pass  # the robot closed it: the rest is not read
    assert sent < 10_000_000  # cut off long before the end (what was sent sat in kernel buffers)
    error = client.reply()
    assert error["op"] == "error" and error["code"] == "frame" and f"{MAX_LINE:,}" in error["reason"]
    wait_until(lambda: server.status().controller is None)


def test_a_silent_client_does_not_stall_the_others(server, robot, clients):
    # it never reads and never speaks: the others get their telemetry and the watchdog works
    mute = clients()
    mute.hello(role="observe")
    client = clients()
    client.hello()
    client.send("act", primitive="push", params=PUSH, max_s=30.0)
    wait_until(robot.moving)
    start = time.monotonic()
    states = 0
    while time.monotonic() - start < 0.9:
        states += client.next()["op"] == "state"
    assert states >= 6
    assert not robot.moving()  # the watchdog, on time, for a controller that stopped speaking


class UnfinishedSweeper(KinematicRobot):
    """A robot whose sweeps are never over: the sweeper is never back."""

    def read(self) -> RobotFeedback:
        feedback = super().read()
        return dataclasses.replace(feedback, sweep_done=False) if isinstance(self.command, SweepCommand) else feedback


SWEEP = {"block_ids": [3], "goal": [700.0, 300.0], "return_to": [100.0, 200.0]}


def test_a_sweep_on_a_lockstep_robot_ends_with_its_period_and_on_a_wall_clock_one_runs_on():
    lockstep = UnfinishedSweeper(manual=True)
    server = RobotServer(lockstep, watchdog_s=5.0)
    server.start()
    client = WireClient(server.address)
    try:
        client.hello()
        seq = client.send("act", primitive="sweep", params=SWEEP, max_s=30.0)
        wait_until(lambda: isinstance(lockstep.command, SweepCommand))
        lockstep.advance()
        start = time.monotonic()
        done = client.reply()
        assert done["re"] == seq and done["ok"] and done["feedback"]["sweep_done"] is False and done["feedback"]["phase"] == "sweep"
        assert time.monotonic() - start < 5.0  # its period's end, not its max_s
    finally:
        client.close()
        server.close()
    wall_clock = UnfinishedSweeper(period_s=0.02)
    server = RobotServer(wall_clock, watchdog_s=5.0)
    server.start()
    client = WireClient(server.address)
    try:
        client.hello()
        start = time.monotonic()
        seq = client.send("act", primitive="sweep", params=SWEEP, max_s=0.5)
        done = client.reply()
        assert done["re"] == seq and done["ok"] and done["feedback"]["sweep_done"] is False
        assert time.monotonic() - start >= 0.45  # over many periods, until its max_s: the sweeper is not back
    finally:
        client.close()
        server.close()
