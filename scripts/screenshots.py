"""Screenshots of the console at 1280 x 800, one per tab, into docs/ (shown in the README).

    .venv/bin/python scripts/screenshots.py [--rounds N] [--out docs]

Starts a console on paper-8b with the shipped config, runs N rounds as fast as possible,
drops a block ahead of the box, pauses, and photographs each tab in Debian's chromium. Then
compare mode from the ready-trained demos, after N rounds of the single lab, its Rounds tab.
Then a replay: a round of the sequential demo recorded, and played back to its middle.
"""

from __future__ import annotations

import argparse
import contextlib
import io
import time
from pathlib import Path

from playwright.sync_api import sync_playwright

from pushlab.app.console import commands as cmd
from pushlab.app.console.compare import PairedRunner
from pushlab.app.console.replay import Recording, ReplayRunner, replay_panel
from pushlab.app.console.runner import LabRunner
from pushlab.app.console.server import Console
from pushlab.core.files import write_atomically
from pushlab.core.knowledge import knowledge_path
from pushlab.core.schema import to_plain
from pushlab.robots.config import DEFAULT_CONFIG, load_lab_config
from pushlab.robots.injection import InjectionLog
from pushlab.robots.recording import Recorder
from pushlab.robots.rounds import RoundsPlan, run_rounds
from pushlab.robots.scenario import known_scenarios, load_scenario

TABS = ("Legend", "Q tables", "GA", "Rounds", "Agents")
FLAGS = [
    "--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
    "--disable-background-networking", "--disable-component-update", "--disable-sync",
]  # fmt: skip
BLOCK = (330.0, 250.0, 25.0)  # ahead of the box


def photograph(runner: LabRunner, rounds: int, shots: dict[str, str]) -> None:
    """Run ``runner`` in a console until its slowest lab has finished ``rounds`` rounds, drop
    the block, pause, and save a picture of each tab of ``shots`` (tab: file)."""
    with contextlib.redirect_stdout(io.StringIO()):
        console = Console(runner, host="127.0.0.1", port=0)
    console.start()
    try:
        runner.submit(cmd.SetSpeed(None, None))
        runner.submit(cmd.Run(None))
        while min(snap.round for snap in runner.snapshots()) < rounds:
            time.sleep(0.5)
        runner.submit(cmd.AddObstacle(None, "removable", *BLOCK))
        time.sleep(3.0)  # a few steps with the block in view
        runner.submit(cmd.Pause(None))
        shoot(console.url, shots)
    finally:
        console.stop()


def shoot(url: str, shots: dict[str, str]) -> None:
    """Save a picture of each tab of ``shots`` (tab: file) of the console at ``url``."""
    with sync_playwright() as p:
        browser = p.chromium.launch(executable_path="/usr/bin/chromium", args=FLAGS, headless=True)
        page = browser.new_page(viewport={"width": 1280, "height": 800})
        page.goto(url)
        for tab, name in shots.items():
            page.get_by_role("tab", name=tab).click(timeout=90_000)
            if tab == "Q tables":  # plotly.js arrives once, then draws the tables
                page.wait_for_selector(".js-plotly-plot .xtick text", state="attached", timeout=90_000)
            time.sleep(4.0)  # software WebGL draws a few frames a second
            page.screenshot(path=name)
            print(name)
        browser.close()


def photograph_replay(config, scenario, name: str) -> None:
    """Record a round of the sequential demo, replay it, and photograph its middle (Q tables)."""
    recorder, path = Recorder(), Path("/tmp/pushlab-screenshots/replay.npz")
    path.parent.mkdir(parents=True, exist_ok=True)
    run_rounds(RoundsPlan(config, scenario, rounds=1, seed=1, knowledge=knowledge_path("paper-8b-sequential"), recorder=recorder))
    header = {"what_ran": {"algorithm": "sequential", "seed": 1}, "config": to_plain(config), "scenario": to_plain(scenario)}
    write_atomically({path: recorder.content(header, InjectionLog())})
    runner = ReplayRunner(Recording(path))
    with contextlib.redirect_stdout(io.StringIO()):
        console = Console(runner, host="127.0.0.1", port=0, make_panel=replay_panel)
    console.start()
    try:
        runner.submit(cmd.Seek(None, runner.recording.rows // 2))
        shoot(console.url, {"Q tables": name})
    finally:
        console.stop()


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--rounds", type=int, default=3)
    parser.add_argument("--out", default="docs")
    args = parser.parse_args()
    out = Path(args.out)
    config, scenario = load_lab_config(DEFAULT_CONFIG), load_scenario("paper-8b")
    options = {"scenario_name": "paper-8b", "scenarios": tuple(known_scenarios()), "seed": 0, "knowledge_dir": Path("/tmp/pushlab-screenshots")}
    photograph(LabRunner(config, scenario, **options), args.rounds, {tab: str(out / f"console-{tab.lower().replace(' ', '-')}.png") for tab in TABS})
    compare = PairedRunner(config, scenario, knowledge=knowledge_path("paper-8b-sequential"), **options)
    photograph(compare, args.rounds, {"Rounds": str(out / "console-compare.png")})
    photograph_replay(config, scenario, str(out / "console-replay.png"))


if __name__ == "__main__":
    main()
