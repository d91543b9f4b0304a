"""The plant: the simulated floor run as if it were the lab (``pushlab plant serve``).

Each robot is served on the robot protocol at its own port, by the same robot server a real
robot runs (robots/robot_server.py), its ``SimDriver`` as the on-board controller; the overhead
virtual camera is served as an IP camera (vision/mjpeg.py). A coordinator then drives it as it
would the real lab: ``pushlab run --robots robots.yaml``.

- ``lockstep``: a push period runs only when every robot has been given its act since the last
  one (reproducible: same seeds, same rounds as in one process);
- ``realtime``: periods run one after the other at wall-clock speed, as hardware does; a robot
  keeps executing its last command, and its watchdog stops it.

Rounds start when the coordinator says so, from the seeds it gives (``new_round``), so that a
round on the plant is the round the same seeds give in one process. Floor changes from the
console reach the plant's world (``change_floor``).
"""

from __future__ import annotations

import dataclasses
import hmac
import threading
import time
from enum import StrEnum
from http import HTTPStatus

import numpy as np
import yaml

from ..core.world import WorldView
from ..robots.config import LabConfig
from ..robots.drivers import Command, HoldCommand, RobotFeedback
from ..robots.injection import ADD, MOVE, REMOVE, change_floor
from ..robots.lab import round_seed
from ..robots.plant_control import seed_from_wire, view_to_wire
from ..robots.motors import MotorBackend
from ..robots.protocol import Caps
from ..robots.robot_server import RobotServer
from ..robots.robots_file import format_address
from ..robots.scenario import CAN_SWEEP, ROBOT_RADIUS, Scenario
from ..robots.simulation import Simulation
from ..robots.world import Refused
from ..vision.mjpeg import CameraServer
from ..vision.profile import VisionProfile
from ..vision.virtual_camera import Scene, VirtualCamera

class Pace(StrEnum):
    """How the plant's periods follow one another (``plant serve --lockstep | --realtime``)."""

    LOCKSTEP = "lockstep"  # a period when every robot has its act: reproducible
    REALTIME = "realtime"  # one after the other at wall-clock speed, as hardware runs


class PlantRobot(MotorBackend):
    """One robot of the plant: its ``SimDriver`` in the plant's current round, behind a robot server."""

    def __init__(self, plant: Plant, index: int):
        self.plant = plant
        self.index = index
        entry = plant.scenario.robots[index]
        physics = plant.config.physics
        self.name, self.kind = entry.name, entry.kind
        self.caps = Caps(physics.robot_max_force, physics.robot_max_speed, (0.0, 0.0, plant.scenario.arena.width, plant.scenario.arena.height), CAN_SWEEP[entry.kind])
        self.period_s = physics.frames_per_step * physics.dt

    def execute(self, command: Command) -> None:
        self.plant.give(self.index, command, act=True)

    def stop(self) -> None:
        self.plant.give(self.index, HoldCommand(None), act=False)

    def read(self) -> RobotFeedback:
        return self.plant.feedback(self.index)

    def periods(self) -> int:
        return self.plant.periods

    def period_running(self) -> bool:
        # In lockstep a period runs only once every act is in: an act never arrives mid-period.
        return self.plant.mode == Pace.REALTIME


class Plant:
    """The simulated floor, its robots behind robot servers and its camera; one round at a time."""

    def __init__(
        self, config: LabConfig, scenario: Scenario, profile: VisionProfile, *, mode: Pace = Pace.LOCKSTEP, seed: int = 0,
        host: str = "127.0.0.1", ports: list[int] | None = None, watchdog_s: float = 0.5,
    ):  # fmt: skip
        """``ports``: one per robot (default: free ones)."""
        self.config = config
        self.scenario = scenario
        self.mode = mode
        self.periods = 0
        self.round = -1
        self._lock = threading.Condition()
        self._acted: set[int] = set()
        self._running = True
        self.profile = profile
        self.sim: Simulation | None = None
        self._camera: VirtualCamera | None = None
        self.camera_server: CameraServer | None = None  # serves ``frame``: told when the floor has changed
        world_seed, _, claims_seed = round_seed(seed, 0).spawn(3)
        self.new_round(world_seed, claims_seed, round_index=0)
        ports = ports or [0] * len(scenario.robots)
        self.robots = [PlantRobot(self, i) for i in range(len(scenario.robots))]
        self.servers = [RobotServer(robot, host=host, port=port, watchdog_s=watchdog_s) for robot, port in zip(self.robots, ports)]
        self._thread = threading.Thread(target=self._run, name="plant", daemon=True)

    def start(self) -> None:
        for server in self.servers:
            server.start()
        self._thread.start()

    def close(self) -> None:
        with self._lock:
            self._running = False
            self._lock.notify_all()
        self._thread.join(timeout=5.0)
        for server in self.servers:
            server.close()

    # -- rounds and the floor ------------------------------------------------------------------

    def new_round(self, world_seed: np.random.SeedSequence, claims_seed: np.random.SeedSequence, *, round_index: int) -> None:
        """The scenario's start, drawn from the seeds a coordinator's round draws it from."""
        with self._lock:
            self.sim = Simulation.of_round(self.scenario, self.config, world_seed, claims_seed)
            world = self.sim.world
            (rng,) = world.rng.spawn(1)  # the camera's noise: a stream of its own, as in one process

            def scene() -> Scene:
                return Scene(world.view(), tuple((*r.position, ROBOT_RADIUS) for r in world.robots))

            self._camera = VirtualCamera(scene, self.profile.markers, self.profile.virtual_camera, rng, clock=lambda: world.time)
            self.round = round_index
            self._acted.clear()

    def publish(self) -> None:
        """In lockstep, a period's acts are done (and a round begun) only once the camera serves a
        frame taken after it, when anyone watches the stream."""
        camera = self.camera_server
        if camera is None or self.mode != Pace.LOCKSTEP or not camera.viewers:
            return
        camera.taken_after(time.monotonic(), 2.0)

    def change_floor(self, action: str, **obstacle) -> int | None:
        """A floor change from the coordinator (``injection.change_floor`` on the world), or ``Refused``."""
        with self._lock:
            return change_floor(self.sim.world, None, (self.round, self.periods), "remote", action, **obstacle)

    def view(self) -> WorldView:
        """The world's ground truth now (``/world.json``: for tests and benchmarks, never a camera's stand-in)."""
        with self._lock:
            return self.sim.world.view()

    def frame(self) -> np.ndarray:
        """The overhead camera's view now (BGR)."""
        with self._lock:
            return self._camera.read().image

    # -- the robots ----------------------------------------------------------------------------

    def give(self, index: int, command: Command, *, act: bool) -> None:
        with self._lock:
            self.sim.drivers[index].send(command)
            if act:
                self._acted.add(index)
                self._lock.notify_all()

    def feedback(self, index: int) -> RobotFeedback:
        with self._lock:
            return self.sim.drivers[index].feedback()

    def _run(self) -> None:
        rounds = self.config.rounds
        period_s = self.config.physics.frames_per_step * self.config.physics.dt
        next_at = time.monotonic()
        while True:
            with self._lock:
                if self.mode == Pace.LOCKSTEP:
                    self._lock.wait_for(lambda: not self._running or len(self._acted) == len(self.sim.drivers))
                if not self._running:
                    return
                self.sim.run_period(rounds.approach_max_frames, rounds.sweep_max_frames, approach=rounds.approach)
                self.sim.maybe_drop_block()
                self._acted.clear()
            self.publish()
            with self._lock:
                self.periods += 1
            if self.camera_server is not None and self.mode == Pace.LOCKSTEP and self.camera_server.viewers:
                self.camera_server.nudge()  # and one more frame: the coordinator waits for one that comes after the dones
            if self.mode == Pace.REALTIME:
                next_at += period_s
                time.sleep(max(0.0, next_at - time.monotonic()))


class PlantServer:
    """The plant on the network: its robots' servers, and one HTTP server for its camera
    (``/camera.mjpg``, ``/snapshot.jpg``, ``/healthz``, ``/status``) and its control
    (robots/plant_control.py: ``POST /round``, ``POST /floor``, ``GET /world.json``)."""

    def __init__(self, plant: Plant, *, host: str = "127.0.0.1", port: int = 0, token: str | None = None, fps: float = 10.0):
        """``token``: what a request that changes the floor or starts a round must carry (None: anyone here may)."""
        self.plant = plant
        self.token = token
        api = {("GET", "/world.json"): self._world, ("POST", "/round"): self._round, ("POST", "/floor"): self._floor}
        self.camera = CameraServer(plant.frame, status=self.status, host=host, port=port, fps=fps, api=api)
        plant.camera_server = self.camera

    def start(self) -> None:
        self.camera.start()
        self.plant.start()

    def close(self) -> None:
        self.plant.close()
        self.camera.close()

    def url(self, path: str) -> str:
        return self.camera.url(path)

    def status(self) -> dict:
        plant = self.plant
        robots = []
        for server in plant.servers:
            status = dataclasses.asdict(server.status())
            status["phase"] = str(status["phase"])
            robots.append(status)
        return {"scenario": plant.scenario.name, "mode": plant.mode, "round": plant.round, "periods": plant.periods, "robots": robots}

    def robots_yaml(self) -> str:
        """A robots file that reaches this plant's robots and camera (``--robots``)."""
        robots = [
            {"name": robot.name, "kind": robot.kind, "address": format_address(*server.address)} for robot, server in zip(self.plant.robots, self.plant.servers)
        ]
        data = {"robots": robots, "camera": {"source": self.url("/camera.mjpg")}, "plant": self.url("").rstrip("/")}
        if self.token is not None:
            data["plant_token"] = self.token
        return "# The robots of a PushLab plant and its camera (pushlab plant serve --write-robots).\n" + yaml.safe_dump(data, sort_keys=False)

    # -- the control -------------------------------------------------------------------------------

    def _allowed(self, headers) -> bool:
        if self.token is None:
            return True
        given = headers.get("Authorization", "")
        return hmac.compare_digest(given.encode(), f"Bearer {self.token}".encode())

    def _world(self, body, headers) -> tuple[int, object]:
        return HTTPStatus.OK, view_to_wire(self.plant.view())

    def _round(self, body, headers) -> tuple[int, object]:
        if not self._allowed(headers):
            return HTTPStatus.UNAUTHORIZED, {"error": "this plant needs its token (Authorization: Bearer TOKEN)"}
        try:
            if not isinstance(body, dict) or not isinstance(body.get("round"), int) or body["round"] < 0:
                raise ValueError("round: an integer >= 0")
            world_seed, claims_seed = seed_from_wire(body.get("world_seed")), seed_from_wire(body.get("claims_seed"))
        except ValueError as error:
            return HTTPStatus.BAD_REQUEST, {"error": str(error)}
        self.plant.new_round(world_seed, claims_seed, round_index=body["round"])
        self.plant.publish()
        return HTTPStatus.OK, {"round": body["round"]}

    def _floor(self, body, headers) -> tuple[int, object]:
        if not self._allowed(headers):
            return HTTPStatus.UNAUTHORIZED, {"error": "this plant needs its token (Authorization: Bearer TOKEN)"}
        fields = {"oid": "id", "kind": "kind", "shape": "shape", "x": "x", "y": "y", "size": "size"}
        if not isinstance(body, dict) or body.get("action") not in (ADD, REMOVE, MOVE) or set(body) - {"action", *fields.values()}:
            return HTTPStatus.BAD_REQUEST, {"error": "a floor change is {action: add | remove | move, id, kind, shape, x, y, size}"}
        try:
            oid = self.plant.change_floor(body["action"], **{mine: body[theirs] for mine, theirs in fields.items() if theirs in body})
        except Refused as why:
            return HTTPStatus.CONFLICT, {"refused": str(why)}
        except (TypeError, ValueError) as error:
            return HTTPStatus.BAD_REQUEST, {"error": str(error)}
        return HTTPStatus.OK, {"id": oid}
