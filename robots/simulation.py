"""The simulated plant: the pymunk world and the robots' drivers, advanced one push period at a time."""

from __future__ import annotations

import numpy as np

from robots.control import ControlConfig
from robots.drivers import SimDriver
from robots.scenario import Scenario
from robots.world import PhysicsConfig, SimWorld


class Simulation:
    """A scenario's world with a simulated driver per robot."""

    def __init__(self, scenario: Scenario, physics: PhysicsConfig, control: ControlConfig, rng: np.random.Generator):
        self.world = SimWorld(scenario, physics, rng)
        self.drivers = [SimDriver(self.world, i, control) for i in range(len(self.world.robots))]
        self.rng = rng
        self.frames = 0

    def run_period(self, approach_max_frames: int, sweep_max_frames: int) -> int:
        """Execute the commands of one step; returns the frames it took.

        Step one: the pushers go to their contact points (at most ``approach_max_frames``), and
        those that arrive wait for the others. Step two, all together: they push for one push
        period of ``frames_per_step`` frames. A sweep runs until the sweeper is back (at most
        ``sweep_max_frames``), while the others hold.
        """
        world, drivers = self.world, self.drivers
        for driver in drivers:
            driver.released = False
        frames = 0
        while frames < approach_max_frames and any(d.approaching for d in drivers):
            self._frame()
            frames += 1
        for driver in drivers:
            driver.released = True
            driver.begin_period()
        pushed = 0
        while pushed < world.physics.frames_per_step or (pushed < sweep_max_frames and any(d.sweeping for d in drivers)):
            self._frame()
            pushed += 1
        frames += pushed
        self.frames += frames
        return frames

    def _frame(self) -> None:
        for driver in self.drivers:
            driver.control_frame()
        self.world.step()
        for driver in self.drivers:
            driver.after_frame()

    def maybe_drop_block(self) -> int | None:
        """Random appearance of a removable block, at the scenario's rate per 1000 steps."""
        dynamic = self.world.scenario.dynamic
        if dynamic.removable_rate_per_1000_steps > 0 and self.rng.random() < dynamic.removable_rate_per_1000_steps / 1000:
            return self.world.appear_random_block(dynamic.size)
        return None
