"""Does watching slow the lab? Prints JSON: the runner's decision steps per second with the
console serving no browser, ten browsers that read everything, and one that stopped reading.

    python bench/bench_console.py [--config FILE] [--scenario NAME] [--seconds S] [--repeats N] [--clients N]

The lab runs as fast as it can (speed: as fast as possible). The ten readers are websocket
clients speaking viser's protocol (subprotocol ``viser-v<version>``, a first camera message
that makes the server treat them as browsers); they run in a child process, as browsers
would, so their own work does not share this process's interpreter lock. The stalled client
completes the websocket handshake, sends its camera message and never reads again.
Steps are counted from the runner's snapshots (finished rounds' steps plus the current one's).
A step's cost depends on what the lab is doing (a sweep runs many more physics frames than a
push), so every case restarts the lab with the same seed and counts the steps done in the
same time: same seed, same steps, so the counts compare like with like. The cases take turns in
short spans and each is compared with the no-browser span of its own turn (the median over the
turns is reported), since other work on a shared machine changes the rate from one second to
the next. ``console_cpu_s_per_s`` is the CPU time per second of every thread of this process but
the runner's (the publisher, viser's event loop): under the interpreter lock, that is about what
the console can take from the runner, however busy the rest of the machine is; on a machine
other work keeps busy, it is the figure to compare, the rates scatter.
``broadcast_windows``: the windows of messages sent to every browser over the whole run, encoded
and sent again from an encoding (``app/console/broadcast.py``).
"""

from __future__ import annotations

import argparse
import asyncio
import base64
import contextlib
import json
import os
import socket
import statistics
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

import msgspec
import viser
from viser import _messages

from pushlab.app.console import commands as cmd
from pushlab.app.console.server import Console
from pushlab.app.console.runner import LabRunner
from pushlab.robots.config import DEFAULT_CONFIG, load_lab_config
from pushlab.robots.scenario import known_scenarios, load_scenario

SUBPROTOCOL = f"viser-v{viser.__version__}"
AIM_PERCENT = 10.0
ALONE, READING, STALLED = "no_browser", "reading_browsers", "1_stalled_browser"
CASES = (ALONE, READING, STALLED)
RUNNER_THREAD = "pushlab-runner"


def camera_message() -> bytes:
    """The first message a browser sends; viser registers a client when it arrives."""
    message = _messages.ViewerCameraMessage(
        wxyz=(1.0, 0.0, 0.0, 0.0), position=(4.75, 3.5, 9.0), fov=0.9, near=0.01, far=1000.0,
        image_height=720, image_width=1280, look_at=(4.75, 3.5, 0.0), up_direction=(0.0, 1.0, 0.0),
    )  # fmt: skip
    return msgspec.msgpack.encode(message.as_serializable_dict())


def total_steps(runner: LabRunner) -> int:
    snap = runner.snapshot()
    return sum(snap.rounds.steps) + snap.step


def thread_clocks() -> dict[str, list[int]]:
    """The CPU clocks of this process's threads, by name (numbered pool threads share one)."""
    clocks: dict[str, list[int]] = {}
    for thread in threading.enumerate():
        name = thread.name.split("_")[0].split("-")[0] if thread.name.startswith(("ThreadPool", "Thread-")) else thread.name
        clocks.setdefault(name, []).append(time.pthread_getcpuclockid(thread.ident))
    return clocks


def cpu_seconds(clocks: dict[str, list[int]]) -> dict[str, float]:
    out = {}
    for name, ids in clocks.items():
        total = 0.0
        for clock in ids:
            try:
                total += time.clock_gettime(clock)
            except OSError:  # the thread ended
                pass
        out[name] = total
    return out


def measure(runner: LabRunner, seconds: float, seed: int) -> tuple[float, dict[str, float]]:
    """Decision steps per second over ``seconds`` from round 0 of ``seed`` with empty tables,
    and the CPU seconds per second each thread of this process spent meanwhile: with the
    interpreter lock, the console's threads (publisher, viser's event loop) take their time
    from the runner's thread, whatever else this shared machine is doing."""
    runner.submit(cmd.Pause(None))
    runner.submit(cmd.SetSeed(None, seed))
    wait_until(lambda: not runner.snapshot().running and total_steps(runner) == 0, 30, "the restart")
    clocks = thread_clocks()
    start, cpu = time.perf_counter(), cpu_seconds(clocks)
    runner.submit(cmd.Run(None))
    time.sleep(seconds)  # the lab runs meanwhile: this is the span measured, not a synchronisation
    steps, elapsed = total_steps(runner), time.perf_counter() - start
    used = {name: (t - cpu[name]) / elapsed for name, t in cpu_seconds(clocks).items()}
    runner.submit(cmd.Pause(None))
    return steps / elapsed, {name: value for name, value in used.items() if value >= 0.001}


def wait_until(condition, timeout: float, what: str) -> None:
    deadline = time.monotonic() + timeout
    while not condition():
        if time.monotonic() > deadline:
            raise SystemExit(f"bench_console: timed out waiting for {what}")
        time.sleep(0.05)


# -- the readers (child process) ----------------------------------------------------------------


async def _read(url: str, counts: list[int], index: int, stop: asyncio.Event) -> None:
    from websockets.asyncio.client import connect

    async with connect(url, subprotocols=[SUBPROTOCOL], max_size=None, compression=None) as ws:
        await ws.send(camera_message())
        while not stop.is_set():
            try:
                data = await asyncio.wait_for(ws.recv(), timeout=0.5)
            except asyncio.TimeoutError:
                continue
            counts[index] += len(data)


async def _readers(url: str, n: int) -> None:
    """Connect ``n`` clients, report when each has bytes, read until stdin says "stop", report
    the bytes read by each during the measured span (from "mark" to "stop")."""
    counts = [0] * n
    stop = asyncio.Event()
    tasks = [asyncio.create_task(_read(url, counts, i, stop)) for i in range(n)]
    loop = asyncio.get_running_loop()
    while not all(counts):
        await asyncio.sleep(0.05)
    print(json.dumps({"connected": n}), flush=True)
    line = await loop.run_in_executor(None, sys.stdin.readline)
    assert line.strip() == "mark", line
    marked, marked_at, cpu = list(counts), time.perf_counter(), time.process_time()
    line = await loop.run_in_executor(None, sys.stdin.readline)
    elapsed, cpu = time.perf_counter() - marked_at, time.process_time() - cpu
    read = [c - m for c, m in zip(counts, marked)]
    stop.set()
    await asyncio.gather(*tasks, return_exceptions=True)
    print(json.dumps({"bytes": read, "seconds": elapsed, "cpu_seconds": cpu}), flush=True)


class Readers:
    """``n`` reading clients in a child process."""

    def __init__(self, port: int, n: int):
        self.process = subprocess.Popen(
            [sys.executable, __file__, "--readers", str(n), "--port", str(port)],
            stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True,
        )  # fmt: skip
        line = self.process.stdout.readline()
        if not line:
            raise SystemExit("bench_console: the readers could not connect")

    def mark(self) -> None:
        self.process.stdin.write("mark\n")
        self.process.stdin.flush()

    def finish(self) -> dict:
        self.process.stdin.write("stop\n")
        self.process.stdin.flush()
        result = json.loads(self.process.stdout.readline())
        self.process.wait(timeout=10)
        return result


# -- the stalled client ------------------------------------------------------------------------


def stalled_client(port: int) -> socket.socket:
    """A websocket client that completes the handshake, says hello and never reads again."""
    sock = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
    sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 4096)  # small: the server's sends back up soon
    sock.connect(("127.0.0.1", port))
    key = base64.b64encode(os.urandom(16)).decode()
    sock.sendall(
        (
            f"GET / HTTP/1.1\r\nHost: 127.0.0.1:{port}\r\nUpgrade: websocket\r\nConnection: Upgrade\r\n"
            f"Sec-WebSocket-Key: {key}\r\nSec-WebSocket-Version: 13\r\nSec-WebSocket-Protocol: {SUBPROTOCOL}\r\n\r\n"
        ).encode()
    )
    response = b""
    while b"\r\n\r\n" not in response:  # the handshake's answer only; never anything after it
        chunk = sock.recv(1)
        if not chunk:
            raise SystemExit("bench_console: the server closed the stalled client's handshake")
        response += chunk
    if not response.startswith(b"HTTP/1.1 101"):
        raise SystemExit(f"bench_console: handshake refused: {response.splitlines()[0]!r}")
    sock.sendall(_masked_frame(camera_message()))
    return sock


def _masked_frame(payload: bytes) -> bytes:
    """One binary websocket frame, masked as a client must."""
    mask = os.urandom(4)
    n = len(payload)
    header = bytes([0x82]) + (bytes([0x80 | n]) if n < 126 else bytes([0x80 | 126]) + n.to_bytes(2, "big"))
    return header + mask + bytes(b ^ mask[i % 4] for i, b in enumerate(payload))


# -- the benchmark -------------------------------------------------------------------------------


def bench(config_path: str, scenario: str, seconds: float, n_readers: int, seed: int, repeats: int) -> dict:
    """Each case runs ``repeats`` spans of ``seconds / repeats``, the cases interleaved (in turn
    forwards and backwards) so that a slow spell of this shared machine hits them all alike."""
    config = load_lab_config(config_path)
    span = seconds / repeats
    rates: dict[str, list[float]] = {case: [] for case in CASES}
    threads: dict[str, list[dict[str, float]]] = {case: [] for case in CASES}
    read_bytes: list[float] = []
    read_seconds = read_cpu = 0.0
    with tempfile.TemporaryDirectory() as knowledge:
        runner = LabRunner(
            config, load_scenario(scenario), scenario_name=scenario, scenarios=tuple(known_scenarios()),
            seed=seed, knowledge_dir=Path(knowledge),
        )  # fmt: skip
        console = Console(runner, host="127.0.0.1", port=0)
        console.start()
        try:
            runner.submit(cmd.SetSpeed(None, None))
            measure(runner, 1.0, seed)  # warm-up: first allocations, caches
            for r in range(repeats):
                for case in CASES if r % 2 == 0 else CASES[::-1]:
                    if case == ALONE:
                        rate, other = measure(runner, span, seed)
                    elif case == READING:
                        readers = Readers(console.port, n_readers)
                        wait_until(lambda: len(console.panels) == n_readers, 30, "the readers to register as browsers")
                        readers.mark()
                        rate, other = measure(runner, span, seed)
                        read = readers.finish()
                        read_bytes = [a + b for a, b in zip(read_bytes, read["bytes"])] if read_bytes else read["bytes"]
                        read_seconds += read["seconds"]
                        read_cpu += read["cpu_seconds"]
                    else:
                        sock = stalled_client(console.port)
                        wait_until(lambda: len(console.panels) == 1, 30, "the stalled client to register")
                        rate, other = measure(runner, span, seed)
                        sock.close()
                    wait_until(lambda: len(console.panels) == 0, 30, "the browsers to leave")
                    rates[case].append(rate)
                    threads[case].append(other)
        finally:
            console.stop()
    windows = {"encoded": console.shared_windows.encoded, "shared": console.shared_windows.shared}
    median = {case: statistics.median(values) for case, values in rates.items()}

    def slowdown(case: str) -> float:
        """Against the no-browser span of the same repeat (the nearest in time), median over repeats."""
        return round(100.0 * statistics.median(1.0 - c / a for c, a in zip(rates[case], rates[ALONE])), 1)

    def console_cpu(case: str) -> float:
        """CPU s/s of every thread but the runner's: what the console can take from it, in the median span."""
        return round(statistics.median(sum(v for name, v in span.items() if name != RUNNER_THREAD) for span in threads[case]), 3)

    per_client = [b / read_seconds for b in read_bytes]
    return {
        "scenario": scenario,
        "config": str(config_path),
        "seed": seed,
        "seconds_per_case": seconds,
        "repeats": repeats,
        "load_average_1min": round(os.getloadavg()[0], 2),
        "steps_per_s": {case: round(value, 1) for case, value in median.items()},
        "steps_per_s_each_repeat": {case: [round(v, 1) for v in values] for case, values in rates.items()},
        "cpu_s_per_s_by_thread": {case: _median_by_name(values) for case, values in threads.items()},
        "console_cpu_s_per_s": {case: console_cpu(case) for case in CASES},
        "slowdown_percent": {READING: slowdown(READING), STALLED: slowdown(STALLED)},
        "reading_browsers_process_cpu_s_per_s": round(read_cpu / read_seconds, 3),
        "bytes_per_s_per_reading_browser": {"mean": round(sum(per_client) / len(per_client)), "min": round(min(per_client))},
        "broadcast_windows": windows,
        "aim_percent": AIM_PERCENT,
        "aim_met": max(slowdown(READING), slowdown(STALLED)) <= AIM_PERCENT,
    }


def _median_by_name(spans: list[dict[str, float]]) -> dict[str, float]:
    names = sorted({name for span in spans for name in span})
    return {name: round(statistics.median(span.get(name, 0.0) for span in spans), 3) for name in names}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--config", default=str(DEFAULT_CONFIG))
    parser.add_argument("--scenario", default="paper-8b")
    parser.add_argument("--seconds", type=float, default=10.0, help="length of each measured case")
    parser.add_argument("--clients", type=int, default=10, help="reading browsers")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--repeats", type=int, default=10, help="spans per case, interleaved")
    parser.add_argument("--readers", type=int, help=argparse.SUPPRESS)  # the child process
    parser.add_argument("--port", type=int, help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.readers is not None:
        asyncio.run(_readers(f"ws://127.0.0.1:{args.port}", args.readers))
        return
    with contextlib.redirect_stdout(sys.stderr):  # viser's banner: stdout carries the JSON only
        result = bench(args.config, args.scenario, args.seconds, args.clients, args.seed, args.repeats)
    print(json.dumps(result, indent=2))


if __name__ == "__main__":
    main()
