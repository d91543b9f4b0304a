"""The motor back end: what a robot server (robots/robot_server.py) drives, and what a lab
implements to put its own robot on the protocol.

A back end is one robot's on-board controller. The server hands it commands already checked
and clamped to its ``caps``, stops it when its watchdog trips, and reads its feedback. It
counts its push periods so that the server knows when an act has ended: an act ends at the end
of the first period that begins after it was given (docs/robot-protocol.md). The simulated
plant's robots are back ends over its ``SimDriver``s (robots/plant.py); a lab's hardware is one
more class.
"""

from __future__ import annotations

import time
from abc import ABC, abstractmethod

from .drivers import Command, HoldCommand, RobotFeedback
from .protocol import Caps


class MotorBackend(ABC):
    """One robot's motors and sensors, as the robot server drives them (called from the server's thread only)."""

    name: str
    kind: str  # "mobile" or "arm"
    caps: Caps
    period_s: float  # one push period: how long an act runs

    @abstractmethod
    def execute(self, command: Command) -> None:
        """Set the hybrid controller's command (checked and clamped); it stays in force until the next."""

    def stop(self) -> None:
        """Zero force, hold where it is: the watchdog, a stop, an e-stop, a refused act, a closed link."""
        self.execute(HoldCommand(None))

    @abstractmethod
    def read(self) -> RobotFeedback:
        """The robot's position, its force on the box (now and over the last period) and its phase."""

    def periods(self) -> int:
        """Push periods completed so far. By default the wall clock's, from the back end's first
        call; a back end that knows its own (the plant's lockstep) says so."""
        start = self.__dict__.setdefault("_clock_start", time.monotonic())
        return int((time.monotonic() - start) / self.period_s)

    def period_running(self) -> bool:
        """Whether a period is under way now. The wall clock's always is, so an act given now
        ends with the period after this one; a lockstep back end that runs a period only when
        its acts are in says False between periods, and an act given then ends with the next."""
        return True
