"""The console end to end in a real headless Chromium (Debian's, driven by Playwright).

The console runs in this process, so a test can look at the physics directly; the browser
is checked by what it draws (pixels of the marker colours) and what it says. Software WebGL
draws a few frames a second here: every wait is on state, with a deadline.
"""

from __future__ import annotations

import math
import re
import shutil
import time
from pathlib import Path

import cv2
import numpy as np
import pytest

from pushlab.app.console import commands as cmd
from pushlab.app.console.compare import PairedRunner
from pushlab.app.console.server import CAMERA_FOV, Console, top_down_view
from pushlab.app.console.runner import LabRunner
from pushlab.app.console.scene import BOX, REMOVABLE_BLOCK, SCALE
from pushlab.robots.config import load_lab_config
from pushlab.robots.scenario import known_scenarios, load_scenario

playwright_api = pytest.importorskip("playwright.sync_api")
CHROMIUM = "/usr/bin/chromium"
FLAGS = [
    "--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
    "--disable-background-networking", "--disable-component-update", "--disable-sync",
]  # fmt: skip
VIEW = {"width": 1100, "height": 680}  # small: software WebGL pays for every pixel
TINY = Path(__file__).resolve().parents[3] / "assets" / "configs" / "tiny.yaml"
DEADLINE = 90.0  # s; software rendering is slow, but state arrives well within this

pytestmark = [
    pytest.mark.slow,
    pytest.mark.skipif(shutil.which("chromium") is None and not Path(CHROMIUM).exists(), reason="needs Debian's chromium"),
]


def wait_for(predicate, what: str, timeout: float = DEADLINE, explain=None):
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        value = predicate()
        if value:
            return value
        time.sleep(0.1)
    raise AssertionError(f"timed out waiting for {what}" + (f": {explain()}" if explain else ""))


def make_console(tmp_path: Path, token: str | None = None, host: str = "127.0.0.1", runner_class=LabRunner) -> Console:
    runner = runner_class(
        load_lab_config(TINY), load_scenario("open"), scenario_name="open", scenarios=tuple(known_scenarios()),
        seed=0, knowledge_dir=tmp_path / "knowledge",
    )  # fmt: skip
    console = Console(runner, host=host, port=0, token=token)
    console.start()
    return console


@pytest.fixture(scope="module")
def browser():
    with playwright_api.sync_playwright() as p:
        instance = p.chromium.launch(executable_path=CHROMIUM, args=FLAGS, headless=True)
        yield instance
        instance.close()


@pytest.fixture
def console(tmp_path):
    console = make_console(tmp_path)
    yield console
    console.stop()


@pytest.fixture
def contexts():
    """Browser contexts opened by a test, closed after it: an open page keeps rendering."""
    opened = []
    yield opened
    for context in opened:
        context.close()


def open_page(browser, contexts, console: Console, url: str | None = None, view: dict = VIEW):
    """A new browser (fresh profile) of size ``view`` on the console, once it has drawn the box where it is."""
    context = browser.new_context(viewport=view)
    contexts.append(context)
    context.set_default_timeout(DEADLINE * 1000)
    page = context.new_page()
    page.goto(url or console.url)
    # The scene's canvas (charts have canvases too, some hidden).
    page.wait_for_function("Array.from(document.querySelectorAll('canvas')).some(c => c.width > 400)", timeout=DEADLINE * 1000)
    wait_for(lambda: camera_fitted(console, len(contexts), view), "the browser's camera fitted to its window", explain=lambda: cameras(console))
    bx, by, _ = console.runner.snapshot().box
    wait_for(lambda: colour_near(page, *to_screen(console, bx, by, view), BOX), "the green box drawn where the box is")
    return page


def cameras(console: Console) -> str:
    out = []
    for c in console.server.get_clients().values():
        try:
            out.append(f"{c.camera.image_width}x{c.camera.image_height} at {c.camera.position} looking at {c.camera.look_at}")
        except AssertionError:
            out.append("no camera report yet")
    return "; ".join(out)


def camera_fitted(console: Console, browsers: int, view: dict = VIEW) -> bool:
    """Every connected browser (``browsers`` of them) reports the top-down camera fitted to ``view``."""
    look_at, position = top_down_view(console._extent(), view["width"], view["height"])
    clients = list(console.server.get_clients().values())
    if len(clients) < browsers:
        return False
    try:
        return all(np.allclose(c.camera.position, position, atol=1e-3) and np.allclose(c.camera.look_at, look_at, atol=1e-3) for c in clients)
    except AssertionError:  # a browser that has not reported its camera yet
        return False


def to_screen(console: Console, x: float, y: float, view: dict = VIEW) -> tuple[float, float]:
    """Where world point (x, y) appears in a page of size ``view`` (the console fits each browser's
    top-down camera to its window)."""
    look_at, position = top_down_view(console._extent(), view["width"], view["height"])
    cx, cy = look_at[0] / SCALE, look_at[1] / SCALE
    visible = 2 * position[2] * math.tan(CAMERA_FOV / 2) / SCALE  # world units across the view's height
    k = view["height"] / visible
    return view["width"] / 2 + (x - cx) * k, view["height"] / 2 - (y - cy) * k


def colour_near(page, x: float, y: float, rgb, radius: int = 4, tolerance: int = 60) -> bool:
    """True when the pixels around (x, y) are close to ``rgb`` (lighting shades it a little)."""
    png = page.screenshot(clip={"x": x - radius, "y": y - radius, "width": 2 * radius, "height": 2 * radius})
    image = cv2.imdecode(np.frombuffer(png, np.uint8), cv2.IMREAD_COLOR)[..., ::-1].astype(int)
    return bool(np.abs(image.reshape(-1, 3).mean(axis=0) - np.array(rgb)).max() < tolerance)


FREE_SPOT = (560.0, 420.0)  # a floor point in view, away from the box, the robots and the goal


def test_page_shows_the_scene_and_run_pause_work(browser, contexts, console):
    page = open_page(browser, contexts, console)
    wait_for(lambda: page.get_by_text("round 0, step 0,").count() > 0, "the round / step / reward status")
    for name in ("/world/box", "/world/goal", "/world/robots/r1", "/world/robots/r2"):
        assert name in console.server.scene._handle_from_node_name
    page.get_by_role("button", name="Run").click()
    wait_for(lambda: console.runner.snapshot().step >= 3, "steps after Run")
    page.get_by_role("button", name="Pause").click()
    wait_for(lambda: not console.runner.snapshot().running, "the runner paused")
    paused_at = console.runner.snapshot().step
    console.runner.submit(cmd.SetSpeed(None, 50.0))  # a command round trip: the runner's loop went round
    wait_for(lambda: console.runner.snapshot().steps_per_s == 50.0, "the runner's loop")
    assert console.runner.snapshot().step == paused_at
    wait_for(lambda: page.get_by_text(f"round 0, step {paused_at},").count() > 0, "the status at the paused step")


def test_click_drops_an_obstacle_that_physics_and_every_browser_see(browser, contexts, console):
    first = open_page(browser, contexts, console)
    second = open_page(browser, contexts, console)
    x, y = FREE_SPOT
    sx, sy = to_screen(console, x, y)
    world = console.runner.live.lab.plant.world
    wait_for(lambda: len(console.panels) == 2, "both browsers connected")
    first.mouse.click(sx, sy)
    dropped = wait_for(lambda: world.obstacles(), "the obstacle in the world")
    (obstacle,) = dropped
    assert obstacle.kind == "removable" and obstacle.shape == "square"
    assert math.dist((obstacle.x, obstacle.y), (x, y)) < 8.0  # where the operator clicked
    body = world._obstacles[obstacle.id].body
    assert body in world.space.bodies  # in the pymunk space: it is physics now
    wait_for(lambda: f"/world/obstacles/{obstacle.id}" in console.server.scene._handle_from_node_name, "the obstacle's scene node")
    for page in (first, second):
        wait_for(lambda page=page: colour_near(page, sx, sy, REMOVABLE_BLOCK), "the orange block drawn in both browsers")
    # A click on it removes it, for everyone.
    second.mouse.click(sx, sy)
    wait_for(lambda: not world.obstacles(), "the obstacle removed")
    wait_for(lambda: f"/world/obstacles/{obstacle.id}" not in console.server.scene._handle_from_node_name, "its node removed")
    wait_for(lambda: not colour_near(first, sx, sy, REMOVABLE_BLOCK), "the block gone from the other browser")


def test_refused_drops_show_the_reason_and_change_nothing(browser, contexts, console):
    page = open_page(browser, contexts, console)
    wait_for(lambda: len(console.panels) == 1, "the browser connected")
    software = page.locator(".mantine-Notification-root", has_text="Software WebGL")  # viser's, here only
    if software.count():
        software.get_by_role("button").click()
    world = console.runner.live.lab.plant.world
    bx, by, _ = console.runner.snapshot().box
    page.mouse.click(*to_screen(console, bx, by))
    wait_for(lambda: page.get_by_text("it would overlap the box").count() > 0, "the reason shown")
    left_of_arena = to_screen(console, -8, 350)
    page.mouse.click(*left_of_arena)
    wait_for(lambda: page.get_by_text("outside the arena").count() > 0, "the reason shown")
    assert world.obstacles() == ()
    # The notifications sit in a band above the arena, not over it.
    arena_top = to_screen(console, 0.0, console.runner.snapshot().arena[1])[1]
    notices = page.locator(".mantine-Notification-root")
    wait_for(lambda: notices.count() == 1, "one notification: the last replaces the one before", explain=notices.all_text_contents)
    box = notices.first.bounding_box()
    assert "outside the arena" in notices.first.text_content() and box["y"] + box["height"] <= arena_top, (box, arena_top)


def test_viewer_without_the_token_cannot_change_anything(browser, contexts, tmp_path):
    console = make_console(tmp_path, token="letmein", host="0.0.0.0")
    try:
        url = f"http://127.0.0.1:{console.port}"
        page = open_page(browser, contexts, console, url)
        wait_for(lambda: len(console.panels) == 1, "the browser connected")
        run = page.get_by_role("button", name="Run", exact=True)
        unlock = page.get_by_role("button", name="Unlock controls")
        unlock.wait_for(timeout=DEADLINE * 1000)
        assert not run.is_visible()  # a watcher has no run buttons
        page.get_by_text("Setup", exact=True).click()
        seed_button = page.get_by_role("button", name="Restart with this seed")
        assert seed_button.is_disabled()
        page.mouse.click(*to_screen(console, *FREE_SPOT))
        wait_for(lambda: page.get_by_text("Watching only").count() > 0, "the watcher told why")
        assert console.runner.live.lab.plant.world.obstacles() == ()
        assert not console.runner.snapshot().running
        # A watcher that forges a click on a control gets nothing either: the server checks.
        panel = next(iter(console.panels.values()))
        panel._on_run_button("Run")
        assert not console.runner.snapshot().running
        # A wrong token is refused; the right one lets the same browser operate.
        page.get_by_role("textbox").first.fill("guess")
        unlock.click()
        wait_for(lambda: page.get_by_text("Wrong token").count() > 0, "the wrong token refused")
        assert seed_button.is_disabled()
        page.get_by_role("textbox").first.fill("letmein")
        unlock.click()
        wait_for(lambda: run.is_visible(), "the controls unlocked")
        run.click()
        wait_for(lambda: console.runner.snapshot().running, "the run started by the operator")
    finally:
        console.stop()


def test_share_url_cannot_be_requested(console):
    from viser import _messages

    assert _messages.ShareUrlRequest not in console.server._websock_server._incoming_handlers


def test_rounds_tab_counts_rounds_and_the_fields_show_the_values_in_force(browser, contexts, console):
    page = open_page(browser, contexts, console)
    page.get_by_role("tab", name="Rounds").click()
    wait_for(lambda: page.get_by_text("No round finished yet").count() > 0, "the Rounds tab saying no round has finished")
    console.runner.submit(cmd.SetSpeed(None, None))
    console.runner.submit(cmd.Run(None))
    wait_for(lambda: console.runner.snapshot().round >= 2, "two finished rounds")
    wait_for(lambda: page.get_by_text(re.compile(r"^\d+ rounds finished")).count() > 0, "the count of finished rounds")
    (panel,) = console.panels.values()
    assert panel.fastest.value is True and panel.speed.disabled is True  # no pace to set at full speed
    console.runner.submit(cmd.Pause(None))
    wait_for(lambda: not console.runner.snapshot().running, "the runner paused")
    tau = round(console.runner.snapshot().tau, 3)
    assert tau < 0.99  # it has fallen since the first step
    wait_for(lambda: panel.tau.value == tau, "the tau field at the value in force", explain=lambda: f"{panel.tau.value} != {tau}")
    page.get_by_text("Parameters", exact=True).click()
    shown = lambda: page.evaluate("Array.from(document.querySelectorAll('input')).map(i => i.value)")  # noqa: E731
    wait_for(lambda: f"{tau:g}" in shown(), f"tau {tau:g} in the browser's field", explain=shown)


def test_a_dropped_obstacle_stays_in_the_next_round_and_the_floor_saves_as_a_scenario(browser, contexts, console, tmp_path):
    page = open_page(browser, contexts, console)
    wait_for(lambda: len(console.panels) == 1, "the browser connected")
    x, y = FREE_SPOT
    sx, sy = to_screen(console, x, y)
    page.mouse.click(sx, sy)
    wait_for(lambda: console.runner.live.lab.plant.world.obstacles(), "the obstacle in the world")
    page.get_by_role("button", name="Reset round").click()
    wait_for(lambda: page.get_by_text("restarted").count() > 0, "the round restarted")
    (kept,) = console.runner.live.lab.plant.world.obstacles()  # the new round's world: the block is in it
    assert kept.kind == "removable" and math.dist((kept.x, kept.y), (x, y)) < 8.0
    wait_for(lambda: colour_near(page, sx, sy, REMOVABLE_BLOCK), "the block drawn in the new round")
    page.get_by_text("Obstacles", exact=True).click()
    # Clicked in the page: the folder opens with an animation that software WebGL slows to a
    # crawl, and a pointer click aimed while it moves lands beside the button (2 runs in 12).
    page.get_by_role("button", name="Save this floor as a scenario").evaluate("button => button.click()")
    saved = tmp_path / "knowledge" / "floor.yaml"
    wait_for(
        saved.is_file, "the scenario file",
        explain=lambda: f"in the folder: {sorted(p.name for p in saved.parent.glob('*'))}; replies: {[r.text for r in console.runner.replies]}",
    )  # fmt: skip
    assert len(load_scenario(str(saved)).obstacles) == 1
    wait_for(lambda: str(saved) in console.panels[next(iter(console.panels))].scenario.options, "the floor in the scenario menu")


def test_the_legend_and_the_exports(browser, contexts, console):
    page = open_page(browser, contexts, console)
    assert page.get_by_text("What you see").count() > 0 and page.get_by_text("a removable block: a robot can sweep it away").count() > 0
    page.get_by_text("Knowledge base", exact=True).first.click()  # the folder (the legend names it too): its menu starts with the demos
    shown = lambda: page.evaluate("Array.from(document.querySelectorAll('input')).map(i => i.value)")  # noqa: E731
    wait_for(lambda: "paper-8b-sequential" in shown(), "the first demo in the knowledge-base menu", explain=shown)
    assert next(iter(console.panels.values())).kb_choice.options == ("paper-8b-sequential", "paper-8b-single")
    step_until_round(console, 1)
    page.get_by_text("Export", exact=True).click()
    with page.expect_download(timeout=DEADLINE * 1000) as download:
        page.get_by_role("button", name="Rounds (CSV)").click()
    lines = Path(download.value.path()).read_text().splitlines()
    assert download.value.suggested_filename == "rounds.csv"
    assert lines[0] == "round,steps,total_reward,reward_per_step,started_untrained"
    assert [int(line.split(",")[1]) for line in lines[1:]] == list(console.runner.live.rounds.so_far.steps)[: len(lines) - 1] and len(lines) >= 2
    with page.expect_download(timeout=DEADLINE * 1000) as download:
        page.get_by_role("button", name="Scene (PNG)").click()
    image = cv2.imread(download.value.path(), cv2.IMREAD_COLOR)
    assert download.value.suggested_filename == "scene.png" and image.shape[:2] == (VIEW["height"], VIEW["width"])
    green = np.all(np.abs(image[..., ::-1].astype(int) - np.array(BOX)) < 60, axis=-1)
    assert green.sum() > 200  # the box is in the picture


def test_q_tables_name_their_actions_and_tell_q_and_p_on_hover(browser, contexts, console):
    page = open_page(browser, contexts, console)
    page.get_by_role("tab", name="Q tables").click()
    for _ in range(3):
        console.runner.submit(cmd.SingleStep(None))
    wait_for(lambda: console.runner.snapshot().step >= 2, "three steps (the third is recorded when the next begins)")
    plots = page.locator(".js-plotly-plot")
    wait_for(lambda: plots.count() == 2 and plots.nth(1).locator(".xtick").count() > 0, "robot 1's and robot 2's tables drawn")
    names = console.runner.snapshot().actions
    ticks = plots.nth(1).locator(".xtick text").all_text_contents()
    assert ticks == list(names), ticks  # robot 2's columns: its actions, by name
    rows = plots.nth(1).locator(".ytick text").all_text_contents()
    assert rows[::-1] == list(names), rows  # rows: robot 1's, the first at the top (drawn from the bottom up)
    assert plots.nth(0).locator(".colorbar").count() == 1 and plots.nth(1).locator(".colorbar").count() == 1
    view = console.runner.snapshot().q[1]
    row, column = view.chosen
    plots.nth(1).scroll_into_view_if_needed()
    heat = plots.nth(1).locator(".nsewdrag").first.bounding_box()  # the heatmap's plot area
    cell_w, cell_h = heat["width"] / len(names), heat["height"] / len(names)
    page.mouse.move(heat["x"] + (column + 0.5) * cell_w, heat["y"] + (row + 0.5) * cell_h)
    hover = wait_for(lambda: page.locator(".hovertext").all_text_contents(), "the hover text")
    text = " ".join(hover)
    page.screenshot(path="/tmp/hover.png")
    assert f"{names[row]}" in text and f"{names[column]}" in text and "Q = " in text, text
    assert f"= {view.probabilities[row, column]:.3f}" in text, text


def test_compare_mode_shows_two_labs_and_drops_in_both(browser, contexts, tmp_path):
    console = make_console(tmp_path, runner_class=PairedRunner)
    try:
        page = open_page(browser, contexts, console)  # the first lab's box drawn
        first, second = console.runner.snapshots()
        offset = console._compare_offset()
        bx, by, _ = second.box
        wait_for(lambda: colour_near(page, *to_screen(console, bx + offset, by), BOX), "the second lab's box, right of the first")
        for name in ("/world/box", "/compare/world/box", "/compare/world/robots/r1"):
            assert name in console.server.scene._handle_from_node_name
        x, y = FREE_SPOT
        sx, sy = to_screen(console, x + offset, y)  # a click on the second arena
        page.mouse.click(sx, sy)
        labs = (console.runner.live.first, console.runner.live.partner)
        wait_for(lambda: all(lab.lab.plant.world.obstacles() for lab in labs), "the block in both labs")
        for lab in labs:
            (block,) = lab.lab.plant.world.obstacles()
            assert math.dist((block.x, block.y), (x, y)) < 8.0
        for at in (to_screen(console, x, y), (sx, sy)):
            wait_for(lambda at=at: colour_near(page, *at, REMOVABLE_BLOCK), "the block drawn in both arenas")
        console.runner.submit(cmd.SetSpeed(None, None))
        console.runner.submit(cmd.Run(None))
        wait_for(lambda: min(snap.round for snap in console.runner.snapshots()) >= 1, "a round finished in both labs")
        console.runner.submit(cmd.Pause(None))
        page.get_by_role("tab", name="Rounds").click()
        verdict = re.compile(r"^Over the first (\d+ rounds|round) of each: sequential \d+, single \d+ steps per round; sequential \d+ % (shorter|longer)")
        wait_for(lambda: page.get_by_text(verdict).count() > 0, "the verdict above the compared rounds")
        wait_for(lambda: page.get_by_text(re.compile(r"^Compare mode: both labs on the same scenario")).count() > 0, "the compared rounds' caption")
        chart = console.views.steps_chart
        assert [s["label"] for s in chart.series[1:]] == [
            "sequential: steps", "sequential: mean of the last 10", "single: steps", "single: mean of the last 10",
        ]  # fmt: skip
        n = len(chart.data[0])
        assert n >= 1 and list(chart.data[1]) == list(console.runner.live.first.rounds.so_far.steps)[:n] and list(chart.data[3]) == list(console.runner.live.partner.rounds.so_far.steps)[:n]
    finally:
        console.stop()


def step_until_round(console: Console, rounds: int) -> None:
    """Run the lab at full speed until ``rounds`` rounds have finished, then pause it."""
    console.runner.submit(cmd.SetSpeed(None, None))
    console.runner.submit(cmd.Run(None))
    wait_for(lambda: console.runner.snapshot().round >= rounds, f"{rounds} finished rounds")
    console.runner.submit(cmd.Pause(None))
    wait_for(lambda: not console.runner.snapshot().running, "the runner paused")


def test_the_learning_views_are_in_sight_at_1280_by_800(browser, contexts, console):
    context = browser.new_context(viewport={"width": 1280, "height": 800})
    contexts.append(context)
    page = context.new_page()
    page.goto(console.url)
    tab = page.get_by_role("tab", name="Q tables")
    tab.wait_for(timeout=DEADLINE * 1000)
    tab.click()
    image = page.get_by_text("Q in state").first
    image.wait_for(timeout=DEADLINE * 1000)
    box = image.bounding_box()
    assert box is not None and box["y"] + box["height"] < 800 - 150, box  # with room for the tables below it
    assert page.get_by_role("button", name="Run", exact=True).bounding_box()["y"] < 200  # the controls too
    assert page.locator('a[title="About Viser"]').count() == 0  # no 3-D axes logo on a floor plan


def test_the_record_button_records_until_it_is_pressed_again(browser, contexts, console):
    page = open_page(browser, contexts, console)
    page.get_by_role("button", name="Record", exact=True).click()
    wait_for(lambda: console.runner.live.recording is not None, "recording on")
    console.runner.submit(cmd.Run(None))
    stop = page.get_by_role("button", name=re.compile(r"Stop recording \(\d+ steps\)"))
    wait_for(lambda: stop.count() > 0 and console.runner.snapshot().recording >= 5, "the button counting the steps recorded")
    stop.click()
    wait_for(lambda: console.runner.live.recording is None, "recording off")
    saved = console.runner.live.recordings.last.split(" (")[0]
    assert Path(saved).is_file() and Path(saved).name == "recording-1.npz"
    wait_for(lambda: page.get_by_text("Last recording:").count() > 0, "where it went, shown")


def replay_console(tmp_path) -> Console:
    """A started console replaying two rounds of the tiny config on the open floor, recorded here."""
    from pushlab.app.console.replay import Recording, ReplayRunner, replay_panel
    from pushlab.core.files import write_atomically
    from pushlab.robots.injection import InjectionLog
    from pushlab.robots.recording import Recorder
    from pushlab.robots.rounds import RoundsPlan, run_rounds

    recorder, path = Recorder(), tmp_path / "r.npz"
    run_rounds(RoundsPlan(load_lab_config(TINY), load_scenario("open"), rounds=2, seed=0, recorder=recorder))
    write_atomically({path: recorder.content({"what_ran": {"algorithm": "sequential"}, "config": _plain(TINY), "scenario": _plain("open")}, InjectionLog())})
    console = Console(ReplayRunner(Recording(path)), port=0, make_panel=replay_panel)
    console.start()
    return console


def test_a_replay_plays_steps_seeks_and_stays_read_only(browser, contexts, tmp_path):
    console = replay_console(tmp_path)
    try:
        page = open_page(browser, contexts, console)  # the box where the first step left it
        page.get_by_role("button", name="Step", exact=True).click()
        wait_for(lambda: page.get_by_text("(step 1 of 0-").count() > 0, "the status at the next step")
        page.get_by_role("button", name="Play").click()
        wait_for(lambda: console.runner.snapshot().replay_row >= 5, "steps played")
        page.get_by_role("button", name="Pause").click()
        wait_for(lambda: not console.runner.snapshot().running, "paused")
        boxes = console.runner.recording.arrays["box"]
        far = int(np.argmax(np.hypot(boxes[:, 0] - boxes[0, 0], boxes[:, 1] - boxes[0, 1])))
        console.runner.submit(cmd.Seek(None, far))
        bx, by = float(boxes[far][0]), float(boxes[far][1])
        assert math.dist(boxes[far][:2], boxes[0][:2]) > 40
        wait_for(lambda: colour_near(page, *to_screen(console, bx, by), BOX), "the box drawn where that step left it")
        page.mouse.click(*to_screen(console, *FREE_SPOT))
        wait_for(lambda: page.get_by_text("A replay shows the floor as it was recorded").count() > 0, "the click refused")
        page.get_by_role("tab", name="Q tables").click()
        wait_for(lambda: page.locator(".js-plotly-plot").count() >= 2, "the two robots' Q tables")
    finally:
        console.stop()


def _plain(config_or_scenario) -> dict:
    """A recording header's config (a config file) or scenario (by name), as plain data."""
    from pushlab.app.config import load_app_config
    from pushlab.core.schema import to_plain

    return to_plain(load_app_config(config_or_scenario) if isinstance(config_or_scenario, Path) else load_scenario(config_or_scenario))
