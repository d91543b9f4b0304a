"""``robots.yaml``: the robots of a lab, in the order of the sequence, and the camera that watches them.

``pushlab run|train|serve --robots robots.yaml`` drives these robots over the robot protocol
(docs/robot-protocol.md) instead of simulating them; ``pushlab plant serve --write-robots``
writes one that reaches the plant's. The robots must be the scenario's, by name and kind, in
its order.
"""

from __future__ import annotations

from dataclasses import dataclass

from ..core.schema import ConfigError, bounded, build_from_yaml, read_text
from .scenario import ARM, MOBILE, Scenario


def parse_address(text: str, path: str) -> tuple[str, int]:
    """``HOST:PORT`` (``[::1]:PORT`` for IPv6) as host and port, or a ``ConfigError`` at ``path``."""
    host, sep, port = text.rpartition(":")
    host = host[1:-1] if host.startswith("[") and host.endswith("]") else host
    if not sep or not host or not port.isdigit() or not 0 < int(port) < 65536:
        raise ConfigError(path, f"must be HOST:PORT (e.g. 127.0.0.1:47001, [::1]:47001), got {text!r}")
    return host, int(port)


def format_address(host: str, port: int) -> str:
    """``HOST:PORT`` as ``parse_address`` reads it (an IPv6 host in brackets)."""
    return f"[{host}]:{port}" if ":" in host else f"{host}:{port}"


@dataclass(frozen=True)
class RobotAddress:
    name: str = bounded(doc="the scenario's robot of this name")
    kind: str = bounded(choices=(MOBILE, ARM), doc="mobile | arm, as the scenario has it")
    address: str = bounded(doc="HOST:PORT of its robot server")

    @property
    def host_port(self) -> tuple[str, int]:
        return parse_address(self.address, "address")


@dataclass(frozen=True)
class CameraEntry:
    source: str | None = bounded(default=None, doc="an MJPEG URL or a device index")
    profile: str | None = bounded(default=None, doc="vision profile; relative to this file (default: assets/vision/default.yaml)")
    ground_truth: bool = bounded(default=False, doc="the plant's ground truth instead of a camera (tests and benchmarks; needs plant:)")

    def __post_init__(self):
        if (self.source is None) == (not self.ground_truth):
            raise ConfigError("camera.source", "give a camera source (an MJPEG URL or a device index), or ground_truth: true on a plant, not both")


@dataclass(frozen=True)
class NetworkEntry:
    connect_timeout_s: float = bounded(gt=0, le=60, default=2.0, doc="a robot that does not answer its hello this long after connecting is not there")
    give_up_after_s: float = bounded(gt=0, le=3600, default=10.0, doc="a robot whose link is down this long ends the run")
    act_max_s: float = bounded(gt=0, le=600, default=5.0, doc="an act not done this long after it was sent: the step is not counted")


@dataclass(frozen=True)
class RobotsFile:
    robots: tuple[RobotAddress, ...] = bounded(min_len=1, doc="in the order of the sequence")
    camera: CameraEntry = bounded(doc="what watches the floor")
    plant: str | None = bounded(default=None, doc="the plant's control (http://HOST:PORT): rounds from this run's seeds, floor changes")
    plant_token: str | None = bounded(default=None, doc="the plant's token, when it listens beyond loopback")
    network: NetworkEntry = NetworkEntry()

    def __post_init__(self):
        for i, robot in enumerate(self.robots):
            parse_address(robot.address, f"robots[{i}].address")
        if len({r.name for r in self.robots}) != len(self.robots):
            raise ConfigError("robots", "each robot needs a name of its own")
        if self.camera.ground_truth and self.plant is None:
            raise ConfigError("camera.ground_truth", "only a plant has a ground truth: give its plant: URL")

    def check_against(self, scenario: Scenario, path: str) -> None:
        """The robots must be the scenario's, by name and kind, in its order."""
        mine = [(r.name, r.kind) for r in self.robots]
        theirs = [(r.name, r.kind) for r in scenario.robots]
        if mine != theirs:
            raise ConfigError("robots", f"must be the scenario's {scenario.name!r} robots in its order, {theirs}, got {mine}", path)


def load_robots_file(path: str) -> RobotsFile:
    return build_from_yaml(RobotsFile, read_text(path, "robots file"), str(path), "robots file")
