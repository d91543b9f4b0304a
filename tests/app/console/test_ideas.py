"""The Ideas tab says the numbers of the config the lab runs and lights this step's state; the
views rewrite it only when its text changes; the Agents tab says what every kind of message
means, the messages as sent behind a details toggle."""

from __future__ import annotations

import dataclasses
import math
import re

import pytest

from pushlab.app.console import commands as cmd
from pushlab.app.console.ideas import SEE_IDEAS, ideas_markdown
from pushlab.app.console.message_words import WORDS, Team, message_in_words
from pushlab.app.console.scene import SECTOR_LIT
from pushlab.app.console.views import FITNESS, Q_HELP, LearningViews, agents_markdown
from pushlab.core.arbitration import GA
from pushlab.core.config import ASSETS, load_config
from pushlab.core.decision import Move, MoveKind
from pushlab.core.world import Box, WorldView
from pushlab.robots.agents import MessageKind, Strategy
from pushlab.robots.bus import BROADCAST, Message
from pushlab.robots.config import LabConfig
from pushlab.robots.drivers import HoldCommand, Phase, PushCommand, RobotFeedback, SweepCommand
from tests.app.console.test_runner import CAP, POST_NEAR_BOX, config, make_runner  # noqa: F401 - config is a fixture
from tests.app.console.test_views import server  # noqa: F401 - a fixture
from tests.robots.simtools import with_rounds

# A config unlike the shipped one in every number the Ideas tab gives.
OVERRIDES = (
    "state.n_theta=12", "state.detection_range=50", "actions.forces=[20,70]", "learning.epsilon=0.6", "learning.mu=0.55",
    "learning.tau0=0.8", "learning.tau_decay=0.995", "learning.tau_min=0.05", "arbitration.rl_probability=0.85",
    "ga.population=14", "ga.max_generations=12", "ga.sweep_fitness=7", "ga.weights=[0.5,0.2,0.1,0.1,0.1]",
)  # fmt: skip
LIT = re.compile(rf"background:rgb\({SECTOR_LIT[0]}, {SECTOR_LIT[1]}, {SECTOR_LIT[2]}\);[^>]*>(\d+)<")


@pytest.fixture(scope="module")
def odd_config():
    return with_rounds(load_config(ASSETS / "configs" / "paper.yaml", LabConfig, OVERRIDES), step_cap=CAP)


def test_the_ideas_carry_the_numbers_of_the_config_the_lab_runs(odd_config, tmp_path):
    runner = make_runner(odd_config, tmp_path)
    for _ in range(5):
        runner.live.step()
    snap = runner.live.build_snapshot()
    text = ideas_markdown(snap)
    for words in (
        "**12 bins** of 30 deg", "**16 sectors**", "within **50** units", "a force (20 or 70)", "**24 pushes**", "**26 actions in all**",
        "Q <- (1 - 0.6) Q + 0.6 (r + 0.55 x", "starts at **0.8**", "falls x0.995 each step, to **0.05**",
        "**RL wins with probability 0.85**, the GA otherwise (0.15)", "14 individuals, up to 12 generations", "The sweep scores 7",
        "(weight 0.5)", f"The last step earned **{snap.last_reward:+.2f}**", f"**tau now {snap.tau:.3f}**",
    ):  # fmt: skip
        assert words in text, words
    assert any(snap.tau == pytest.approx(0.8 * 0.995**k) for k in range(1, 6))  # the config's schedule, a few steps on
    steps_left = math.log(0.05 / snap.tau) / math.log(0.995)
    assert f"in about {steps_left:,.0f} more steps" in text
    assert f"an action with Q 1 higher is {math.exp(1 / snap.tau):.1f} times as likely" in text
    assert "r1** chooses first" in text and "r1's contact point is excluded" in text


def test_the_state_lit_is_the_snapshots_state(config, tmp_path):
    runner = make_runner(config, tmp_path)
    runner.apply(cmd.AddObstacle(None, "fixed", *POST_NEAR_BOX))  # in sector 1 of the box at its start
    runner.live.step()
    snap = runner.live.build_snapshot()
    occupied = [k for k, bit in enumerate(snap.sectors) if bit]
    assert 1 in occupied
    text = ideas_markdown(snap)
    assert [int(k) for k in LIT.findall(text)] == occupied
    theta_bin = snap.current_cell[0]
    assert snap.state == theta_bin * 2**16 + sum(1 << k for k in occupied)
    assert f"state number **{snap.state:,}** = bin {theta_bin} x 2^16" in text
    assert f"goal bin {theta_bin} (about {theta_bin * 45} deg)" in text
    other = dataclasses.replace(snap, sectors=(0,) * 3 + (1, 1) + (0,) * 11)
    assert [int(k) for k in LIT.findall(ideas_markdown(other))] == [3, 4]
    assert "sectors 3, 4 occupied" in ideas_markdown(other)


def test_single_and_team_say_how_they_differ_from_sequential(config, tmp_path):
    snap = make_runner(config, tmp_path).live.build_snapshot()
    single = ideas_markdown(dataclasses.replace(snap, algorithm="single"))
    assert "##### Single: each robot on its own" in single and "knowing nothing of the other" in single
    assert "the other pushes nothing that step" in single
    team = ideas_markdown(dataclasses.replace(snap, algorithm="team"))
    n = len(snap.actions)
    assert f"{n} x {n} = {n * n} entries per state" in team


class Counting:
    """A markdown handle's stand-in that counts what is written to it."""

    def __init__(self):
        self.content, self.writes = "", 0

    def __setattr__(self, name, value):
        if name == "content":
            self.__dict__["writes"] = self.__dict__.get("writes", 0) + 1
        self.__dict__[name] = value


def test_the_ideas_are_rewritten_only_when_their_numbers_change(config, tmp_path, server):
    runner = make_runner(config, tmp_path)
    views = LearningViews(server)
    views.ideas = Counting()
    views.ideas.writes = 0
    snap = runner.live.build_snapshot()
    for _ in range(5):  # the same numbers, as most of the snapshots of a paused lab
        views.update(dataclasses.replace(snap, version=snap.version + 1))
    assert views.ideas.writes == 1 and views.ideas.content == ideas_markdown(snap)
    runner.live.step()  # tau falls, the step earns a reward: new numbers
    views.update(runner.live.build_snapshot())
    assert views.ideas.writes == 2


def test_the_q_tables_and_ga_captions_point_to_the_ideas_and_say_what_fitness_is(config, tmp_path, server):
    runner = make_runner(config, tmp_path)
    views = LearningViews(server)
    views.update(runner.live.build_snapshot())
    assert Q_HELP.endswith(SEE_IDEAS) and views.ga_caption.content.endswith(f"{FITNESS} {SEE_IDEAS}")
    for _ in range(60):  # until the GA wins a step (0.3 a step)
        runner.live.step()
        if runner.live.build_snapshot().ga is not None:
            break
    views.update(runner.live.build_snapshot())
    assert views.ga_caption.content.startswith("Last GA search") and views.ga_caption.content.endswith(SEE_IDEAS)
    assert "Fitness: how good a strategy looks" in views.ga_caption.content


TEAM = Team(("r1", "r2"), (120.0, 80.0))
VIEW = WorldView(950.0, 700.0, Box(150.0, 120.0, 0.0, 120.0, 80.0), 800.0, 580.0)
FEEDBACK = RobotFeedback("r1", (88.0, 121.0), (50.0, 0.0), (48.0, 14.0), Phase.BLOCKED, False)
EXAMPLES = {
    MessageKind.WORLD_STATE: (Message(1, 3, "vision", BROADCAST, MessageKind.WORLD_STATE, "", VIEW), "the box is at (150, 120), turned 0 deg"),
    MessageKind.STALE: (Message(2, 3, "vision", BROADCAST, MessageKind.STALE, "x", None), "every robot holds"),
    MessageKind.STRATEGY: (
        Message(3, 3, "learning", BROADCAST, MessageKind.STRATEGY, "", Strategy(3, (Move(MoveKind.PUSH, math.pi, 0.0, 60.0), Move(MoveKind.HOLD)), (), (800.0, 580.0), GA)),
        "chosen by the GA's search: r1 pushes the left side with force 60; r2 holds",
    ),
    MessageKind.PROGRESS: (Message(4, 3, "learning", BROADCAST, MessageKind.PROGRESS, "goal reached after 812 steps"), "the round is over: goal reached after 812 steps"),
    MessageKind.COMMAND: (
        Message(5, 3, "assistant-r1", "robot-r1", MessageKind.COMMAND, "", PushCommand((-60.0, 0.0), (1.0, 0.0), (1.0, 0.0), 60.0)),
        "go to the box's left side at (-60, 0) from its centre and push with force 60",
    ),
    MessageKind.FEEDBACK: (
        Message(6, 3, "assistant-r1", "learning", MessageKind.FEEDBACK, "", FEEDBACK),
        "passes its robot's report on: r1 at (88, 121), waiting: another robot has its contact point; its push on the box averaged 50",
    ),
}  # fmt: skip


def test_every_kind_of_message_is_said_in_words():
    assert set(WORDS) == set(MessageKind) == set(EXAMPLES)
    for kind, (message, words) in EXAMPLES.items():
        assert words in message_in_words(message, TEAM), (kind, message_in_words(message, TEAM))
    sweep = Message(7, 3, "assistant-r2", "robot-r2", MessageKind.COMMAND, "", SweepCommand((4, 7), (800.0, 580.0), (1.0, 2.0)))
    assert message_in_words(sweep, TEAM) == "leave the box, push blocks 4, 7 out of its path, then come back"
    hold = Message(8, 3, "assistant-r2", "robot-r2", MessageKind.COMMAND, "", HoldCommand((1.0, 2.0)))
    assert message_in_words(hold, TEAM) == "stay where you are this step"
    unknown = Message(9, 3, "vision", BROADCAST, "calibration", "homography updated")
    assert message_in_words(unknown, TEAM) == "homography updated"  # a kind of its own: as it was sent


def test_the_agents_tab_says_the_messages_in_words_and_keeps_the_matrices_behind_a_toggle(config, tmp_path):
    runner = make_runner(config, tmp_path)
    for _ in range(3):
        runner.live.step()
    snap = runner.live.build_snapshot()
    text = agents_markdown(snap)
    shown, hidden = text.split("<details>")
    assert "Lambda" not in shown and "Lambda = [[" in hidden and hidden.rstrip().endswith("</details>")
    assert "| vision -> everyone | the box is at (" in shown and "| learner -> everyone | this step's plan, chosen by" in shown
    assert "-> robot-r1 | go to the box's" in shown or "-> robot-r1 | stay where you are" in shown
    for m in snap.messages:
        assert m.words and f"| {m.words.replace('|', '/')} |" in shown
