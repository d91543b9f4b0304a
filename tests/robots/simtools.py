"""Helpers shared by the tests of ``robots/``: scenario files, geometry, frame-by-frame runs.

Nothing here replaces the world: every test runs the real pymunk simulation. These are only
measuring tools (distances to the box, snapshots of the world) and small builders.
"""

from __future__ import annotations

import copy
import dataclasses
import math
from pathlib import Path

import numpy as np
import pymunk
import yaml

from pushlab.core.actions import contact_point
from pushlab.robots.drivers import PushCommand
from pushlab.robots.scenario import SCENARIOS
from pushlab.robots.simulation import Simulation

SHIPPED = ("open", "paper-8a", "paper-8b", "random", "testbed")
ALL_SHAPES = pymunk.ShapeFilter()  # a query filter that sees every category


def scenario_data(name: str) -> dict:
    """A shipped scenario as plain YAML data (a fresh copy)."""
    return copy.deepcopy(yaml.safe_load((SCENARIOS / f"{name}.yaml").read_text(encoding="utf-8")))


def write_scenario(folder: Path, data, name: str = "scenario.yaml") -> Path:
    path = Path(folder) / name
    path.write_text(yaml.safe_dump(data, sort_keys=False), encoding="utf-8")
    return path


def with_rounds(config, **changes):
    """A copy of a lab config with some ``rounds`` values changed."""
    return dataclasses.replace(config, rounds=dataclasses.replace(config.rounds, **changes))


def with_physics(config, **changes):
    return dataclasses.replace(config, physics=dataclasses.replace(config.physics, **changes))


def make_sim(config, scenario, seed: int = 0) -> Simulation:
    return Simulation(scenario, config.physics, config.control, np.random.default_rng(seed))


# -- geometry ----------------------------------------------------------------------------------


def to_box_frame(pose, point):
    bx, by, a = pose
    c, s = math.cos(a), math.sin(a)
    dx, dy = point[0] - bx, point[1] - by
    return (c * dx + s * dy, -s * dx + c * dy)


def to_world(pose, local):
    bx, by, a = pose
    c, s = math.cos(a), math.sin(a)
    return (bx + c * local[0] - s * local[1], by + s * local[0] + c * local[1])


def rotate(pose, vector):
    a = pose[2]
    c, s = math.cos(a), math.sin(a)
    return (c * vector[0] - s * vector[1], s * vector[0] + c * vector[1])


def distance_to_rectangle(local, half_w: float, half_h: float) -> float:
    """Distance from a point (box frame) to the filled rectangle |x| <= hw, |y| <= hh (0 inside)."""
    ox, oy = abs(local[0]) - half_w, abs(local[1]) - half_h
    return math.hypot(max(ox, 0.0), max(oy, 0.0))


def distance_to_box(world, point) -> float:
    """Distance from a world point to the box's outline region (0 when inside the box)."""
    hw, hh = 0.5 * world.box_size[0], 0.5 * world.box_size[1]
    return distance_to_rectangle(to_box_frame(world.box_pose(), point), hw, hh)


def _segments_intersect(p, q, a, b) -> bool:
    def cross(o, u, v):
        return (u[0] - o[0]) * (v[1] - o[1]) - (u[1] - o[1]) * (v[0] - o[0])

    d1, d2, d3, d4 = cross(a, b, p), cross(a, b, q), cross(p, q, a), cross(p, q, b)
    return (d1 > 0) != (d2 > 0) and (d3 > 0) != (d4 > 0)


def _point_segment_distance(p, a, b) -> float:
    ax, ay = b[0] - a[0], b[1] - a[1]
    length2 = ax * ax + ay * ay
    t = 0.0 if length2 == 0 else max(0.0, min(1.0, ((p[0] - a[0]) * ax + (p[1] - a[1]) * ay) / length2))
    return math.hypot(p[0] - a[0] - t * ax, p[1] - a[1] - t * ay)


def segment_rectangle_distance(a, b, half_w: float, half_h: float) -> float:
    """Exact distance between segment a-b and the filled rectangle |x| <= hw, |y| <= hh (box frame)."""
    corners = [(half_w, half_h), (-half_w, half_h), (-half_w, -half_h), (half_w, -half_h)]
    if distance_to_rectangle(a, half_w, half_h) == 0 or distance_to_rectangle(b, half_w, half_h) == 0:
        return 0.0
    edges = list(zip(corners, corners[1:] + corners[:1]))
    if any(_segments_intersect(a, b, c, d) for c, d in edges):
        return 0.0
    return min(
        [distance_to_rectangle(a, half_w, half_h), distance_to_rectangle(b, half_w, half_h)]
        + [_point_segment_distance(c, a, b) for c in corners]
    )


def circle_rectangle_gap(center, radius: float, pose, size) -> float:
    """Gap between a disc and a rotated rectangle (negative: overlap)."""
    return distance_to_rectangle(to_box_frame(pose, center), 0.5 * size[0], 0.5 * size[1]) - radius


def square_corners(x: float, y: float, side: float, angle: float = 0.0) -> np.ndarray:
    c, s = math.cos(angle), math.sin(angle)
    half = 0.5 * side
    local = np.array([[-half, -half], [half, -half], [half, half], [-half, half]])
    return local @ np.array([[c, s], [-s, c]]) + (x, y)


# -- commands ----------------------------------------------------------------------------------


def push_at(alpha: float, force: float, box_size=(120.0, 80.0), beta: float = 0.0) -> PushCommand:
    """The push command an assistant would give for (alpha, beta, F)."""
    px, py, nx, ny = contact_point(alpha, *box_size)
    cb, sb = math.cos(beta), math.sin(beta)
    return PushCommand((px, py), (nx, ny), (nx * cb - ny * sb, nx * sb + ny * cb), float(force))


def side_push(local_contact, normal, force: float) -> PushCommand:
    return PushCommand(tuple(map(float, local_contact)), tuple(map(float, normal)), tuple(map(float, normal)), float(force))


def force_along(feedback_force, pose, direction_local) -> float:
    """A measured world-frame force projected on a box-frame direction."""
    dx, dy = rotate(pose, direction_local)
    return feedback_force[0] * dx + feedback_force[1] * dy


def robot_depths(world) -> list[float]:
    """For each robot: how far its centre is from the box (0 when the centre is inside)."""
    return [distance_to_box(world, r.position) for r in world.robots]
