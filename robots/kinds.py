"""Robot kinds (SPEC 8, paper section 7): how a desired planar force becomes motion.

- ``mobile``: a two-wheel differential drive. It can only push along its heading (its wheels
  do not slip sideways), turns at a limited rate, and can sweep.
- ``arm``: a fixed-base planar arm with two arm joints and two wrist joints. Its end effector
  moves in any direction but only within the arm's reach; it cannot sweep.
"""

from __future__ import annotations

import math

from robots.scenario import ARM, MOBILE
from robots.world import PhysicsConfig, RobotBody

CAN_SWEEP = {MOBILE: True, ARM: False}


class Drive:
    """Exerts a desired force on a robot body within the drive's limits."""

    def __init__(self, robot: RobotBody, physics: PhysicsConfig):
        self.robot = robot
        self.physics = physics

    def exert(self, force: tuple[float, float], position: tuple[float, float], velocity: tuple[float, float]) -> tuple[float, float]:
        """Apply the force for the coming frame (the body at ``position``, moving at ``velocity``);
        returns what was really applied."""
        raise NotImplementedError

    def _limit_speed(self, vx: float, vy: float) -> None:
        speed, top = math.hypot(vx, vy), self.physics.robot_max_speed
        if speed > top:
            vx, vy = vx * top / speed, vy * top / speed
        self.robot.body.velocity = (vx, vy)


class DifferentialDrive(Drive):
    """Two wheels: force only along the heading; the heading turns towards the desired force."""

    def __init__(self, robot: RobotBody, physics: PhysicsConfig, turn_gain: float):
        super().__init__(robot, physics)
        self.turn_gain = turn_gain

    def exert(self, force, position, velocity):
        body, p = self.robot.body, self.physics
        heading = body.angle
        if force[0] * force[0] + force[1] * force[1] > 1e-18:
            # Turn towards the desired force; drive forwards only (a push needs the front).
            error = _wrap(math.atan2(force[1], force[0]) - heading)
            body.angular_velocity = max(-p.robot_turn_rate, min(p.robot_turn_rate, self.turn_gain * error))
        else:
            body.angular_velocity = 0.0
        hx, hy = math.cos(heading), math.sin(heading)
        # No sideways slip: only the velocity along the heading survives.
        speed = velocity[0] * hx + velocity[1] * hy
        self._limit_speed(speed * hx, speed * hy)
        along = max(0.0, min(p.robot_max_force, force[0] * hx + force[1] * hy))
        applied = (along * hx, along * hy)
        body.force = applied
        return applied


class ArmDrive(Drive):
    """The end effector of a planar arm: force in any direction, position within reach
    (the world's slide joint enforces the reach)."""

    def exert(self, force, position, velocity):
        p = self.physics
        norm = math.hypot(force[0], force[1])
        scale = 1.0 if norm <= p.robot_max_force else p.robot_max_force / norm
        fx, fy = force[0] * scale, force[1] * scale
        vx, vy = velocity
        (bx, by), reach = self.robot.base, self.robot.reach
        dx, dy = position[0] - bx, position[1] - by
        d = math.hypot(dx, dy)
        ux, uy = (dx / d, dy / d) if d > 1e-9 else (0.0, 0.0)
        # The joints cannot stretch the arm beyond its reach: near it, no outward push, and
        # no faster outward motion than stops at the reach by the end of the frame (with
        # what this frame's force adds).
        out_force = fx * ux + fy * uy
        if out_force > 0 and d >= reach - 1.0:
            fx, fy = fx - out_force * ux, fy - out_force * uy
            out_force = 0.0
        room = max(reach - 1.0 - d, 0.0) / p.dt - max(out_force, 0.0) / p.robot_mass * p.dt
        out_speed = vx * ux + vy * uy
        if out_speed > room:
            vx, vy = vx - (out_speed - max(room, 0.0)) * ux, vy - (out_speed - max(room, 0.0)) * uy
        self._limit_speed(vx, vy)
        self.robot.body.force = (fx, fy)
        return (fx, fy)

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


def make_drive(robot: RobotBody, physics: PhysicsConfig, turn_gain: float) -> Drive:
    if robot.kind == MOBILE:
        return DifferentialDrive(robot, physics, turn_gain)
    return ArmDrive(robot, physics)


def _wrap(angle: float) -> float:
    return (angle + math.pi) % (2 * math.pi) - math.pi
