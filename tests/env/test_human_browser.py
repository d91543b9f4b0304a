"""render_mode="human" with human_port: the console on the running environment, in a real
headless Chromium. It shows each world step as the environment's agents take it, and changes
nothing when asked to. Every wait is on state, with a deadline."""

from __future__ import annotations

import socket

import numpy as np

import pushlab.env
from pushlab.app.console import commands as cmd
from pushlab.app.console.watched import DRIVEN
from tests.app.console.test_console_browser import (  # noqa: F401 - browser and contexts are fixtures
    BOX, browser, colour_near, contexts, open_page, pytestmark, to_screen, wait_for,
)

__all__ = ["browser", "contexts", "pytestmark"]


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def test_the_console_follows_the_environments_steps(browser, contexts):  # noqa: F811
    environment = pushlab.env.parallel_env(scenario="open", render_mode="human", human_port=free_port())
    try:
        console = environment.unwrapped.renderer.console.console
        observations, _ = environment.reset(seed=0)
        page = open_page(browser, contexts, console)
        rng = np.random.default_rng(0)
        for expected in (5, 40):
            while environment.unwrapped.episode.cycles < expected:
                observations, *_ = environment.step({a: int(rng.choice(np.flatnonzero(o["action_mask"]))) for a, o in observations.items()})
            assert environment.render() is None
            wait_for(lambda: page.get_by_text(f"round 0, step {expected},").count() > 0, f"the status line at step {expected}")
            x, y, _ = environment.unwrapped.episode.lab.box_pose()
            wait_for(lambda: colour_near(page, *to_screen(console, x, y), BOX), f"the box drawn where step {expected} left it")
        console.runner.submit(cmd.SingleStep(None))  # as a browser's Step would: refused, shown to the browsers
        wait_for(lambda: page.get_by_text(DRIVEN).count() > 0, "the refusal in the browser")
        assert environment.unwrapped.episode.cycles == 40
    finally:
        environment.close()
    assert console._thread is not None and not console._thread.is_alive()
