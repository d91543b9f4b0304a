"""The Rounds charts in a real headless Chromium, as a browser open since round 0 sees them:
drawn first with no round finished, hidden behind another tab while rounds finish, then opened.
What the chart holds and draws is read from viser's own test hook on each uPlot chart
(``window.__viserTestpoints.uplots``): its points, its x range, the pixel of each point and
the tick labels. Every wait is on state, with a deadline."""

from __future__ import annotations

import re

from tests.app.console.test_console_browser import (  # noqa: F401 - browser, console and contexts are fixtures
    browser, console, contexts, open_page, pytestmark, step_until_round, wait_for,
)

__all__ = ["browser", "console", "contexts", "pytestmark"]

CHARTS = """() => Object.values((window.__viserTestpoints || {}).uplots || {}).map(t => {
    const u = t.chart, xs = Array.from(u.data[0]);
    return {
        title: u.root.querySelector('.u-title') ? u.root.querySelector('.u-title').textContent : '',
        width: u.width, xs: xs, ys: Array.from(u.data[1]), min: u.scales.x.min, max: u.scales.x.max,
        left: xs.map(x => u.valToPos(x, 'x')), plotWidth: u.bbox.width / devicePixelRatio,
        ticks: u.axes[0]._values ? Array.from(u.axes[0]._values) : null,
    };
})"""


def charts(page) -> dict[str, dict]:
    return {chart["title"]: chart for chart in page.evaluate(CHARTS)}


def test_the_rounds_charts_are_right_when_their_tab_is_opened_after_rounds_finished_hidden(browser, contexts, console):  # noqa: F811
    page = open_page(browser, contexts, console)
    page.get_by_role("tab", name="Rounds").click()  # the charts drawn at round 0, with no point
    wait_for(lambda: {t: c["xs"] for t, c in charts(page).items()} == {"steps per round": [], "reward per step": []}, "both charts, empty")
    page.get_by_role("tab", name="Legend").click()
    wait_for(lambda: all(c["width"] == 0 for c in charts(page).values()), "the charts hidden", explain=lambda: charts(page))
    step_until_round(console, 4)
    steps = list(console.runner.live.rounds.so_far.steps)
    n = len(steps)
    rounds = [float(r) for r in range(1, n + 1)]
    wait_for(lambda: charts(page).get("steps per round", {}).get("xs") == rounds, f"the {n} rounds in the hidden chart", explain=lambda: charts(page))
    page.get_by_role("tab", name="Rounds").click()
    shown = lambda: [c for c in charts(page).values() if c["width"] > 0 and c["ticks"]]  # noqa: E731
    wait_for(lambda: len(shown()) == 2, "both charts drawn in the opened tab", explain=lambda: charts(page))
    drawn = charts(page)
    assert drawn["steps per round"]["ys"] == [float(s) for s in steps]
    for title, chart in drawn.items():
        assert chart["xs"] == rounds, title
        assert (chart["min"], chart["max"]) == (0.5, n + 0.5), (title, chart["min"], chart["max"])  # every round in view
        assert all(0 < left < chart["plotWidth"] for left in chart["left"]), (title, chart["left"], chart["plotWidth"])
        assert chart["ticks"] and all(re.fullmatch(r"\d+", tick) and 1 <= int(tick) <= n for tick in chart["ticks"]), (title, chart["ticks"])
    wait_for(lambda: page.get_by_text(re.compile(rf"^{n} rounds finished, \d+ steps on average")).count() > 0, "the caption")
