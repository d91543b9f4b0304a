"""Does the console hold up for a long session under load, and a demo screen left on for a day?
Prints JSON figures.

    python bench/soak_console.py [--minutes N] [--span S] [--config FILE] [--scenario NAME]
    python bench/soak_console.py --demo [--compare] [--minutes N] [--readers R]

The console runs with an operator token and the lab as fast as it can. For N minutes it
serves ten reading browsers (a child process), one browser that stopped reading, a watcher
flooding refused "Reset round" presses as fast as its websocket takes them (another child
process) and an operator who, every second, drops a block in a corner of the floor and, the
next second, removes it (a click each, as the page sends it).

Figures, and the aims they are checked against (``aims_met``):

- ``steps_per_s``: the lab's decision steps per second in spans of S seconds, each restarted
  with the same seed (same seed, same steps; the block's corner is beyond the robots' and the
  box's reach), with no browser at all (``idle``, before and after the soak) and during it
  (``loaded``, one span a minute). Aim: the loaded median within 10 % of the idle one.
- ``operator``: from the operator's click to its browser being told "Done", the command
  applied. Aim: every one within 0.5 s.
- ``rss_mb``: this process's resident memory, sampled every 5 s. Aim: it grows less than
  10 % after the first minute.

With ``--demo``, the console runs as ``pushlab serve --run --fast`` (``--compare``: compare mode's
two labs) for N minutes, never restarted, read by R browsers and operated by nobody: a screen
left on at an open day. Figures: ``rss_mb`` sampled every 5 s (aim: it grows less than 10 %
after the first 10 minutes); the rounds finished and the most the Rounds chart drew (aim: no more
than ``rounds.HISTORY_ROUNDS`` however many rounds finished); the steps a second, each minute.

None of the watcher's presses may reach the lab. The stalled browser is reported, not
required: it stays connected while the server's sends to it are stuck, and websockets drops
it when a keepalive ping goes out and no pong comes back within 20 s, which is what a server
should do with a dead browser. Either way the others must be served as before.
"""

from __future__ import annotations

import argparse
import contextlib
import json
import logging
import os
import statistics
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

import msgspec
from viser import _messages

from bench_console import SUBPROTOCOL, Readers, camera_message, measure, stalled_client, wait_until
from pushlab.app.console import commands as cmd
from pushlab.app.console.compare import PairedRunner
from pushlab.app.console.rounds import HISTORY_ROUNDS
from pushlab.app.console.server import Console
from pushlab.app.console.runner import LabRunner
from pushlab.robots.config import DEFAULT_CONFIG, load_lab_config
from pushlab.robots.scenario import known_scenarios, load_scenario

TOKEN = "soak-operator-token-0123"
CORNER = (925.0, 30.0)  # world units, paper-8b: far from the box's path to the goal
IDLE_SPANS = 3  # before the soak and again after it
SAMPLE_S = 5.0
AIM_SLOWDOWN_PERCENT, AIM_OPERATOR_S, AIM_RSS_GROWTH_PERCENT = 10.0, 0.5, 10.0
DEMO_SETTLED_S = 600.0  # a demo's memory is compared from its first 10 minutes on


def drain(ws) -> None:
    """Read and forget what the server sends, in a thread of its own, until the socket closes."""

    def run():
        with contextlib.suppress(Exception):  # the connection closed, however it did
            for _ in ws:
                pass

    threading.Thread(target=run, daemon=True).start()


def rss_mb() -> float:
    with open("/proc/self/status") as status:
        for line in status:
            if line.startswith("VmRSS:"):
                return int(line.split()[1]) / 1024
    raise RuntimeError("no VmRSS in /proc/self/status")


# -- the watcher's flood (child process) -----------------------------------------------------------


def flood(port: int) -> None:
    """Connect, say "connected <local port>", read the press's target from stdin and press as fast
    as the websocket takes it; when the server drops the connection, connect again. Ends when
    stdin says "stop", printing the presses sent and the connections made."""
    from websockets.exceptions import ConnectionClosed
    from websockets.sync.client import connect

    presses = connections = 0
    stopped = threading.Event()
    while not stopped.is_set():
        with connect(f"ws://127.0.0.1:{port}", origin=f"http://127.0.0.1:{port}", subprotocols=[SUBPROTOCOL], max_size=None) as ws:
            connections += 1
            ws.send(camera_message())
            drain(ws)
            print("connected", ws.local_address[1], flush=True)
            press = msgspec.msgpack.encode({"type": "GuiUpdateMessage", "uuid": sys.stdin.readline().strip(), "updates": {"value": "Reset round"}})
            if connections == 1:
                threading.Thread(target=lambda: sys.stdin.readline() and stopped.set(), daemon=True).start()
            with contextlib.suppress(ConnectionClosed):
                while not stopped.is_set():
                    ws.send(press)
                    presses += 1
    print(json.dumps({"presses": presses, "connections": connections}), flush=True)


class Flooder:
    """The watcher's child process. Each time it connects, it is told the Reset button of its
    panel (found by the port it connects from)."""

    def __init__(self, console: Console):
        self.console = console
        self.process = subprocess.Popen(
            [sys.executable, __file__, "--flood", str(console.port)], stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True
        )
        self.panel_id: int | None = None
        self._connected = threading.Event()
        self._result: dict = {}
        threading.Thread(target=self._answer, daemon=True).start()
        if not self._connected.wait(30):
            raise SystemExit("soak_console: the watcher could not connect")

    def _panel_at(self, port: int):
        server = self.console.server._websock_server._live_connections
        for panel in list(self.console.panels.values()):
            connection = server.get(panel.id)
            if connection is not None and connection.remote_address[1] == port:
                return panel
        return None

    def _answer(self) -> None:
        for line in self.process.stdout:
            if not line.startswith("connected"):
                self._result = json.loads(line)
                return
            port = int(line.split()[1])
            wait_until(lambda: self._panel_at(port) is not None, 30, "the watcher to register")
            panel = self._panel_at(port)
            self.panel_id = panel.id
            self.process.stdin.write(panel.run_buttons._impl.uuid + "\n")
            self.process.stdin.flush()
            self._connected.set()

    def finish(self) -> dict:
        """Presses sent and connections made."""
        self.process.stdin.write("stop\n")
        self.process.stdin.flush()
        self.process.wait(timeout=30)
        wait_until(lambda: self._result, 10, "the watcher's count")
        return self._result


# -- the operator (a websocket client in this process, so that it can read its panel) ------------


class Operator:
    """Unlocks with the token, then clicks the corner once a second: a drop, then its removal."""

    def __init__(self, console: Console):
        from websockets.sync.client import connect

        port = console.port
        before = set(console.panels)
        self.ws = connect(f"ws://127.0.0.1:{port}", origin=f"http://127.0.0.1:{port}", subprotocols=[SUBPROTOCOL], max_size=None)
        drain(self.ws)
        self.ws.send(camera_message())
        wait_until(lambda: set(console.panels) - before, 30, "the operator to register")
        self.panel = console.panels[(set(console.panels) - before).pop()]
        self.told = threading.Condition()
        self.answers: list[tuple[str, str]] = []
        self.panel.notify = self._told
        self._set(self.panel.token, TOKEN)
        self._set(self.panel.unlock, True)
        self._wait_for_answer(30.0)
        if not console.access.may_operate(self.panel.id):
            raise SystemExit(f"soak_console: the operator could not unlock: {self.answers}")
        self.latencies: list[float] = []
        self.missed = 0
        self.wrong: list[str] = []
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._loop, daemon=True)

    def _told(self, title: str, body: str, *, ok: bool) -> None:
        with self.told:
            self.answers.append((title, body))
            self.told.notify_all()

    def _set(self, handle, value) -> None:
        self.ws.send(msgspec.msgpack.encode(_messages.GuiUpdateMessage(handle._impl.uuid, {"value": value}).as_serializable_dict()))

    def _wait_for_answer(self, timeout: float) -> tuple[str, str] | None:
        with self.told:
            if self.told.wait_for(lambda: self.answers, timeout):
                return self.answers.pop(0)
        return None

    def _click(self) -> None:
        """A click at the corner, as the page sends it: a ray straight down onto the floor."""
        from pushlab.app.console.scene import SCALE

        x, y = CORNER[0] * SCALE, CORNER[1] * SCALE
        click = _messages.ScenePointerMessage("click", (x, y, 5.0), (0.0, 0.0, -1.0), ((0.5, 0.5),), None)
        self.ws.send(msgspec.msgpack.encode(click.as_serializable_dict()))

    def _loop(self) -> None:
        while not self._stop.wait(1.0):
            with self.told:
                self.answers.clear()
            sent = time.perf_counter()
            self._click()
            answer = self._wait_for_answer(10.0)
            if answer is None:
                self.missed += 1
            elif answer[0] != "Done":
                self.wrong.append(f"{answer[0]}: {answer[1]}")
            else:
                self.latencies.append(time.perf_counter() - sent)

    def start(self) -> None:
        self._thread.start()

    def stop(self) -> None:
        self._stop.set()
        self._thread.join(timeout=15)
        self.ws.close()


# -- the soak ----------------------------------------------------------------------------------------


def soak(config_path: str, scenario: str, minutes: float, span: float, seed: int) -> dict:
    config = load_lab_config(config_path)
    idle, loaded, rss = [], [], []
    with tempfile.TemporaryDirectory() as knowledge:
        runner = LabRunner(
            config, load_scenario(scenario), scenario_name=scenario, scenarios=tuple(known_scenarios()),
            seed=seed, knowledge_dir=Path(knowledge),
        )  # fmt: skip
        from_browsers: list[int] = []  # who asked, for every command the browsers' panels queue
        submit = runner.submit
        runner.submit = lambda command: (from_browsers.append(command.client), submit(command))[-1]
        console = Console(runner, host="127.0.0.1", port=0, token=TOKEN)
        console.start()
        try:
            runner.submit(cmd.SetSpeed(None, None))
            measure(runner, 1.0, seed)  # warm-up
            idle += [measure(runner, span, seed)[0] for _ in range(IDLE_SPANS)]
            readers = Readers(console.port, 10)
            wait_until(lambda: len(console.panels) == 10, 30, "the readers to register")
            before = set(console.panels)
            stalled = stalled_client(console.port)
            wait_until(lambda: set(console.panels) - before, 30, "the stalled browser to register")
            (stalled_id,) = set(console.panels) - before
            flooder = Flooder(console)
            operator = Operator(console)
            wait_until(lambda: len(console.panels) == 13, 30, "every browser to register")
            readers.mark()
            operator.start()
            runner.submit(cmd.Run(None))
            began = time.perf_counter()
            next_span = next_sample = began
            while (now := time.perf_counter()) < began + 60.0 * minutes:
                if now >= next_sample:
                    rss.append((round(now - began, 1), round(rss_mb(), 1)))
                    next_sample += SAMPLE_S
                if now >= next_span:
                    loaded.append(measure(runner, span, seed)[0])
                    runner.submit(cmd.Run(None))
                    next_span += 60.0
                time.sleep(0.1)
            stalled_connected = stalled_id in console.panels
            operator.stop()
            flooded = flooder.finish()
            read = readers.finish()
            stalled.close()
            wait_until(lambda: len(console.panels) == 0, 30, "the browsers to leave")
            idle += [measure(runner, span, seed)[0] for _ in range(IDLE_SPANS)]
        finally:
            console.stop()
    idle_median, loaded_median = statistics.median(idle), statistics.median(loaded)
    slowdown = round(100.0 * (1.0 - loaded_median / idle_median), 1)
    growth = rss_growth_percent(rss, 60.0)
    latencies = sorted(operator.latencies)
    worst = max(latencies) if latencies else None
    return {
        "scenario": scenario,
        "config": str(config_path),
        "seed": seed,
        "minutes": minutes,
        "span_s": span,
        "load_average_1min": round(os.getloadavg()[0], 2),
        "steps_per_s": {
            "idle_median": round(idle_median, 1),
            "loaded_median": round(loaded_median, 1),
            "idle": [round(v, 1) for v in idle],
            "loaded": [round(v, 1) for v in loaded],
            "slowdown_percent": slowdown,
        },
        "operator": {
            "commands": len(latencies) + operator.missed + len(operator.wrong),
            "applied": len(latencies),
            "not_answered_in_10_s": operator.missed,
            "refused": operator.wrong[:5],
            "median_s": round(statistics.median(latencies), 3) if latencies else None,
            "p95_s": round(latencies[int(0.95 * (len(latencies) - 1))], 3) if latencies else None,
            "max_s": round(worst, 3) if worst is not None else None,
        },
        "rss_mb": {"samples": rss, "growth_after_first_minute_percent": growth},
        "watcher": {**flooded, "commands_that_reached_the_lab": sum(c not in (None, operator.panel.id) for c in from_browsers)},
        "reading_browsers_bytes_per_s": round(sum(read["bytes"]) / len(read["bytes"]) / read["seconds"]),
        "stalled_browser_still_connected": stalled_connected,
        "aims_met": {
            "steps_per_s": slowdown <= AIM_SLOWDOWN_PERCENT,
            "operator": worst is not None and worst <= AIM_OPERATOR_S and not operator.missed and not operator.wrong,
            "rss": growth is not None and growth < AIM_RSS_GROWTH_PERCENT,
        },
    }


def rss_growth_percent(rss: list[tuple[float, float]], after_s: float) -> float | None:
    """How much the resident memory grew from its first sample at ``after_s`` to its highest after it."""
    settled = [mb for at, mb in rss if at >= after_s]
    return round(100.0 * (max(settled) / settled[0] - 1.0), 1) if settled else None


class FailedPublishes(logging.Handler):
    """Counts the publishes the console logged as failed (and carried on after)."""

    def __init__(self):
        super().__init__(logging.ERROR)
        self.count = 0

    def emit(self, record: logging.LogRecord) -> None:
        self.count += "publish failed" in record.getMessage()


def views_fresh(console: Console, runner) -> bool:
    """The views show the lab's round as it is now: the publisher still publishes."""
    def shown() -> bool:
        return f"round {runner.snapshot().round}," in console.views.status.content

    deadline = time.monotonic() + 10
    while not shown() and time.monotonic() < deadline:
        time.sleep(0.1)
    return shown()


def demo_soak(config_path: str, scenario: str, minutes: float, seed: int, *, compare: bool, readers: int) -> dict:
    """A screen left on: the console as `pushlab serve --run --fast` makes it, read, never operated."""
    config = load_lab_config(config_path)
    rss, pace, finished, drawn = [], [], [], 0

    failed = FailedPublishes()
    logging.getLogger("pushlab.console").addHandler(failed)

    def minute(runner) -> None:
        snaps = runner.snapshots()
        pace.append(round(snaps[0].measured_steps_per_s, 1))
        finished.append([snap.rounds.finished for snap in snaps])
    with tempfile.TemporaryDirectory() as knowledge:
        options = dict(scenario_name=scenario, scenarios=tuple(known_scenarios()), seed=seed, knowledge_dir=Path(knowledge))
        runner = PairedRunner(config, load_scenario(scenario), **options) if compare else LabRunner(config, load_scenario(scenario), **options)
        console = Console(runner, host="127.0.0.1", port=0)
        runner.submit(cmd.SetSpeed(None, None))
        runner.submit(cmd.Run(None))
        console.start()
        try:
            watching = Readers(console.port, readers)
            wait_until(lambda: len(console.panels) == readers, 30, "the readers to register")
            watching.mark()
            began = time.perf_counter()
            next_minute = next_sample = began
            while (now := time.perf_counter()) < began + 60.0 * minutes:
                if now >= next_sample:
                    rss.append((round(now - began, 1), round(rss_mb(), 1)))
                    drawn = max(drawn, len(console.views.steps_chart.data[0]))
                    next_sample += SAMPLE_S
                if now >= next_minute:
                    minute(runner)
                    next_minute += 60.0
                time.sleep(0.1)
            minute(runner)
            read = watching.finish()
            still_running = runner.snapshot().running
            publishing = console._thread.is_alive() and views_fresh(console, runner)
        finally:
            console.stop()
    growth = rss_growth_percent(rss, DEMO_SETTLED_S)
    return {
        "demo": "compare" if compare else "one lab",
        "scenario": scenario,
        "config": str(config_path),
        "seed": seed,
        "minutes": minutes,
        "reading_browsers": readers,
        "load_average_1min": round(os.getloadavg()[0], 2),
        "rounds_finished": finished[-1] if finished else None,
        "rounds_finished_each_minute": finished,
        "most_rounds_drawn": drawn,
        "steps_per_s_each_minute": pace,
        "rss_mb": {"samples": rss, "growth_after_first_10_minutes_percent": growth},
        "reading_browsers_bytes_per_s": round(sum(read["bytes"]) / len(read["bytes"]) / read["seconds"]),
        "still_running": still_running,
        "still_publishing": publishing,
        "failed_publishes": failed.count,
        "aims_met": {
            "rss": growth is not None and growth < AIM_RSS_GROWTH_PERCENT,
            "rounds_drawn": drawn <= HISTORY_ROUNDS,
            "running": still_running and publishing,
        },
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--minutes", type=float, default=30.0)
    parser.add_argument("--span", type=float, default=10.0, help="seconds of each measured span")
    parser.add_argument("--config", default=str(DEFAULT_CONFIG))
    parser.add_argument("--scenario", default="paper-8b")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--demo", action="store_true", help="a screen left on: running as fast as it can, read, never operated")
    parser.add_argument("--compare", action="store_true", help="with --demo: compare mode's two labs")
    parser.add_argument("--readers", type=int, default=3, help="with --demo: how many browsers read it")
    parser.add_argument("--flood", type=int, help=argparse.SUPPRESS)  # the watcher's child process
    args = parser.parse_args()
    if args.flood is not None:
        flood(args.flood)
        return
    with contextlib.redirect_stdout(sys.stderr):  # viser's banner: stdout carries the JSON only
        if args.demo:
            result = demo_soak(args.config, args.scenario, args.minutes, args.seed, compare=args.compare, readers=args.readers)
        else:
            result = soak(args.config, args.scenario, args.minutes, args.span, args.seed)
    print(json.dumps(result, indent=2))


if __name__ == "__main__":
    main()
