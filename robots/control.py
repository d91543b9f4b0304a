"""Hybrid force/position control of one robot (paper section 5, Fig. 6), executed by
the physics engine.

The selection matrices are the axes of pymunk constraints between the robot and the floor:

- Force control along the push (Lambda' = I - Lambda): a pivot joint to a point
  ``lost_contact`` ahead on the push line whose ``max_force`` is the commanded force and whose
  ``max_bias`` (the speed it aims for) is above any speed the box reaches. It is saturated while
  the robot leans on the box, so the robot pushes with exactly the commanded force.
- Position control across the push (Lambda): a groove joint along the push line through the
  robot's position where the push starts, holding the line with at most ``lateral_ratio`` times
  the push force. It stops motion across the line and corrects no drift (``max_bias`` 0):
  pulled back onto a line, the robot would pull the box sideways. Held against the floor, it
  shares the box's load with the bumper's friction and resists the box's turning, so the
  shipped configs hold nothing (``lateral_ratio`` 0): the bumper's friction keeps the robot at
  its point and the force servo aims along the push line (docs/simulation.md).
- Position control while holding or approaching: the pivot joint at the target point, its error
  corrected at the position bandwidth, its speed capped at the robot's top speed.

Once per push period the force loop measures the force the robot exerted on the box from a
momentum balance of the robot (no per-frame callback) and corrects the commanded force by
integral action. Recursive least squares identifies the robot's mass and drag on line whenever
it moves freely; the momentum balance uses the identified model.
The two-step strategy stays: first position control to the contact point, going around the
box, then hybrid control for the push period.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import pymunk

from ..core.schema import ConfigError, bounded


@dataclass(frozen=True)
class ControlConfig:
    """Gains and geometry of the low-level controllers."""

    position_bandwidth: float = bounded(gt=0, le=100, doc="rate at which the position loop corrects its error, rad/s")
    force_gain: float = bounded(gt=0, le=1, doc="integral gain of the force loop, per push period (1: the whole last error at once)")
    lateral_ratio: float = bounded(ge=0, le=10, doc="pushing, the position loop across the push exerts at most this share of the push force")
    rls_forgetting: float = bounded(gt=0.5, le=1, doc="forgetting factor of the model identification")
    clearance: float = bounded(gt=0, le=100, doc="how far around the box robots travel to a new contact point")
    contact_tolerance: float = bounded(gt=0, le=20, doc="distance from the contact point at which pushing starts")
    lost_contact: float = bounded(gt=0, le=200, doc="distance from the contact point at which a push goes back to approaching")
    turn_gain: float = bounded(gt=0, le=100, doc="mobile robots: heading error to turning rate, 1/s")
    sweep_margin: float = bounded(ge=0, le=200, doc="how far beyond the box's corridor a swept block is left")

    def validate(self) -> None:
        if self.lost_contact <= self.contact_tolerance:
            raise ConfigError("lost_contact", f"must be > contact_tolerance, got {self.lost_contact:g}")


class ModelIdentifier:
    """Recursive least squares for m a + b v = u: the mass m and drag b of the robot.

    ``u`` is the net force the robot's drive and contacts put on it. Plain floats: it runs on
    every re-aim of a robot that moves freely.
    """

    def __init__(self, mass_guess: float, forgetting: float, drag_guess: float = 0.0):
        self.m, self.b = mass_guess, drag_guess
        self.p11, self.p12, self.p22 = 10.0 * mass_guess**2, 0.0, 10.0
        self.forgetting = forgetting
        self._low, self._high = 0.2 * mass_guess, 5.0 * mass_guess

    def update(self, acceleration: float, velocity: float, force: float) -> None:
        a, v = acceleration, velocity
        if a * a + v * v < 1e-6:  # nothing to learn from standing still
            return
        pa = self.p11 * a + self.p12 * v
        pv = self.p12 * a + self.p22 * v
        denominator = self.forgetting + a * pa + v * pv
        ka, kv = pa / denominator, pv / denominator
        error = force - (self.m * a + self.b * v)
        self.m += ka * error
        self.b += kv * error
        lam = self.forgetting
        self.p11 = (self.p11 - ka * pa) / lam
        self.p12 = (self.p12 - ka * pv) / lam
        self.p22 = (self.p22 - kv * pv) / lam

    @property
    def mass(self) -> float:
        return min(max(self.m, self._low), self._high)

    @property
    def drag(self) -> float:
        return max(self.b, 0.0)


@dataclass(slots=True)
class Selection:
    """The constraint matrices of Fig. 6: Lambda (position-controlled directions) and
    Lambda' = I - Lambda (force-controlled), for a force along ``force_direction`` (a unit
    vector; None: every direction position-controlled). Made with every push command: a
    ``__slots__`` dataclass (cheap to build), not to be changed once made."""

    force_direction: tuple[float, float] | None

    @property
    def position_matrix(self) -> tuple[tuple[float, float], tuple[float, float]]:
        if self.force_direction is None:
            return ((1.0, 0.0), (0.0, 1.0))
        dx, dy = self.force_direction
        return ((1.0 - dx * dx, -dx * dy), (-dx * dy, 1.0 - dy * dy))

    @property
    def force_matrix(self) -> tuple[tuple[float, float], tuple[float, float]]:
        (a, b), (c, d) = self.position_matrix
        return ((1.0 - a, -b), (-c, 1.0 - d))


HOLD_ALL = Selection(None)


FAR = 1e5  # half the length of the groove that holds the push line: endless


class HybridServo:
    """One robot's hybrid force/position controller as pymunk constraints to the floor.

    The joints are made once and stay in the space; a new command only re-aims them, so the
    solver's warm start carries over from one period to the next. The servo keeps what it set
    the joints to and sets a field only when its value changes: each of pymunk's setters goes
    through its Python wrapper, and most periods leave most fields as they were.
    """

    def __init__(
        self, space: pymunk.Space, body: pymunk.Body, config: ControlConfig, *,
        max_force: float, max_speed: float, dt: float, mass_guess: float, drag_guess: float,
    ):
        """``mass_guess``, ``drag_guess``: the model's starting point (the robot's specification);
        identification refines it whenever the robot moves freely."""
        self.config = config
        self.body = body
        self.max_force = max_force
        self.max_speed = max_speed
        self.dt = dt
        self.model = ModelIdentifier(mass_guess, config.rls_forgetting, drag_guess)
        static = space.static_body
        start = tuple(body.position)
        self.pivot = pymunk.PivotJoint(static, body, start, (0, 0))
        self.groove = pymunk.GrooveJoint(static, body, (0, 0), (1, 0), (0, 0))
        self.groove.max_force = 0.0
        self.groove.max_bias = 0.0  # it stops motion across the line, but pulls nothing back onto it
        # What the joints are set to (pymunk's own values, kept so that they are read and set
        # only when they change): the pivot's anchor and force, the groove's line and force.
        self._anchor: tuple[float, float] = start
        self._pivot_force = self.pivot.max_force
        self._groove: tuple = ((0.0, 0.0), (1.0, 0.0), 0.0)
        # The pivot corrects its position error at the position bandwidth: after one second
        # exp(-bandwidth) of it is left.
        self._error_bias = math.exp(-config.position_bandwidth)
        self._push_error_bias = 0.1 ** (1.0 / dt)  # a tenth of the error left after a frame
        space.add(self.pivot, self.groove)
        self.force_command = 0.0
        self.correction = 0.0  # the force loop's integral
        self.direction: tuple[float, float] = (1.0, 0.0)
        self._frame_start: tuple | None = None
        self.pivot.max_bias = max_speed  # holding and pushing alike
        self._pushing: bool | None = None  # the servo's mode, None before the first
        self.hold(start)

    def aim(self, point: tuple[float, float]) -> None:
        """The position servo pulls towards ``point`` from the next frame on."""
        if point != self._anchor:
            self._anchor = point
            self.pivot.anchor_a = point

    def hold(self, point: tuple[float, float]) -> None:
        """Position control in every direction (Lambda = I) towards ``point``."""
        self.aim(point)
        if self._pushing is not False:
            self._pushing = False
            self._set_pivot_force(self.max_force)
            self.pivot.error_bias = self._error_bias
            self._set_groove(self._groove[0], self._groove[1], 0.0)

    def push(self, direction: tuple[float, float], line_point: tuple[float, float], force: float, aim: tuple[float, float]) -> None:
        """Force ``force`` along ``direction`` (Lambda'), position held on the push line through
        ``line_point`` (Lambda). The servo is commanded the desired force plus the force loop's
        correction, which carries over from push to push (what the robot's own drag takes).

        The servo aims at ``aim``, a point ahead on the push line, at the robot's top speed, and
        corrects nine tenths of its error in a frame: leaning on the box (which moves far less
        in a period than the distance to ``aim``) it is saturated and pushes with exactly
        ``force``; a robot that loses the box stops at ``aim`` instead of running away.
        """
        dx, dy = direction
        self.direction = direction
        self.force_command = min(max(force + self.correction, 0.0), self.max_force)
        self.aim(aim)
        self._set_pivot_force(self.force_command)
        if not self._pushing:
            self._pushing = True
            self.pivot.error_bias = self._push_error_bias
        px, py = line_point
        self._set_groove((px - dx * FAR, py - dy * FAR), (px + dx * FAR, py + dy * FAR), self.config.lateral_ratio * force)

    def _set_pivot_force(self, force: float) -> None:
        if force != self._pivot_force:
            self._pivot_force = self.pivot.max_force = force

    def _set_groove(self, a: tuple[float, float], b: tuple[float, float], force: float) -> None:
        """The groove's line from ``a`` to ``b`` and its largest force, each set if it changed."""
        groove, (old_a, old_b, old_force) = self.groove, self._groove
        if force == 0.0:  # a hold without force: where its line runs does not matter
            if old_force != 0.0:
                groove.max_force = 0.0
                self._groove = (old_a, old_b, 0.0)
            return
        if a != old_a:
            groove.groove_a = a
        if b != old_b:
            groove.groove_b = b
        if force != old_force:
            groove.max_force = force
        self._groove = (a, b, force)

    @property
    def saturated(self) -> bool:
        """Did the force servo exert its whole force in the last frame (the robot leaning on something)?"""
        return abs(self.pivot.impulse) >= 0.999 * self.force_command * self.dt

    def pushed_force(self, frames: int, velocity_change: float, displacement: float) -> float:
        """The force the robot exerted along the push over the last ``frames`` frames, from the
        momentum balance of the robot along the push: m dv = J_servo - J_contact - b dx
        (the groove acts across the push only)."""
        duration = frames * self.dt
        servo_impulse = self.force_command * duration
        return (servo_impulse - self.model.mass * velocity_change - self.model.drag * displacement) / duration

    def correct(self, desired: float, measured: float) -> None:
        """The force loop, once per period: integral action on the force error."""
        correction = self.correction + self.config.force_gain * (desired - measured)
        self.correction = min(max(correction, -self.max_force), self.max_force)

    def before_free_frame(self, position: tuple[float, float], velocity: tuple[float, float]) -> None:
        """A frame of position control begins (the pivot re-aimed) with the body at ``position``,
        moving at ``velocity``: note what the identifier needs."""
        self._frame_start = (velocity, _unit(self._anchor, position))

    @property
    def identifying(self) -> bool:
        """Does the frame running now teach the identifier (``after_free_frame`` needs the velocity)?"""
        start = self._frame_start
        return start is not None and start[1] is not None and self._pivot_force == self.max_force

    def after_free_frame(self, velocity: tuple[float, float] | None) -> None:
        """Feed the identifier the frame just run, which left the body moving at ``velocity``
        (None: not ``identifying``, nothing to learn). The pivot's impulse, towards its anchor,
        was the only force besides the floor's drag, so m a + b v = u along it (in pymunk's
        order: v the velocity before the frame, a its change over the frame)."""
        start, self._frame_start = self._frame_start, None
        if velocity is None:
            return
        (vx, vy), (ux, uy) = start
        acceleration = ((velocity[0] - vx) * ux + (velocity[1] - vy) * uy) / self.dt
        self.model.update(acceleration, vx * ux + vy * uy, self.pivot.impulse / self.dt)


def _unit(to: tuple[float, float], start: tuple[float, float]) -> tuple[float, float] | None:
    dx, dy = to[0] - start[0], to[1] - start[1]
    norm = math.hypot(dx, dy)
    return None if norm < 1e-9 else (dx / norm, dy / norm)


def path_waypoint(start, goal, box_pose, box_size, *, clearance: float, radius: float, bounds) -> tuple[float, float] | None:
    """The next point to head for on the way from ``start`` to ``goal`` without touching the box.

    A robot of ``radius`` must keep off the box; paths run around its corners at ``clearance``,
    pulled in where a corner would leave the floor ``bounds`` (width, height). Returns ``goal``
    when the straight line is clear, None when there is no way round.
    """
    bx, by, angle = box_pose
    c, s = math.cos(angle), math.sin(angle)

    def local(p):
        dx, dy = p[0] - bx, p[1] - by
        return (c * dx + s * dy, -s * dx + c * dy)

    hx, hy = 0.5 * box_size[0] + radius + 0.5, 0.5 * box_size[1] + radius + 0.5
    a, b = local(start), local(goal)
    if abs(a[0]) < hx and abs(a[1]) < hy:
        # Pressed against the box: first step straight out through the nearest side.
        qx, qy = (math.copysign(hx + 1.0, a[0]), a[1]) if hx - abs(a[0]) < hy - abs(a[1]) else (a[0], math.copysign(hy + 1.0, a[1]))
        return (bx + c * qx - s * qy, by + s * qx + c * qy)
    if not _segment_hits_rect(a, b, hx, hy):
        return goal
    width, height = bounds
    cx, cy = 0.5 * box_size[0] + clearance, 0.5 * box_size[1] + clearance
    corners = []
    for qx, qy in ((cx, cy), (-cx, cy), (-cx, -cy), (cx, -cy)):
        wx = min(max(bx + c * qx - s * qy, radius + 1.0), width - radius - 1.0)
        wy = min(max(by + s * qx + c * qy, radius + 1.0), height - radius - 1.0)
        corners.append((wx, wy))
    nodes = [a, b] + [local(w) for w in corners]
    n = len(nodes)
    dist = [math.inf] * n
    previous = [-1] * n
    dist[0] = 0.0
    done = [False] * n
    for _ in range(n):  # Dijkstra over six nodes
        i = min((k for k in range(n) if not done[k]), key=dist.__getitem__)
        done[i] = True
        if i == 1 or dist[i] == math.inf:
            break
        for j in range(n):
            if not done[j] and not _segment_hits_rect(nodes[i], nodes[j], hx, hy):
                d = dist[i] + math.dist(nodes[i], nodes[j])
                if d < dist[j]:
                    dist[j], previous[j] = d, i
    if previous[1] == -1:
        return None
    step = 1
    while previous[step] != 0:
        step = previous[step]
    return goal if step == 1 else corners[step - 2]


def _segment_hits_rect(a, b, hw: float, hh: float) -> bool:
    """Does the segment a-b pass through the open rectangle |x| < hw, |y| < hh? (slab test)"""
    t0, t1 = 0.0, 1.0
    for p, d, h in ((a[0], b[0] - a[0], hw), (a[1], b[1] - a[1], hh)):
        if abs(d) < 1e-12:
            if abs(p) >= h:
                return False
            continue
        u0, u1 = (-h - p) / d, (h - p) / d
        if u0 > u1:
            u0, u1 = u1, u0
        t0, t1 = max(t0, u0), min(t1, u1)
        if t0 >= t1:
            return False
    return True
