"""The coordinator's plant on real inputs: robots reached over the robot protocol, a camera.

``NetworkPlant`` is a ``Plant`` (robots/plant.py) whose drivers are ``NetworkDriver``s and
whose world state is what the camera shows: nothing in it touches a simulator. A push period
is one ``act`` to every robot and their ``done``s; the camera's next frame after them is the
step's outcome. What the plant knows of the box and the obstacles is what the vision agent saw
last.

A robot whose link is degraded (telemetry older than its driver's limit), or whose act did not
end, makes the world state of the coming step stale: the team holds, and the step is neither
learned from nor counted, as with a stale camera. A robot gone for longer than its driver gives
it ends the run with ``RobotLinkError``, one line.

The robots, the links and the camera outlive a round: ``NetworkRobots`` (below)
keeps them and hands each round a ``NetworkPlant`` on them.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence

from ..core.world import Obstacle, WorldView
from .drivers import HoldCommand
from .network_driver import NetworkDriver, RobotLinkError
from .plant import Plant, RobotPose, ViewSource
from .scenario import Scenario
from .world import Refused


class SeenFloor:
    """The floor as the camera saw it last, with the live-change calls of ``injection.change_floor``:
    changes go to the floor's ``control`` (the plant's, when it has one), else they are refused:
    a real floor changes by hand."""

    def __init__(self, scenario: Scenario, clock: Callable[[], float], control: Callable[..., int | None] | None):
        self.scenario = scenario
        self.scenario_obstacle_ids = scenario.obstacle_ids
        self._clock = clock
        self._start = clock()
        self._control = control
        self.view: WorldView | None = None

    @property
    def time(self) -> float:
        """Seconds since the round began."""
        return self._clock() - self._start

    def obstacles(self) -> tuple[Obstacle, ...]:
        return self.view.obstacles if self.view is not None else ()

    def add_obstacle(self, kind: str, shape, x: float, y: float, size: float) -> int:
        return self._change("add", kind=str(kind), shape=str(shape), x=x, y=y, size=size)

    def remove_obstacle(self, obstacle_id: int) -> None:
        self._change("remove", id=obstacle_id)

    def move_obstacle(self, obstacle_id: int, x: float, y: float) -> None:
        self._change("move", id=obstacle_id, x=x, y=y)

    def _change(self, action: str, **fields):
        if self._control is None:
            raise Refused("this lab's floor has no remote control: change it by hand, the camera sees it")
        return self._control(action, **fields)


class NetworkPlant(Plant):
    """One round on robots over the network, watched by a camera."""

    def __init__(
        self, scenario: Scenario, drivers: Sequence[NetworkDriver], camera: ViewSource, *, act_max_s: float, settle: Callable[[float], None],
        floor_control: Callable[..., int | None] | None = None, clock: Callable[[], float] = time.monotonic,
    ):  # fmt: skip
        """``camera``: the world state from the camera's newest frame (None: none current);
        ``act_max_s``: how long an act may take before its robot counts as not done;
        ``settle(t)``: waits until the camera has a frame taken after ``t`` (bounded);
        ``floor_control(action, **fields)``: carries a floor change to the plant, or None."""
        self.scenario = scenario
        self.drivers = list(drivers)
        self.frames = 0
        self._camera = camera
        self._act_max_s = act_max_s
        self._settle = settle
        self._clock = clock
        self._floor = SeenFloor(scenario, clock, floor_control)
        self._unfinished = False  # the last period's acts did not all end
        bases = {i: (r.x, r.y) for i, r in enumerate(scenario.robots) if r.reach is not None}
        self._bases = [bases.get(i) for i in range(len(self.drivers))]

    @property
    def floor(self) -> SeenFloor:
        return self._floor

    def run_period(self, approach_max_frames: int, sweep_max_frames: int, *, approach) -> int:
        """One act to every robot, then their dones; then the camera's next frame."""
        self._check_links()
        started = self._clock()
        for driver in self.drivers:
            driver.start_act(self._act_max_s)
        deadline = started + self._act_max_s
        finished = [driver.wait_done(deadline) for driver in self.drivers]
        self._unfinished = not all(finished)
        self._settle(self._clock())
        return 0

    def maybe_drop_block(self) -> int | None:
        return None  # blocks appear on the floor itself; the camera sees them

    def box_pose(self) -> tuple[float, float, float]:
        box = self.view().box
        return box.x, box.y, box.angle

    def obstacles(self) -> tuple[Obstacle, ...]:
        return self._floor.obstacles()

    def view(self) -> WorldView:
        if self._floor.view is None:
            self._see()
        if self._floor.view is None:
            raise RobotLinkError("the camera has not seen the box yet: is it in view?")
        return self._floor.view

    def robot_poses(self) -> tuple[RobotPose, ...]:
        return tuple(RobotPose((*d.feedback().position, 0.0), base) for d, base in zip(self.drivers, self._bases))

    def view_source(self, world_source) -> ViewSource:
        if world_source is not None:
            raise ValueError("a lab on networked robots reads its own camera")
        return self._see

    def _see(self) -> WorldView | None:
        """The world state for the coming step, or None (stale) when a robot is degraded or did not finish its act."""
        self._check_links()
        view = self._camera()
        if view is not None:
            self._floor.view = view
        if self._unfinished or any(d.link.degraded for d in self.drivers):
            self._unfinished = False
            return None
        return view

    def _check_links(self) -> None:
        for driver in self.drivers:
            link = driver.link
            if link.gone:  # its last error names the robot and says where it is
                why = link.last_error or f"robot {driver.name}: the link was lost"
                raise RobotLinkError(f"{why}; down for over {driver.give_up_after_s:g} s, giving up")


class NetworkRobots:
    """The robots of a ``robots.yaml``, connected once for a run, and what watches them; each
    round a ``NetworkPlant`` on them (this is the run's ``PlantMaker``).

    ``camera_for_round()`` gives a round its world-state source (a fresh vision loop on the same
    camera); ``control``, when the lab is a plant, starts each round from the round's seeds and
    carries floor changes.
    """

    def __init__(
        self, drivers: Sequence[NetworkDriver], camera_for_round: Callable[[], ViewSource], settle: Callable[[float], None], *,
        act_max_s: float, control=None, close_camera: Callable[[], None] = lambda: None, describe_camera: Callable[[], str] = lambda: "",
    ):  # fmt: skip
        """``describe_camera()``: the camera in a few words, e.g. how old its newest frame is (for the console)."""
        self.drivers = list(drivers)
        self.describe_camera = describe_camera
        self._camera_for_round = camera_for_round
        self._settle = settle
        self._act_max_s = act_max_s
        self.control = control
        self._close_camera = close_camera
        self._rounds = 0

    def __call__(self, scenario: Scenario, config, world_seed, claims_seed) -> NetworkPlant:
        if self.control is not None:
            self.control.new_round(self._rounds, world_seed, claims_seed)
        self._settle(time.monotonic())  # the round's first world state is a frame of the floor as it now is
        self._rounds += 1
        for driver in self.drivers:
            driver.send(HoldCommand(None))  # a round starts with every robot stopped, as the floor was reset
        return NetworkPlant(
            scenario, self.drivers, self._camera_for_round(), act_max_s=self._act_max_s, settle=self._settle,
            floor_control=None if self.control is None else self.control.change_floor,
        )  # fmt: skip

    def estop(self) -> None:
        for driver in self.drivers:
            driver.estop()

    def clear(self) -> None:
        for driver in self.drivers:
            driver.clear()

    def close(self) -> None:
        for driver in self.drivers:
            driver.close()
        self._close_camera()
