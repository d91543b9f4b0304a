"""What operators can ask of the running lab, checked before it is queued.

Every value that comes from a browser passes through these constructors: types, ranges
and finite numbers are checked here (``BadCommand`` says what is wrong, in one line);
obstacle ids are checked by the world when the runner applies the command.
"""

from __future__ import annotations

import re
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from ...core.knowledge import known_knowledge_bases
from ...core.qlearning import ALGORITHMS
from ...core.world import FIXED, REMOVABLE

TRAIN, EVALUATE = "train", "evaluate"
MODES = (TRAIN, EVALUATE)
MAX_STEPS_PER_S = 10_000.0
MAX_SEED = 2**53 - 1  # the largest whole number a browser holds exactly
KNOWLEDGE_NAME = re.compile(r"[A-Za-z0-9][A-Za-z0-9_.-]{0,80}\.npz")
FLOOR_NAME = re.compile(r"[A-Za-z0-9][A-Za-z0-9_.-]{0,80}\.yaml")


class BadCommand(ValueError):
    """A request the console refuses before it reaches the lab; the message says why."""


def number(name: str, value, low: float, high: float) -> float:
    """``value`` as a float in [low, high], or ``BadCommand``."""
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise BadCommand(f"{name} must be a number, got {str(value)[:40]!r}")
    value = float(value)
    if not low <= value <= high:  # false for NaN too
        raise BadCommand(f"{name} must be in [{low:g}, {high:g}], got {value:g}")
    return value


def integer(name: str, value, low: int, high: int) -> int:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not float(value).is_integer():
        raise BadCommand(f"{name} must be a whole number, got {str(value)[:40]!r}")
    value = int(value)
    if not low <= value <= high:
        raise BadCommand(f"{name} must be in [{low}, {high}], got {value}")
    return value


def choice(name: str, value, options) -> str:
    if value not in options:
        raise BadCommand(f"{name} must be one of {', '.join(options)}, got {str(value)[:40]!r}")
    return value


def knowledge_name(value) -> str:
    """A knowledge-base file name inside the console's knowledge folder (no paths)."""
    if not isinstance(value, str) or not KNOWLEDGE_NAME.fullmatch(value):
        raise BadCommand(f"knowledge file must be a plain file name ending in .npz, got {str(value)[:40]!r}")
    return value


def floor_name(value) -> str:
    """A scenario file name for a saved floor, inside the console's knowledge folder (no paths)."""
    if not isinstance(value, str) or not FLOOR_NAME.fullmatch(value):
        raise BadCommand(f"scenario file must be a plain file name ending in .yaml, got {str(value)[:40]!r}")
    return value


@dataclass(frozen=True)
class Command:
    """Base of every command; ``client`` is who asked (replies go there), None for the lab itself."""

    client: int | None


@dataclass(frozen=True)
class Run(Command):
    pass


@dataclass(frozen=True)
class Pause(Command):
    pass


@dataclass(frozen=True)
class SingleStep(Command):
    pass


@dataclass(frozen=True)
class StepBack(Command):
    """A replay: one step back."""


@dataclass(frozen=True)
class Seek(Command):
    """A replay: show the recording's row ``row`` (from 0, over all its rounds)."""

    row: int

    def __post_init__(self):
        object.__setattr__(self, "row", integer("step", self.row, 0, 10**9))


@dataclass(frozen=True)
class SeekRound(Command):
    """A replay: show the first step of the recording's round ``round`` (from 0, as recorded)."""

    round: int

    def __post_init__(self):
        object.__setattr__(self, "round", integer("round", self.round, 0, 10**9))


REPLAY_ONLY = (StepBack, Seek, SeekRound)  # what only a replay does


@dataclass(frozen=True)
class ResetRound(Command):
    """The current round again from the scenario's start, keeping what has been learned."""


@dataclass(frozen=True)
class SetSpeed(Command):
    steps_per_s: float | None  # None: as fast as possible

    def __post_init__(self):
        if self.steps_per_s is not None:
            object.__setattr__(self, "steps_per_s", number("speed", self.steps_per_s, 0.1, MAX_STEPS_PER_S))


@dataclass(frozen=True)
class SetMode(Command):
    mode: str

    def __post_init__(self):
        choice("mode", self.mode, MODES)


@dataclass(frozen=True)
class SetAlgorithm(Command):
    algorithm: str

    def __post_init__(self):
        choice("algorithm", self.algorithm, ALGORITHMS)


@dataclass(frozen=True)
class SetScenario(Command):
    scenario: str
    known: tuple[str, ...]

    def __post_init__(self):
        choice("scenario", self.scenario, self.known)


@dataclass(frozen=True)
class SetSeed(Command):
    seed: int

    def __post_init__(self):
        object.__setattr__(self, "seed", integer("seed", self.seed, 0, MAX_SEED))


@dataclass(frozen=True)
class SetParameters(Command):
    """Live learning parameters; None leaves one as it is."""

    rl_probability: float | None = None
    epsilon: float | None = None
    mu: float | None = None
    tau: float | None = None

    def __post_init__(self):
        for name, low, high in (("rl_probability", 0.0, 1.0), ("epsilon", 1e-6, 1.0), ("mu", 0.0, 0.999999), ("tau", 1e-3, 100.0)):
            value = getattr(self, name)
            if value is not None:
                object.__setattr__(self, name, number(name, value, low, high))


@dataclass(frozen=True)
class SaveKnowledge(Command):
    """Save the tables as they are; ``replace``: the operator confirmed replacing an existing file."""

    name: str
    replace: bool = False

    def __post_init__(self):
        knowledge_name(self.name)
        switch("replace", self.replace)


@dataclass(frozen=True)
class LoadKnowledge(Command):
    """Load a ready-trained demo by name, or a file of the console's knowledge folder."""

    name: str

    def __post_init__(self):
        if self.name not in known_knowledge_bases():
            knowledge_name(self.name)


@dataclass(frozen=True)
class AddObstacle(Command):
    kind: str
    x: float
    y: float
    size: float

    def __post_init__(self):
        choice("kind", self.kind, (FIXED, REMOVABLE))
        for name in ("x", "y", "size"):
            object.__setattr__(self, name, number(name, getattr(self, name), -1e6, 1e6))


@dataclass(frozen=True)
class RemoveObstacle(Command):
    obstacle_id: int

    def __post_init__(self):
        object.__setattr__(self, "obstacle_id", integer("obstacle id", self.obstacle_id, 0, 2**31))


@dataclass(frozen=True)
class MoveObstacle(Command):
    obstacle_id: int
    x: float
    y: float

    def __post_init__(self):
        object.__setattr__(self, "obstacle_id", integer("obstacle id", self.obstacle_id, 0, 2**31))
        for name in ("x", "y"):
            object.__setattr__(self, name, number(name, getattr(self, name), -1e6, 1e6))


@dataclass(frozen=True)
class SetRandomBlocks(Command):
    on: bool

    def __post_init__(self):
        switch("random blocks", self.on)


@dataclass(frozen=True)
class SetKeepObstacles(Command):
    """Whether the next rounds keep the obstacles as the operator left them (else: the scenario's)."""

    on: bool

    def __post_init__(self):
        switch("keeping obstacles", self.on)


@dataclass(frozen=True)
class SetRecording(Command):
    """Record the lab's steps from the next one on, or stop and save the recording."""

    on: bool

    def __post_init__(self):
        switch("recording", self.on)


@dataclass(frozen=True)
class SaveFloor(Command):
    """Save the floor as it is (the scenario with the operator's obstacles) as a scenario file;
    ``replace``: the operator confirmed replacing an existing file."""

    name: str
    replace: bool = False

    def __post_init__(self):
        floor_name(self.name)
        switch("replace", self.replace)


def switch(what: str, value) -> None:
    if not isinstance(value, bool):
        raise BadCommand(f"{what} must be on or off, got {str(value)[:40]!r}")


class CommandTable:
    """Who handles which command: one handler per command type, found by the command's type.

    A class declares its table once (``commands = CommandTable()``) and marks each handler
    with ``@commands.handles(Run)``; ``find`` returns the handler (a function of the owner and
    the command) or None for a command the class does not handle. The live console's lab
    (``live.LiveLab``) and the replay (``replay.ReplayRunner``) each hold one.
    """

    def __init__(self):
        self._handlers: dict[type[Command], Callable[[Any, Command], str | None]] = {}

    def handles(self, *types: type[Command]):
        """Register the decorated function as the handler of commands of ``types``."""

        def register(handler):
            for kind in types:
                if kind in self._handlers:
                    raise ValueError(f"two handlers of {kind.__name__}")
                self._handlers[kind] = handler
            return handler

        return register

    def find(self, command: Command) -> Callable[[Any, Command], str | None] | None:
        return self._handlers.get(type(command))

    def __contains__(self, command_type: type[Command]) -> bool:
        return command_type in self._handlers
