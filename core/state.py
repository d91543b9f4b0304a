"""World state encoding of the paper's section 4.1 (Fig. 3): s = (theta, b0 ... b15).

theta is the goal direction in the box frame, binned; bit k of the obstacle code is set
when an obstacle lies in sector k of the detection circle around the box. Obstacles and
walls are represented by points sampled along their outlines, so a large obstacle lights
every sector it reaches into, and distance is measured to its surface, not its centre.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from .schema import ConfigError, bounded
from .world import REMOVABLE, Obstacle, Shape, WorldView

TWO_PI = 2.0 * math.pi


@dataclass(frozen=True)
class StateConfig:
    """How the world is turned into a discrete state."""

    n_theta: int = bounded(ge=1, le=360, doc="bins of the goal direction in the box frame; bin 0 is centred on 0 deg")
    n_sectors: int = bounded(ge=4, le=32, doc="sectors of the detection circle (the paper: 16, 22.5 deg each)")
    detection_range: float = bounded(gt=0, doc="how far around the box obstacles are detected (paper: 72)")
    measured_from: str = bounded(
        choices=("outline", "center"),
        doc="'outline': range counted from the box outline (default reading); 'center': from the box centre (literal)",
    )
    walls_are_obstacles: bool = bounded(doc="walls light sectors as fixed obstacles do")
    outline_spacing: float = bounded(gt=0, le=20, doc="spacing of the points sampled along obstacle and wall outlines")

    def validate(self) -> None:
        if self.n_theta * 2**self.n_sectors >= 2**62:
            raise ConfigError("n_sectors", f"state index would overflow, got {self.n_sectors}")

    @property
    def n_states(self) -> int:
        return self.n_theta * 2**self.n_sectors


@dataclass(frozen=True)
class StateCell:
    """A state index decoded: the goal-direction bin and the bits b0 ... b(n-1) of the obstacle code."""

    theta_bin: int
    sectors: tuple[int, ...]

    @property
    def occupied(self) -> int:
        """How many sectors hold an obstacle."""
        return sum(self.sectors)


@dataclass(frozen=True)
class Observation:
    """The encoded state plus what the GA and the sweep action need to know about it."""

    index: int
    theta_bin: int
    code: int
    goal_angle: float
    removable_in_path: bool
    removable_ids: tuple[int, ...]
    nearest_obstacle: tuple[float, float] | None


def theta_bin(goal_angle: float, n_theta: int) -> int:
    """Bin of an angle in the box frame; bin 0 is centred on 0."""
    width = TWO_PI / n_theta
    return int(math.floor(goal_angle / width + 0.5)) % n_theta


def obstacle_outline(obstacle: Obstacle, spacing: float) -> np.ndarray:
    """Points along an obstacle's outline, shape (k, 2), at most ``spacing`` apart."""
    return _outline(obstacle.shape, obstacle.x, obstacle.y, obstacle.size, obstacle.angle, spacing)


@lru_cache(maxsize=4096)
def _outline(shape: str, x: float, y: float, size: float, angle: float, spacing: float) -> np.ndarray:
    if shape == Shape.CIRCLE:
        k = max(8, math.ceil(TWO_PI * size / spacing))
        t = np.arange(k) * (TWO_PI / k)
        pts = np.column_stack((size * np.cos(t), size * np.sin(t)))
    else:
        per_side = max(2, math.ceil(size / spacing))
        s = np.linspace(-0.5 * size, 0.5 * size, per_side, endpoint=False)
        h = np.full_like(s, 0.5 * size)
        pts = np.concatenate(
            [np.column_stack((s, -h)), np.column_stack((h, s)), np.column_stack((-s, h)), np.column_stack((-h, -s))]
        )
        c, sn = math.cos(angle), math.sin(angle)
        pts = pts @ np.array([[c, sn], [-sn, c]])
    pts = pts + (x, y)
    pts.setflags(write=False)
    return pts


@lru_cache(maxsize=64)
def _wall_outline(width: float, height: float, spacing: float) -> np.ndarray:
    nx, ny = math.ceil(width / spacing) + 1, math.ceil(height / spacing) + 1
    xs, ys = np.linspace(0.0, width, nx), np.linspace(0.0, height, ny)
    pts = np.concatenate(
        [
            np.column_stack((xs, np.zeros(nx))),
            np.column_stack((xs, np.full(nx, height))),
            np.column_stack((np.zeros(ny), ys)),
            np.column_stack((np.full(ny, width), ys)),
        ]
    )
    pts.setflags(write=False)
    return pts


class StateEncoder:
    """Encodes a ``WorldView`` as the discrete state of the paper's section 4.1 (docs/paper.md)."""

    def __init__(self, config: StateConfig):
        self.config = config
        self.sector_width = TWO_PI / config.n_sectors
        self._static_key: tuple | None = None
        self._static: tuple[np.ndarray, np.ndarray, np.ndarray] = (np.empty(0), np.empty((0, 2)), np.empty(0, dtype=np.int64))
        # Imported here, not at the top: the kernels bring numba, which `pushlab --help` must not load.
        from .state_kernel import SCAN

        self._scan = SCAN

    def cell(self, index: int) -> StateCell:
        """The goal bin and sector bits of state ``index`` (``encode``'s index = theta_bin * 2**n_sectors + code)."""
        n = self.config.n_sectors
        theta, code = divmod(int(index), 2**n)
        return StateCell(theta, tuple((code >> k) & 1 for k in range(n)))

    def encode(self, view: WorldView) -> Observation:
        cfg = self.config
        box = view.box
        cos_a, sin_a = math.cos(box.angle), math.sin(box.angle)
        gx, gy = view.goal_x - box.x, view.goal_y - box.y
        # Goal direction rotated by minus the box angle: the box frame.
        goal_angle = math.atan2(-sin_a * gx + cos_a * gy, cos_a * gx + sin_a * gy)
        t_bin = theta_bin(goal_angle, cfg.n_theta)

        # Cheap cut before the exact test: nothing beyond half-diagonal + range counts.
        reach = box.half_diagonal + cfg.detection_range
        points, owners = self._points_near(view, reach)
        code, closest, removable = self._scan(
            points, owners, float(box.x), float(box.y), cos_a, sin_a, 0.5 * box.width, 0.5 * box.height, reach,
            cfg.measured_from == "outline", float(cfg.detection_range), cfg.n_sectors, float(gx), float(gy),
        )  # fmt: skip
        removable_ids = tuple(removable.tolist())
        nearest = None if closest < 0 else (float(points[closest, 0] - box.x), float(points[closest, 1] - box.y))
        return Observation(
            index=t_bin * 2**cfg.n_sectors + code,
            theta_bin=t_bin,
            code=code,
            goal_angle=goal_angle,
            removable_in_path=bool(removable_ids),
            removable_ids=removable_ids,
            nearest_obstacle=nearest,
        )

    def _points_near(self, view: WorldView, reach: float) -> tuple[np.ndarray, np.ndarray]:
        """The outline points that may lie within ``reach`` of the box centre, (k, 2) in the
        world frame, with the removable owner's id (-1: fixed obstacles and walls).

        The removable blocks come first, in the view's order, then the walls and fixed
        obstacles sorted by x. Those do not move within a round, so they are kept from call to
        call, sorted, and only the slice of them within reach in x is passed on; an operator
        adding, removing or moving a fixed obstacle has them built anew. Among points equally
        near the box, the nearest obstacle is the first of them in this order.
        """
        box, spacing = view.box, self.config.outline_spacing
        key = (view.arena_width, view.arena_height, tuple(o for o in view.obstacles if o.kind != REMOVABLE))
        if key != self._static_key:
            self._static_key, self._static = key, self._static_points(view)
        xs, points, fixed = self._static
        lo, hi = np.searchsorted(xs, (box.x - reach, box.x + reach))
        clouds, owners = [], []
        for obstacle in view.obstacles:
            # An outline lies within its centre's distance plus the obstacle's size (a square's
            # half-diagonal is less than its side).
            if obstacle.kind == REMOVABLE and abs(obstacle.x - box.x) <= reach + obstacle.size and abs(obstacle.y - box.y) <= reach + obstacle.size:
                pts = obstacle_outline(obstacle, spacing)
                clouds.append(pts)
                owners.append(np.full(len(pts), obstacle.id, dtype=np.int64))
        if not clouds:
            return points[lo:hi], fixed[lo:hi]
        clouds.append(points[lo:hi])
        owners.append(fixed[lo:hi])
        return np.concatenate(clouds), np.concatenate(owners)

    def _static_points(self, view: WorldView) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The outline points of the fixed obstacles and the walls sorted by x: their x, the
        points, and their owner ids (all -1)."""
        spacing = self.config.outline_spacing
        clouds = [obstacle_outline(o, spacing) for o in view.obstacles if o.kind != REMOVABLE]
        if self.config.walls_are_obstacles:
            clouds.append(_wall_outline(view.arena_width, view.arena_height, spacing))
        points = np.concatenate(clouds) if clouds else np.empty((0, 2))
        points = points[np.argsort(points[:, 0], kind="stable")]
        return np.ascontiguousarray(points[:, 0]), points, np.full(len(points), -1, dtype=np.int64)
