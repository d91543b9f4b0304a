"""The options of `pushlab plant ...` (the simulated floor served as if it were the lab) and
`pushlab robot serve` (one robot on the robot protocol). What each does is in
``app/cli/robots_commands.py``, imported when one runs.
"""

from __future__ import annotations

from collections.abc import Callable

from .later import Later

COMMANDS = f"{__package__}.robots_commands"


def add_robot_commands(commands, examples: Callable[..., str], *, common, port, seed) -> None:
    """Add ``plant`` to the subparsers ``commands``; ``common``: the config options' parent
    parser; ``port``, ``seed``: argparse types."""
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
