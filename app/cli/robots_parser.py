"""The options of `pushlab plant ...` (the simulated floor served as if it were the lab) and
`pushlab robot serve` (one robot of a lab's own on the robot protocol). What each does is in
``app/cli/robots_commands.py``, imported when one runs.
"""

from __future__ import annotations

import argparse
from collections.abc import Callable

from .later import Later

COMMANDS = f"{__package__}.robots_commands"


def add_robot_commands(commands, examples: Callable[..., str], *, common, port, seed) -> None:
    """Add ``plant`` and ``robot`` to the subparsers ``commands``; ``common``: the config
    options' parent parser; ``port``, ``seed``: argparse types."""
    plant = commands.add_parser(
        "plant", help="the simulated floor served as the lab: robots on the robot protocol, the camera as MJPEG",
        epilog=examples("pushlab plant serve --scenario paper-8b --write-robots robots.yaml", "pushlab plant status 127.0.0.1:47000"),
    )  # fmt: skip
    group = plant.add_subparsers(dest="plant_command", required=True, metavar="COMMAND")

    serve = group.add_parser(
        "serve", parents=[common], help="serve a scenario's floor: each robot at its own port, the camera at http://HOST:PORT/camera.mjpg",
        epilog=examples(
            "pushlab plant serve --scenario paper-8b --write-robots robots.yaml",
            "pushlab plant serve --scenario open --realtime --port 47000",
        ),
    )  # fmt: skip
    serve.add_argument("--scenario", default="paper-8b", metavar="NAME|FILE", help="a shipped scenario or a file")
    serve.add_argument("--port", type=port, default=0, help="the camera's and the plant's HTTP port; the robots take the next ones (0: free ones)")
    pace = serve.add_mutually_exclusive_group()
    pace.add_argument("--lockstep", dest="realtime", action="store_false", help="a push period runs when every robot has its act (the default: reproducible)")
    pace.add_argument("--realtime", dest="realtime", action="store_true", help="push periods at wall-clock speed, as hardware runs")
    serve.add_argument("--seed", type=seed, default=0, metavar="S", help="seed of the floor until a coordinator starts a round from its own")
    serve.add_argument("--write-robots", metavar="FILE", help="write the robots.yaml that reaches this plant's robots and camera (default: none)")
    serve.add_argument("--host", default="127.0.0.1", help="address to listen on; another than loopback needs a token for floor changes and rounds")
    serve.add_argument("--token", help="the plant's token for --host other than loopback (default: a new one, printed)")
    serve.set_defaults(run=Later(COMMANDS, "plant_serve"), realtime=False)

    status = group.add_parser(
        "status", help="each robot of a plant: address, link, phase, last act, force, watchdog trips",
        epilog=examples("pushlab plant status 127.0.0.1:47000", "pushlab plant status 127.0.0.1:47000 --json"),
    )  # fmt: skip
    status.add_argument("address", metavar="HOST:PORT", help="the plant's HTTP address (its serve prints it)")
    status.add_argument("--json", action="store_true", help="print the status as JSON")
    status.set_defaults(run=Later(COMMANDS, "plant_status"))

    robot = commands.add_parser(
        "robot", help="one robot of your own on the robot protocol, over the motor back end you write",
        epilog=examples("pushlab robot serve --backend my_lab.motors:ArmOne --port 47001"),
    )  # fmt: skip
    robot_group = robot.add_subparsers(dest="robot_command", required=True, metavar="COMMAND")
    serve_robot = robot_group.add_parser(
        "serve", help="serve one robot: its watchdog, clamping and checks on the robot's side (docs/robot-protocol.md)",
        epilog=examples(
            "pushlab robot serve --backend my_lab.motors:ArmOne --port 47001",
            "pushlab robot serve --backend my_lab.motors:ArmOne --param serial=/dev/ttyUSB0 --host 0.0.0.0",
        ),
    )  # fmt: skip
    serve_robot.add_argument("--backend", required=True, metavar="MODULE:CLASS", help="your MotorBackend subclass (robots/motors.py), importable here")
    serve_robot.add_argument("--param", action="append", default=[], metavar="KEY=VALUE", help="a keyword argument of the class, YAML-read (repeatable; default: none)")
    serve_robot.add_argument("--host", default="127.0.0.1", help="address to listen on")
    serve_robot.add_argument("--port", type=port, default=47001, help="port to listen on (0: a free one)")
    serve_robot.add_argument("--watchdog", type=_watchdog, default=0.5, metavar="S", help="stop the robot this long after its controller's last message")
    serve_robot.set_defaults(run=Later(COMMANDS, "robot_serve"))


def _watchdog(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"must be a number of seconds, got {text!r}") from None
    if not 0.05 <= value <= 10.0:
        raise argparse.ArgumentTypeError(f"must be in [0.05, 10] seconds, got {value:g}")
    return value
