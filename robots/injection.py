"""Obstacle injections: scheduled changes to the floor while rounds run, and their log.

A schedule file (``--inject FILE``) is YAML with a list of events::

    events:
      - {round: 0, step: 50, action: add, kind: removable, shape: square, x: 400, y: 260, size: 30}
      - {round: every, step: 200, action: move, id: 9, x: 600, y: 300}
      - {round: 2, step: 10, action: remove, id: 4}

Each event is carried out before the decision step it names (steps count from 0 in each
round), through the world's live-change calls that the console's clicks use. The world
may refuse one (a robot stands there, no obstacle has that id); that is logged with its
reason and the round goes on. A schedule is checked whole before a run starts: an unknown
action, an obstacle outside the arena, an event for a round or step that never comes is a
one-line error.

Every injection, from a schedule, the console or the random-block generator, is a row of
the run's ``injections.csv``.
"""

from __future__ import annotations

import contextlib
import csv
import io
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

from ..core.config import ASSETS, read_shipped, shipped_names, shipped_path
from ..core.files import csv_bytes
from ..core.schema import ConfigError, bounded, build_from_yaml
from ..core.world import FIXED, REMOVABLE, Shape
from .scenario import Scenario, inside, outline
from .world import Refused, SimWorld

ADD, REMOVE, MOVE = "add", "remove", "move"
EVERY = "every"
SCHEDULE, CONSOLE, RANDOM = "schedule", "console", "random"  # where an injection came from
SCHEDULES = ASSETS / "schedules"  # the shipped schedules, by name
COLUMNS = ("round", "step", "time", "source", "action", "obstacle_id", "kind", "shape", "x", "y", "size", "accepted", "reason")
_CELL_TYPES = {"round": int, "step": int, "time": float, "obstacle_id": int, "x": float, "y": float, "size": float, "accepted": int}


@dataclass(frozen=True)
class InjectionEvent:
    round: int | str = bounded(ge=0, le=10**9, choices=(EVERY,), doc="the round, from 0, or every")
    step: int = bounded(ge=0, le=10_000_000, doc="before this decision step of the round, from 0")
    action: str = bounded(choices=(ADD, REMOVE, MOVE))
    kind: str | None = bounded(choices=(FIXED, REMOVABLE), default=None, doc="add")
    shape: Shape | None = bounded(default=None, doc="add")
    x: float | None = bounded(default=None, doc="add, move: the centre")
    y: float | None = bounded(default=None, doc="add, move: the centre")
    radius: float | None = bounded(gt=0, default=None, doc="add: a circle's")
    size: float | None = bounded(gt=0, default=None, doc="add: a square's side")
    id: int | None = bounded(ge=0, le=1_000_000, default=None, doc="remove, move: the obstacle's world id")

    def validate(self) -> None:
        needed = {ADD: ("kind", "shape", "x", "y"), REMOVE: ("id",), MOVE: ("id", "x", "y")}[self.action]
        for name in needed:
            if getattr(self, name) is None:
                raise ConfigError(name, f"missing required key (a {self.action} names it)")
        unused = {"kind", "shape", "x", "y", "radius", "size", "id"} - set(needed) - ({"radius", "size"} if self.action == ADD else set())
        for name in sorted(unused):
            if getattr(self, name) is not None:
                raise ConfigError(name, f"not used by {self.action}")
        if self.action == ADD:
            extent, other = ("radius", "size") if self.shape == Shape.CIRCLE else ("size", "radius")
            if getattr(self, extent) is None:
                raise ConfigError(extent, f"missing required key (a {self.shape} needs its {extent})")
            if getattr(self, other) is not None:
                raise ConfigError(other, f"a {self.shape} has a {extent}, not a {other}")

    @property
    def extent(self) -> float | None:
        return self.radius if self.shape == Shape.CIRCLE else self.size


@dataclass(frozen=True)
class Schedule:
    events: tuple[InjectionEvent, ...] = bounded(min_len=1)
    description: str = bounded(default="", doc="one line: what the schedule does")

    def check(self, scenario: Scenario, *, first: int, rounds: int, step_cap: int, source: str) -> None:
        """Refuse what cannot happen in a run of rounds ``first`` .. ``first + rounds - 1`` on
        ``scenario``: a round that never comes, a step beyond the cap, a place outside the arena."""
        w, h = scenario.arena.width, scenario.arena.height
        for i, e in enumerate(self.events):
            where = f"events[{i}]"
            if e.round != EVERY and not first <= e.round < first + rounds:
                raise ConfigError(f"{where}.round", f"round {e.round} never comes: the run has rounds {first}-{first + rounds - 1}", source)
            if e.step >= step_cap:
                raise ConfigError(f"{where}.step", f"step {e.step} never comes: rounds end by step {step_cap - 1} (rounds.step_cap)", source)
            if e.x is not None:
                shape, size = (e.shape, e.extent) if e.action == ADD else (Shape.CIRCLE, 0.0)
                if not inside(outline(shape, e.x, e.y, size), w, h):
                    raise ConfigError(where, f"({e.x:g}, {e.y:g}) is outside the arena ({w:g} x {h:g})", source)

    def first_step(self, round_index: int) -> int | None:
        """The step of round ``round_index``'s first event (``every`` events count in every
        round); None when the schedule leaves the round alone."""
        steps = [e.step for e in self.events if e.round in (EVERY, round_index)]
        return min(steps) if steps else None


def schedule_path(name_or_file: str | Path) -> Path:
    """A shipped schedule by name (``passage-narrowed``) or a file path."""
    return shipped_path(SCHEDULES, name_or_file)


def known_schedules() -> list[str]:
    return shipped_names(SCHEDULES)


def load_schedule(name_or_file: str | Path) -> Schedule:
    """Read and validate a schedule, a shipped one by name or a file; every problem is a
    one-line ``ConfigError``."""
    text, path = read_shipped(SCHEDULES, name_or_file, "schedule")
    return build_from_yaml(Schedule, text, str(path), "schedule")


class InjectionLog:
    """The injections of a run, as ``injections.csv`` rows; each is also handed to ``sink``
    as it happens, when given (the console's session record)."""

    def __init__(self, sink: Callable[[tuple], None] | None = None):
        self.rows: list[tuple] = []
        self.sink = sink

    def add(self, round_index: int, step: int, time: float, source: str, action: str, obstacle_id, kind, shape, x, y, size,
            refusal: str | None = None) -> None:  # fmt: skip
        shown = [None if v is None else round(float(v), 3) for v in (x, y, size)]
        row = (round_index, step, round(time, 3), source, action, obstacle_id, kind, shape, *shown, int(refusal is None), refusal or "")
        self.rows.append(row)
        if self.sink is not None:
            self.sink(row)

    def csv(self) -> bytes:
        return csv_bytes([list(COLUMNS), *self.rows])

    @classmethod
    def of_csv(cls, data: bytes) -> InjectionLog:
        """The log whose ``csv()`` was ``data`` (a resumed run's injections so far), its rows
        typed as ``add`` makes them, so that ``csv()`` gives ``data`` back byte for byte;
        ``ValueError`` for a file of another form."""
        lines = list(csv.reader(io.StringIO(data.decode("utf-8"))))
        if not lines or tuple(lines[0]) != COLUMNS or any(len(line) != len(COLUMNS) for line in lines[1:]):
            raise ValueError(f"its header is not {','.join(COLUMNS)}, or a row has another number of cells")
        log = cls()
        for line in lines[1:]:
            cells = [_CELL_TYPES.get(name, str)(cell) if cell else None for name, cell in zip(COLUMNS, line)]
            cells[-1] = cells[-1] or ""  # an accepted injection's reason is empty, not missing
            log.rows.append(tuple(cells))
        return log

    def carried_out(self, round_index: int, step: int, source: str = SCHEDULE) -> bool:
        """Did the world accept an injection from ``source`` before ``step`` of ``round_index``?"""
        return any(row[:2] == (round_index, step) and row[3] == source and row[-2] == 1 for row in self.rows)


def change_floor(world: SimWorld, log: InjectionLog | None, where: tuple[int, int], source: str, action: str, *,
                 oid: int | None = None, kind=None, shape=None, x=None, y=None, size=None) -> int | None:  # fmt: skip
    """Carry out one change to the floor through the world's live-change calls and log it at
    ``where`` (round, step): the obstacle's id, or ``Refused``, logged with its reason first."""
    if action != ADD:  # the obstacle named, as it is before the change
        known = next((o for o in world.obstacles() if o.id == oid), None)
        if known is not None:
            kind, shape, size = known.kind, known.shape, known.size
    try:
        if action == ADD:
            oid = world.add_obstacle(kind, shape, x, y, size)
        elif action == REMOVE:
            world.remove_obstacle(oid)
        else:
            world.move_obstacle(oid, x, y)
    except Refused as why:
        if log is not None:
            log.add(*where, world.time, source, action, oid, kind, shape, x, y, size, str(why))
        raise
    if log is not None:
        log.add(*where, world.time, source, action, oid, kind, shape, x, y, size)
    return oid


class Injector:
    """Carries out one round's due events on its world, and logs them and the random blocks."""

    def __init__(self, schedule: Schedule | None, round_index: int, log: InjectionLog | None):
        self.events = [e for e in schedule.events if e.round in (EVERY, round_index)] if schedule is not None else []
        self.round = round_index
        self.log = log

    def before_step(self, world: SimWorld, step: int) -> None:
        for e in self.events:
            if e.step == step:
                with contextlib.suppress(Refused):  # logged; the round goes on
                    change_floor(world, self.log, (self.round, step), SCHEDULE, e.action, oid=e.id, kind=e.kind, shape=e.shape, x=e.x, y=e.y, size=e.extent)

    def random_block(self, world: SimWorld, step: int, oid: int) -> None:
        if self.log is not None:
            block = next(o for o in world.obstacles() if o.id == oid)
            self.log.add(self.round, step, world.time, RANDOM, ADD, oid, block.kind, block.shape, block.x, block.y, block.size)


def round_injector(schedule: Schedule | None, round_index: int, log: InjectionLog | None) -> Injector | None:
    """Round ``round_index``'s injector; None when there is nothing to inject nor to log."""
    return None if schedule is None and log is None else Injector(schedule, round_index, log)
