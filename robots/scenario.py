"""Scenario files (docs/scenarios.md): arena, box, goal, robots in their sequence, obstacles.

The format is public and kept stable; ``assets/scenarios/*.yaml`` are examples. Errors name
the offending path, e.g. ``obstacles[3].radius: must be > 0, got -4``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..core.config import ASSETS, read_shipped, shipped_names, shipped_path
from ..core.schema import ConfigError, bounded, build_from_yaml
from ..core.world import FIXED, REMOVABLE, Shape

SCENARIOS = ASSETS / "scenarios"
MOBILE, ARM = "mobile", "arm"
CAN_SWEEP = {MOBILE: True, ARM: False}  # a mobile robot can leave the box to sweep a block; an arm cannot reach
ROBOT_RADIUS = 5.0
COORD = 1e5  # the largest arena side: positions and sizes are checked against the arena


@dataclass(frozen=True)
class ArenaSpec:
    width: float = bounded(gt=0, le=COORD)
    height: float = bounded(gt=0, le=COORD)


@dataclass(frozen=True)
class BoxSpec:
    width: float = bounded(gt=0, doc="along the box's x axis (the long side)")
    height: float = bounded(gt=0)
    x: float
    y: float
    angle_deg: float = bounded(ge=-360, le=360, default=0.0)


@dataclass(frozen=True)
class GoalSpec:
    x: float
    y: float
    tolerance: float = bounded(gt=0, default=25.0, doc="a round succeeds within this of the goal")


@dataclass(frozen=True)
class RobotEntry:
    """A robot; the order of entries is the sequence of sequential Q-learning."""

    name: str
    kind: str = bounded(choices=(MOBILE, ARM))
    x: float = bounded(doc="a mobile robot's start, an arm's base")
    y: float
    reach: float | None = bounded(gt=0, default=None, doc="arm only: how far the end effector reaches")

    def validate(self) -> None:
        if not self.name or not self.name.replace("-", "").replace("_", "").isalnum():
            raise ConfigError("name", f"must be letters, digits, - or _, got {self.name!r}")
        if self.kind == ARM and self.reach is None:
            raise ConfigError("reach", "missing required key (an arm needs its reach)")
        if self.kind == MOBILE and self.reach is not None:
            raise ConfigError("reach", "only an arm has a reach")


@dataclass(frozen=True)
class ObstacleEntry:
    kind: str = bounded(choices=(FIXED, REMOVABLE))
    shape: Shape
    x: float
    y: float
    radius: float | None = bounded(gt=0, default=None, doc="circles")
    size: float | None = bounded(gt=0, default=None, doc="squares: the side")
    id: int | None = bounded(ge=0, le=1_000_000, default=None, doc="its id in the world; by default the next free one")

    def validate(self) -> None:
        if self.shape == Shape.CIRCLE:
            if self.radius is None:
                raise ConfigError("radius", "missing required key (a circle needs its radius)")
            if self.size is not None:
                raise ConfigError("size", "a circle has a radius, not a size")
        else:
            if self.size is None:
                raise ConfigError("size", "missing required key (a square needs its size)")
            if self.radius is not None:
                raise ConfigError("radius", "a square has a size, not a radius")

    @property
    def extent(self) -> float:
        """The obstacle's size as the learning core's ``Obstacle.size``: radius or side."""
        return self.radius if self.shape == Shape.CIRCLE else self.size


@dataclass(frozen=True)
class RandomObstacles:
    """Extra fixed posts placed at random (seeded) where they overlap nothing."""

    count: int = bounded(ge=0, le=100, default=0)
    seed: int = bounded(ge=0, le=2**32 - 1, default=0)
    radius_min: float = bounded(gt=0, default=15.0)
    radius_max: float = bounded(gt=0, default=35.0)

    def validate(self) -> None:
        if self.radius_min > self.radius_max:
            raise ConfigError("radius_min", f"must be <= radius_max ({self.radius_max:g}), got {self.radius_min:g}")


@dataclass(frozen=True)
class DynamicSpec:
    """Random appearance of removable blocks while a round runs."""

    removable_rate_per_1000_steps: float = bounded(ge=0, le=1000, default=0.0)
    size: float = bounded(gt=0, default=30.0, doc="side of the blocks that appear")


@dataclass(frozen=True)
class Scenario:
    name: str
    arena: ArenaSpec
    box: BoxSpec
    goal: GoalSpec
    robots: tuple[RobotEntry, ...] = bounded(min_len=1)
    obstacles: tuple[ObstacleEntry, ...] = bounded(default=())
    random_obstacles: RandomObstacles = bounded(default=RandomObstacles())
    dynamic: DynamicSpec = bounded(default=DynamicSpec())
    description: str = bounded(default="", doc="one line for `pushlab scenarios`")

    @property
    def obstacle_ids(self) -> list[int]:
        """The world ids of the obstacles, in their order: the ids they name, the next free ones for the others."""
        next_id = max((o.id for o in self.obstacles if o.id is not None), default=-1) + 1
        ids = []
        for o in self.obstacles:
            if o.id is None:
                o_id, next_id = next_id, next_id + 1
            else:
                o_id = o.id
            ids.append(o_id)
        return ids

    def validate(self) -> None:
        if "\n" in self.description:
            raise ConfigError("description", "must be one line")
        names = [r.name for r in self.robots]
        for i, name in enumerate(names):
            if name in names[:i]:
                raise ConfigError(f"robots[{i}].name", f"must be unique, got {name!r} twice")
        ids = [o.id for o in self.obstacles]
        for i, oid in enumerate(ids):
            if oid is not None and oid in ids[:i]:
                raise ConfigError(f"obstacles[{i}].id", f"must be unique, got {oid} twice")
        w, h = self.arena.width, self.arena.height
        box = self.box_polygon()
        if not inside(box, w, h):
            raise ConfigError("box", "must lie inside the arena")
        if not (0 <= self.goal.x <= w and 0 <= self.goal.y <= h):
            raise ConfigError("goal", f"must lie inside the arena, got ({self.goal.x:g}, {self.goal.y:g})")
        placed: list[tuple[str, np.ndarray]] = []  # path, outline
        bodies = [(f"obstacles[{i}]", o.shape, o.x, o.y, o.extent) for i, o in enumerate(self.obstacles)]
        bodies += [(f"robots[{i}]", Shape.CIRCLE, r.x, r.y, ROBOT_RADIUS) for i, r in enumerate(self.robots)]
        for path, shape, x, y, size in bodies:
            poly = outline(shape, x, y, size)
            if not inside(poly, w, h):
                raise ConfigError(path, "must lie inside the arena")
            if polygons_overlap(poly, box):
                raise ConfigError(path, "overlaps the box")
            for other, other_poly in placed:
                if polygons_overlap(poly, other_poly):
                    raise ConfigError(path, f"overlaps {other}")
            placed.append((path, poly))
        for i, r in enumerate(self.robots):
            path = f"robots[{i}]"
            if r.kind == ARM and math.hypot(self.box.x - r.x, self.box.y - r.y) > r.reach:
                raise ConfigError(f"{path}.reach", f"must reach the box, got {r.reach:g}")

    def box_polygon(self) -> np.ndarray:
        return rectangle(self.box.x, self.box.y, self.box.width, self.box.height, math.radians(self.box.angle_deg))


def rectangle(x: float, y: float, width: float, height: float, angle: float) -> np.ndarray:
    """Corners of a rotated rectangle, counter-clockwise, shape (4, 2)."""
    c, s = math.cos(angle), math.sin(angle)
    half = np.array([[-width, -height], [width, -height], [width, height], [-width, height]]) / 2
    return half @ np.array([[c, s], [-s, c]]) + (x, y)


def outline(shape: Shape, x: float, y: float, size: float) -> np.ndarray:
    """A convex polygon for a shape: a square of side ``size``, or a circle of radius ``size``
    (32 sides, circumscribed so that it contains the circle)."""
    if shape == Shape.SQUARE:
        return rectangle(x, y, size, size, 0.0)
    k = 32
    t = np.arange(k) * (2 * math.pi / k)
    r = size / math.cos(math.pi / k)
    return np.column_stack((x + r * np.cos(t), y + r * np.sin(t)))


def polygons_overlap(a: np.ndarray, b: np.ndarray) -> bool:
    """Separating-axis test for two convex polygons (touching counts as no overlap)."""
    for poly in (a, b):
        edges = np.roll(poly, -1, axis=0) - poly
        normals = np.column_stack((-edges[:, 1], edges[:, 0]))
        pa, pb = a @ normals.T, b @ normals.T
        if ((pa.max(axis=0) <= pb.min(axis=0) + 1e-9) | (pb.max(axis=0) <= pa.min(axis=0) + 1e-9)).any():
            return False
    return True


def inside(poly: np.ndarray, width: float, height: float, margin: float = 0.0) -> bool:
    """Is the polygon on the floor, at least ``margin`` off the walls?"""
    return bool((poly >= margin).all() and (poly[:, 0] <= width - margin).all() and (poly[:, 1] <= height - margin).all())


def scenario_path(name_or_file: str) -> Path:
    """A shipped scenario by name (``paper-8b``) or a file path."""
    return shipped_path(SCENARIOS, name_or_file)


def known_scenarios() -> list[str]:
    return shipped_names(SCENARIOS)


def load_scenario(name_or_file: str) -> Scenario:
    """Read and validate a scenario; every problem is a one-line ``ConfigError``."""
    text, path = read_shipped(SCENARIOS, name_or_file, "scenario")
    return build_from_yaml(Scenario, text, str(path), "scenario")
