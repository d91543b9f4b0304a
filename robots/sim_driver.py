"""The simulated robot's driver: its hybrid controller (robots/control.py) in the pymunk world.

``SimDriver`` implements the driver interface of robots/drivers.py for a robot body of a
``SimWorld``; the simulation (robots/simulation.py) drives a period of all of them together.
"""

from __future__ import annotations

import math

from .control import ControlConfig, HybridServo, path_waypoint
from .drivers import Command, HoldCommand, Phase, PushCommand, RobotDriver, RobotFeedback, SweepCommand
from .kinds import make_steering
from .scenario import ROBOT_RADIUS
from .sweep import SweepProgress, plan_block_push
from .world import SimWorld

PLACED_DEPTH = 0.3  # how far into the box a placed robot stands, so that it touches it from the first frame
STEER_EVERY = 3  # frames between two aims of a robot on its way somewhere (its servo acts every frame)


class SimDriver(RobotDriver):
    """A simulated robot: its hybrid controller as pymunk constraints (robots/control.py).

    While every robot pushes or holds, no Python runs between the frames of a period: the
    controller is set up at the start of the period (``begin_period``) and read at its end
    (``end_period``). Approaching around the box, sweeping and driving to a hold point re-aim
    the position servo every ``STEER_EVERY`` frames (``steer``).
    """

    def __init__(self, world: SimWorld, index: int, control: ControlConfig):
        self.world = world
        self.robot = world.robots[index]
        self.name, self.kind = self.robot.name, self.robot.kind
        physics = world.physics
        self.control = control
        self.steering = make_steering(self.robot, physics, control.turn_gain, STEER_EVERY)
        self.servo = HybridServo(
            world.space, self.robot.body, control,
            max_force=physics.robot_max_force, max_speed=physics.robot_max_speed, dt=physics.dt,
            mass_guess=physics.robot_mass, drag_guess=physics.robot_drag,
        )
        self.command: Command = HoldCommand(self.robot.position)
        self.phase = Phase.HOLD
        self._at_hold_point = True
        self._sweep: SweepProgress | None = None  # the last sweep commanded
        self._blocked_at = self.robot.position
        self._waypoint: tuple[float, float] | None = None
        self._goal: tuple[float, float] | None = None
        self._frames_to_replan = 0
        self._force = (0.0, 0.0)  # on the box, over the last push period
        self._geometry: tuple = (None, None, None)  # command, box state, _push_geometry of them
        self._push_start: tuple[int, float, float] | None = None  # frame, velocity and position along the push
        # Pushing starts together: a robot at its contact point waits until released.
        self.released = True

    def send(self, command: Command) -> None:
        if command == self.command:
            return  # the same command goes on as it was
        self.command = command
        self._waypoint, self._frames_to_replan = None, 0
        self._push_start = None
        if isinstance(command, PushCommand):
            self.phase = Phase.APPROACH
        elif isinstance(command, SweepCommand):
            self.phase, self._sweep = Phase.SWEEP, SweepProgress(command.block_ids)
        else:
            self.phase = Phase.HOLD
        self._hold_still()

    def feedback(self) -> RobotFeedback:
        sweep_done = self._sweep is not None and self._sweep.done
        return RobotFeedback(self.name, self.robot.position, self._force, self._force, self.phase, sweep_done)

    @property
    def sweeping(self) -> bool:
        return self.phase == Phase.SWEEP and not self._sweep.done

    @property
    def approaching(self) -> bool:
        return self.phase == Phase.APPROACH

    @property
    def steers(self) -> bool:
        """Does this robot need its servo re-aimed as it goes (on its way somewhere)?"""
        if self.phase == Phase.HOLD:
            return not self._at_hold_point
        return self.phase in (Phase.APPROACH, Phase.SWEEP)

    # -- a period ----------------------------------------------------------------------------

    def begin_period(self) -> None:
        """Released: a robot at its contact point starts pushing; the others hold or go on."""
        self.released = True
        self._force = (0.0, 0.0)
        if self.phase == Phase.PUSH:
            self._start_push()
        else:
            self._push_start = None

    def steer(self) -> None:
        """Re-aim the position servo for the coming ``STEER_EVERY`` frames (approaching, sweeping,
        driving to a hold point)."""
        if not self.steers:
            return  # pushing, blocked or at its hold point: the servo goes on as it is
        robot, servo = self.robot, self.servo
        position, velocity = robot.position, robot.velocity
        if self.phase == Phase.APPROACH:
            self._approach(self.command, position, velocity)
        elif self.phase == Phase.SWEEP:
            servo.aim(self._sweep_aim(self.command, position))
        else:  # holding, on its way to the hold point
            point = self._hold_point()
            if math.dist(position, point) <= self.control.contact_tolerance:
                self._at_hold_point = True  # from here the servo holds the point itself
                servo.aim(point)
            else:
                servo.aim(self.steering.aim(point))
        if self.phase != Phase.PUSH:  # (an approach that just arrived leans on the box: not free)
            servo.before_free_frame(position, velocity)

    def after_frame(self) -> None:
        """After the first frame since ``steer``: this robot's free motion teaches the model identifier."""
        servo = self.servo
        servo.after_free_frame(self.robot.velocity if servo.identifying else None)

    def end_period(self) -> None:
        """Measure the push (the momentum balance of the robot), correct the commanded force,
        and notice a contact lost."""
        if self.phase != Phase.PUSH or self._push_start is None:
            return
        command = self.command
        frame0, v0, x0 = self._push_start
        frames = self.world.frames - frame0
        if frames <= 0:
            return
        d = self.servo.direction
        (vx, vy), (x, y) = self.robot.velocity, self.robot.position
        if self.servo.saturated:
            measured = self.servo.pushed_force(frames, vx * d[0] + vy * d[1] - v0, x * d[0] + y * d[1] - x0)
            self.servo.correct(command.force, measured)
        else:
            measured = 0.0  # nothing held the robot back: it is not on the box any more
        self._force = (measured * d[0], measured * d[1])
        _, _, target, _ = self._push_geometry(command)
        if math.dist((x, y), target) > self.control.lost_contact:
            self.phase = Phase.APPROACH
            self._hold_still()

    def _start_push(self) -> None:
        command = self.command
        _, _, target, d = self._push_geometry(command)
        self.steering.face(d)
        x, y = self.robot.position
        ahead = self.steering.within_reach((x + d[0] * self.control.lost_contact, y + d[1] * self.control.lost_contact))
        self.servo.push(d, (x, y), command.force, ahead)
        vx, vy = self.robot.velocity
        self._push_start = (self.world.frames, vx * d[0] + vy * d[1], x * d[0] + y * d[1])

    def _hold_still(self) -> None:
        """Hold where the command says: there already, the servo holds the point; else the robot
        first drives there (``steer``)."""
        point = self._blocked_at if self.phase == Phase.BLOCKED else self._hold_point()
        self._at_hold_point = math.dist(self.robot.position, point) <= self.control.contact_tolerance
        self.servo.hold(point if self._at_hold_point else self.robot.position)

    def _hold_point(self) -> tuple[float, float]:
        if isinstance(self.command, HoldCommand) and self.command.position is not None:
            return self.command.position
        return self.robot.position

    # -- spots -------------------------------------------------------------------------------

    def push_spot(self) -> tuple[float, float] | None:
        """Where this robot stands to push (touching the box), while it has a push to do."""
        if self.phase not in (Phase.APPROACH, Phase.PUSH, Phase.BLOCKED):
            return None
        contact, normal, _, _ = self._push_geometry(self.command)
        return _touching(contact, normal)

    def block(self) -> None:
        """Another robot has this robot's contact point: it waits where it is for this period
        (two robots cannot stand on one spot; the sequential learners avoid that, paper section 4.1)."""
        self.phase = Phase.BLOCKED
        self._blocked_at = self.robot.position
        self._push_start = None
        self._hold_still()

    def unblock(self) -> None:
        if self.phase == Phase.BLOCKED:
            self.phase = Phase.APPROACH

    def place(self) -> bool:
        """Put an approaching robot at rest at its contact point, facing along the push, as if it
        had driven there; False (and nothing changed) when the spot is taken or out of reach."""
        if self.phase != Phase.APPROACH:
            return False
        _, _, _, d = self._push_geometry(self.command)
        if not self._lean_on_box(math.atan2(d[1], d[0])):
            return False
        self._arrive()
        return True

    def _lean_on_box(self, heading: float) -> bool:
        """Put the robot at rest a hair into the box at its contact point (in contact from the
        first frame), facing ``heading``; False (nothing changed) when the spot is taken."""
        contact, normal, _, _ = self._push_geometry(self.command)
        if not self.world.robot_fits(self.robot, _touching(contact, normal)):
            return False
        self.world.put_robot(self.robot, _touching(contact, normal, PLACED_DEPTH), heading)
        return True

    def _arrive(self) -> None:
        """At the contact point: push now if released, else wait there for the others."""
        self.phase = Phase.PUSH
        self._push_start = None
        if self.released:
            self._start_push()
        else:
            contact, normal, _, _ = self._push_geometry(self.command)
            self.servo.hold(_touching(contact, normal, PLACED_DEPTH))  # leaning on the box, as placed

    def _push_geometry(self, command: PushCommand):
        """In the world frame as the box lies now: the contact point, the inward normal there,
        where the robot's centre goes to push (just off the contact point) and the force's direction."""
        box_state = self.world.box_state
        if self._geometry[0] is command and self._geometry[1] is box_state:
            return self._geometry[2]  # asked several times a period, and each frame while steering
        geometry = _geometry(command, box_state)
        self._geometry = (command, box_state, geometry)
        return geometry

    # -- steering ----------------------------------------------------------------------------

    def _approach(self, command: PushCommand, position, velocity) -> None:
        """Step one: around the box to the entry of a lane along the normal, then in; at the
        contact point and nearly at rest (arriving fast would hit the box), push."""
        (cx, cy), (nx, ny), target, _ = self._push_geometry(command)
        settled = math.hypot(*velocity) <= 0.5 * self.control.contact_tolerance * self.control.position_bandwidth
        if math.dist(position, target) <= self.control.contact_tolerance and settled:
            # Close the last gap as placing does: driven at the box by the force servo, the robot
            # would cover it within a frame and land in the box (pymunk moves bodies before it
            # resolves their contacts).
            self._lean_on_box(self.robot.body.angle)
            self._arrive()
            return
        lane = self.control.clearance + ROBOT_RADIUS + 2.0
        rx, ry = position[0] - cx, position[1] - cy
        outside, lateral = -(rx * nx + ry * ny), -rx * ny + ry * nx
        if 0.0 < outside <= lane + 2.0 and abs(lateral) <= self.control.contact_tolerance:
            self.servo.aim(self.steering.aim(target))
        else:
            self.servo.aim(self._go(position, (cx - nx * lane, cy - ny * lane)))

    def _go(self, position, goal) -> tuple[float, float]:
        """The aim point towards ``goal`` around the box; where there is no way, stay put.

        Corners on the way are passed at full speed: the servo aims beyond them.
        """
        waypoint = self._toward(position, goal)
        if waypoint is None:
            return self.steering.aim(position)
        if waypoint is not goal:
            dx, dy = waypoint[0] - position[0], waypoint[1] - position[1]
            far = self.world.physics.robot_max_speed / self.control.position_bandwidth * 4.0
            norm = math.hypot(dx, dy) or 1.0
            waypoint = (position[0] + dx / norm * far, position[1] + dy / norm * far)
        return self.steering.aim(waypoint)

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

    def _sweep_aim(self, command: SweepCommand, position) -> tuple[float, float]:
        """The aim point: behind each block in turn, pushing it out of the corridor, then back."""
        sweep, world = self._sweep, self.world
        while sweep.on_blocks:
            index, pushing = sweep.current()
            block = world.obstacle(sweep.block_ids[index])
            if block is None:
                sweep.next_block()
                continue
            push_dir, remaining, half = plan_block_push(command.goal, block, world.box_state, world.box_radius, self.control.sweep_margin)
            behind = (block.x - push_dir[0] * (half + ROBOT_RADIUS + 2), block.y - push_dir[1] * (half + ROBOT_RADIUS + 2))
            if remaining <= 0:
                sweep.next_block()
                continue
            if not pushing:
                if math.dist(position, behind) <= self.control.contact_tolerance:
                    sweep.behind_block()
                    continue
                return self._go(position, behind)
            # Push through the block's centre towards where it is out of the way; once the block
            # has slipped off to a side, go behind it again.
            rx, ry = position[0] - block.x, position[1] - block.y
            lateral = abs(rx * push_dir[1] - ry * push_dir[0])
            # (Above the approach's tolerance, so that a robot just behind the block pushes.)
            if lateral > max(0.5 * half, self.control.contact_tolerance + 1.0) or rx * push_dir[0] + ry * push_dir[1] > 0:
                sweep.slipped_off()
                continue
            ahead = (block.x + push_dir[0] * (remaining + half), block.y + push_dir[1] * (remaining + half))
            return self.steering.aim(ahead)
        if math.dist(position, command.return_to) <= self.control.contact_tolerance:
            sweep.done = True
        return self._go(position, command.return_to)


def _geometry(command: PushCommand, box_state: tuple[float, float, float]):
    """``SimDriver._push_geometry`` for the box at ``box_state``."""
    bx, by, angle = box_state
    c, s = math.cos(angle), math.sin(angle)
    (px, py), (nx, ny), (dx, dy) = command.contact, command.normal, command.direction
    cx, cy = bx + c * px - s * py, by + s * px + c * py
    nx, ny = c * nx - s * ny, s * nx + c * ny
    standoff = ROBOT_RADIUS + 0.5
    return (cx, cy), (nx, ny), (cx - nx * standoff, cy - ny * standoff), (c * dx - s * dy, s * dx + c * dy)


def _touching(contact: tuple[float, float], normal: tuple[float, float], depth: float = 0.0) -> tuple[float, float]:
    """A robot's centre when it touches the box at ``contact`` (``normal`` pointing inwards),
    ``depth`` into it."""
    r = ROBOT_RADIUS - depth
    return (contact[0] - normal[0] * r, contact[1] - normal[1] * r)
