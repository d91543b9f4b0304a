"""The plant: what a lab's round runs on, simulated in this process or real over the network.

A ``Lab`` (robots/lab.py) runs one round on a ``Plant``: the robots' drivers, the floor they
push on, and one push period at a time of them executing their commands. ``Simulation``
(robots/simulation.py) is the pymunk floor in this process; ``NetworkPlant``
(robots/network_plant.py) is robots reached over the robot protocol and a camera that watches
them. Nothing above this face knows which it has.

The floor is what the world's live-change calls reach (robots/injection.py's ``change_floor``:
``obstacles()``, ``add_obstacle``, ``remove_obstacle``, ``move_obstacle``, ``time``,
``scenario``, ``scenario_obstacle_ids``), as the simulated world has them.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Callable
from typing import NamedTuple

import numpy as np

from ..core.world import Obstacle, WorldView
from .config import LabConfig
from .drivers import RobotDriver
from .scenario import Scenario

# What the vision agent reads the world state from, built on a plant's floor (None: no current one).
ViewSource = Callable[[], WorldView | None]


class RobotPose(NamedTuple):
    pose: tuple[float, float, float]  # x, y, heading
    base: tuple[float, float] | None  # an arm's fixed base


class Plant(ABC):
    """One round's robots and floor."""

    drivers: list[RobotDriver]  # in the order of the sequence
    frames: int  # physics frames run in this round (0 where the plant does not count them)

    @property
    @abstractmethod
    def floor(self):
        """The floor's live-change calls (see the module's docstring)."""

    @abstractmethod
    def run_period(self, approach_max_frames: int, sweep_max_frames: int, *, approach) -> int:
        """Every robot executes its command for one push period; returns the frames it took."""

    @abstractmethod
    def maybe_drop_block(self) -> int | None:
        """A removable block that appeared at random after a period (its id), or None."""

    @abstractmethod
    def box_pose(self) -> tuple[float, float, float]:
        """The box's centre and angle, as well as the plant knows them."""

    @abstractmethod
    def obstacles(self) -> tuple[Obstacle, ...]:
        """The obstacles on the floor, as well as the plant knows them."""

    @abstractmethod
    def view(self) -> WorldView:
        """The world state now, as well as the plant knows it (for readings between steps)."""

    @abstractmethod
    def robot_poses(self) -> tuple[RobotPose, ...]:
        """Each robot's pose, in the sequence's order."""

    @abstractmethod
    def view_source(self, world_source) -> ViewSource:
        """What the vision agent reads: ``world_source`` (built on the floor) or the plant's own."""


# Builds one round's plant: (scenario, config, world seed, claims seed) -> Plant.
PlantMaker = Callable[[Scenario, LabConfig, np.random.SeedSequence, np.random.SeedSequence], Plant]
