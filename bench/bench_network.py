"""Benchmark of the robots on the network: what the wire costs, and what a round costs over it.

    python bench/bench_network.py [--seconds S] [--json] [--acts N] [--rounds R] [--repetitions K] [--seed S] [--plant subprocess|thread]

Everything runs on this machine, over loopback (127.0.0.1), on free ports.

1. The wire. A robot server (robots/robot_server.py) over a back end whose push period takes
   no time, driven by a ``NetworkDriver``: act-to-done latency over ``--acts`` acts (median and
   p99), then the ping round trip over as many pings on an observer's connection. What is
   measured is the protocol, the sockets and the two ends' code, not a period.
2. Decision steps. Paper-8b from the shipped knowledge base paper-8b-sequential, the same
   rounds (``--seed``, rounds 0 .. R-1) for three variants: (a) in this process (``RoundsPlan``
   without a plant), (b) over the network on the plant in lockstep, the world state from the
   plant's ground truth (``ground_truth: true``), (c) the same on the plant's MJPEG camera, read
   by OpenCV and the blob detector. The variants take turns, ``--repetitions`` times, and each
   figure is the median over the repetitions. Reported: wall-clock steps per second (what a user
   waits: the network variants wait on sockets, which this process's CPU time would not show),
   this process's CPU time per step (the coordinator's, every thread of it), the time a step
   spends on its acts (sent to both robots until both dones, and in (c) the camera's next frame),
   and the mean steps per round: (b) must be (a) record for record, (c) differs by vision noise.
   The plant's own CPU time per step is read from /proc when it runs in a subprocess.

The plant runs by default in a subprocess, ``python -m pushlab plant serve --write-robots F``, as
a lab's robots and camera live outside the coordinator: its physics and its camera's rendering
then neither share this process's interpreter lock nor count in its CPU time.
``--plant thread`` runs it in this process instead (the figures then include the plant).

The plant's virtual camera renders a frame in tens of milliseconds, and in lockstep a period's
dones wait for a frame of it (app/plant.py, ``publish``), so the plant's rendering bounds (b) and
(c); the render and JPEG times of one frame are printed with the rest.

Prints a table (``--json``: JSON). The default run takes two to three minutes on two cores.
"""

from __future__ import annotations

import argparse
import json
import os
import signal
import socket
import statistics
import subprocess
import sys
import tempfile
import time
import urllib.request
from collections.abc import Callable
from contextlib import ExitStack
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np
import yaml

from pushlab.app.config import load_app_config
from pushlab.app.networked import connect_robots
from pushlab.app.plant import Pace, Plant, PlantServer
from pushlab.core.errors import InputError
from pushlab.core.knowledge import knowledge_path
from pushlab.robots.config import DEFAULT_CONFIG
from pushlab.robots.drivers import Command, HoldCommand, Phase, PushCommand, RobotFeedback
from pushlab.robots.motors import MotorBackend
from pushlab.robots.network_driver import NetworkDriver
from pushlab.robots.protocol import PROTO, Caps, Op, Role, encode, parse
from pushlab.robots.robot_server import RobotServer
from pushlab.robots.rounds import RoundsPlan, run_rounds
from pushlab.robots.scenario import load_scenario
from pushlab.vision.profile import load_profile

SCENARIO = "paper-8b"
KNOWLEDGE = "paper-8b-sequential"
VARIANTS = ("a in process", "b network, ground truth", "c network, camera")
PLANT_START_S = 60.0  # the plant subprocess writes its robots file within this
PLANT_STOP_S = 15.0  # and stops this long after Ctrl-C at the most
RELEASED_S = 10.0  # a closed coordinator's robots are free again within this
REPLY_S = 5.0  # a robot answers a ping or an act within this
FRAMES_TIMED = 20  # camera frames rendered to time one
PUSH = PushCommand((-20.0, 0.0), (1.0, 0.0), (1.0, 0.0), 30.0)


# -- 1. the wire ------------------------------------------------------------------------------


class InstantRobot(MotorBackend):
    """A robot whose push period takes no time. Its period begins once the server has read the
    period count after giving it an act, and is over at the server's next look, in the same turn
    of the server's loop: an act's done goes out as soon as the act is taken, so act-to-done is
    the wire and the two ends' code, not a period and not the server's tick."""

    name, kind = "r1", "mobile"
    caps = Caps(force_max=60.0, speed_max=40.0, workspace=(0.0, 0.0, 800.0, 400.0), can_sweep=False)
    period_s = 0.001

    def __init__(self):
        self._count = 0
        self._given = False  # an act was executed; its period begins at the next look
        self._begun = False  # a period has begun; it is over at the next look
        self._command: Command = HoldCommand(None)

    def execute(self, command: Command) -> None:
        self._command = command
        self._given = True

    def read(self) -> RobotFeedback:
        force = (30.0, 0.0) if isinstance(self._command, PushCommand) else (0.0, 0.0)
        return RobotFeedback(self.name, (100.0, 200.0), force, force, Phase.PUSH if force[0] else Phase.HOLD, False)

    def periods(self) -> int:
        if self._begun:
            self._count, self._begun = self._count + 1, False
        if self._given:
            self._begun, self._given = True, False
        return self._count

    def period_running(self) -> bool:
        return False


def _ms(samples: list[float]) -> dict:
    """Median and p99 of seconds, in milliseconds."""
    return {"n": len(samples), "median_ms": 1000 * statistics.median(samples), "p99_ms": 1000 * float(np.percentile(samples, 99))}


def bench_wire(acts: int, seconds: float) -> dict:
    """Act-to-done over ``acts`` acts and the ping round trip over as many pings, each within ``seconds``."""
    server = RobotServer(InstantRobot(), watchdog_s=2.0)
    server.start()
    driver = NetworkDriver("r1", "mobile", *server.address, client="bench")
    try:
        driver.connect()
        driver.send(PUSH)
        latencies = []
        end = time.monotonic() + seconds
        while len(latencies) < acts and time.monotonic() < end:
            start = time.perf_counter()
            driver.start_act(REPLY_S)
            if not driver.wait_done(time.monotonic() + REPLY_S):
                raise InputError(f"act {len(latencies) + 1}: no done within {REPLY_S:g} s ({driver.link.last_error or 'no reason given'})")
            latencies.append(time.perf_counter() - start)
        pings = _ping(server.address, acts, seconds)
    finally:
        driver.close()
        server.close()
    return {"act_to_done": _ms(latencies), "ping_round_trip": _ms(pings)}


def _ping(address: tuple[str, int], count: int, seconds: float) -> list[float]:
    """Round trips of ``count`` pings on an observer's connection, one after the other (within ``seconds``)."""
    sock = socket.create_connection(address, timeout=5.0)
    sock.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
    inbox = bytearray()

    def answer_to(seq: int) -> dict:
        """The robot's reply to message ``seq`` (its state and pings skipped), within ``REPLY_S``."""
        deadline = time.monotonic() + REPLY_S
        while time.monotonic() < deadline:
            while (end := inbox.find(b"\n")) < 0:
                data = sock.recv(65536)
                if not data:
                    raise InputError("the robot closed the observer's connection")
                inbox.extend(data)
            message = parse(bytes(inbox[: end + 1]))
            del inbox[: end + 1]
            if message.get("re") == seq:
                return message
        raise InputError(f"the robot did not answer message {seq} within {REPLY_S:g} s")

    try:
        sock.sendall(encode({"op": str(Op.HELLO), "seq": 0, "t": time.monotonic(), "proto": PROTO, "client": "bench", "role": str(Role.OBSERVE)}))
        if (welcome := answer_to(0))["op"] != Op.WELCOME:
            raise InputError(f"the robot answered an observer's hello with {welcome['op']}")
        trips = []
        end = time.monotonic() + seconds
        while len(trips) < count and time.monotonic() < end:
            seq = len(trips) + 1
            start = time.perf_counter()
            sock.sendall(encode({"op": str(Op.PING), "seq": seq, "t": time.monotonic()}))
            answer_to(seq)
            trips.append(time.perf_counter() - start)
        sock.sendall(encode({"op": str(Op.BYE), "seq": len(trips) + 1, "t": time.monotonic()}))
        return trips
    finally:
        sock.close()


# -- 2. decision steps ------------------------------------------------------------------------


class PlantProcess:
    """``python -m pushlab plant serve`` in a subprocess: its robots file, its CPU time; ``close()`` stops it."""

    def __init__(self, folder: Path, config: Path):
        self.robots_file = folder / "robots.yaml"
        self._log_path = folder / "plant.log"
        self._log = self._log_path.open("wb")
        command = [sys.executable, "-m", "pushlab", "plant", "serve", "--config", str(config), "--scenario", SCENARIO, "--write-robots", str(self.robots_file)]
        self._process = subprocess.Popen(command, stdin=subprocess.DEVNULL, stdout=self._log, stderr=subprocess.STDOUT)
        try:
            deadline = time.monotonic() + PLANT_START_S
            while not self.robots_file.exists():
                if self._process.poll() is not None:
                    raise InputError(f"the plant stopped at its start: {self._last_line()}")
                if time.monotonic() > deadline:
                    raise InputError(f"the plant wrote no robots file within {PLANT_START_S:g} s")
                time.sleep(0.05)
        except BaseException:
            self.close()
            raise

    def cpu_s(self) -> float | None:
        """The plant's CPU time so far (user and system), None where /proc does not tell."""
        try:
            fields = Path(f"/proc/{self._process.pid}/stat").read_text().rsplit(")", 1)[1].split()
        except OSError:
            return None
        return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")

    def close(self) -> None:
        if self._process.poll() is None:
            self._process.send_signal(signal.SIGINT)  # the plant's own way to stop: it closes its servers
            try:
                self._process.wait(timeout=PLANT_STOP_S)
            except subprocess.TimeoutExpired:
                self._process.kill()
                self._process.wait(timeout=PLANT_STOP_S)
        self._log.close()

    def _last_line(self) -> str:
        self._log.flush()
        lines = self._log_path.read_text(errors="replace").strip().splitlines()
        return lines[-1] if lines else f"exit status {self._process.returncode}"


class PlantThreads:
    """The plant in this process (``Plant`` and ``PlantServer`` on their threads)."""

    def __init__(self, folder: Path, config):
        scenario = load_scenario(SCENARIO)
        self._server = PlantServer(Plant(config, scenario, load_profile(config.vision_profile), mode=Pace.LOCKSTEP))
        self._server.start()
        self.robots_file = folder / "robots.yaml"
        self.robots_file.write_text(self._server.robots_yaml())

    def cpu_s(self) -> None:
        return None  # it is this process's

    def close(self) -> None:
        self._server.close()


@dataclass(frozen=True)
class Run:
    """One variant's rounds in one repetition."""

    steps: list[int]
    records: list
    wall_s: float
    cpu_s: float
    acts_s: float  # in the plant's run_period: acts sent until every done (and the camera's frame)
    plant_cpu_s: float | None
    successes: int


def timed_periods(robots, spent: list[float]) -> Callable:
    """A plant maker that makes ``robots``' plants and adds the wall time of their periods to ``spent[0]``."""

    def make(*args):
        plant = robots(*args)
        inner = plant.run_period

        def run_period(*a, **k):
            start = time.perf_counter()
            try:
                return inner(*a, **k)
            finally:
                spent[0] += time.perf_counter() - start

        plant.run_period = run_period
        return plant

    return make


def one_run(plan: RoundsPlan, robots_file: Path | None, plant_cpu: Callable[[], float | None]) -> Run:
    """The plan's rounds, in this process (``robots_file`` None) or on the robots of the file."""
    scenario = plan.scenario
    spent = [0.0]
    with ExitStack() as stack:
        if robots_file is not None:
            robots = connect_robots(str(robots_file), scenario)
            stack.callback(robots.close)
            plan = RoundsPlan(plan.config, scenario, rounds=plan.rounds, seed=plan.seed, knowledge=plan.knowledge, plant=timed_periods(robots, spent))
        plant_start = plant_cpu()
        wall, cpu = time.perf_counter(), time.process_time()
        results = run_rounds(plan)
        wall, cpu = time.perf_counter() - wall, time.process_time() - cpu
        plant_end = plant_cpu()
    plant_s = None if plant_start is None or plant_end is None else plant_end - plant_start
    return Run([r.steps for r in results], [r.records for r in results], wall, cpu, spent[0], plant_s, sum(r.success for r in results))


def wait_released(plant_url: str) -> None:
    """Until no robot of the plant has a controller (the last coordinator's byes are in)."""
    deadline = time.monotonic() + RELEASED_S
    while True:
        with urllib.request.urlopen(plant_url + "/status", timeout=5.0) as reply:
            status = json.loads(reply.read(1 << 20))
        if all(robot["controller"] is None for robot in status["robots"]):
            return
        if time.monotonic() > deadline:
            raise InputError(f"the plant's robots still had a controller {RELEASED_S:g} s after the coordinator closed")
        time.sleep(0.02)


def camera_frame_ms(config) -> dict:
    """What one frame of the plant's virtual camera costs on paper-8b: render and JPEG encoding."""
    plant = Plant(config, load_scenario(SCENARIO), load_profile(config.vision_profile), mode=Pace.LOCKSTEP)
    plant.start()
    try:
        render, jpeg = [], []
        for _ in range(FRAMES_TIMED):
            start = time.perf_counter()
            image = plant.frame()
            render.append(time.perf_counter() - start)
            start = time.perf_counter()
            cv2.imencode(".jpg", image, [cv2.IMWRITE_JPEG_QUALITY, 80])
            jpeg.append(time.perf_counter() - start)
    finally:
        plant.close()
    return {"size": f"{image.shape[1]}x{image.shape[0]}", "render_ms": 1000 * statistics.median(render), "jpeg_ms": 1000 * statistics.median(jpeg)}


def bench_steps(config_path: Path, rounds: int, repetitions: int, seed: int, plant_kind: str) -> dict:
    config = load_app_config(config_path)
    scenario = load_scenario(SCENARIO)
    plan = RoundsPlan(config, scenario, rounds=rounds, seed=seed, knowledge=str(knowledge_path(KNOWLEDGE)))
    runs: dict[str, list[Run]] = {v: [] for v in VARIANTS}
    with tempfile.TemporaryDirectory(prefix="bench-network-") as folder, ExitStack() as stack:
        folder = Path(folder)
        plant = PlantProcess(folder, config_path) if plant_kind == "subprocess" else PlantThreads(folder, config)
        stack.callback(plant.close)
        camera_file = plant.robots_file
        data = yaml.safe_load(camera_file.read_text())
        data["camera"] = {"ground_truth": True}
        truth_file = folder / "robots-ground-truth.yaml"
        truth_file.write_text(yaml.safe_dump(data, sort_keys=False))
        files = {VARIANTS[0]: None, VARIANTS[1]: truth_file, VARIANTS[2]: camera_file}
        for _ in range(repetitions):
            for variant, robots_file in files.items():
                runs[variant].append(one_run(plan, robots_file, plant.cpu_s if robots_file is not None else lambda: None))
                if robots_file is not None:
                    wait_released(data["plant"])
    return summarise(runs, rounds)


def summarise(runs: dict[str, list[Run]], rounds: int) -> dict:
    here = runs[VARIANTS[0]]
    variants = {}
    for variant, reps in runs.items():
        steps = [sum(r.steps) for r in reps]

        def median(per_step: Callable[[Run], float]) -> float:
            return statistics.median(per_step(r) / max(sum(r.steps), 1) for r in reps)

        plant_cpu = [r.plant_cpu_s / max(sum(r.steps), 1) for r in reps if r.plant_cpu_s is not None]
        variants[variant] = {
            "steps_per_s": statistics.median(sum(r.steps) / r.wall_s for r in reps),
            "steps_per_s_per_repetition": [sum(r.steps) / r.wall_s for r in reps],
            "ms_per_step": 1000 * median(lambda r: r.wall_s),
            "cpu_ms_per_step": 1000 * median(lambda r: r.cpu_s),
            "acts_ms_per_step": 1000 * median(lambda r: r.acts_s) if variant != VARIANTS[0] else None,
            "plant_cpu_ms_per_step": 1000 * statistics.median(plant_cpu) if plant_cpu else None,
            "mean_steps_per_round": statistics.mean(steps) / rounds,
            "steps_per_repetition": steps,
            "successes_per_repetition": [r.successes for r in reps],
        }
    base = variants[VARIANTS[0]]
    for figures in variants.values():
        figures["steps_per_s_ratio_to_a"] = figures["steps_per_s"] / base["steps_per_s"]
        figures["cpu_per_step_ratio_to_a"] = figures["cpu_ms_per_step"] / base["cpu_ms_per_step"]
    truth, camera = runs[VARIANTS[1]], runs[VARIANTS[2]]
    a_steps, c_steps = base["mean_steps_per_round"], variants[VARIANTS[2]]["mean_steps_per_round"]
    return {
        "variants": variants,
        "b_equals_a_record_for_record": all(b.records == a.records for a, b in zip(here, truth)),
        "c_steps_over_a": c_steps / a_steps - 1.0,
        "c_steps_per_round_range": [min(sum(r.steps) for r in camera) / rounds, max(sum(r.steps) for r in camera) / rounds],
    }


# -- the report -------------------------------------------------------------------------------


def opt(value: float | None) -> str:
    return "-" if value is None else f"{value:.2f}"


def table(result: dict) -> str:
    wire, frame, steps, setup = result["wire"], result["camera_frame"], result["steps"], result["setup"]
    lines = [
        f"PushLab on the network: loopback, {setup['cpus']} CPUs (load {setup['load_average_1min']['before']:.1f} before, "
        f"{setup['load_average_1min']['after']:.1f} after), plant {setup['plant']}",
        "",
        "the wire (a robot server over a back end whose period takes no time)",
        f"  act -> done      {wire['act_to_done']['n']:4d} acts   median {wire['act_to_done']['median_ms']:6.3f} ms   p99 {wire['act_to_done']['p99_ms']:6.3f} ms",
        f"  ping round trip  {wire['ping_round_trip']['n']:4d} pings  median {wire['ping_round_trip']['median_ms']:6.3f} ms   p99 {wire['ping_round_trip']['p99_ms']:6.3f} ms",
        f"the plant's camera frame ({frame['size']}): render {frame['render_ms']:.1f} ms, JPEG {frame['jpeg_ms']:.1f} ms",
        "",
        f"decision steps: {SCENARIO} from {KNOWLEDGE}, seed {setup['seed']}, rounds 0..{setup['rounds'] - 1}, "
        f"{setup['repetitions']} repetitions, variants in turn (medians)",
    ]
    header = ("variant", "steps/s", "x a", "ms/step", "acts ms/step", "CPU ms/step", "x a", "plant CPU ms/step", "steps/round", "at goal")
    rows = [header]
    for variant, f in steps["variants"].items():
        rows.append((
            variant, f"{f['steps_per_s']:.1f}", f"{f['steps_per_s_ratio_to_a']:.3f}", f"{f['ms_per_step']:.2f}", opt(f["acts_ms_per_step"]),
            f"{f['cpu_ms_per_step']:.2f}", f"{f['cpu_per_step_ratio_to_a']:.2f}", opt(f["plant_cpu_ms_per_step"]), f"{f['mean_steps_per_round']:.1f}",
            "/".join(str(s) for s in f["successes_per_repetition"]),
        ))  # fmt: skip
    widths = [max(len(row[i]) for row in rows) for i in range(len(header))]
    lines += ["  " + "  ".join(cell.ljust(w) if i == 0 else cell.rjust(w) for i, (cell, w) in enumerate(zip(row, widths))) for row in rows]
    low, high = steps["c_steps_per_round_range"]
    lines += [
        "",
        f"  b equals a record for record (every state, action, reward, box pose and force): {'yes' if steps['b_equals_a_record_for_record'] else 'NO'}",
        f"  c against a: {steps['c_steps_over_a']:+.1%} steps per round (vision noise; c's repetitions {low:.0f} .. {high:.0f})",
        f"  total {result['seconds']:.0f} s",
    ]
    return "\n".join(lines)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=10.0, help="the most each wire measurement may take (default 10)")
    parser.add_argument("--acts", type=int, default=500, help="acts and pings timed on the wire (default 500)")
    parser.add_argument("--rounds", type=int, default=1, help="rounds per variant and repetition (default 1)")
    parser.add_argument("--repetitions", type=int, default=3, help="times each variant runs its rounds, in turn with the others (default 3)")
    parser.add_argument("--seed", type=int, default=0, help="seed of the rounds (default 0)")
    parser.add_argument("--plant", choices=("subprocess", "thread"), default="subprocess", help="where the plant runs (default: a subprocess)")
    parser.add_argument("--json", action="store_true", help="print JSON instead of the table")
    args = parser.parse_args()
    for name in ("seconds", "acts", "rounds", "repetitions"):
        if not getattr(args, name) > 0:
            parser.error(f"--{name} must be > 0, got {getattr(args, name)}")
    start, load_before = time.monotonic(), os.getloadavg()[0]
    try:
        config = load_app_config(DEFAULT_CONFIG)
        wire = bench_wire(args.acts, args.seconds)
        frame = camera_frame_ms(config)
        steps = bench_steps(DEFAULT_CONFIG, args.rounds, args.repetitions, args.seed, args.plant)
    except (InputError, OSError) as error:
        print(f"bench_network: {error}", file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        print("bench_network: interrupted", file=sys.stderr)
        return 130
    where = "in a subprocess (python -m pushlab plant serve)" if args.plant == "subprocess" else "in this process (threads)"
    # the machine may be shared: its load says how far to trust the wall-clock figures
    load = {"before": load_before, "after": os.getloadavg()[0]}
    setup = {"cpus": os.cpu_count(), "load_average_1min": load, "plant": where, "seed": args.seed, "rounds": args.rounds, "repetitions": args.repetitions}
    result = {"setup": setup, "wire": wire, "camera_frame": frame, "steps": steps, "seconds": time.monotonic() - start}
    print(json.dumps(result, indent=2) if args.json else table(result))
    return 0


if __name__ == "__main__":
    sys.exit(main())
