"""Screenshots of every tab of the console, live, in compare mode and in a replay, at the two
window sizes a class has (1280 x 800 and 1024 x 768), into one folder.

    .venv/bin/python scripts/screenshots.py [--out docs/screenshots] [--rounds N]

Needs Playwright and Debian's chromium (`bash scripts/test` installs them). Each console is a
real one on 127.0.0.1, on a free port: live, the ready-trained sequential demo on paper-8b,
after N rounds as fast as possible and a block dropped ahead of the box; compare mode from the
demos' pair after N rounds of both labs; a replay of three rounds of the demo that this script
records with `pushlab run --record`, in the middle of its last round. The tabs are the page's own, read from it
(a tab added to the console is photographed too). Files are named
`<live|compare|replay>-<width>x<height>-<tab>.png`, e.g. `live-1280x800-rounds.png`. Every wait
is on state (rounds finished, the box drawn where it is, the tab's tables or charts drawn),
each within DEADLINE seconds: a console that does not get there is a one-line error.
"""

from __future__ import annotations

import argparse
import contextlib
import io
import math
import re
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable
from pathlib import Path

import cv2
import numpy as np
from playwright.sync_api import sync_playwright

from pushlab.app.console import commands as cmd
from pushlab.app.console.compare import PairedRunner
from pushlab.app.console.replay import Recording, ReplayRunner, replay_panel
from pushlab.app.console.runner import LabRunner
from pushlab.app.console.scene import BOX, SCALE
from pushlab.app.console.server import CAMERA_FOV, Console, top_down_view
from pushlab.core.knowledge import knowledge_path
from pushlab.robots.config import DEFAULT_CONFIG, load_lab_config
from pushlab.robots.scenario import known_scenarios, load_scenario

SIZES = ((1280, 800), (1024, 768))
CHROMIUM = "/usr/bin/chromium"
FLAGS = [
    "--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
    "--disable-background-networking", "--disable-component-update", "--disable-sync",
]  # fmt: skip
DEADLINE = 120.0  # s per wait: software WebGL draws a few frames a second
ROUNDS_DEADLINE = 20 * DEADLINE  # s for the rounds run first (a round of paper-8b: seconds to a minute)
BLOCK = (330.0, 250.0, 25.0)  # x, y, side: a removable block ahead of the box on paper-8b
DEMO = "paper-8b-sequential"
REPLAY_ROUNDS = 3  # the recording's: its Rounds tab, in the last, shows the two before


class NotThere(RuntimeError):
    """A console or page that did not reach the state waited for in time."""


def wait_for(predicate: Callable[[], object], what: str, timeout: float = DEADLINE):
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        value = predicate()
        if value:
            return value
        time.sleep(0.2)
    raise NotThere(f"timed out after {timeout:.0f} s waiting for {what}")


def start(runner, **options) -> Console:
    with contextlib.redirect_stdout(io.StringIO()):
        console = Console(runner, host="127.0.0.1", port=0, **options)
    console.start()
    return console


def run_rounds(console: Console, rounds: int) -> None:
    """Run the console's lab(s) as fast as possible until each has finished ``rounds`` rounds,
    drop the block, let it take a few steps, and pause."""
    runner = console.runner
    runner.submit(cmd.SetSpeed(None, None))
    runner.submit(cmd.Run(None))
    wait_for(lambda: min(s.round for s in runner.snapshots()) >= rounds, f"{rounds} finished rounds", timeout=ROUNDS_DEADLINE)
    runner.submit(cmd.AddObstacle(None, "removable", *BLOCK))
    dropped_at = runner.snapshot().step
    wait_for(lambda: runner.snapshot().step >= dropped_at + 20 or runner.snapshot().round > rounds, "steps with the block in view")
    runner.submit(cmd.Pause(None))
    wait_for(lambda: not runner.snapshot().running, "the lab paused")


def box_drawn(page, console: Console, width: int, height: int) -> bool:
    """Is the box drawn green where it is (the console fits each browser's camera to its window)?"""
    look_at, position = top_down_view(console._extent(), width, height)
    bx, by, _ = console.runner.snapshot().box
    k = height / (2 * position[2] * math.tan(CAMERA_FOV / 2) / SCALE)  # pixels per world unit
    x, y = width / 2 + (bx - look_at[0] / SCALE) * k, height / 2 - (by - look_at[1] / SCALE) * k
    png = page.screenshot(clip={"x": x - 3, "y": y - 3, "width": 6, "height": 6})
    pixels = cv2.imdecode(np.frombuffer(png, np.uint8), cv2.IMREAD_COLOR)[..., ::-1].reshape(-1, 3)
    return bool(np.abs(pixels.mean(axis=0) - np.array(BOX)).max() < 60)


# What a tab shows once it is drawn: its Plotly tables have their names, its charts their
# axes, its images their pixels (a hidden tab's are drawn at size 0, so only the shown tab's
# count); ``plots`` and ``charts``: how many of each it must show at least.
TAB_DRAWN = """([plots, charts]) => {
    const shown = selector => Array.from(document.querySelectorAll(selector)).filter(e => e.offsetHeight > 0 && e.offsetWidth > 0);
    const tables = shown('.js-plotly-plot'), lines = shown('.uplot'), images = shown('img');
    return tables.length >= plots && lines.length >= charts && tables.every(p => p.querySelector('.xtick text'))
        && lines.every(c => c.querySelector('.u-axis')) && images.every(i => i.complete && i.naturalWidth > 0);
}"""
# The tabs whose views must be there before the picture: (Plotly tables, uPlot charts).
MUST_SHOW = {"Q tables": (1, 0), "Rounds": (0, 2)}
FRAMES = "() => new Promise(done => requestAnimationFrame(() => requestAnimationFrame(() => done(true))))"


def photograph(console: Console, mode: str, out: Path, browser) -> list[Path]:
    """Every tab of the page at each size, as ``out/<mode>-<w>x<h>-<tab>.png``."""
    saved = []
    for width, height in SIZES:
        context = browser.new_context(viewport={"width": width, "height": height})
        try:
            page = context.new_page()
            page.set_default_timeout(DEADLINE * 1000)
            page.goto(console.url)
            page.get_by_role("tab").first.wait_for()
            wait_for(lambda: box_drawn(page, console, width, height), "the box drawn where it is")
            software = page.locator(".mantine-Notification-root", has_text="Software WebGL")  # headless chromium's, not a student's
            if software.count():
                software.get_by_role("button").click()
                wait_for(lambda: software.count() == 0, "the WebGL notice closed")
            for tab in page.get_by_role("tab").all_text_contents():
                page.get_by_role("tab", name=tab, exact=True).click()
                plots, charts = MUST_SHOW.get(tab, (0, 0))
                wait_for(lambda: page.evaluate(TAB_DRAWN, [plots, charts]), f"the {tab} tab drawn")
                page.evaluate(FRAMES)
                path = out / f"{mode}-{width}x{height}-{re.sub(r'[^a-z0-9]+', '-', tab.lower()).strip('-')}.png"
                page.screenshot(path=str(path))
                shrink(path)
                saved.append(path)
                print(path, flush=True)
        finally:
            context.close()
    return saved


def shrink(path: Path) -> None:
    """Rewrite ``path`` with the strongest PNG compression (the same pixels, a smaller file)."""
    image = cv2.imread(str(path), cv2.IMREAD_COLOR)
    cv2.imwrite(str(path), image, [cv2.IMWRITE_PNG_COMPRESSION, 9])


def record_rounds(folder: Path) -> Path:
    """REPLAY_ROUNDS rounds of the sequential demo on paper-8b, recorded by ``pushlab run --record``."""
    recording = folder / "demo-rounds.npz"
    command = [
        sys.executable, "-m", "pushlab", "run", "--kb", DEMO, "--scenario", "paper-8b", "--rounds", str(REPLAY_ROUNDS), "--seed", "1",
        "--record", str(recording), "--out", str(folder / "run"),
    ]  # fmt: skip
    try:
        done = subprocess.run(command, capture_output=True, text=True, timeout=ROUNDS_DEADLINE)
    except subprocess.TimeoutExpired:
        raise NotThere(f"pushlab run --record took over {ROUNDS_DEADLINE:.0f} s") from None
    if done.returncode != 0:
        said = done.stderr.strip().splitlines()
        raise NotThere(f"pushlab run --record failed: {said[-1] if said else f'exit status {done.returncode}'}")
    return recording


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", default="docs/screenshots", help="the folder for the PNGs (default: docs/screenshots)")
    parser.add_argument("--rounds", type=int, default=5, help="rounds the live and compare consoles run first (default: 5)")
    args = parser.parse_args()
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    config, scenario = load_lab_config(DEFAULT_CONFIG), load_scenario("paper-8b")
    with tempfile.TemporaryDirectory(prefix="pushlab-screenshots-") as scratch, sync_playwright() as playwright:
        options = {"scenario_name": "paper-8b", "scenarios": tuple(known_scenarios()), "seed": 0, "knowledge_dir": Path(scratch) / "knowledge"}
        browser = playwright.chromium.launch(executable_path=CHROMIUM, args=FLAGS, headless=True)
        try:
            for mode, runner_class in (("live", LabRunner), ("compare", PairedRunner)):
                console = start(runner_class(config, scenario, knowledge=knowledge_path(DEMO), **options))
                try:
                    run_rounds(console, args.rounds)
                    photograph(console, mode, out, browser)
                finally:
                    console.stop()
            runner = ReplayRunner(Recording(record_rounds(Path(scratch))))
            console = start(runner, make_panel=replay_panel)
            try:
                row = runner.recording.rows * (2 * REPLAY_ROUNDS - 1) // (2 * REPLAY_ROUNDS)  # about the middle of the last round
                runner.submit(cmd.Seek(None, row))
                wait_for(lambda: runner.snapshot().replay_row == row, "the replay in its last round")
                photograph(console, "replay", out, browser)
            finally:
                console.stop()
        except NotThere as error:
            print(f"screenshots: {error}", file=sys.stderr)
            return 1
        finally:
            browser.close()
    return 0


if __name__ == "__main__":
    sys.exit(main())
