"""The Ideas tab and the Agents tab's details toggle in a real headless Chromium: the ideas
are read with this step's state lit, and the messages as sent stay folded until their summary
is clicked. Every wait is on state, with a deadline."""

from __future__ import annotations

from pushlab.app.console import commands as cmd
from tests.app.console.test_console_browser import (  # noqa: F401 - browser, console and contexts are fixtures
    browser, console, contexts, open_page, pytestmark, wait_for,
)

__all__ = ["browser", "console", "contexts", "pytestmark"]


def test_the_ideas_tab_and_the_agents_details_toggle(browser, contexts, console):  # noqa: F811
    page = open_page(browser, contexts, console)
    console.runner.submit(cmd.SingleStep(None))
    wait_for(lambda: console.runner.snapshot().messages, "a step's messages")
    page.get_by_role("tab", name="Ideas").click()
    heading = page.get_by_text("The state: what the learner sees")
    wait_for(heading.is_visible, "the Ideas tab's first heading")
    state = console.runner.snapshot().state
    wait_for(lambda: page.get_by_text(f"state number {state:,}").first.is_visible(), f"state {state} in the Ideas tab")
    assert page.get_by_text("RL wins with probability 0.7").first.is_visible()

    page.get_by_role("tab", name="Agents").click()
    summary = page.locator("details > summary").filter(has_text="The messages as sent")
    wait_for(summary.is_visible, "the details toggle's summary")
    wait_for(lambda: page.get_by_text("vision -> everyone").first.is_visible(), "the messages in words")
    raw = page.locator("details").filter(has_text="Lambda = [[").first
    assert raw.count() == 1 and not page.get_by_text("Lambda = [[").first.is_visible()  # folded
    summary.click()
    wait_for(lambda: page.get_by_text("Lambda = [[").first.is_visible(), "the matrices shown once the toggle is opened")
    summary.click()
    wait_for(lambda: not page.get_by_text("Lambda = [[").first.is_visible(), "the matrices folded again")
