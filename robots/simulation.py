"""The simulated plant: the pymunk world and the robots' drivers, advanced one push period at a time."""

from __future__ import annotations

import itertools
import math

import numpy as np

from ..core.sampling import StepStreams
from ..core.world import Obstacle, WorldView
from .config import Approach, LabConfig
from .control import ControlConfig
from .drivers import Phase
from .plant import Plant, RobotPose, ViewSource
from .scenario import ROBOT_RADIUS, Scenario
from .sim_driver import STEER_EVERY, SimDriver
from .world import PhysicsConfig, SimWorld


class Simulation(Plant):
    """A scenario's world with a simulated driver per robot: the plant in this process.

    ``rng`` draws the world's randomness (blocks that appear); ``claims`` seeds the draws that
    settle two robots' claims on one spot, one stream per period (default: seed 0).
    """

    def __init__(
        self, scenario: Scenario, physics: PhysicsConfig, control: ControlConfig, rng: np.random.Generator,
        claims: np.random.SeedSequence | None = None,
    ):  # fmt: skip
        self.world = SimWorld(scenario, physics, rng)
        self.control = control
        self.drivers = [SimDriver(self.world, i, control) for i in range(len(self.world.robots))]
        self.rng = rng
        self._claims = StepStreams(claims if claims is not None else np.random.SeedSequence(0))
        self.periods = 0
        self.frames = 0

    @classmethod
    def of_round(cls, scenario: Scenario, config: LabConfig, world_seed: np.random.SeedSequence, claims_seed: np.random.SeedSequence) -> Simulation:
        """A round's simulation (the ``PlantMaker`` of a lab in this process)."""
        return cls(scenario, config.physics, config.control, np.random.default_rng(world_seed), claims_seed)

    @property
    def floor(self) -> SimWorld:
        return self.world

    def box_pose(self) -> tuple[float, float, float]:
        return self.world.box_pose()

    def obstacles(self) -> tuple[Obstacle, ...]:
        return self.world.obstacles()

    def view(self) -> WorldView:
        return self.world.view()

    def robot_poses(self) -> tuple[RobotPose, ...]:
        return tuple(RobotPose((*robot.position, robot.body.angle), robot.base) for robot in self.world.robots)

    def view_source(self, world_source) -> ViewSource:
        """The ground truth, or ``world_source(world)`` (a camera on the world)."""
        return self.world.view if world_source is None else world_source(self.world)

    def run_period(self, approach_max_frames: int, sweep_max_frames: int, *, approach: Approach = Approach.DRIVEN) -> int:
        """Execute the commands of one step; returns the frames it took.

        Step one: the pushers go to their contact points (at most ``approach_max_frames``), and
        those that arrive wait for the others. Step two, all together: they push for one push
        period of ``frames_per_step`` frames. A sweep runs until the sweeper is back (at most
        ``sweep_max_frames``), while the others hold. Two robots cannot push from one spot: the
        second waits the period out (see ``_claim_spots``).

        ``Approach.PLACED``: step one is not simulated. The box and blocks are brought to rest at once (on
        the quasi-static floor the next frame would stop them), and each pusher is put at rest
        at its contact point; one whose spot is taken (a block, a wall, out of an arm's reach)
        drives there as usual.

        While every robot pushes or holds, the period's frames run without any Python between
        them: the controllers are pymunk constraints.
        """
        world, drivers = self.world, self.drivers
        for driver in drivers:
            driver.released = False
        self._claim_spots()
        start = world.frames
        if approach == Approach.PLACED and any(d.approaching for d in drivers):
            world.bring_to_rest()
            for driver in drivers:
                driver.place()
        while world.frames - start < approach_max_frames and any(d.approaching for d in drivers):
            self._steered_frames(min(STEER_EVERY, approach_max_frames - (world.frames - start)))
        for driver in drivers:
            driver.begin_period()
        period = world.physics.frames_per_step
        pushed = 0
        while pushed < period or (pushed < sweep_max_frames and any(d.sweeping for d in drivers)):
            limit = period if pushed < period else sweep_max_frames
            if any(d.steers for d in drivers):
                frames = min(STEER_EVERY, limit - pushed)
                self._steered_frames(frames)
            else:
                frames = period - pushed  # (past the period only a sweep goes on, steered)
                world.step(frames)
            pushed += frames
        for driver in drivers:
            driver.end_period()
        frames = world.frames - start
        self.frames += frames
        self.periods += 1
        return frames

    def _claim_spots(self) -> None:
        """Two robots cannot push from one spot. A robot already pushing or standing there keeps
        it; otherwise a draw from this period's own random stream decides, never the sequence's
        order. The other waits the period out: it pushes nothing."""
        for driver in self.drivers:
            driver.unblock()
        spots = [(driver, driver.push_spot()) for driver in self.drivers]
        claims = [(d, spot) for d, spot in spots if spot is not None]
        tolerance = self.control.contact_tolerance
        standing = [c for c in claims if c[0].phase == Phase.PUSH or math.dist(c[0].robot.position, c[1]) <= tolerance]
        coming = [c for c in claims if c not in standing]
        if any(math.dist(a[1], b[1]) < 2 * ROBOT_RADIUS for a, b in itertools.combinations(coming, 2)):
            order = self._claims.at(self.periods).permutation(len(coming)).tolist()
            coming = [coming[i] for i in order]
        taken: list[tuple[float, float]] = []
        for driver, spot in standing + coming:
            if any(math.dist(spot, other) < 2 * ROBOT_RADIUS for other in taken):
                driver.block()
            else:
                taken.append(spot)

    def _steered_frames(self, frames: int) -> None:
        """``frames`` frames after the drivers on their way re-aimed their servos; the first of
        them teaches the model identifiers."""
        drivers = self.drivers
        for driver in drivers:
            driver.steer()
        self.world.step()
        for driver in drivers:
            driver.after_frame()
        if frames > 1:
            self.world.step(frames - 1)

    def maybe_drop_block(self) -> int | None:
        """Random appearance of a removable block, at the scenario's rate per 1000 steps."""
        dynamic = self.world.scenario.dynamic
        if dynamic.removable_rate_per_1000_steps > 0 and self.rng.random() < dynamic.removable_rate_per_1000_steps / 1000:
            return self.world.appear_random_block(dynamic.size)
        return None
