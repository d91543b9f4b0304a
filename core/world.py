"""The learning core's view of the scene: plain, immutable numbers, no physics.

The vision agent fills a ``WorldView`` from the simulator or from camera frames; the
state encoder and the genetic algorithm read it. Units are the paper's ("units"),
world frame x right, y up, origin at the arena's bottom-left corner (docs/scenarios.md).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from enum import StrEnum

FIXED = "fixed"
REMOVABLE = "removable"


class Shape(StrEnum):
    """An obstacle's outline; the value is the word scenario and schedule files use."""

    CIRCLE = "circle"  # its size is the radius
    SQUARE = "square"  # its size is the side


@dataclass(slots=True)
class Box:
    """The transported box: centre, orientation (radians, CCW) and size (x along ``width``).

    A box and a world view are read every decision step: ``__slots__`` dataclasses (cheap to
    build), plain data all the same, not to be changed once made."""

    x: float
    y: float
    angle: float
    width: float
    height: float

    @property
    def half_diagonal(self) -> float:
        return 0.5 * math.hypot(self.width, self.height)


@dataclass(frozen=True)
class Obstacle:
    """A fixed post or removable block. ``size`` is a circle's radius or a square's side."""

    id: int
    kind: str
    shape: Shape
    x: float
    y: float
    size: float
    angle: float = 0.0


@dataclass(slots=True)
class WorldView:
    """Everything the learning core needs to know about one instant of the world (see ``Box``)."""

    arena_width: float
    arena_height: float
    box: Box
    goal_x: float
    goal_y: float
    obstacles: tuple[Obstacle, ...] = ()

    @property
    def goal_distance(self) -> float:
        return math.hypot(self.goal_x - self.box.x, self.goal_y - self.box.y)
