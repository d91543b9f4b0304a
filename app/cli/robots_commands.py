"""What `pushlab plant serve`, `pushlab plant status` and `pushlab robot serve` do (their
options are app/cli/robots_parser.py's)."""

from __future__ import annotations

import argparse
import importlib
import json
import os
import sys
import urllib.error
import urllib.request
from pathlib import Path

from .commands import until_ctrl_c
from .outputs import output_file
from ..config import load_app_config
from ...core.errors import InputError
from ...core.files import write_atomically
from ...core.schema import load_yaml
from ...robots.robots_file import format_address, parse_address
from ...robots.scenario import load_scenario

STATUS_COLUMNS = ("robot", "address", "link", "phase", "last act", "force", "trips")


def plant_serve(args: argparse.Namespace) -> int:
    """`pushlab plant serve`: the scenario's floor as the lab, until Ctrl-C."""
    from ..console.access import MIN_TOKEN, needs_token, new_token
    from ..plant import Pace, Plant, PlantServer
    from ...vision.profile import load_profile

    config = load_app_config(args.config, args.overrides)
    scenario = load_scenario(args.scenario)
    token = (args.token or new_token()) if needs_token(args.host) else None
    if token is None and args.token is not None:
        raise InputError("--token: only needed with a --host other than loopback (on 127.0.0.1 everyone here operates)")
    if token is not None and len(token) < MIN_TOKEN:
        raise InputError(f"--token: must be at least {MIN_TOKEN} characters, got {len(token)} (leave it out for a new random one)")
    if args.write_robots is not None:
        output_file("--write-robots", args.write_robots)
    ports = [args.port + 1 + i if args.port else 0 for i in range(len(scenario.robots))]
    plant = Plant(
        config, scenario, load_profile(config.vision_profile), mode=Pace.REALTIME if args.realtime else Pace.LOCKSTEP, seed=args.seed,
        host=args.host, ports=ports,
    )  # fmt: skip
    server = PlantServer(plant, host=args.host, port=args.port, token=token)
    try:
        server.start()
        if args.write_robots is not None:
            write_atomically({Path(args.write_robots): server.robots_yaml().encode()})
        if token is not None:
            print(f"plant token: {token}  (floor changes and rounds need it)", flush=True)
        for robot in server.plant.servers:
            host, port = robot.address
            print(f"robot {robot.status().name}: {format_address(host, port)}", flush=True)
        print(f"camera: {server.url('/camera.mjpg')}", flush=True)
        written = f"; robots file {args.write_robots}" if args.write_robots else ""
        print(f"PushLab plant: {server.url('')}  ({scenario.name}, {plant.mode}{written}; Ctrl-C stops)", flush=True)
        until_ctrl_c()
    except KeyboardInterrupt:
        print("plant stopped", file=sys.stderr)
    finally:
        server.close()
    return 0


def plant_status(args: argparse.Namespace) -> int:
    """`pushlab plant status ADDR`: each robot of the plant, one line each (or JSON)."""
    host, port = parse_address(args.address, "address")
    url = f"http://{format_address(host, port)}/status"
    try:
        with urllib.request.urlopen(url, timeout=5.0) as reply:
            status = json.loads(reply.read(1 << 20))
        robots = status["robots"]
    except (urllib.error.URLError, OSError) as error:
        raise InputError(f"plant {args.address}: cannot be reached ({getattr(error, 'reason', error)})") from None
    except (ValueError, KeyError, TypeError):
        raise InputError(f"plant {args.address}: /status is not a plant's status") from None
    if args.json:
        print(json.dumps(status, indent=2))
        return 0
    print(f"plant {args.address}: {status.get('scenario')}, {status.get('mode')}, round {status.get('round')}, {status.get('periods')} periods")
    rows = [STATUS_COLUMNS]
    for r in robots:
        link = r["controller"] and f"controlled by {r['controller']}" or "no controller"
        if r["observers"]:
            link += f", {r['observers']} observing"
        force = (r["force"][0] ** 2 + r["force"][1] ** 2) ** 0.5
        rows.append((r["name"], format_address(*r["address"]), link + (", E-STOP" if r["estop"] else ""), r["phase"], r["last_act"] or "-", f"{force:.0f}", str(r["trips"])))
    widths = [max(len(row[i]) for row in rows) for i in range(len(STATUS_COLUMNS))]
    for row in rows:
        print("  ".join(cell.ljust(w) for cell, w in zip(row, widths)).rstrip())
    return 0


def robot_serve(args: argparse.Namespace) -> int:
    """`pushlab robot serve`: one robot of the lab's own on the protocol, until Ctrl-C."""
    from ...robots.motors import MotorBackend
    from ...robots.robot_server import RobotServer

    backend_class = _backend_class(args.backend, MotorBackend)
    params = {}
    for text in args.param:
        key, sep, value = text.partition("=")
        if not sep or not key.isidentifier():
            raise InputError(f"--param {text!r}: must be KEY=VALUE with KEY a Python name")
        params[key] = load_yaml(value, f"--param {text}", "value")
    try:
        backend = backend_class(**params)
    except TypeError as error:
        raise InputError(f"--backend {args.backend}: {error}") from None
    server = RobotServer(backend, host=args.host, port=args.port, watchdog_s=args.watchdog)
    try:
        server.start()
    except OSError as error:
        raise InputError(f"--host {args.host} --port {args.port}: {error.strerror or error}") from None
    try:
        print(f"robot {backend.name} ({backend.kind}): {format_address(*server.address)}  (pushlab-robot/1, watchdog {args.watchdog:g} s; Ctrl-C stops)", flush=True)
        until_ctrl_c()
    except KeyboardInterrupt:
        print("robot stopped", file=sys.stderr)
    finally:
        server.close()
    return 0


def _backend_class(spec: str, base: type) -> type:
    """The class ``MODULE:CLASS`` names, a subclass of ``base``, or one line saying why not."""
    module_name, sep, class_name = spec.partition(":")
    if not sep or not module_name or not class_name:
        raise InputError(f"--backend {spec!r}: must be MODULE:CLASS, e.g. my_lab.motors:ArmOne")
    if os.getcwd() not in sys.path:
        sys.path.insert(0, os.getcwd())  # a lab's module in the folder it is run from, as `python -m` finds it
    try:
        module = importlib.import_module(module_name)
    except ImportError as error:
        raise InputError(f"--backend {spec}: cannot import {module_name} ({error})") from None
    found = getattr(module, class_name, None)
    if not (isinstance(found, type) and issubclass(found, base)):
        raise InputError(f"--backend {spec}: {module_name} has no MotorBackend subclass {class_name}")
    return found
