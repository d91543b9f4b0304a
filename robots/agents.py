"""The agents of the paper's section 3 (Fig. 2), talking only through the message bus.

- the vision agent produces the world state and broadcasts it;
- the learning/evolution agent builds the state, runs RL + GA + arbitrator, assigns roles
  (pusher / sweeper / holder), broadcasts the strategy and monitors progress;
- one robot assistant agent per robot turns the strategy into its robot's command
  (contact point, force, constraint matrices) and forwards the robot's feedback upward;
- one physical agent per robot hands commands to its driver and reports feedback.

With two robots that is the paper's six agents; n robots give 2 + 2n.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from enum import StrEnum
from functools import partial
from typing import NamedTuple

from ..core.actions import contact_point
from ..core.decision import Decision, DecisionMaker, Move, MoveKind, reward
from ..core.world import WorldView
from .bus import BROADCAST, Message, MessageBus
from .control import HOLD_ALL, Selection
from .drivers import Command, HoldCommand, Phase, PushCommand, RobotDriver, RobotFeedback, SweepCommand

VISION, LEARNING = "vision", "learning"
ROLES = {MoveKind.PUSH: "pusher", MoveKind.SWEEP: "sweeper", MoveKind.HOLD: "holder"}
STILL = 0.01  # the box moved less than this (and turned less than this in radians): it stood still


class MessageKind(StrEnum):
    """The kinds of message the agents send each other (the bus carries any; its log shows the value)."""

    WORLD_STATE = "world_state"  # vision -> everyone: a WorldView
    STALE = "stale"  # vision -> everyone: no current world state, robots hold
    STRATEGY = "strategy"  # learning -> everyone: a Strategy
    PROGRESS = "progress"  # learning -> everyone: the goal or the step cap reached
    COMMAND = "command"  # assistant -> its robot: a Command
    FEEDBACK = "feedback"  # robot -> its assistant -> learning: a RobotFeedback


def assistant_name(robot: str) -> str:
    return f"assistant-{robot}"


def physical_name(robot: str) -> str:
    return f"robot-{robot}"


# NamedTuples, not frozen dataclasses: every decision step makes a strategy and a step record,
# and a frozen dataclass costs a few times as much to build.


class Strategy(NamedTuple):
    """What the learning agent broadcasts: one move per robot, in the robots' order."""

    step: int
    moves: tuple[Move, ...]
    removable_ids: tuple[int, ...]
    goal: tuple[float, float]
    mechanism: str  # who won the step: RL or GA


class StepRecord(NamedTuple):
    """One decision step, as a round's log keeps it."""

    step: int  # of the round, from 0
    state: int
    actions: tuple[int, ...]  # credited: what was executed (a blocked robot held)
    mechanism: str
    reward: float
    box: tuple[float, float, float]  # x, y, angle after the step
    forces: tuple[float, ...]  # each robot's mean push on the box over the step
    tau: float  # the temperature the step's actions were drawn at
    same_spot: bool  # two robots chose the same contact point
    blocked: int  # robots another robot kept off their spot
    still: bool  # the box did not move (the net push stayed below friction)
    blind: tuple[bool, ...]  # per table: RL drew from a row learning had never set (``QLearner.blind``; () when chosen outside)


class VisionAgent:
    """Turns what is seen (the simulator's ground truth, or camera frames) into the world state.

    A source returns None when it has no current world state (camera frames stale, or the box
    not seen): the agent then broadcasts ``stale`` and every robot holds until views return.
    """

    name = VISION

    def __init__(self, bus: MessageBus, source: Callable[[], WorldView | None]):
        self.bus = bus
        self.source = source
        bus.register(self)

    def observe(self) -> WorldView | None:
        view = self.source()
        if view is None:
            self.bus.send(self.name, BROADCAST, MessageKind.STALE, "no current world state: robots hold")
            return None
        self.bus.send(self.name, BROADCAST, MessageKind.WORLD_STATE, describe_view, view)
        return view

    def receive(self, message: Message) -> None:
        pass


class LearningAgent:
    """The learning/evolution agent: decides, learns from the outcome, watches for the goal."""

    name = LEARNING

    def __init__(self, bus: MessageBus, maker: DecisionMaker, goal_tolerance: float, step_cap: int):
        self.bus = bus
        self.maker = maker
        self.goal_tolerance = goal_tolerance
        self.step_cap = step_cap
        self.records: list[StepRecord] = []
        self.total_reward = 0.0  # of the records, summed as they come
        self.done = False
        self.success = False
        self.decision: Decision | None = None
        self._last_view: WorldView | None = None
        # The learner's step count goes on across rounds (a knowledge base or the last round
        # hands it on); steps of this round count from 0, as schedules and records name them.
        self._first_step = maker.step
        names = tuple(robot.name for robot in maker.robots)
        self._index = {name: i for i, name in enumerate(names)}
        self._forces = [(0.0, 0.0)] * len(names)  # each robot's last reported mean push on the box
        self._blocked = [False] * len(names)  # as last reported: another robot had its spot
        self._describe = partial(describe_strategy, names)
        self._handlers = {MessageKind.FEEDBACK: self._on_feedback, MessageKind.WORLD_STATE: self._on_world, MessageKind.STALE: self._on_stale}
        bus.register(self)

    @property
    def upcoming_step(self) -> int:
        """The step of this round the next decision will belong to (the last one is still to be learned from)."""
        return self.maker.step - self._first_step + (self.decision is not None)

    def receive(self, message: Message) -> None:
        handler = self._handlers.get(message.kind)
        if handler is not None:
            handler(message)

    def _on_feedback(self, message: Message) -> None:
        feedback = message.payload
        i = self._index[feedback.name]
        self._forces[i] = feedback.mean_force_on_box
        self._blocked[i] = feedback.phase == Phase.BLOCKED

    def _on_stale(self, message: Message) -> None:
        # The step's outcome was not seen when it ended: it is neither learned from nor counted.
        self.decision = None

    def _on_world(self, message: Message) -> None:
        view = message.payload
        if self.decision is not None:
            self._learn(view)
        self._last_view = view
        if view.goal_distance <= self.goal_tolerance:
            self.done = self.success = True
            self.bus.send(self.name, BROADCAST, MessageKind.PROGRESS, f"goal reached after {len(self.records)} steps")
            return
        if len(self.records) >= self.step_cap:
            self.done = True
            self.bus.send(self.name, BROADCAST, MessageKind.PROGRESS, f"step cap of {self.step_cap} reached")

    def decide(self, joint: tuple[int, ...] | None = None) -> None:
        """Decide in the world state last seen (RL + GA + arbitrator), or execute ``joint``, a
        joint action chosen outside (``DecisionMaker.execute``), and broadcast the strategy."""
        view = self._last_view
        decision = self.decision = self.maker.decide(view) if joint is None else self.maker.execute(view, joint)
        strategy = Strategy(decision.step, decision.moves, decision.observation.removable_ids, (view.goal_x, view.goal_y), decision.mechanism)
        self.bus.send(self.name, BROADCAST, MessageKind.STRATEGY, self._describe, strategy)

    def _learn(self, view: WorldView) -> None:
        decision, before = self.decision, self._last_view
        r = reward(before, view)
        tau = self.maker.learner.tau
        blocked = tuple(self._blocked)
        credited = self.maker.learn(decision, r, view, blocked)
        b, a = view.box, before.box
        forces = tuple([math.hypot(fx, fy) for fx, fy in self._forces])
        still = math.hypot(b.x - a.x, b.y - a.y) < STILL and abs(b.angle - a.angle) < STILL
        self.total_reward += r
        self.records.append(
            StepRecord(
                decision.step - self._first_step, decision.observation.index, credited, decision.mechanism, r, (b.x, b.y, b.angle), forces,
                tau, self.maker.actions.same_spot(decision.joint), sum(blocked), still, decision.blind,
            )
        )  # fmt: skip
        self.decision = None


class AssistantAgent:
    """Turns its robot's move into a command for the robot, and forwards feedback upward."""

    def __init__(self, bus: MessageBus, robot: str, index: int, box_size: tuple[float, float]):
        self.name = assistant_name(robot)
        self.robot = robot
        self.index = index
        self.box_size = box_size
        self.bus = bus
        self.feedback: RobotFeedback | None = None
        self.selection = HOLD_ALL
        self._physical = physical_name(robot)
        self._handlers = {MessageKind.STRATEGY: self._on_strategy, MessageKind.FEEDBACK: self._on_feedback, MessageKind.STALE: self._on_stale}
        bus.register(self)

    def receive(self, message: Message) -> None:
        handler = self._handlers.get(message.kind)
        if handler is not None:
            handler(message)

    def _on_strategy(self, message: Message) -> None:
        self.bus.send(self.name, self._physical, MessageKind.COMMAND, describe_command, self.command_for(message.payload))

    def _on_feedback(self, message: Message) -> None:
        if message.sender == self._physical:
            self.feedback = message.payload
            self.bus.send(self.name, LEARNING, MessageKind.FEEDBACK, describe_feedback, message.payload)

    def _on_stale(self, message: Message) -> None:
        self.selection = HOLD_ALL
        command = HoldCommand(self.feedback.position if self.feedback is not None else None)
        self.bus.send(self.name, self._physical, MessageKind.COMMAND, describe_command, command)

    def command_for(self, strategy: Strategy) -> Command:
        move = strategy.moves[self.index]
        here = self.feedback.position if self.feedback is not None else None
        if move.kind is MoveKind.PUSH:
            px, py, nx, ny = contact_point(move.alpha, *self.box_size)
            cb, sb = math.cos(move.beta), math.sin(move.beta)
            direction = (nx * cb - ny * sb, nx * sb + ny * cb)
            # Lambda: position control across the push; Lambda' = I - Lambda: force along it.
            self.selection = Selection(direction)
            return PushCommand((px, py), (nx, ny), direction, move.force)
        self.selection = HOLD_ALL
        if move.kind is MoveKind.SWEEP:
            return SweepCommand(strategy.removable_ids, strategy.goal, here)
        return HoldCommand(here)


class PhysicalAgent:
    """A robot: hands each command to its driver, which keeps executing it until the next."""

    def __init__(self, bus: MessageBus, driver: RobotDriver):
        self.name = physical_name(driver.name)
        self.driver = driver
        self.bus = bus
        self._assistant = assistant_name(driver.name)
        bus.register(self)

    def receive(self, message: Message) -> None:
        if message.kind == MessageKind.COMMAND and message.recipient == self.name:
            self.driver.send(message.payload)

    def report(self) -> None:
        self.bus.send(self.name, self._assistant, MessageKind.FEEDBACK, describe_feedback, self.driver.feedback())


# The messages' summaries, written from their payloads only when someone reads them (robots/bus.py).


def describe_view(view: WorldView) -> str:
    b = view.box
    return f"box at ({b.x:.0f}, {b.y:.0f}) {math.degrees(b.angle):.0f} deg, {len(view.obstacles)} obstacles"


def describe_strategy(robots: tuple[str, ...], strategy: Strategy) -> str:
    roles = ", ".join(f"{robot}: {ROLES[move.kind]}" for robot, move in zip(robots, strategy.moves))
    return f"{strategy.mechanism.upper()} wins; {roles}"


def describe_feedback(fb: RobotFeedback) -> str:
    return f"{fb.phase} at ({fb.position[0]:.0f}, {fb.position[1]:.0f}), pushing {math.hypot(*fb.mean_force_on_box):.0f}"


def describe_command(command: Command) -> str:
    if isinstance(command, PushCommand):
        # The assistant's Lambda for this command: position control across the push direction.
        (a, b), (c, d) = Selection(command.direction).position_matrix
        return (
            f"push at ({command.contact[0]:.0f}, {command.contact[1]:.0f}) with {command.force:g}, "
            f"Lambda = [[{a:.2f}, {b:.2f}], [{c:.2f}, {d:.2f}]]"
        )
    if isinstance(command, SweepCommand):
        return f"sweep blocks {list(command.block_ids)} out of the path"
    return "hold"
