"""The learning views' Rounds tab: steps against round numbers (not time) over a range the
console sets, whole-round ticks, their moving average from two rounds on, the untrained rounds'
mean once there is something to compare with it, reward per step, and what the tab says
before the first round has finished; the Legend and the Camera tab in a replay and live."""

from __future__ import annotations

import contextlib
import io

import numpy as np
import pytest
import viser

from pushlab.app.console import commands as cmd
from pushlab.app.console.legend import REPLAY_HOW_TO
from pushlab.app.console.replay import Recording
from pushlab.app.console.rounds import RoundsSoFar
from pushlab.app.console.views import AVERAGE, MOVING_AVERAGE, NO_CAMERA, LearningViews, rounds_series, state_in_words
from tests.app.cli.test_cli import TINY, run
from tests.app.console.test_runner import config, make_runner, step_rounds  # noqa: F401 - config is a fixture

__all__ = ["config"]


def test_rounds_are_numbered_from_1_with_a_moving_average():
    steps = [100, 80, 60, 40, 20] * 3
    rounds, shown, moving, reference = rounds_series(RoundsSoFar.of(steps, steps, [False] * len(steps)))
    assert rounds.tolist() == list(range(1, 16)) and shown.tolist() == steps
    assert moving[0] == 100 and moving[1] == 90 and moving[4] == 60
    assert moving[-1] == pytest.approx(np.mean(steps[-MOVING_AVERAGE:]))
    assert np.isnan(reference).all()  # no round started from empty tables: nothing to compare with


def test_the_untrained_mean_is_drawn_once_a_round_has_learned_from_earlier_ones():
    untrained_only = rounds_series(RoundsSoFar.of([300, 500], [0, 0], [True, True]))[3]
    assert np.isnan(untrained_only).all()
    reference = rounds_series(RoundsSoFar.of([300, 500, 200, 100], [0] * 4, [True, True, False, False]))[3]
    assert reference.tolist() == [400.0] * 4


@pytest.fixture
def server():
    with contextlib.redirect_stdout(io.StringIO()):
        server = viser.ViserServer(host="127.0.0.1", port=0, verbose=False)
    yield server
    server.stop()


def test_the_rounds_tab_counts_rounds_not_time(config, tmp_path, server):  # noqa: F811
    runner = make_runner(config, tmp_path)
    views = LearningViews(server)
    for _ in range(4):
        runner.live.step()
    snap = runner.live.build_snapshot()
    views.update(snap)
    assert snap.step >= 3 and views.rounds_caption.content.startswith(f"No round finished yet (this round: {snap.step} steps so far)")
    assert views.steps_chart.scales["x"]["time"] is False and views.reward_chart.scales["x"]["time"] is False

    step_rounds(runner, 3)
    views.update(runner.live.build_snapshot())
    x, steps, moving, reference = views.steps_chart.data
    assert x.tolist() == [1.0, 2.0, 3.0] and steps.tolist() == list(runner.live.rounds.so_far.steps)
    assert moving[-1] == pytest.approx(np.mean(list(runner.live.rounds.so_far.steps)))
    rewards = views.reward_chart.data[1]
    assert rewards.tolist() == pytest.approx([r / s for r, s in zip(list(runner.live.rounds.so_far.rewards), list(runner.live.rounds.so_far.steps))])
    # Round 1 started from empty tables, rounds 2 and 3 from what it learned: the reference is round 1.
    assert list(runner.live.rounds.so_far.untrained) == [True, False, False]
    assert views.steps_chart.series[3]["show"] is True and reference.tolist() == [list(runner.live.rounds.so_far.steps)[0]] * 3
    assert "3 rounds finished" in views.rounds_caption.content

    runner.apply(cmd.SetSeed(None, 11))  # a new run: history cleared
    views.update(runner.live.build_snapshot())
    assert views.rounds_caption.content.startswith("No round finished yet")


def test_the_state_is_described_in_words(config, tmp_path, server):  # noqa: F811
    runner = make_runner(config, tmp_path, scenario="paper-8b")
    runner.apply(cmd.AddObstacle(None, "fixed", 240.0, 190.0, 10.0))  # a post off the box's top-right corner
    snap = runner.live.build_snapshot()
    LearningViews(server).update(snap)
    occupied = [k for k, bit in enumerate(snap.sectors) if bit]
    n_theta = snap.visited.shape[0]
    words = state_in_words(snap)
    assert occupied and f"sector{'s' if len(occupied) > 1 else ''} {', '.join(map(str, occupied))} (of {len(snap.sectors)})" in words
    assert f"(bin {snap.current_cell[0]} of {n_theta})" in words


def test_the_rounds_charts_span_the_rounds_in_whole_rounds_and_average_from_two_on(config, tmp_path, server):  # noqa: F811
    runner = make_runner(config, tmp_path)
    views = LearningViews(server)
    averages = lambda: [s.get("show") for s in views.steps_chart.series if s["label"] == AVERAGE]  # noqa: E731
    views.update(runner.live.build_snapshot())
    assert views.steps_chart.scales["x"]["range"] == (0.5, 1.5) and averages() == [False]
    ticks = views.steps_chart.axes[0]["incrs"]
    assert views.reward_chart.axes[0]["incrs"] == ticks and ticks[0] == 1 and all(float(t).is_integer() for t in ticks)

    step_rounds(runner, 1)
    views.update(runner.live.build_snapshot())
    assert views.steps_chart.scales["x"]["range"] == (0.5, 1.5) and averages() == [False]  # one round: nothing to average
    steps = list(runner.live.rounds.so_far.steps)[0]
    assert views.rounds_caption.content.startswith(f"1 round finished, in {steps} steps; this round:"), views.rounds_caption.content

    step_rounds(runner, 2)
    views.update(runner.live.build_snapshot())
    for chart in (views.steps_chart, views.reward_chart):
        assert chart.scales["x"] == {"time": False, "range": (0.5, 3.5)} and chart.data[0].tolist() == [1.0, 2.0, 3.0]
    assert averages() == [True]
    assert views.rounds_caption.content.startswith(f"3 rounds finished, {np.mean(list(runner.live.rounds.so_far.steps)):.0f} steps on average; untrained")


def test_compare_charts_average_each_lab_from_two_rounds_on(server):
    views = LearningViews(server, compare=True)
    shown = [s.get("show") for s in views.steps_chart.series if s["label"].endswith(AVERAGE)]
    assert shown == [False, False]


@pytest.fixture(scope="module")
def one_round(tmp_path_factory) -> Recording:
    folder = tmp_path_factory.mktemp("one-round")
    done = run(
        "run", "--config", str(TINY), "--set", "rounds.step_cap=15", "--scenario", "open", "--rounds", "1", "--seed", "1",
        "--record", str(folder / "one.npz"), "--out", str(folder / "out"),
    )  # fmt: skip
    assert done.returncode == 0, done.stderr
    return Recording(folder / "one.npz")


def test_a_replay_tells_its_own_controls_and_counts_one_round(one_round, config, tmp_path, server):  # noqa: F811
    views = LearningViews(server)
    live_legend, live_camera = views.legend.content, views.camera_caption.content
    assert "**Run** starts the robots" in live_legend and "Click the floor" in live_legend and live_camera == NO_CAMERA
    assert one_round.rounds_in_words() == "1 round"
    snap = one_round.snapshot(3, 1, playing=False, speed=10.0, pace=0.0)
    assert snap.replay == f"one.npz (step 3 of 0-{one_round.rows - 1}, over its 1 round)"
    views.update(snap)
    legend = views.legend.content
    assert "How to use the replay" in legend and all(line in legend for line in REPLAY_HOW_TO)
    assert "**Run**" not in legend and "Click the floor" not in legend and "evaluate" not in legend
    for control in ("**Play**", "**Pause**", "**Step back**", "**Step**", "**steps/s**", "**step (of all rounds)**", "**round (as recorded)**"):
        assert control in legend, control
    assert views.camera_caption.content.startswith("A recording holds no camera frames")
    views.update(make_runner(config, tmp_path).live.build_snapshot())  # the live console's again
    assert views.legend.content == live_legend and views.camera_caption.content == live_camera


def test_the_camera_tab_says_how_to_put_vision_in_the_loop():
    assert "`vision.in_loop: true`" in NO_CAMERA and "--set vision.in_loop=true" in NO_CAMERA
    assert "--robots FILE" in NO_CAMERA and "docs/real-robots.md" in NO_CAMERA
