"""Robot kinds (paper sections 5 and 7): where each kind can go next on its way to a target.

The robot's position servo (robots/control.py) pulls it towards an aim point; the kind decides
that point:

- ``mobile``: a two-wheel differential drive. It moves only along its heading (its wheels do
  not slip sideways), turns towards where it goes at a limited rate, and can sweep.
- ``arm``: a fixed-base planar arm with two arm joints and two wrist joints. Its end effector
  moves in any direction but only within the arm's reach (a slide joint in the world); it
  cannot sweep.
"""

from __future__ import annotations

import math

from .scenario import MOBILE
from .world import PhysicsConfig, RobotBody

TURN_IN_PLACE = math.radians(30)  # a mobile robot further off its heading turns before it drives


class Steering:
    """Turns a target point into this frame's aim point for the position servo."""

    def __init__(self, robot: RobotBody, physics: PhysicsConfig):
        self.robot = robot
        self.physics = physics

    def aim(self, target: tuple[float, float]) -> tuple[float, float]:
        raise NotImplementedError

    def within_reach(self, point: tuple[float, float]) -> tuple[float, float]:
        """``point``, or the nearest point this robot can reach."""
        return point

    def face(self, direction: tuple[float, float]) -> None:
        """Point the robot along ``direction`` (a push: a mobile robot pushes with its front)."""


class DifferentialSteering(Steering):
    """Two wheels: the aim point lies ahead on the heading; the heading turns towards the target,
    at most ``robot_turn_rate`` times the time until the next aim."""

    def __init__(self, robot: RobotBody, physics: PhysicsConfig, turn_gain: float, steer_every: int):
        super().__init__(robot, physics)
        self.turn_gain = turn_gain
        self.interval = steer_every * physics.dt

    def aim(self, target):
        robot, p = self.robot, self.physics
        body = robot.body
        # From where the coming frame leaves the robot: pymunk first moves it by the velocity it has.
        (x, y), (vx, vy) = robot.position, robot.velocity
        x, y = x + vx * p.dt, y + vy * p.dt
        dx, dy = target[0] - x, target[1] - y
        if dx * dx + dy * dy <= 1e-12:
            return (x, y)
        heading = body.angle
        error = _wrap(math.atan2(dy, dx) - heading)
        most = p.robot_turn_rate * self.interval
        heading += max(-most, min(most, self.turn_gain * self.interval * error))
        body.angle = heading
        if abs(error) > TURN_IN_PLACE:
            return (x, y)  # turn on the spot first, so that the path stays the planned straight line
        hx, hy = math.cos(heading), math.sin(heading)
        # Forwards only, and no sideways slip: the servo pulls along the heading alone.
        ahead = max(0.0, dx * hx + dy * hy)
        return (x + ahead * hx, y + ahead * hy)

    def face(self, direction):
        body, heading = self.robot.body, math.atan2(direction[1], direction[0])
        if body.angle != heading:  # (placed robots already do)
            body.angle = heading


class ArmSteering(Steering):
    """The end effector of a planar arm: straight to the target (the world's slide joint keeps it within reach)."""

    def aim(self, target):
        return self.within_reach(target)

    def within_reach(self, point):
        """The arm's joints cannot stretch it further than its reach."""
        (bx, by), limit = self.robot.base, self.robot.reach - 1.0
        dx, dy = point[0] - bx, point[1] - by
        d = math.hypot(dx, dy)
        if d <= limit:
            return point
        return (bx + dx * limit / d, by + dy * limit / d)

    def joint_angles(self, wrist_direction: float) -> tuple[float, float, float, float]:
        """Shoulder, elbow, wrist and wrist roll angles (radians) that put the end effector where
        it is, two equal links, elbow up; the wrist points along ``wrist_direction``."""
        (bx, by), (x, y) = self.robot.base, self.robot.position
        link = 0.5 * self.robot.reach
        d = min(math.hypot(x - bx, y - by), 2 * link - 1e-9)
        elbow = math.pi - 2 * math.asin(min(1.0, d / (2 * link)))
        shoulder = math.atan2(y - by, x - bx) - 0.5 * elbow
        wrist = _wrap(wrist_direction - shoulder - elbow)
        return shoulder, elbow, wrist, 0.0


def make_steering(robot: RobotBody, physics: PhysicsConfig, turn_gain: float, steer_every: int) -> Steering:
    """``steer_every``: frames between two aims (the heading turns between them)."""
    if robot.kind == MOBILE:
        return DifferentialSteering(robot, physics, turn_gain, steer_every)
    return ArmSteering(robot, physics)


def _wrap(angle: float) -> float:
    return (angle + math.pi) % (2 * math.pi) - math.pi
