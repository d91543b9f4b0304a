"""Robot drivers: the one interface between a physical agent and its robot (SPEC 7).

A physical agent hands its driver a command; the robot keeps executing the last command
until a new one comes, so a slow decision never stalls it. The driver reports feedback
(position, the force the robot exerts on the box, what it is doing). ``SimDriver`` runs the
robot's low-level controller inside the simulated world; a networked driver for real
robots implements the same two methods, so nothing above this module assumes a simulator.
"""

from __future__ import annotations

import math
from abc import ABC, abstractmethod
from dataclasses import dataclass

from robots.control import ControlConfig, HybridController, Selection, path_waypoint
from robots.kinds import CAN_SWEEP, make_drive
from robots.scenario import ROBOT_RADIUS
from robots.world import SimWorld

APPROACH, PUSH, HOLD, SWEEP, BLOCKED = "approach", "push", "hold", "sweep", "blocked"


@dataclass(frozen=True)
class PushCommand:
    """Push the box at a contact point with a constant force (all vectors in the box frame)."""

    contact: tuple[float, float]  # on the box outline
    normal: tuple[float, float]  # inward normal there
    direction: tuple[float, float]  # of the force: the normal turned by beta
    force: float


@dataclass(frozen=True)
class HoldCommand:
    """Stay at a point (world frame)."""

    position: tuple[float, float]


@dataclass(frozen=True)
class SweepCommand:
    """Push these removable blocks out of the box's corridor to the goal, then come back."""

    block_ids: tuple[int, ...]
    goal: tuple[float, float]
    return_to: tuple[float, float]


Command = PushCommand | HoldCommand | SweepCommand


@dataclass(frozen=True)
class RobotFeedback:
    name: str
    position: tuple[float, float]
    force_on_box: tuple[float, float]  # now
    mean_force_on_box: tuple[float, float]  # over the frames since the last command period began
    phase: str
    sweep_done: bool


class RobotDriver(ABC):
    """What a physical agent needs from its robot, simulated or real."""

    name: str
    kind: str

    @property
    def can_sweep(self) -> bool:
        return CAN_SWEEP[self.kind]

    @abstractmethod
    def send(self, command: Command) -> None:
        """Start executing ``command``; it stays in force until the next one."""

    @abstractmethod
    def feedback(self) -> RobotFeedback:
        """The robot's latest position, force on the box and phase."""


class SimDriver(RobotDriver):
    """A simulated robot: its drive and hybrid controller, run once per physics frame."""

    def __init__(self, world: SimWorld, index: int, control: ControlConfig):
        self.world = world
        self.robot = world.robots[index]
        self.name, self.kind = self.robot.name, self.robot.kind
        physics = world.physics
        self.control = control
        self.drive = make_drive(self.robot, physics, control.turn_gain)
        self.controller = HybridController(control, physics.robot_mass, physics.robot_max_force, physics.robot_max_speed, physics.dt)
        self.command: Command = HoldCommand(self.robot.position)
        self.phase = HOLD
        self._sweep_stage = 0
        self._sweep_done = False
        self._blocked_at = self.robot.position
        self._waypoint: tuple[float, float] | None = None
        self._goal: tuple[float, float] | None = None
        self._frames_to_replan = 0
        self._force_sum = (0.0, 0.0)
        self._frames = 0
        # Pushing starts together: a robot at its contact point waits until released.
        self.released = True

    def send(self, command: Command) -> None:
        if command == self.command:
            return  # the same command goes on as it was
        self.command = command
        self.controller.reset_force_loop()
        self._waypoint, self._frames_to_replan = None, 0
        if isinstance(command, PushCommand):
            self.phase = APPROACH
        elif isinstance(command, SweepCommand):
            self.phase, self._sweep_stage, self._sweep_done = SWEEP, 0, False
        else:
            self.phase = HOLD

    def feedback(self) -> RobotFeedback:
        n = max(self._frames, 1)
        mean = (self._force_sum[0] / n, self._force_sum[1] / n)
        return RobotFeedback(self.name, self.robot.position, self.robot.contact_force, mean, self.phase, self._sweep_done)

    def begin_period(self) -> None:
        """Start averaging the force on the box afresh."""
        self._force_sum, self._frames = (0.0, 0.0), 0

    def after_frame(self) -> None:
        fx, fy = self.robot.contact_force
        self._force_sum = (self._force_sum[0] + fx, self._force_sum[1] + fy)
        self._frames += 1

    @property
    def sweeping(self) -> bool:
        return self.phase == SWEEP and not self._sweep_done

    @property
    def approaching(self) -> bool:
        return self.phase == APPROACH

    # -- one frame ----------------------------------------------------------------------

    def control_frame(self) -> None:
        """Compute and exert this frame's force (called by the simulation before each frame)."""
        body = self.robot.body
        position, velocity = body.position, body.velocity  # Vec2d: tuples
        contact = self.robot.contact_force
        self.controller.observe(velocity, (-contact[0], -contact[1]))
        command = self.command
        if self.phase == BLOCKED:
            force = self.controller.position_force(position, velocity, self._blocked_at)
        elif isinstance(command, PushCommand):
            force = self._push(command, position, velocity)
        elif isinstance(command, SweepCommand):
            force = self._sweep(command, position, velocity)
        else:
            force = self.controller.position_force(position, velocity, command.position)
        self.controller.applied(self.drive.exert(force, position, velocity))

    def push_spot(self) -> tuple[float, float] | None:
        """Where this robot stands to push (touching the box), while it has a push to do."""
        if self.phase not in (APPROACH, PUSH, BLOCKED):
            return None
        contact, normal, _, _ = self._push_geometry(self.command)
        return _touching(contact, normal)

    def block(self) -> None:
        """Another robot has this robot's contact point: it waits where it is for this period
        (two robots cannot stand on one spot; the sequential learners avoid that, SPEC 4)."""
        self.phase = BLOCKED
        self._blocked_at = self.robot.position

    def unblock(self) -> None:
        if self.phase == BLOCKED:
            self.phase = APPROACH

    def place(self) -> bool:
        """Put an approaching robot at rest at its contact point, facing along the push, as if it
        had driven there; False (and nothing changed) when the spot is taken or out of reach."""
        if self.phase != APPROACH:
            return False
        contact, normal, _, (dx, dy) = self._push_geometry(self.command)
        spot = _touching(contact, normal)  # as a robot that drove there ends up, leaning on the box
        if not self.world.robot_fits(self.robot, spot):
            return False
        self.world.put_robot(self.robot, spot, math.atan2(dy, dx))
        self.controller.restart()
        return True

    def _push_geometry(self, command: PushCommand):
        """In the world frame as the box lies now: the contact point, the inward normal there,
        where the robot's centre goes to push (just off the contact point) and the force's direction."""
        bx, by, angle = self.world.box_state
        c, s = math.cos(angle), math.sin(angle)
        (px, py), (nx, ny), (dx, dy) = command.contact, command.normal, command.direction
        cx, cy = bx + c * px - s * py, by + s * px + c * py
        nx, ny = c * nx - s * ny, s * nx + c * ny
        standoff = ROBOT_RADIUS + 0.5
        return (cx, cy), (nx, ny), (cx - nx * standoff, cy - ny * standoff), (c * dx - s * dy, s * dx + c * dy)

    def _push(self, command: PushCommand, position, velocity) -> tuple[float, float]:
        (cx, cy), (nx, ny), target, d = self._push_geometry(command)
        distance = math.dist(position, target)
        if self.phase == PUSH and distance > self.control.lost_contact:
            self.phase = APPROACH
            self.controller.reset_force_loop()
        if self.phase == APPROACH:
            # At the contact point and nearly at rest: arriving fast would hit the box.
            settled = math.hypot(*velocity) <= 0.5 * self.control.contact_tolerance * self.control.position_bandwidth
            if distance <= self.control.contact_tolerance and settled:
                self.phase = PUSH
            else:
                # Step one: around the box to the entry of a lane along the normal, then in.
                lane = self.control.clearance + ROBOT_RADIUS + 2.0
                rx, ry = position[0] - cx, position[1] - cy
                outside, lateral = -(rx * nx + ry * ny), -rx * ny + ry * nx
                if 0.0 < outside <= lane + 2.0 and abs(lateral) <= self.control.contact_tolerance:
                    return self.controller.position_force(position, velocity, target)
                entry = (cx - nx * lane, cy - ny * lane)
                return self._go(position, velocity, entry)
        if not self.released:
            return self.controller.position_force(position, velocity, target)
        measured = self.robot.contact_force[0] * d[0] + self.robot.contact_force[1] * d[1]
        return self.controller.hybrid_force(position, velocity, target, Selection(d), command.force, measured)

    def _go(self, position, velocity, goal) -> tuple[float, float]:
        """Position control towards ``goal`` around the box; where there is no way, stay put.

        Corners on the way are passed at full speed: the position loop aims beyond them.
        """
        waypoint = self._toward(position, goal)
        if waypoint is None:
            return self.controller.position_force(position, velocity, position)
        if waypoint is not goal:
            dx, dy = waypoint[0] - position[0], waypoint[1] - position[1]
            far = self.world.physics.robot_max_speed / max(self.control.position_bandwidth, 1e-9) * 4.0
            norm = math.hypot(dx, dy) or 1.0
            waypoint = (position[0] + dx / norm * far, position[1] + dy / norm * far)
        return self.controller.position_force(position, velocity, waypoint)

    def _toward(self, position, goal) -> tuple[float, float] | None:
        """The next waypoint towards ``goal`` around the box, re-planned every few frames and
        whenever a corner is (nearly) reached."""
        waypoint = self._waypoint
        near_corner = waypoint is not None and waypoint != self._goal and math.dist(position, waypoint) < 0.7 * self.control.clearance
        moved = self._goal is None or math.dist(goal, self._goal) > 2.0
        if self._frames_to_replan <= 0 or near_corner or moved:
            world = self.world
            self._waypoint = path_waypoint(
                position, goal, world.box_state, world.box_size,
                clearance=self.control.clearance, radius=ROBOT_RADIUS, bounds=(world.width, world.height),
            )
            self._goal = goal
            self._frames_to_replan = 10
        self._frames_to_replan -= 1
        return goal if self._waypoint == self._goal else self._waypoint

    def _sweep(self, command: SweepCommand, position, velocity) -> tuple[float, float]:
        """Go behind each block, push it out of the corridor, then come back."""
        blocks = {o.id: o for o in self.world.obstacles()}
        while self._sweep_stage < 2 * len(command.block_ids):
            index, pushing = divmod(self._sweep_stage, 2)
            block_id = command.block_ids[index]
            if block_id not in blocks:
                self._sweep_stage = 2 * (index + 1)
                continue
            block = blocks[block_id]
            push_dir, remaining, half = self._sweep_plan(command.goal, block)
            behind = (block.x - push_dir[0] * (half + ROBOT_RADIUS + 2), block.y - push_dir[1] * (half + ROBOT_RADIUS + 2))
            if remaining <= 0:
                self._sweep_stage = 2 * (index + 1)
                continue
            if not pushing:
                if math.dist(position, behind) <= self.control.contact_tolerance:
                    self._sweep_stage += 1
                    continue
                return self._go(position, velocity, behind)
            # Push through the block's centre towards where it is out of the way; once the block
            # has slipped off to a side, go behind it again.
            rx, ry = position[0] - block.x, position[1] - block.y
            lateral = abs(rx * push_dir[1] - ry * push_dir[0])
            # (Above the approach's tolerance, so that a robot just behind the block pushes.)
            if lateral > max(0.5 * half, self.control.contact_tolerance + 1.0) or rx * push_dir[0] + ry * push_dir[1] > 0:
                self._sweep_stage -= 1
                continue
            ahead = (block.x + push_dir[0] * (remaining + half), block.y + push_dir[1] * (remaining + half))
            return self.controller.position_force(position, velocity, ahead)
        if math.dist(position, command.return_to) <= self.control.contact_tolerance:
            self._sweep_done = True
        return self._go(position, velocity, command.return_to)

    def _sweep_plan(self, goal, block) -> tuple[tuple[float, float], float, float]:
        """Direction to push a block out of the corridor from the box to the goal, how far, and
        the block's half extent (its circumradius)."""
        bx, by, _ = self.world.box_state
        ux, uy = goal[0] - bx, goal[1] - by
        length = math.hypot(ux, uy) or 1.0
        ux, uy = ux / length, uy / length
        offset = ux * (block.y - by) - uy * (block.x - bx)  # signed distance from the corridor's centre line
        side = 1.0 if offset >= 0 else -1.0
        push_dir = (-uy * side, ux * side)
        half = 0.5 * block.size * math.sqrt(2) if block.shape == "square" else block.size
        needed = self.world.box_radius + half + self.control.sweep_margin
        return push_dir, needed - abs(offset), half


def _touching(contact: tuple[float, float], normal: tuple[float, float]) -> tuple[float, float]:
    """A robot's centre when it touches the box at ``contact`` (``normal`` pointing inwards)."""
    return (contact[0] - normal[0] * ROBOT_RADIUS, contact[1] - normal[1] * ROBOT_RADIUS)
