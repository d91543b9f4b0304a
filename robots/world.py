"""The simulated world (docs/simulation.md): pymunk physics of the arena, box, obstacles and robot bodies.

Top-down, no gravity. The box and the removable blocks slide on the floor with Coulomb
friction, modelled by a pivot joint and a gear joint to the static body with
``max_bias = 0`` and ``max_force`` = the friction force (torque). Fixed posts are static. A
rail keeps the box and the blocks ``rail_gap`` off the walls. Robots are discs that collide
with the box, the blocks and the walls, but pass each other, the posts and the rail.

The floor is quasi-static (docs/simulation.md): every body keeps only ``floor_retention`` of its velocity
from one frame to the next (pymunk's space damping), and its mass is set from its viscous
drag b so that the steady speed under a net force F is F / b whatever ``dt`` is:
m = b dt / (1 - retention), since v' = retention v + F dt / m. A heavy box on a high-friction
floor is heavy in friction and drag, not in inertia: it reaches its speed within a frame and
stops when the push ends, so a push from rest moves it about as far as one that goes on.

The world changes only through this class: obstacles are added, removed and moved through
one API that refuses invalid requests with a reason and leaves the world unchanged.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
import pymunk
from pymunk._chipmunk import lib as cp

from ..core.schema import ConfigError, bounded
from ..core.world import FIXED, REMOVABLE, Box, Obstacle, Shape, WorldView
from .scenario import ARM, ROBOT_RADIUS, Scenario, inside, outline, polygons_overlap, rectangle
from .signals import raise_held, signals_held

BOX_TYPE, OBSTACLE_TYPE, WALL_TYPE = 1, 3, 4
FIRST_ROBOT_TYPE = 100  # robot i has collision type FIRST_ROBOT_TYPE + i
# Collision categories. Robots are bodies to each other, to the box, the blocks and the
# walls: two robots that choose nearby spots get in each other's way. They pass under the
# rail that keeps sliding bodies (box, blocks) a robot's width off the walls, so a box is
# never pinned to a wall with no room left to push it away, and they pass the fixed posts:
# their paths around the box do not plan around posts, so a post must not trap them.
ROBOT_CAT, SLIDING_CAT, WALL_CAT, RAIL_CAT, POST_CAT = 1, 2, 4, 8, 16
ROBOT_FILTER = pymunk.ShapeFilter(categories=ROBOT_CAT, mask=ROBOT_CAT | SLIDING_CAT | WALL_CAT)
SLIDING_FILTER = pymunk.ShapeFilter(categories=SLIDING_CAT, mask=ROBOT_CAT | SLIDING_CAT | WALL_CAT | RAIL_CAT | POST_CAT)
RAIL_FILTER = pymunk.ShapeFilter(categories=RAIL_CAT, mask=SLIDING_CAT)
POST_FILTER = pymunk.ShapeFilter(categories=POST_CAT, mask=SLIDING_CAT)
MIN_OBSTACLE_SIZE = 4.0


@dataclass(frozen=True)
class PhysicsConfig:
    """The simulated floor and bodies."""

    dt: float = bounded(gt=0, le=0.1, doc="seconds per physics frame")
    frames_per_step: int = bounded(ge=1, le=1000, doc="the push period of one decision step, in frames")
    iterations: int = bounded(ge=1, le=100, doc="pymunk solver iterations")
    floor_retention: float = bounded(ge=0, lt=1, doc="share of its velocity a body keeps from one frame to the next (0: quasi-static)")
    box_drag: float = bounded(gt=0, doc="viscous floor drag of the box, force per unit/s (its mass follows, see mass_for)")
    box_friction_force: float = bounded(ge=0, doc="Coulomb floor friction of the box")
    box_friction_torque: float = bounded(ge=0, doc="Coulomb floor friction against turning the box")
    block_drag: float = bounded(gt=0, doc="viscous floor drag of a removable block")
    block_friction_force: float = bounded(ge=0)
    block_friction_torque: float = bounded(ge=0)
    rail_gap: float = bounded(ge=0, le=100, doc="the rail keeps the box and blocks this far off the walls")
    robot_drag: float = bounded(gt=0, doc="viscous drag of a robot's wheels or arm")
    robot_max_force: float = bounded(gt=0, doc="largest force a robot's drive can exert")
    robot_max_speed: float = bounded(gt=0, doc="units per second")
    robot_turn_rate: float = bounded(gt=0, doc="largest turning rate of a mobile robot, rad/s")
    max_obstacles: int = bounded(ge=0, le=500, doc="cap on obstacles in the world")
    max_obstacle_size: float = bounded(gt=MIN_OBSTACLE_SIZE, doc="largest radius or side an operator may drop")

    def mass_for(self, drag: float) -> float:
        """The mass that gives a body of viscous ``drag`` the steady speed F / drag: b dt / (1 - retention)."""
        return drag * self.dt / (1.0 - self.floor_retention)

    @property
    def space_damping(self) -> float:
        """pymunk's damping: the share of velocity kept after one second."""
        return self.floor_retention ** (1.0 / self.dt)

    @property
    def box_mass(self) -> float:
        return self.mass_for(self.box_drag)

    @property
    def block_mass(self) -> float:
        return self.mass_for(self.block_drag)

    @property
    def robot_mass(self) -> float:
        return self.mass_for(self.robot_drag)


class Refused(ValueError):
    """A live change the world would not make; the message says why. The world is unchanged."""


@dataclass
class RobotBody:
    """A robot's body in the simulation: a mobile base, or an arm's end effector.

    Its position and velocity are read from pymunk once per frame and kept until the world
    steps or puts the robot somewhere (``moved``): the controllers ask for them several
    times a period, and each of pymunk's reads goes through its Python wrapper.
    """

    name: str
    kind: str
    body: pymunk.Body
    shape: pymunk.Circle
    base: tuple[float, float] | None = None  # arm only
    reach: float = 0.0  # arm only
    _position: tuple[float, float] | None = field(default=None, repr=False, compare=False)
    _velocity: tuple[float, float] | None = field(default=None, repr=False, compare=False)

    @property
    def position(self) -> tuple[float, float]:
        p = self._position
        if p is None:
            v = self.body.position
            p = self._position = (v.x, v.y)
        return p

    @property
    def velocity(self) -> tuple[float, float]:
        v = self._velocity
        if v is None:
            w = self.body.velocity
            v = self._velocity = (w.x, w.y)
        return v

    def moved(self) -> None:
        """The body moved (a frame ran, or it was put somewhere): read it afresh when asked."""
        self._position = self._velocity = None


@dataclass
class _ObstacleBody:
    obstacle_id: int
    kind: str
    shape_name: Shape
    size: float
    body: pymunk.Body
    parts: list = field(default_factory=list)  # shapes and constraints to add / remove together
    still: Obstacle | None = None  # a fixed post's reading: posts move only when an operator moves them

    def keep_reading(self) -> None:
        """A fixed post's reading, made when it is placed (blocks are read as they move)."""
        if self.kind == FIXED:
            self.still = _reading(self)


class SimWorld:
    """The pymunk world of one scenario."""

    def __init__(self, scenario: Scenario, physics: PhysicsConfig, rng: np.random.Generator):
        self.scenario = scenario
        self.physics = physics
        self.rng = rng
        self.width, self.height = scenario.arena.width, scenario.arena.height
        self.goal = (scenario.goal.x, scenario.goal.y)
        self.space = pymunk.Space()
        self.space.iterations = physics.iterations
        self.space.damping = physics.space_damping
        self._obstacles: dict[int, _ObstacleBody] = {}
        self.time = 0.0  # simulated seconds: the clock a camera on this world stamps its frames with
        self.frames = 0  # physics frames run so far
        self._add_walls()
        spec = scenario.box
        self.box_size = (spec.width, spec.height)
        self.box = self._add_sliding_body(
            spec.x, spec.y, math.radians(spec.angle_deg), rectangle(0.0, 0.0, *self.box_size, 0.0),
            physics.box_mass, physics.box_friction_force, physics.box_friction_torque, BOX_TYPE,
        )[0]
        self._box_state: tuple[float, float, float] | None = None  # ``box_state``, read when first asked
        self._from_rest = False  # brought to rest since the last frame
        self._check_rail(scenario)
        self.robots = [self._add_robot(i, r) for i, r in enumerate(scenario.robots)]
        self.scenario_obstacle_ids = scenario.obstacle_ids
        for o, oid in zip(scenario.obstacles, self.scenario_obstacle_ids):
            self._create_obstacle(o.kind, o.shape, o.x, o.y, o.extent, oid)
        self._next_id = max(self.scenario_obstacle_ids, default=-1) + 1
        self._place_random_posts()

    # -- construction -------------------------------------------------------------------

    def _add_walls(self) -> None:
        static = self.space.static_body
        w, h, g = self.width, self.height, self.physics.rail_gap
        for inset, shape_filter in ((0.0, pymunk.ShapeFilter(categories=WALL_CAT)), (g, RAIL_FILTER)):
            corners = [(inset, inset), (w - inset, inset), (w - inset, h - inset), (inset, h - inset)]
            for a, b in zip(corners, corners[1:] + corners[:1]):
                wall = pymunk.Segment(static, a, b, 0.0)
                wall.collision_type = WALL_TYPE
                wall.friction = 0.5
                wall.filter = shape_filter
                self.space.add(wall)

    def _add_sliding_body(self, x, y, angle, vertices, mass, friction_force, friction_torque, collision_type):
        """A dynamic body that slides on the floor, with Coulomb friction by joints."""
        vertices = [tuple(v) for v in vertices]
        body = pymunk.Body(mass, pymunk.moment_for_poly(mass, vertices))
        body.position = (x, y)
        body.angle = angle
        shape = pymunk.Poly(body, vertices)
        shape.friction = 0.5
        shape.collision_type = collision_type
        shape.filter = SLIDING_FILTER
        pivot = pymunk.PivotJoint(self.space.static_body, body, (0, 0), (0, 0))
        pivot.max_bias, pivot.max_force = 0.0, friction_force
        gear = pymunk.GearJoint(self.space.static_body, body, 0.0, 1.0)
        gear.max_bias, gear.max_force = 0.0, friction_torque
        parts = [body, shape, pivot, gear]
        self.space.add(*parts)
        return body, parts

    def _add_robot(self, index: int, entry) -> RobotBody:
        body = pymunk.Body(self.physics.robot_mass, math.inf)  # no spin from contacts
        shape = pymunk.Circle(body, ROBOT_RADIUS)
        shape.friction = 1.0  # rubber bumpers: angled pushes hold on the box
        shape.collision_type = FIRST_ROBOT_TYPE + index
        shape.filter = ROBOT_FILTER
        robot = RobotBody(entry.name, entry.kind, body, shape)
        if entry.kind == ARM:
            # The end effector starts on the way from the base to the box, as far out as it can
            # without touching the box; a slide joint keeps it within reach.
            body.position = self._arm_start(entry)
            reach = pymunk.SlideJoint(self.space.static_body, body, (entry.x, entry.y), (0, 0), 0.0, entry.reach)
            reach.error_bias = 1e-9  # a stretched arm gives way by almost nothing
            self.space.add(body, shape, reach)
            robot.base, robot.reach = (entry.x, entry.y), entry.reach
        else:
            body.position = (entry.x, entry.y)
            self.space.add(body, shape)
        return robot

    def _check_rail(self, scenario: Scenario) -> None:
        """The box and the removable blocks of a scenario must start inside the rail."""
        g = self.physics.rail_gap
        bodies = [("box", self.box_polygon())]
        bodies += [(f"obstacles[{i}]", outline(o.shape, o.x, o.y, o.extent)) for i, o in enumerate(scenario.obstacles) if o.kind == REMOVABLE]
        for path, poly in bodies:
            if not inside(poly, self.width, self.height, g):
                raise ConfigError(path, f"must keep physics.rail_gap ({g:g}) off the walls", f"scenario {scenario.name}")

    def _arm_start(self, entry) -> tuple[float, float]:
        bx, by = self.box.position
        d = math.hypot(bx - entry.x, by - entry.y)
        box = self.box_polygon()
        for step in range(20, -1, -1):
            t = 0.5 * entry.reach * step / 20
            x, y = entry.x + (bx - entry.x) / d * t, entry.y + (by - entry.y) / d * t
            if not polygons_overlap(outline(Shape.CIRCLE, x, y, ROBOT_RADIUS + 2.0), box):
                return (x, y)
        return (entry.x, entry.y)

    @property
    def box_radius(self) -> float:
        return 0.5 * math.hypot(*self.box_size)

    def _place_random_posts(self) -> None:
        spec = self.scenario.random_obstacles
        rng = np.random.default_rng(spec.seed)
        placed, tries = 0, 0
        while placed < spec.count and tries < 1000 * max(spec.count, 1):
            tries += 1
            r = float(rng.uniform(spec.radius_min, spec.radius_max))
            x, y = float(rng.uniform(r, self.width - r)), float(rng.uniform(r, self.height - r))
            # Keep the start and the goal clear so that every seed gives a solvable floor.
            clear = self.box_radius + r + 2 * ROBOT_RADIUS + 20
            if math.hypot(x - self.goal[0], y - self.goal[1]) < clear:
                continue
            if self._why_not(FIXED, Shape.CIRCLE, x, y, r, margin=2 * ROBOT_RADIUS + 10) is None:
                self._create_obstacle(FIXED, Shape.CIRCLE, x, y, r)
                placed += 1

    def _create_obstacle(self, kind: str, shape_name: Shape, x: float, y: float, size: float, oid: int | None = None) -> int:
        if oid is None:
            oid = self._next_id
            self._next_id += 1
        if kind == FIXED:
            body = pymunk.Body(body_type=pymunk.Body.STATIC)
            body.position = (x, y)
            shape = pymunk.Circle(body, size) if shape_name == Shape.CIRCLE else pymunk.Poly.create_box(body, (size, size))
            shape.friction = 0.5
            shape.collision_type = OBSTACLE_TYPE
            shape.filter = POST_FILTER
            parts = [body, shape]
            self.space.add(*parts)
        else:
            p = self.physics
            body, parts = self._add_sliding_body(
                x, y, 0.0, outline(shape_name, 0.0, 0.0, size), p.block_mass, p.block_friction_force,
                p.block_friction_torque, OBSTACLE_TYPE,
            )
        entry = self._obstacles[oid] = _ObstacleBody(oid, kind, shape_name, size, body, parts)
        entry.keep_reading()
        return oid

    # -- live changes ---------------------------------------------------------------------

    def add_obstacle(self, kind: str, shape: Shape | str, x: float, y: float, size: float) -> int:
        """Add an obstacle now; its id, or ``Refused`` with the reason."""
        reason = self._why_not(kind, shape, x, y, size)
        if reason is not None:
            raise Refused(reason)
        if len(self._obstacles) >= self.physics.max_obstacles:
            raise Refused(f"too many obstacles (the cap is {self.physics.max_obstacles})")
        return self._create_obstacle(kind, Shape(shape), float(x), float(y), float(size))

    def remove_obstacle(self, obstacle_id: int) -> None:
        self.space.remove(*self._obstacles.pop(self._known(obstacle_id)).parts)

    def move_obstacle(self, obstacle_id: int, x: float, y: float) -> None:
        """Move an obstacle to a new centre, or ``Refused`` (it then stays where it was)."""
        entry = self._obstacles[self._known(obstacle_id)]
        reason = self._why_not(entry.kind, entry.shape_name, x, y, entry.size, ignore=obstacle_id)
        if reason is not None:
            raise Refused(reason)
        entry.body.position = (float(x), float(y))
        entry.body.velocity = (0.0, 0.0)
        self.space.reindex_shapes_for_body(entry.body)
        entry.keep_reading()

    def _known(self, obstacle_id) -> int:
        if isinstance(obstacle_id, bool) or not isinstance(obstacle_id, (int, np.integer)):
            raise Refused(f"obstacle ids are integers, got {obstacle_id!r}")
        if int(obstacle_id) not in self._obstacles:
            raise Refused(f"no obstacle with id {obstacle_id}")
        return int(obstacle_id)

    def _why_not(self, kind, shape, x, y, size, *, ignore: int | None = None, margin: float = 0.0) -> str | None:
        """Why an obstacle could not be placed there, or None."""
        if kind not in (FIXED, REMOVABLE):
            return f"kind must be {FIXED} or {REMOVABLE}, got {kind!r}"
        if shape not in tuple(Shape):
            return f"shape must be {Shape.CIRCLE} or {Shape.SQUARE}, got {shape!r}"
        for name, value in (("x", x), ("y", y), ("size", size)):
            if isinstance(value, bool) or not isinstance(value, (int, float)) or not _finite(value):
                return f"{name} must be a finite number, got {_short_repr(value)}"
        if not MIN_OBSTACLE_SIZE <= size <= self.physics.max_obstacle_size:
            return f"size must be in [{MIN_OBSTACLE_SIZE:g}, {self.physics.max_obstacle_size:g}], got {size:g}"
        poly = outline(shape, x, y, size)
        if not inside(poly, self.width, self.height):
            return "outside the arena"
        if kind == REMOVABLE and not inside(poly, self.width, self.height, self.physics.rail_gap):
            return "too close to a wall (a block slides inside the rail)"
        grown = outline(shape, x, y, size + margin)
        if polygons_overlap(grown, self.box_polygon()):
            return "it would overlap the box"
        if polygons_overlap(grown, self.goal_region()):
            return "it would block the goal"
        for robot in self.robots:
            if polygons_overlap(grown, outline(Shape.CIRCLE, *robot.position, ROBOT_RADIUS)):
                return f"it would overlap robot {robot.name}"
        for other in self.obstacles():
            if other.id != ignore and polygons_overlap(grown, obstacle_polygon(other)):
                return f"it would overlap obstacle {other.id}"
        return None

    def goal_region(self) -> np.ndarray:
        """Where the box must be free to stand to reach the goal, in any orientation: a disc of
        its circumradius plus the goal's tolerance around the goal (no obstacle may go there)."""
        return outline(Shape.CIRCLE, *self.goal, self.box_radius + self.scenario.goal.tolerance)

    def appear_random_block(self, size: float) -> int | None:
        """A removable block at a random free spot (the dynamic scenarios' random appearance)."""
        if len(self._obstacles) >= self.physics.max_obstacles:
            return None
        for _ in range(50):
            x = float(self.rng.uniform(size, self.width - size))
            y = float(self.rng.uniform(size, self.height - size))
            if self._why_not(REMOVABLE, Shape.SQUARE, x, y, size, margin=2 * ROBOT_RADIUS) is None:
                return self._create_obstacle(REMOVABLE, Shape.SQUARE, x, y, size)
        return None

    # -- robots ------------------------------------------------------------------------------

    def robot_fits(self, robot: RobotBody, position: tuple[float, float]) -> bool:
        """Could ``robot`` stand at ``position``: on the floor, within an arm's reach, touching
        no block and no wall (the box it is about to push may be as close as it likes)?"""
        x, y = position
        r = ROBOT_RADIUS
        if not (r <= x <= self.width - r and r <= y <= self.height - r):
            return False
        if robot.base is not None and math.dist(robot.base, position) > robot.reach - 1.0:
            return False
        with signals_held():  # pymunk hands each hit to a Python callback
            hits = self.space.point_query(position, r, ROBOT_FILTER)
        return all(hit.shape.body is self.box or hit.shape.body is robot.body for hit in hits)

    def put_robot(self, robot: RobotBody, position: tuple[float, float], heading: float) -> None:
        """Move ``robot`` there at rest (a mobile robot facing ``heading``)."""
        body = robot.body
        body.position = position
        body.velocity = (0.0, 0.0)
        if robot.base is None:
            body.angle = heading
        robot.moved()
        self.space.reindex_shapes_for_body(body)

    def bring_to_rest(self) -> None:
        """The box and the blocks stop where they are (robots stop when they are put somewhere).
        On the quasi-static floor that is what the next frame without pushes would do; doing it
        at once saves simulating it. The next frame starts from rest (``step``)."""
        for body in self._sliding_bodies():
            body.velocity = (0.0, 0.0)
            body.angular_velocity = 0.0
        self._from_rest = True

    def _sliding_bodies(self) -> list[pymunk.Body]:
        return [self.box] + [o.body for o in self._obstacles.values() if o.kind == REMOVABLE]

    # -- reading the world -----------------------------------------------------------------

    def box_pose(self) -> tuple[float, float, float]:
        """The box's centre and angle now."""
        x, y = self.box.position
        return (x, y, self.box.angle)

    @property
    def box_state(self) -> tuple[float, float, float]:
        """The box's pose as of the last frame, read once per frame: the same tuple until the
        next frame (the controllers key what they derive from it on it)."""
        state = self._box_state
        if state is None:
            state = self._box_state = self.box_pose()
        return state

    def box_polygon(self) -> np.ndarray:
        x, y, a = self.box_pose()
        return rectangle(x, y, *self.box_size, a)

    def obstacles(self) -> tuple[Obstacle, ...]:
        return tuple(o.still or _reading(o) for o in self._obstacles.values())

    def obstacle(self, obstacle_id: int) -> Obstacle | None:
        """One obstacle as it is now, or None when there is none with that id."""
        entry = self._obstacles.get(obstacle_id)
        return None if entry is None else _reading(entry)

    def view(self) -> WorldView:
        """Ground truth, as the learning core sees a world."""
        x, y, a = self.box_pose()
        return WorldView(self.width, self.height, Box(x, y, a, *self.box_size), *self.goal, self.obstacles())

    # -- time --------------------------------------------------------------------------------

    def step(self, frames: int = 1) -> None:
        """``frames`` physics frames. No Python runs inside them: the robots' controllers are
        pymunk constraints (robots/control.py)."""
        raise_held()
        space, dt = self.space, self.physics.dt
        if self._from_rest:
            self._frame_from_rest()
        else:
            space.step(dt)
        # The other frames straight into Chipmunk: nothing is added or removed in between and no
        # callback runs, so pymunk's bookkeeping around each step (a couple of microseconds, as
        # much as the frame itself) has nothing to do.
        cp_step, handle = cp.cpSpaceStep, space._space
        for _ in range(frames - 1):
            cp_step(handle, dt)
        self.frames += frames
        self.time += frames * dt
        self._box_state = None
        for robot in self.robots:
            robot.moved()


    def _frame_from_rest(self) -> None:
        """The first frame after ``bring_to_rest``, in which every body moves by the velocity
        solved in it. pymunk moves the bodies by their velocities before it solves the frame's
        contacts and joints, so a frame from rest would move nothing, and a push from rest would
        lose its first frame against one that goes on (and more of its period the coarser the
        frame: docs/simulation.md). Moved here by what the frame changed in their velocity, the
        bodies have gone as far after the frame as a push that goes on goes in one."""
        self._from_rest = False
        robots = [(robot.body._body, robot.velocity) for robot in self.robots]
        dt = self.physics.dt
        self.space.step(dt)
        # Straight into Chipmunk, as the frames of ``step``: pymunk's wrappers would make a
        # vector for every read.
        velocity, position, set_position = cp.cpBodyGetVelocity, cp.cpBodyGetPosition, cp.cpBodySetPosition
        for body in self._sliding_bodies():  # at rest before the frame
            handle = body._body
            v, p = velocity(handle), position(handle)
            set_position(handle, (p.x + v.x * dt, p.y + v.y * dt))
            cp.cpBodySetAngle(handle, cp.cpBodyGetAngle(handle) + cp.cpBodyGetAngularVelocity(handle) * dt)
        for handle, (ux, uy) in robots:
            v, p = velocity(handle), position(handle)
            set_position(handle, (p.x + (v.x - ux) * dt, p.y + (v.y - uy) * dt))


def _reading(o: _ObstacleBody) -> Obstacle:
    p = o.body.position
    return Obstacle(o.obstacle_id, o.kind, o.shape_name, p.x, p.y, o.size, o.body.angle)


def _finite(value: int | float) -> bool:
    try:
        return math.isfinite(value)
    except OverflowError:  # an integer too large for a float
        return False


def _short_repr(value) -> str:
    text = repr(value)
    return text if len(text) <= 40 else text[:37] + "..."


def obstacle_polygon(o: Obstacle) -> np.ndarray:
    if o.shape == Shape.SQUARE:
        return rectangle(o.x, o.y, o.size, o.size, o.angle)
    return outline(Shape.CIRCLE, o.x, o.y, o.size)
