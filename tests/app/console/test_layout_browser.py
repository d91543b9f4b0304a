"""The page's layout in a real headless Chromium at the two window sizes a class has, 1280 x 800
and 1024 x 768: each learning view a tab shows lies inside the window and inside the panel's
visible part, with nothing scrolled (read from the elements' bounding boxes), and compare
mode's two floor captions stay apart and clear of the panel (read from the page's pixels:
the labels are drawn in WebGL). Every wait is on state, with a deadline."""

from __future__ import annotations

import cv2
import numpy as np
import pytest

from pushlab.app.console import commands as cmd
from pushlab.app.console.compare import PairedRunner
from pushlab.app.console.server import COMPARE_GAP
from tests.app.console.test_console_browser import (  # noqa: F401 - browser, console and contexts are fixtures
    browser, console, contexts, make_console, open_page, pytestmark, step_until_round, to_screen, wait_for,
)

__all__ = ["browser", "console", "contexts", "pytestmark"]

LINE = 20  # px: room for the state's caption a line longer (more sectors lit) than on this open floor
SIZES = ({"width": 1280, "height": 800}, {"width": 1024, "height": 768})

# An element's box and the box it can be seen in: the window cut by every ancestor that clips
# (the panel's scroll area among them), and how far those ancestors are scrolled.
SIGHT = """element => {
    const r = element.getBoundingClientRect();
    const seen = {top: 0, bottom: innerHeight, left: 0, right: innerWidth};
    let scrolled = window.scrollY;
    for (let a = element.parentElement; a; a = a.parentElement) {
        const style = getComputedStyle(a);
        if (/(auto|scroll|hidden)/.test(style.overflowX + style.overflowY)) {
            const q = a.getBoundingClientRect();
            seen.top = Math.max(seen.top, q.top); seen.bottom = Math.min(seen.bottom, q.bottom);
            seen.left = Math.max(seen.left, q.left); seen.right = Math.min(seen.right, q.right);
            scrolled += a.scrollTop + a.scrollLeft;
        }
    }
    return {top: r.top, bottom: r.bottom, left: r.left, right: r.right, seen: seen, scrolled: scrolled};
}"""


def assert_in_sight(locator, what: str, spare: float = 0.0) -> None:
    """``locator``'s element wholly in sight, nothing scrolled, with ``spare`` pixels left below it."""
    box = locator.evaluate(SIGHT)
    seen = {**box["seen"], "bottom": box["seen"]["bottom"] - spare}
    assert box["scrolled"] == 0, (what, box)
    assert box["bottom"] > box["top"] and box["right"] > box["left"], (what, "not drawn", box)
    inside = seen["top"] - 0.5 <= box["top"] and box["bottom"] <= seen["bottom"] + 0.5
    assert inside and seen["left"] - 0.5 <= box["left"] and box["right"] <= seen["right"] + 0.5, (what, box)


@pytest.mark.parametrize("view", SIZES, ids=lambda v: f"{v['width']}x{v['height']}")
def test_the_legend_and_both_q_tables_are_in_sight_without_scrolling(browser, contexts, console, view):  # noqa: F811
    page = open_page(browser, contexts, console, view=view)
    howto = page.locator("ol").filter(has_text="Run").last  # the Legend's how-to, shown first
    howto.wait_for()
    assert_in_sight(howto, "the Legend's how-to")
    page.get_by_role("tab", name="Q tables").click()
    for _ in range(3):
        console.runner.submit(cmd.SingleStep(None))
    wait_for(lambda: console.runner.snapshot().step >= 2, "three steps: both robots' tables")
    names = console.runner.snapshot().actions
    plots = page.locator(".js-plotly-plot")
    named = lambda: plots.count() == 2 and plots.nth(1).locator(".ytick text").count() == len(names)  # noqa: E731
    wait_for(named, "both tables drawn, robot 2's with every row named", explain=lambda: plots.nth(1).locator(".ytick text").all_text_contents())
    assert plots.nth(1).locator(".ytick text").all_text_contents()[::-1] == list(names)
    assert plots.nth(0).locator(".xtick text").count() == len(names)
    for k, robot in enumerate(("robot 1's table", "robot 2's table")):
        assert_in_sight(plots.nth(k), robot, spare=LINE)


@pytest.mark.parametrize("view", SIZES, ids=lambda v: f"{v['width']}x{v['height']}")
def test_compare_mode_rounds_chart_and_the_captions_fit(browser, contexts, tmp_path, view):  # noqa: F811
    console = make_console(tmp_path, runner_class=PairedRunner)
    try:
        page = open_page(browser, contexts, console, view=view)
        step_until_round(console, 2)
        page.get_by_role("tab", name="Rounds").click()
        charts = page.locator(".uplot")
        drawn = lambda: charts.count() == 2 and all(charts.nth(k).locator(".u-legend").count() for k in range(2))  # noqa: E731
        wait_for(lambda: drawn() and charts.nth(0).evaluate("e => e.offsetWidth") > 0, "both rounds charts drawn")
        steps = charts.nth(0)
        for part, what in ((steps, "the steps chart"), (steps.locator(".u-legend"), "its legend"), (steps.locator(".u-axis").first, "its round axis")):
            assert_in_sight(part, what)
        first = console.runner.snapshots()[0]
        panel_left = page.get_by_role("tablist").bounding_box()["x"] - 10  # the tabs span the panel, inside its padding
        found = lambda explain=False: captions(page, console, view, panel_left, explain)  # noqa: E731
        wait_for(found, "both captions drawn", explain=lambda: found(True))
        left, right = found()
        w = first.arena[0]
        second_arena = to_screen(console, console._compare_offset(), 0, view)[0]
        assert left[1] < second_arena - 4, (left, second_arena)  # the first caption ends before the second arena begins
        assert right[0] >= second_arena - 2 and left[1] < right[0], (left, right)  # they do not meet
        assert right[1] < panel_left - 20, (right, panel_left)  # the second ends well clear of the panel
        assert left[1] - left[0] > 0.4 * (to_screen(console, w, 0, view)[0] - to_screen(console, 0, 0, view)[0])  # a caption, not a speck
    finally:
        console.stop()


def captions(page, console, view, panel_left: float, explain: bool = False):
    """The horizontal extents (x from, x to, in pixels) of the dark text under the first and the
    second arena, left of the panel (a caption cut by it would reach its edge), or None while
    either is missing; ``explain``: what was found."""
    top = to_screen(console, 0, -5, view)[1]
    bottom = to_screen(console, 0, -75, view)[1]
    gap_middle = to_screen(console, console.runner.snapshots()[0].arena[0] + COMPARE_GAP / 2, 0, view)[0]
    png = page.screenshot(clip={"x": 0, "y": top, "width": panel_left, "height": bottom - top})
    strip = cv2.imdecode(np.frombuffer(png, np.uint8), cv2.IMREAD_GRAYSCALE)
    columns = np.flatnonzero((strip < 110).sum(axis=0) > 0)
    halves = columns[columns < gap_middle], columns[columns >= gap_middle]
    if explain:
        return f"dark columns {columns.tolist()[:5]}...{columns.tolist()[-5:]}, gap at {gap_middle:.0f}"
    if any(len(h) < 20 for h in halves):
        return None
    return tuple((int(h.min()), int(h.max())) for h in halves)
