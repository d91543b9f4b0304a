"""The console's 3-D scene: the arena seen from above, drawn from runner snapshots.

Scene node names are a public convention that scripts and tests rely on:

- ``/world/box`` the box, with ``/world/box/sectors/<k>`` its 16 detection sectors (shown when
  occupied) and ``/world/box/detection`` the detection circle;
- ``/world/goal`` the goal, with ``/world/goal/ring`` its tolerance ring;
- ``/world/robots/<name>`` one node per robot (an arm's link is ``/world/arms/<name>``);
- ``/world/forces/<name>`` each robot's force arrow, its length the force F;
- ``/world/obstacles/<id>`` one node per obstacle (the world's obstacle id);
- ``/world/floor``, ``/world/walls``, ``/world/trail`` (the box's trail), ``/world/label``
  (round, step, reward).

In compare mode (``pushlab serve --compare``) the second lab has the same nodes under
``/compare`` (``/compare/world/box``, ...), its arena drawn to the right of the first; both
labels then begin with their algorithm.

The 2-D world (x right, y up) lies in the scene's x-y plane, scaled by ``SCALE``; the camera
looks down the -z axis with +y up, so a click's ray meets the floor at z = 0.
"""

from __future__ import annotations

import math

import numpy as np
import viser

from .live import TRAIL_POINTS
from .snapshot import Snapshot
from ...core.world import FIXED, Obstacle, Shape
from ...robots.scenario import ROBOT_RADIUS

SCALE = 0.01  # scene units per world unit
FORCE_SCALE = 1.0  # world units of arrow per unit of force
# Marker colours as the overhead camera sees them (docs/vision.md), so the console and the camera agree.
FLOOR = (225, 225, 225)
WALL = (70, 70, 70)
BOX = (40, 160, 70)
GOAL = (230, 180, 30)
ROBOT = {"mobile": (40, 90, 220), "arm": (0, 160, 170)}
FIXED_POST = (130, 60, 170)
REMOVABLE_BLOCK = (240, 130, 20)
SECTOR_LIT = (255, 80, 60)
FORCE = (220, 30, 30)
TRAIL = (90, 90, 90)
ARROW_Z = 0.09  # just above the robots: higher, the perspective would shift the arrows off them
FLAT = {"cast_shadow": False, "receive_shadow": False}  # no shadows on a floor plan
LABEL_HEIGHT = 42.0  # world units: a label's text, its line of about 50 characters as wide as the arena at most
HEIGHT = {"trail": 0.03, "goal": 0.01, "obstacle": 0.04, "box": 0.05, "robot": 0.08}  # flat: it is a floor plan


def to_scene(x: float, y: float, z: float = 0.0) -> tuple[float, float, float]:
    return (x * SCALE, y * SCALE, z)


def floor_point(ray_origin, ray_direction) -> tuple[float, float] | None:
    """Where a click's ray meets the floor, in world units; None if it runs parallel to it."""
    oz, dz = ray_origin[2], ray_direction[2]
    if abs(dz) < 1e-9:
        return None
    t = -oz / dz
    if t < 0:
        return None
    return ((ray_origin[0] + t * ray_direction[0]) / SCALE, (ray_origin[1] + t * ray_direction[1]) / SCALE)


def _yaw(angle: float) -> tuple[float, float, float, float]:
    return (math.cos(angle / 2), 0.0, 0.0, math.sin(angle / 2))


def _circle(radius: float, n: int = 64) -> np.ndarray:
    """Line segments (n x 2 x 3) of a circle about the origin, in scene units."""
    t = np.linspace(0, 2 * np.pi, n + 1)
    pts = np.stack([np.cos(t) * radius * SCALE, np.sin(t) * radius * SCALE, np.zeros_like(t)], axis=1)
    return np.stack([pts[:-1], pts[1:]], axis=1)


def _wedge(inner: float, outer: float, start: float, end: float, n: int = 6) -> tuple[np.ndarray, np.ndarray]:
    """A flat annulus sector as a mesh (vertices, faces), in scene units about the origin."""
    t = np.linspace(start, end, n + 1)
    ring = [(r * math.cos(a) * SCALE, r * math.sin(a) * SCALE, 0.0) for a in t for r in (inner, outer)]
    faces = []
    for k in range(n):
        a, b, c, d = 2 * k, 2 * k + 1, 2 * k + 2, 2 * k + 3
        faces += [(a, b, d), (a, d, c)]
    return np.array(ring, dtype=np.float32), np.array(faces, dtype=np.uint32)


class LabScene:
    """Keeps the scene in step with the latest snapshot (call ``update`` from one thread).

    ``root``: the prefix of this lab's node names, empty for the console's lab; compare mode
    draws its second lab under ``/compare``, a frame ``offset`` world units to the right."""

    def __init__(self, server: viser.ViserServer, root: str = "", offset: float = 0.0, *, name_algorithm: bool = False):
        self.server = server
        self.scene = server.scene
        self.root, self.offset = root, offset
        self.name_algorithm = name_algorithm
        self._layout: tuple | None = None
        self._obstacles: dict[int, tuple[Obstacle, object]] = {}
        self._robots: dict[str, object] = {}
        self._arms: dict[str, object] = {}
        self._forces: dict[str, object] = {}
        self._sectors: list = []
        self._lit: tuple[int, ...] = ()
        self._trail_shown = None
        self._sent: dict[tuple[str, str], object] = {}
        self.box = self.label = self.trail = None

    def update(self, snap: Snapshot) -> None:
        layout = (snap.arena, snap.box_size, snap.goal, snap.goal_tolerance, snap.detection_radius, tuple(r.name for r in snap.robots))
        if layout != self._layout:
            self._build(snap)
            self._layout = layout
        x, y, angle = snap.box
        self._set("box", self.box, position=to_scene(x, y, HEIGHT["box"] / 2), wxyz=_yaw(angle))
        if snap.sectors != self._lit:
            for handle, lit in zip(self._sectors, snap.sectors):
                handle.visible = bool(lit)
            self._lit = snap.sectors
        for robot in snap.robots:
            self._set(robot.name, self._robots[robot.name], position=to_scene(robot.x, robot.y, HEIGHT["robot"] / 2), wxyz=_yaw(robot.heading))
            if robot.base is not None:
                link = (to_scene(*robot.base, 0.05), to_scene(robot.x, robot.y, 0.05))
                self._set(f"arm {robot.name}", self._arms[robot.name], points=link)
            fx, fy = robot.force
            shown = math.hypot(fx, fy) > 1.0
            tip = (robot.x + fx * FORCE_SCALE, robot.y + fy * FORCE_SCALE)
            ends = (to_scene(robot.x, robot.y, ARROW_Z), to_scene(*tip, ARROW_Z)) if shown else None
            self._set(f"force {robot.name}", self._forces[robot.name], points=ends)
        self._sync_obstacles(snap.obstacles)

    def _set(self, key: str, handle, **props) -> None:
        """Assign only the properties that changed since the last update: each assignment is a
        message to every browser. ``points`` is a segment's two ends in scene units, or None to
        hide the node."""
        for name, value in props.items():
            if self._sent.get((key, name), ()) == value:
                continue
            self._sent[(key, name)] = value
            if name == "points":
                handle.visible = value is not None
                if value is not None:
                    handle.points = np.array([value], dtype=np.float32)
            else:
                setattr(handle, name, value)

    def update_slow(self, snap: Snapshot) -> None:
        """The parts that may lag a little, sent with the views: the trail (the largest message)
        and the label."""
        newest = (len(snap.trail), tuple(snap.trail[-1]) if len(snap.trail) else None)
        if newest != self._trail_shown:
            self.trail.points = _trail_segments(snap.trail)
            self._trail_shown = newest
        text = f"round {snap.round} · step {snap.step} · reward {snap.last_reward:+.1f}"
        # Compare mode's labels name their lab, and leave out the round's reward to fit under it.
        self.label.text = f"{snap.algorithm} · {text}" if self.name_algorithm else f"{text} (round {snap.round_reward:+.1f})"

    def _build(self, snap: Snapshot) -> None:
        """The parts that change only with the scenario: floor, walls, goal, detection circle, robots."""
        scene = self.scene
        self._sent.clear()
        for node in list(self._obstacles.values()):
            node[1].remove()
        self._obstacles.clear()
        w, h = snap.arena
        if self.root:
            scene.add_frame(self.root, show_axes=False, position=to_scene(self.offset, 0.0))
        scene.add_frame(f"{self.root}/world", show_axes=False)
        scene.add_box(f"{self.root}/world/floor", **FLAT, color=FLOOR, dimensions=(w * SCALE, h * SCALE, 0.01), position=(w * SCALE / 2, h * SCALE / 2, -0.006))
        corners = [to_scene(0, 0, 0.05), to_scene(w, 0, 0.05), to_scene(w, h, 0.05), to_scene(0, h, 0.05)]
        walls = np.array([[corners[i], corners[(i + 1) % 4]] for i in range(4)], dtype=np.float32)
        scene.add_line_segments(f"{self.root}/world/walls", points=walls, colors=WALL, thickness=4.0, thickness_units="screen")
        gx, gy = snap.goal
        scene.add_cylinder(f"{self.root}/world/goal", **FLAT, radius=6 * SCALE, height=0.02, color=GOAL, position=to_scene(gx, gy, HEIGHT["goal"]))
        scene.add_line_segments(f"{self.root}/world/goal/ring", points=_circle(snap.goal_tolerance), colors=GOAL, thickness=3.0, thickness_units="screen")
        bw, bh = snap.box_size
        self.box = scene.add_box(f"{self.root}/world/box", **FLAT, color=BOX, dimensions=(bw * SCALE, bh * SCALE, HEIGHT["box"]))
        inner, outer = 0.5 * math.hypot(bw, bh), snap.detection_radius
        scene.add_line_segments(f"{self.root}/world/box/detection", points=_circle(outer), colors=(150, 150, 150), thickness=1.0, thickness_units="screen")
        self._sectors = []
        n = len(snap.sectors)
        for k in range(n):
            vertices, faces = _wedge(inner, outer, 2 * math.pi * k / n, 2 * math.pi * (k + 1) / n)
            self._sectors.append(
                scene.add_mesh_simple(f"{self.root}/world/box/sectors/{k}", vertices, faces, **FLAT, color=SECTOR_LIT, opacity=0.35, side="double", visible=False)
            )
        self._lit = (0,) * n
        for name in list(self._robots):
            self._robots.pop(name).remove()
            self._forces.pop(name).remove()
            arm = self._arms.pop(name, None)
            if arm is not None:
                arm.remove()
        for robot in snap.robots:
            color = ROBOT.get(robot.kind, ROBOT["mobile"])
            self._robots[robot.name] = scene.add_cylinder(
                f"{self.root}/world/robots/{robot.name}", **FLAT, radius=ROBOT_RADIUS * 1.6 * SCALE, height=HEIGHT["robot"], color=color
            )
            scene.add_box(f"{self.root}/world/robots/{robot.name}/heading", **FLAT, color=(255, 255, 255), dimensions=(6 * SCALE, 2 * SCALE, 0.02), position=(5 * SCALE, 0, HEIGHT["robot"] / 2))
            if robot.base is not None:
                self._arms[robot.name] = scene.add_line_segments(
                    f"{self.root}/world/arms/{robot.name}", points=np.zeros((1, 2, 3), np.float32), colors=color, thickness=5.0, thickness_units="screen"
                )
            self._forces[robot.name] = scene.add_arrows(
                f"{self.root}/world/forces/{robot.name}", points=np.zeros((1, 2, 3), np.float32), colors=FORCE,
                shaft_radius=0.012, head_radius=0.03, head_length=0.06, visible=False,
            )
        self.trail = scene.add_line_segments(f"{self.root}/world/trail", points=_trail_segments(snap.trail), colors=TRAIL, thickness=2.0, thickness_units="screen")
        self._trail_shown = None
        # Sized in the scene, not on the screen: the label scales with its arena, so that it stays
        # under it at any window size, and compare mode's two never meet or run under the panel.
        self.label = scene.add_label(
            f"{self.root}/world/label", "", position=to_scene(0, -8, 0.1), anchor="top-left", font_size_mode="scene", font_scene_height=LABEL_HEIGHT * SCALE,
        )  # fmt: skip

    def _sync_obstacles(self, obstacles: tuple[Obstacle, ...]) -> None:
        seen = set()
        for o in obstacles:
            seen.add(o.id)
            known = self._obstacles.get(o.id)
            if known is not None and known[0] == o:
                continue
            if known is None or (known[0].shape, known[0].size, known[0].kind) != (o.shape, o.size, o.kind):
                if known is not None:
                    known[1].remove()
                handle = self._add_obstacle(o)
            else:
                handle = known[1]
                height = HEIGHT["obstacle"]
                handle.position = to_scene(o.x, o.y, height / 2)
                handle.wxyz = _obstacle_wxyz(o)
            self._obstacles[o.id] = (o, handle)
        for oid in set(self._obstacles) - seen:
            self._obstacles.pop(oid)[1].remove()

    def _add_obstacle(self, o: Obstacle):
        name, height = f"{self.root}/world/obstacles/{o.id}", HEIGHT["obstacle"]
        color = FIXED_POST if o.kind == FIXED else REMOVABLE_BLOCK
        position = to_scene(o.x, o.y, height / 2)
        if o.shape == Shape.CIRCLE:
            return self.scene.add_cylinder(name, **FLAT, radius=o.size * SCALE, height=height, color=color, position=position, wxyz=_obstacle_wxyz(o))
        return self.scene.add_box(name, **FLAT, color=color, dimensions=(o.size * SCALE, o.size * SCALE, height), position=position, wxyz=_obstacle_wxyz(o))


def _trail_segments(trail: np.ndarray) -> np.ndarray:
    """The trail as a fixed number of segments (unused ones collapsed onto the newest point):
    the browser keeps a line's buffer at the size it was first given."""
    pts = np.zeros((TRAIL_POINTS, 3), np.float32)
    if len(trail):
        pts[: len(trail), :2] = trail[-TRAIL_POINTS:] * SCALE
        pts[len(trail) :, :2] = trail[-1] * SCALE
    pts[:, 2] = HEIGHT["trail"]
    return np.stack([pts[:-1], pts[1:]], axis=1)


def _obstacle_wxyz(o: Obstacle) -> tuple[float, float, float, float]:
    return _yaw(o.angle)
