"""The console's 3-D scene: the arena seen from above, drawn from runner snapshots.

Scene node names are a public convention that scripts and tests rely on:

- ``/world/box`` the box, with ``/world/box/sectors/<k>`` its 16 detection sectors (shown when
  occupied) and ``/world/box/detection`` the detection circle;
- ``/world/goal`` the goal, with ``/world/goal/ring`` its tolerance ring;
- ``/world/robots/<name>`` one node per robot (an arm's link is ``/world/arms/<name>``);
- ``/world/forces/<name>`` each robot's force arrow, its length the force F;
- ``/world/obstacles/<id>`` one node per obstacle (the world's obstacle id);
- ``/world/floor``, ``/world/walls``, ``/world/trail`` (the box's trail) with
  ``/world/trail/head`` (its newest part, up to the box), ``/world/label`` (round, step, reward).

In compare mode (``pushlab serve --compare``) the second lab has the same nodes under
``/compare`` (``/compare/world/box``, ...), its arena drawn to the right of the first; both
labels then begin with their algorithm.

The 2-D world (x right, y up) lies in the scene's x-y plane, scaled by ``SCALE``; the camera
looks down the -z axis with +y up, so a click's ray meets the floor at z = 0.

One step, one frame: the browser applies a node's pose (position, orientation) and its
visibility in the frame that receives them, but its other properties (a line's points, a
label's text, a mesh's instances) only in the frame after, once React has committed them. A
scene whose box moved by its pose while its arrows moved by their points showed the arrows,
the trail and the label one update behind the robots and the box. So every node that changes
with the step is drawn by its properties alone: the box, the robots, their heading marks, the
sectors, the detection circle and the obstacles are one-instance batched meshes placed by
their instance's position, at rest poses that never change; an arrow is hidden by a scale of
0, not by its visibility. Each update is sent in one batch (``server.atomic()``), so a browser
draws the whole of one step in one frame.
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
DETECTION = (150, 150, 150)
DETECTION_WIDTH = 1.2  # world units: the detection circle, drawn as a thin ring
HEAD_POINTS = 64  # the trail's head: its newest points, sent with every update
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


def _prism(outline: np.ndarray, height: float) -> tuple[np.ndarray, np.ndarray]:
    """A flat-topped solid over a convex ``outline`` (k x 2, counter-clockwise, world units
    about the origin), ``height`` scene units tall about z = 0: (vertices, faces) in scene units."""
    k = len(outline)
    xy = np.asarray(outline, dtype=np.float32) * SCALE
    bottom = np.column_stack([xy, np.full(k, -height / 2, np.float32)])
    top = np.column_stack([xy, np.full(k, height / 2, np.float32)])
    faces = [(k + 0, k + i, k + i + 1) for i in range(1, k - 1)]  # the top, a fan
    faces += [(0, i + 1, i) for i in range(1, k - 1)]  # the bottom, facing down
    for i in range(k):
        j = (i + 1) % k
        faces += [(i, j, k + j), (i, k + j, k + i)]
    return np.vstack([bottom, top]).astype(np.float32), np.array(faces, dtype=np.uint32)


def _disc_outline(radius: float, n: int = 32) -> np.ndarray:
    t = np.linspace(0, 2 * np.pi, n, endpoint=False)
    return np.column_stack([np.cos(t), np.sin(t)]) * radius


def _linear(rgb) -> tuple[int, int, int]:
    """An sRGB colour as a batched mesh takes it: its instance colours are read as linear light."""
    return tuple(int(round(255 * (((c / 255 + 0.055) / 1.055) ** 2.4 if c / 255 > 0.04045 else c / 255 / 12.92))) for c in rgb)


def _rect_outline(width: float, height: float, centre: tuple[float, float] = (0.0, 0.0)) -> np.ndarray:
    cx, cy = centre
    return np.array([(cx - width / 2, cy - height / 2), (cx + width / 2, cy - height / 2), (cx + width / 2, cy + height / 2), (cx - width / 2, cy + height / 2)])


class LabScene:
    """Keeps the scene in step with the latest snapshot (call ``update`` from one thread, inside
    ``server.atomic()``: one batch per snapshot).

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
        self._headings: dict[str, object] = {}
        self._arms: dict[str, object] = {}
        self._forces: dict[str, object] = {}
        self._sectors: list = []
        self._sent: dict[tuple[str, str], object] = {}
        self._trail_end: tuple[float, float] | None = None  # the last point of the trail's body as sent
        self.box = self.detection = self.label = self.trail = self.head = None

    def update(self, snap: Snapshot, *, whole_trail: bool = False) -> None:
        """Draw ``snap``: everything that changes with the step, and the trail's head up to the
        box; the trail's body (the largest message) only with ``whole_trail``, or when the head
        no longer joins it (a new round, a replay's jump)."""
        layout = (snap.arena, snap.box_size, snap.goal, snap.goal_tolerance, snap.detection_radius, tuple(r.name for r in snap.robots))
        if layout != self._layout:
            self._build(snap)
            self._layout = layout
        x, y, angle = snap.box
        self._place("box", self.box, x, y, HEIGHT["box"] / 2, angle)
        self._place("detection", self.detection, x, y, 0.002, 0.0)
        for k, (handle, lit) in enumerate(zip(self._sectors, snap.sectors)):
            self._set(f"sector {k}", handle, batched_scales=1.0 if lit else 0.0)
            if lit:  # an unlit sector is not drawn: where it is matters once it lights up
                self._place(f"sector {k}", handle, x, y, 0.004, angle)
        for robot in snap.robots:
            self._place(robot.name, self._robots[robot.name], robot.x, robot.y, HEIGHT["robot"] / 2, robot.heading)
            c, s = math.cos(robot.heading), math.sin(robot.heading)
            self._place(f"heading {robot.name}", self._headings[robot.name], robot.x + 5 * c, robot.y + 5 * s, HEIGHT["robot"], robot.heading)
            if robot.base is not None:
                link = (to_scene(*robot.base, 0.05), to_scene(robot.x, robot.y, 0.05))
                self._set(f"arm {robot.name}", self._arms[robot.name], points=link)
            fx, fy = robot.force
            shown = math.hypot(fx, fy) > 1.0
            tip = (robot.x + fx * FORCE_SCALE, robot.y + fy * FORCE_SCALE)
            arrow = self._forces[robot.name]
            self._set(f"force {robot.name}", arrow, scale=1.0 if shown else 0.0)  # hidden by its scale: drawn with its points
            if shown:
                self._set(f"force {robot.name}", arrow, points=(to_scene(robot.x, robot.y, ARROW_Z), to_scene(*tip, ARROW_Z)))
        self._sync_obstacles(snap.obstacles)
        self._draw_trail(snap.trail, whole_trail)
        text = f"round {snap.round} · step {snap.step} · reward {snap.last_reward:+.1f}"
        # Compare mode's labels name their lab, and leave out the round's reward to fit under it.
        self._set("label", self.label, text=f"{snap.algorithm} · {text}" if self.name_algorithm else f"{text} (round {snap.round_reward:+.1f})")

    def _set(self, key: str, handle, **props) -> None:
        """Assign only the properties that changed since the last update: each assignment is a
        message to every browser. ``points`` is a segment's two ends in scene units;
        ``batched_*`` the one instance's value (a tuple, or a scale)."""
        for name, value in props.items():
            if self._sent.get((key, name), ()) == value:
                continue
            self._sent[(key, name)] = value
            if name == "points" or name.startswith("batched_"):
                value = np.array([value], dtype=np.float32)
            setattr(handle, name, value)

    def _place(self, key: str, handle, x: float, y: float, z: float, angle: float) -> None:
        """Put a one-instance batched mesh's instance at world (x, y), scene height z, turned by ``angle``."""
        self._set(key, handle, batched_positions=to_scene(x, y, z), batched_wxyzs=_yaw(angle))

    def _draw_trail(self, trail: np.ndarray, whole: bool) -> None:
        """The trail as its body (all but the newest points, sent now and then) and its head (from
        the body's last point to the box, sent with every update), so that it ends at the box."""
        joins = None
        if self._trail_end is not None and len(trail):
            same = np.flatnonzero(np.all(trail == np.asarray(self._trail_end), axis=1))
            joins = int(same[-1]) if len(same) and len(trail) - same[-1] <= HEAD_POINTS else None
        if whole or joins is None:
            self._send_line("trail", self.trail, _trail_segments(trail))
            self._trail_end = tuple(trail[-1]) if len(trail) else None
            joins = len(trail) - 1
        head = trail[max(joins, 0) :]
        self._send_line("head", self.head, _trail_segments(head, HEAD_POINTS))

    def _send_line(self, key: str, handle, segments: np.ndarray) -> None:
        """A line's segments, if they changed since they were last sent."""
        if self._sent.get((key, "points")) != (sent := segments.tobytes()):
            self._sent[(key, "points")] = sent
            handle.points = segments

    def _build(self, snap: Snapshot) -> None:
        """The nodes, and the parts that change only with the scenario: floor, walls, goal."""
        scene = self.scene
        self._sent.clear()
        self._trail_end = None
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
        self.box = self._instance(f"{self.root}/world/box", _prism(_rect_outline(bw, bh), HEIGHT["box"]), BOX)
        inner, outer = 0.5 * math.hypot(bw, bh), snap.detection_radius
        self.detection = self._instance(f"{self.root}/world/box/detection", _wedge(outer - DETECTION_WIDTH, outer, 0.0, 2 * math.pi, 64), DETECTION)
        self._sectors = []
        n = len(snap.sectors)
        for k in range(n):
            wedge = _wedge(inner, outer, 2 * math.pi * k / n, 2 * math.pi * (k + 1) / n)
            self._sectors.append(self._instance(f"{self.root}/world/box/sectors/{k}", wedge, SECTOR_LIT, opacity=0.35, side="double", batched_scales=np.zeros(1, np.float32)))
        for name in list(self._robots):
            self._robots.pop(name).remove()
            self._headings.pop(name).remove()
            self._forces.pop(name).remove()
            arm = self._arms.pop(name, None)
            if arm is not None:
                arm.remove()
        for robot in snap.robots:
            color = ROBOT.get(robot.kind, ROBOT["mobile"])
            base = f"{self.root}/world/robots/{robot.name}"
            self._robots[robot.name] = self._instance(base, _prism(_disc_outline(ROBOT_RADIUS * 1.6), HEIGHT["robot"]), color)
            self._headings[robot.name] = self._instance(f"{base}/heading", _prism(_rect_outline(6, 2), 0.02), (255, 255, 255))
            if robot.base is not None:
                self._arms[robot.name] = scene.add_line_segments(
                    f"{self.root}/world/arms/{robot.name}", points=np.zeros((1, 2, 3), np.float32), colors=color, thickness=5.0, thickness_units="screen"
                )
            self._forces[robot.name] = scene.add_arrows(
                f"{self.root}/world/forces/{robot.name}", points=np.zeros((1, 2, 3), np.float32), colors=FORCE,
                shaft_radius=0.012, head_radius=0.03, head_length=0.06, scale=0.0,
            )
        self.trail = scene.add_line_segments(f"{self.root}/world/trail", points=_trail_segments(snap.trail), colors=TRAIL, thickness=2.0, thickness_units="screen")
        self.head = scene.add_line_segments(f"{self.root}/world/trail/head", points=_trail_segments(snap.trail[-1:], HEAD_POINTS), colors=TRAIL, thickness=2.0, thickness_units="screen")
        # Sized in the scene, not on the screen: the label scales with its arena, so that it stays
        # under it at any window size, and compare mode's two never meet or run under the panel.
        self.label = scene.add_label(
            f"{self.root}/world/label", "", position=to_scene(0, -8, 0.1), anchor="top-left", font_size_mode="scene", font_scene_height=LABEL_HEIGHT * SCALE,
        )  # fmt: skip

    def _instance(self, name: str, mesh: tuple[np.ndarray, np.ndarray], color, **options):
        """A mesh drawn as one batched instance, at the origin until ``_place`` puts it."""
        vertices, faces = mesh
        return self.scene.add_batched_meshes_simple(
            name, vertices, faces, batched_wxyzs=np.array([(1.0, 0.0, 0.0, 0.0)], np.float32), batched_positions=np.zeros((1, 3), np.float32),
            batched_colors=_linear(color), lod="off", flat_shading=True, **FLAT, **options,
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
            self._place(f"obstacle {o.id}", handle, o.x, o.y, HEIGHT["obstacle"] / 2, o.angle)
            self._obstacles[o.id] = (o, handle)
        for oid in set(self._obstacles) - seen:
            self._obstacles.pop(oid)[1].remove()
            self._sent.pop((f"obstacle {oid}", "batched_positions"), None)
            self._sent.pop((f"obstacle {oid}", "batched_wxyzs"), None)

    def _add_obstacle(self, o: Obstacle):
        name = f"{self.root}/world/obstacles/{o.id}"
        self._sent.pop((f"obstacle {o.id}", "batched_positions"), None)  # a new node: placed afresh
        self._sent.pop((f"obstacle {o.id}", "batched_wxyzs"), None)
        color = FIXED_POST if o.kind == FIXED else REMOVABLE_BLOCK
        outline = _disc_outline(o.size) if o.shape == Shape.CIRCLE else _rect_outline(o.size, o.size)
        return self._instance(name, _prism(outline, HEIGHT["obstacle"]), color)


def _trail_segments(trail: np.ndarray, n: int = TRAIL_POINTS) -> np.ndarray:
    """The trail's last ``n`` points as ``n - 1`` segments (unused ones collapsed onto the newest
    point): the browser keeps a line's buffer at the size it was first given."""
    pts = np.zeros((n, 3), np.float32)
    trail = trail[-n:]
    if len(trail):
        pts[: len(trail), :2] = trail * SCALE
        pts[len(trail) :, :2] = trail[-1] * SCALE
    pts[:, 2] = HEIGHT["trail"]
    return np.stack([pts[:-1], pts[1:]], axis=1)
