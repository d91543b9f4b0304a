"""A small honest motor back end for the wire's tests: a kinematic robot that records what it
was told and counts push periods by a counter the test advances (or by the wall clock)."""

from __future__ import annotations

import threading

from pushlab.robots.drivers import Command, HoldCommand, Phase, PushCommand, RobotFeedback, SweepCommand
from pushlab.robots.motors import MotorBackend
from pushlab.robots.protocol import Caps

CAPS = Caps(force_max=60.0, speed_max=40.0, workspace=(0.0, 0.0, 800.0, 400.0), can_sweep=True)


class KinematicRobot(MotorBackend):
    """Goes where it is told at once: a hold's position is its position, a push's force is its
    force on the box (the box frame taken as the world's). ``manual``: periods are ``advance()``d."""

    def __init__(self, name: str = "r1", kind: str = "mobile", *, period_s: float = 0.05, manual: bool = False, caps: Caps = CAPS):
        self.name, self.kind, self.caps, self.period_s = name, kind, caps, period_s
        self.manual = manual
        self.count = 0
        self.position = (100.0, 200.0)
        self.command: Command = HoldCommand(None)
        self.commands: list[Command] = []  # everything executed, in order
        self.stops = 0  # of those, the stops
        self.lock = threading.Lock()

    def execute(self, command: Command) -> None:
        with self.lock:
            self.command = command
            self.commands.append(command)
            if isinstance(command, HoldCommand) and command.position is not None:
                self.position = command.position

    def stop(self) -> None:
        with self.lock:
            self.stops += 1
        super().stop()

    def moving(self) -> bool:
        """Whether it is doing anything but holding."""
        with self.lock:
            return not isinstance(self.command, HoldCommand)

    def read(self) -> RobotFeedback:
        with self.lock:
            command = self.command
        if isinstance(command, PushCommand):
            force = (command.direction[0] * command.force, command.direction[1] * command.force)
            return RobotFeedback(self.name, self.position, force, force, Phase.PUSH if command.force > 0 else Phase.APPROACH, False)
        if isinstance(command, SweepCommand):
            return RobotFeedback(self.name, self.position, (0.0, 0.0), (0.0, 0.0), Phase.SWEEP, True)
        return RobotFeedback(self.name, self.position, (0.0, 0.0), (0.0, 0.0), Phase.HOLD, False)

    def periods(self) -> int:
        return self.count if self.manual else super().periods()

    def period_running(self) -> bool:
        return not self.manual  # the test advances whole periods: between them none runs

    def advance(self, n: int = 1) -> None:
        self.count += n
