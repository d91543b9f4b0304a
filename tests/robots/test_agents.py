"""The agents and their message bus (robots/agents.py, robots/bus.py; paper section 3), and sweeping (docs/simulation.md)."""

from __future__ import annotations

import ast
import dataclasses
import math
from collections import Counter
from pathlib import Path

import pytest
from simtools import make_sim, scenario_data, with_rounds, write_scenario

from pushlab.core.actions import contact_point
from pushlab.core.arbitration import RL
from pushlab.core.decision import Move, MoveKind
from pushlab.core.world import WorldView
from pushlab.robots.agents import ROLES, AssistantAgent, MessageKind, PhysicalAgent, Strategy
from pushlab.robots.bus import BROADCAST, MessageBus
from pushlab.robots.drivers import HoldCommand, Phase, PushCommand, RobotDriver, RobotFeedback, SweepCommand
from pushlab.robots.lab import Lab, round_seed
from pushlab.robots.scenario import load_scenario

ROOT = Path(__file__).resolve().parents[2]


def lab_for(config, scenario, seed=0):
    return Lab(config, scenario, round_seed(seed, 0), log_messages=True)


def run_steps(lab, n):
    for _ in range(n):
        lab.step()


# -- the agents of a lab -----------------------------------------------------------------------------


def test_two_robots_make_the_six_agents(tiny_config):
    lab = lab_for(tiny_config, load_scenario("open"))
    assert sorted(lab.bus.agents) == sorted(
        ["vision", "learning", "assistant-r1", "assistant-r2", "robot-r1", "robot-r2"]
    )


def test_bus_log_holds_the_expected_traffic(tiny_config):
    lab = lab_for(tiny_config, load_scenario("open"))
    steps = 4
    run_steps(lab, steps)
    log = list(lab.bus.log)
    assert [m.seq for m in log] == list(range(1, len(log) + 1))  # nothing dropped (the log is large)
    pairs = Counter((m.kind, m.sender, m.recipient) for m in log)
    robots = ("r1", "r2")
    expected = Counter({(MessageKind.WORLD_STATE, "vision", BROADCAST): steps, (MessageKind.STRATEGY, "learning", BROADCAST): steps})
    for r in robots:
        expected[(MessageKind.COMMAND, f"assistant-{r}", f"robot-{r}")] = steps
        expected[(MessageKind.FEEDBACK, f"robot-{r}", f"assistant-{r}")] = steps + 1  # one report before the first step
        expected[(MessageKind.FEEDBACK, f"assistant-{r}", "learning")] = steps + 1
    assert pairs == expected
    for m in log:
        assert m.summary and "\n" not in m.summary
        payload_type = {MessageKind.WORLD_STATE: WorldView, MessageKind.STRATEGY: Strategy, MessageKind.FEEDBACK: RobotFeedback}.get(m.kind)
        if payload_type is not None:
            assert isinstance(m.payload, payload_type)
        else:
            assert isinstance(m.payload, (PushCommand, HoldCommand, SweepCommand))
    # each step: the world state, then the strategy, then the commands, then the feedback
    kinds = [m.kind for m in log]
    per_step = [MessageKind.WORLD_STATE, MessageKind.STRATEGY, *[MessageKind.COMMAND] * 2, *[MessageKind.FEEDBACK] * 4]
    assert kinds == [MessageKind.FEEDBACK] * 4 + per_step * steps
    # people read the kinds as they always were: in the console's log and in a message's line
    assert [f"{kind}" for kind in kinds[4:12]] == ["world_state", "strategy", "command", "command", "feedback", "feedback", "feedback", "feedback"]
    assert repr(log[4]).startswith("Message(5, step 0, vision -> *, world_state: box at (")
    assert log[0].summary.startswith("hold at (")  # a robot's phase, before its first command


def test_messages_are_stamped_with_their_decision_step(tiny_config):
    lab = lab_for(tiny_config, load_scenario("open"))
    run_steps(lab, 4)
    strategies = [m for m in lab.bus.log if m.kind == MessageKind.STRATEGY]
    assert [m.payload.step for m in strategies] == [0, 1, 2, 3]
    assert [m.step for m in strategies] == [m.payload.step for m in strategies]


def test_commands_carry_the_strategy(tiny_config):
    lab = lab_for(tiny_config, load_scenario("open"))
    run_steps(lab, 3)
    log = list(lab.bus.log)
    box = lab.plant.world.box_size
    for i, m in enumerate(log):
        if m.kind != MessageKind.STRATEGY:
            continue
        commands = {c.recipient: c.payload for c in log[i + 1 : i + 3]}
        for index, name in enumerate(("r1", "r2")):
            move, command = m.payload.moves[index], commands[f"robot-{name}"]
            assert move.kind == MoveKind.PUSH  # the sweep needs a removable block, the open floor has none
            px, py, nx, ny = contact_point(move.alpha, *box)
            assert command.contact == pytest.approx((px, py)) and command.normal == pytest.approx((nx, ny))
            assert command.force == move.force
            assert command.direction == pytest.approx((nx * math.cos(move.beta) - ny * math.sin(move.beta), nx * math.sin(move.beta) + ny * math.cos(move.beta)))
        roles = ", ".join(f"{r}: {ROLES[mv.kind]}" for r, mv in zip(("r1", "r2"), m.payload.moves))
        assert roles in m.summary


def test_log_is_bounded_by_the_config(tiny_config):
    config = with_rounds(tiny_config, message_log=10)
    lab = lab_for(config, load_scenario("open"))
    run_steps(lab, 5)
    log = list(lab.bus.log)
    total = 4 + 5 * 8
    assert len(log) == 10
    assert [m.seq for m in log] == list(range(total - 9, total + 1))  # the latest ones are kept
    assert lab.bus.log.maxlen == 10


def _three_robot_scenario(tmp_path):
    data = scenario_data("open")
    data["robots"].append({"name": "r3", "kind": "mobile", "x": 240, "y": 120})
    return load_scenario(str(write_scenario(tmp_path, data)))


def test_three_robots_make_eight_agents_and_three_actions(tiny_config, tmp_path):
    scenario = _three_robot_scenario(tmp_path)
    lab = lab_for(tiny_config, scenario)
    assert len(lab.bus.agents) == 8
    assert {"assistant-r3", "robot-r3"} <= set(lab.bus.agents)
    run_steps(lab, 4)
    records = lab.learning.records
    assert len(records) == 3
    assert all(len(r.actions) == 3 and len(r.forces) == 3 for r in records)
    strategies = [m.payload for m in lab.bus.log if m.kind == MessageKind.STRATEGY]
    assert all(len(s.moves) == 3 for s in strategies)
    commands = Counter(m.recipient for m in lab.bus.log if m.kind == MessageKind.COMMAND)
    assert commands == Counter({"robot-r1": 4, "robot-r2": 4, "robot-r3": 4})


def test_bus_refuses_unknown_recipients_and_duplicate_names():
    bus = MessageBus(50)

    class Named:
        def __init__(self, name):
            self.name = name
            self.got = []

        def receive(self, message):
            self.got.append(message)

    a = Named("a")
    bus.register(a)
    with pytest.raises(ValueError):
        bus.register(Named("a"))
    with pytest.raises(ValueError):
        bus.send("a", "nobody", "x", "to no one")
    b = Named("b")
    bus.register(b)
    bus.send("a", BROADCAST, "x", "to all")
    assert len(a.got) == 0 and len(b.got) == 1  # the sender does not hear itself


def test_a_summary_is_written_from_its_payload_when_first_read():
    bus = MessageBus(50)

    class Named:
        name = "a"

        def receive(self, message):
            pass

    bus.register(Named())
    written = []

    def line(payload):
        written.append(payload)
        return f"value {payload}"

    bus.send("x", "a", "k", line, 7)
    bus.send("x", "a", "k", "as given", 8)
    lazy, given = bus.log
    assert written == []  # nobody has read it yet
    assert lazy.summary == "value 7" and lazy.summary == "value 7" and written == [7]  # written once
    assert given.summary == "as given" and "value 7" in repr(lazy)


def test_messages_sent_by_a_handler_wait_until_it_returns():
    bus = MessageBus(50)
    events = []

    class Relay:
        def __init__(self, name, to):
            self.name, self.to = name, to

        def receive(self, message):
            events.append(f"{self.name} gets {message.kind}")
            if self.to is not None:
                bus.send(self.name, self.to, f"after {message.kind}", "relayed")
                bus.send(self.name, BROADCAST, f"all after {message.kind}", "relayed")
            events.append(f"{self.name} done")

    bus.register(Relay("a", "b"))
    bus.register(Relay("b", None))
    bus.send("outside", "a", "start", "first")
    assert events == [
        "a gets start", "a done",
        "b gets after start", "b done",
        "b gets all after start", "b done",  # a sent it: a does not hear it
    ]  # fmt: skip
    assert [m.kind for m in bus.log] == ["start", "after start", "all after start"]
    assert [m.seq for m in bus.log] == [1, 2, 3]


def test_a_bus_without_a_log_delivers_alike_and_keeps_nothing(tiny_config):
    bus = MessageBus()
    got = Recorder("a")
    bus.register(got)
    written = []
    bus.send("x", "a", "k", lambda payload: written.append(payload) or "line", 7)
    bus.send("x", BROADCAST, "k", "to all", 8)
    assert [(m.seq, m.kind, m.payload) for m in got.got] == [(1, "k", 7), (2, "k", 8)]
    assert len(bus.log) == 0 and written == []  # nothing kept, no line written
    # A lab keeps no log unless asked (the console asks); the steps are the same either way.
    quiet, logged = Lab(tiny_config, load_scenario("open"), round_seed(3, 0)), lab_for(tiny_config, load_scenario("open"), 3)
    run_steps(quiet, 4)
    run_steps(logged, 4)
    assert len(quiet.bus.log) == 0 and quiet.reading(messages=5).messages == ()
    assert len(logged.bus.log) == 4 + 4 * 8 and len(logged.reading(messages=5).messages) == 5
    assert quiet.records == logged.records and quiet.box_pose() == logged.box_pose()


# -- drivers seen only through their interface --------------------------------------------------------


class FakeDriver(RobotDriver):
    """A robot that only records what it is told."""

    def __init__(self, name, kind="mobile", position=(10.0, 20.0)):
        self.name, self.kind = name, kind
        self.position = position
        self.commands = []
        self.reports = 0

    def send(self, command):
        self.commands.append(command)

    def feedback(self):
        self.reports += 1
        return RobotFeedback(self.name, self.position, (1.0, 2.0), (3.0, 4.0), "idle", False)


class Recorder:
    def __init__(self, name):
        self.name = name
        self.got = []

    def receive(self, message):
        self.got.append(message)


def test_fake_driver_receives_the_commands_and_reports_up():
    bus = MessageBus(100)
    learning = Recorder("learning")
    bus.register(learning)
    driver = FakeDriver("f1")
    assistant = AssistantAgent(bus, "f1", 0, (120.0, 80.0))
    physical = PhysicalAgent(bus, driver)
    assert physical.name == "robot-f1" and assistant.name == "assistant-f1"
    assert driver.can_sweep  # a mobile robot

    physical.report()
    assert driver.reports == 1
    up = [m for m in learning.got if m.kind == MessageKind.FEEDBACK]
    assert len(up) == 1 and up[0].sender == "assistant-f1" and up[0].payload.position == (10.0, 20.0)

    push = Strategy(0, (Move(MoveKind.PUSH, math.pi, 0.2, 45.0),), (), (800.0, 580.0), RL)
    bus.send("learning", BROADCAST, MessageKind.STRATEGY, "push", push)
    px, py, nx, ny = contact_point(math.pi, 120.0, 80.0)
    assert len(driver.commands) == 1
    command = driver.commands[0]
    assert isinstance(command, PushCommand)
    assert command.contact == pytest.approx((px, py)) and command.normal == pytest.approx((nx, ny))
    assert command.force == 45.0
    d = (nx * math.cos(0.2) - ny * math.sin(0.2), nx * math.sin(0.2) + ny * math.cos(0.2))
    assert command.direction == pytest.approx(d)
    # the assistant's constraint matrices: force along the push direction, position across it
    (a, b), (c, e) = assistant.selection.force_matrix
    assert [a, b, c, e] == pytest.approx([d[0] * d[0], d[0] * d[1], d[0] * d[1], d[1] * d[1]])

    bus.send("learning", BROADCAST, MessageKind.STRATEGY, "hold", Strategy(1, (Move(MoveKind.HOLD),), (), (800.0, 580.0), RL))
    assert driver.commands[-1] == HoldCommand((10.0, 20.0))  # where the robot last said it was
    assert assistant.selection.position_matrix == ((1.0, 0.0), (0.0, 1.0))

    bus.send("learning", BROADCAST, MessageKind.STRATEGY, "sweep", Strategy(2, (Move(MoveKind.SWEEP),), (4, 7), (800.0, 580.0), RL))
    assert driver.commands[-1] == SweepCommand((4, 7), (800.0, 580.0), (10.0, 20.0))


class InterfaceOnly(RobotDriver):
    """Wraps a simulated driver and lets through nothing but the RobotDriver interface."""

    def __init__(self, inner):
        self._inner = inner
        self.name, self.kind = inner.name, inner.kind
        self.sent = []
        self.reports = 0

    def send(self, command):
        self.sent.append(command)
        self._inner.send(command)

    def feedback(self):
        self.reports += 1
        return self._inner.feedback()


def test_agents_use_drivers_only_through_the_interface(tiny_config):
    lab = lab_for(tiny_config, load_scenario("open"))
    proxies = []
    for agent in lab.physical:
        proxy = InterfaceOnly(agent.driver)
        agent.driver = proxy
        proxies.append(proxy)
    run_steps(lab, 4)
    assert [len(p.sent) for p in proxies] == [4, 4]
    assert [p.reports for p in proxies] == [4, 4]
    assert len(lab.learning.records) == 3


def test_agents_module_does_not_know_the_simulator():
    tree = ast.parse((ROOT / "robots" / "agents.py").read_text(encoding="utf-8"))
    imported = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.ImportFrom):
            # Relative to pushlab.robots: ``.drivers`` is pushlab.robots.drivers, ``..core`` pushlab.core.
            package = ["pushlab", "robots"][: 3 - node.level] if node.level else []
            module = ".".join(package + ([node.module] if node.module else []))
            imported.add(module)
            imported.update(f"{module}.{a.name}" for a in node.names)
        elif isinstance(node, ast.Import):
            imported.update(a.name for a in node.names)
    assert "pushlab.robots.drivers" in imported  # (the walk reads the relative imports)
    simulator = ("pushlab.robots.simulation", "pushlab.robots.sim_driver", "pushlab.robots.world", "pushlab.robots.kinds", "pymunk")
    assert not {m for m in imported if m.startswith(simulator)}


# -- sweeping -------------------------------------------------------------------------------------------


def _corridor_distance(world, point):
    """Distance of a point from the line from the box centre to the goal."""
    bx, by, _ = world.box_pose()
    gx, gy = world.goal
    ux, uy = gx - bx, gy - by
    return abs(ux * (point[1] - by) - uy * (point[0] - bx)) / math.hypot(ux, uy)


def test_sweep_moves_the_block_out_of_the_corridor_and_comes_back(paper_config):
    sim = make_sim(paper_config, load_scenario("testbed"))
    world = sim.world
    arm, mobile = sim.drivers
    (block,) = [o for o in world.obstacles() if o.kind == "removable"]
    assert _corridor_distance(world, (block.x, block.y)) < world.box_radius  # in the way at first
    start, arm_start = mobile.feedback().position, arm.feedback().position
    arm.send(HoldCommand(arm_start))
    mobile.send(SweepCommand((block.id,), world.goal, start))
    frames = sim.run_period(paper_config.rounds.approach_max_frames, paper_config.rounds.sweep_max_frames)
    assert frames < paper_config.rounds.sweep_max_frames  # it finished, not timed out
    assert mobile.feedback().sweep_done
    (moved,) = [o for o in world.obstacles() if o.id == block.id]
    assert _corridor_distance(world, (moved.x, moved.y)) > world.box_radius
    assert math.dist(mobile.feedback().position, start) < 5.0
    assert math.dist(arm.feedback().position, arm_start) < 2.0 and arm.phase == Phase.HOLD


def _ga_only(config):
    return dataclasses.replace(config, arbitration=dataclasses.replace(config.arbitration, rl_probability=0.0))


def test_ga_picks_the_sweep_and_the_roles_follow(paper_config):
    config = _ga_only(paper_config)
    lab = lab_for(config, load_scenario("testbed"))
    world = lab.plant.world
    mobile_start = lab.plant.drivers[1].feedback().position
    lab.step()
    decision = lab.learning.decision
    assert decision.mechanism == "ga"
    assert decision.observation.removable_in_path and decision.observation.removable_ids == (0,)
    assert decision.ga.sweep and decision.ga.fitness == config.ga.sweep_fitness == 10
    strategy = next(m for m in lab.bus.log if m.kind == MessageKind.STRATEGY)
    assert [m.kind for m in strategy.payload.moves] == [MoveKind.HOLD, MoveKind.SWEEP]  # arm holds, mobile sweeps
    assert "arm: holder" in strategy.summary and "mobile: sweeper" in strategy.summary
    commands = {m.recipient: m.payload for m in lab.bus.log if m.kind == MessageKind.COMMAND}
    assert isinstance(commands["robot-arm"], HoldCommand)
    assert commands["robot-mobile"] == SweepCommand((0,), world.goal, mobile_start)
    # the sweep ran within the step: the block is out of the way and the robot is back
    (block,) = world.obstacles()
    assert _corridor_distance(world, (block.x, block.y)) > world.box_radius
    assert math.dist(lab.plant.drivers[1].feedback().position, mobile_start) < 5.0
    lab.step()
    assert lab.learning.records[0].mechanism == "ga"


def test_ga_never_sweeps_without_a_removable_block_in_the_path(paper_config):
    lab = lab_for(_ga_only(paper_config), load_scenario("open"))
    run_steps(lab, 4)
    moves = [mv.kind for m in lab.bus.log if m.kind == MessageKind.STRATEGY for mv in m.payload.moves]
    assert moves == [MoveKind.PUSH] * 8
    assert not any(isinstance(m.payload, SweepCommand) for m in lab.bus.log if m.kind == MessageKind.COMMAND)
