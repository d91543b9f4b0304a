"""Robot drivers: the one interface between a physical agent and its robot (paper section 3).

This module is the seam a networked robot implements. A physical agent hands its driver a
command; the robot keeps executing the last command until a new one comes, so a slow decision
never stalls it. The driver reports feedback (position, the force the robot exerts on the box,
its phase). The simulated robot (robots/sim_driver.py) and a driver for real robots implement
the same two methods, so nothing above this module assumes a simulator.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from dataclasses import dataclass
from enum import StrEnum

from .scenario import CAN_SWEEP


class Phase(StrEnum):
    """What a robot is doing, as its feedback reports it (the value is shown and logged)."""

    APPROACH = "approach"  # on its way to its contact point
    PUSH = "push"  # at its contact point: pushing, or waiting there for the others
    HOLD = "hold"
    SWEEP = "sweep"
    BLOCKED = "blocked"  # another robot has its contact point: it waits where it is for the period


# The commands and the feedback go over the bus every decision step: ``__slots__`` dataclasses,
# several times cheaper to build than frozen ones (which set each field through
# object.__setattr__). They are plain data all the same: not to be changed once made.


@dataclass(slots=True)
class PushCommand:
    """Push the box at a contact point with a constant force (all vectors in the box frame)."""

    contact: tuple[float, float]  # on the box outline
    normal: tuple[float, float]  # inward normal there
    direction: tuple[float, float]  # of the force: the normal turned by beta
    force: float


@dataclass(slots=True)
class HoldCommand:
    """Stay at a point (world frame)."""

    position: tuple[float, float]


@dataclass(slots=True)
class SweepCommand:
    """Push these removable blocks out of the box's corridor to the goal, then come back."""

    block_ids: tuple[int, ...]
    goal: tuple[float, float]
    return_to: tuple[float, float]


Command = PushCommand | HoldCommand | SweepCommand


@dataclass(slots=True)
class RobotFeedback:
    """What a robot reports after a push period."""

    name: str
    position: tuple[float, float]
    force_on_box: tuple[float, float]  # the latest measurement
    mean_force_on_box: tuple[float, float]  # over the last push period
    phase: Phase
    sweep_done: bool  # the last sweep commanded is over: the robot is back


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
