"""RL + GA + arbitrator in one decision step (paper section 4.3), and eq. 2."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from pushlab.core.arbitration import GA, RL, Arbitrator
from pushlab.core.decision import DecisionMaker, MoveKind, Tuning, reward
from pushlab.core.team import RobotSpec
from pushlab.core.world import Box, Obstacle, WorldView
from tests.conftest import TWO_MOBILES


def test_arbitrator_picks_rl_with_probability_07():
    arbitrator = Arbitrator(0.7, np.random.default_rng(21))
    n = 100_000
    share = sum(arbitrator.choose() == RL for _ in range(n)) / n
    assert share == pytest.approx(0.7, abs=0.006)  # about 4 sigma


def test_reward_is_the_decrease_of_goal_distance():
    before = WorldView(950, 700, Box(100, 100, 0, 120, 80), 400, 500)
    after = WorldView(950, 700, Box(130, 140, 0, 120, 80), 400, 500)
    assert reward(before, after) == pytest.approx(500.0 - 450.0)
    assert reward(after, before) == pytest.approx(-50.0)


def world(step: int, removable: bool = False) -> WorldView:
    """A box creeping towards the goal past a post, optionally with a block ahead of it."""
    x = 150.0 + 2.0 * step
    obstacles = (Obstacle(0, "fixed", "circle", 300.0, 200.0, 30.0),)
    if removable:
        obstacles += (Obstacle(1, "removable", "square", x + 100.0, 130.0, 30.0),)
    return WorldView(950.0, 700.0, Box(x, 120.0 + step, 0.01 * step, 120.0, 80.0), 800.0, 580.0, obstacles)


def run(config, seed, steps=150, preview_ga=False, robots=TWO_MOBILES, algorithm=None):
    maker = DecisionMaker(config, robots, 120.0, 80.0, seed, algorithm=algorithm)
    decisions = []
    for t in range(steps):
        view = world(t, removable=t % 3 == 0)
        decision = maker.decide(view)
        if preview_ga and decision.ga is None:  # e.g. the console showing the GA every step
            maker.search(view, decision.observation, decision.rl_joint)
        after = world(t + 1, removable=(t + 1) % 3 == 0)
        maker.learn(decision, reward(view, after), after)
        decisions.append((decision.mechanism, decision.joint, decision.rl_joint, decision.moves))
    return decisions, maker


def test_same_seed_same_decisions_bit_for_bit(tiny_config):
    a, maker_a = run(tiny_config, 3)
    b, maker_b = run(tiny_config, 3)
    assert a == b
    for ta, tb in zip(maker_a.learner.tables, maker_b.learner.tables):
        assert ta.to_arrays()[1].tobytes() == tb.to_arrays()[1].tobytes()
    assert run(tiny_config, 4)[0] != a


def test_running_the_ga_when_it_lost_changes_nothing(tiny_config):
    assert run(tiny_config, 5, preview_ga=True)[0] == run(tiny_config, 5)[0]


def test_both_mechanisms_win_in_proportion(tiny_config):
    decisions, maker = run(tiny_config, 6, steps=400)
    assert maker.counts[RL] + maker.counts[GA] == 400
    assert 0.6 < maker.counts[RL] / 400 < 0.8
    assert sum(m == GA for m, *_ in decisions) == maker.counts[GA]


def test_ga_win_is_credited_to_the_nearest_discrete_actions(tiny_config):
    config = dataclasses.replace(tiny_config, arbitration=dataclasses.replace(tiny_config.arbitration, rl_probability=0.0))
    maker = DecisionMaker(config, TWO_MOBILES, 120.0, 80.0, seed=1)
    view = world(0)
    decision = maker.decide(view)
    assert decision.mechanism == GA and decision.ga is not None and not decision.ga.sweep
    assert decision.joint == maker.learner.snap(decision.ga.moves())
    assert [m.kind for m in decision.moves] == [MoveKind.PUSH, MoveKind.PUSH]
    assert [(m.alpha, m.beta, m.force) for m in decision.moves] == list(decision.ga.moves())
    maker.learn(decision, 4.0, view)
    state = decision.observation.index
    assert maker.learner.tables[0].value(state, decision.joint[:1]) == pytest.approx(0.9 * 4.0)


def test_sweep_goes_to_the_first_robot_that_can_sweep(tiny_config):
    config = dataclasses.replace(tiny_config, arbitration=dataclasses.replace(tiny_config.arbitration, rl_probability=0.0))
    arm_first = (RobotSpec("arm", "arm", False), RobotSpec("r2", "mobile", True))
    maker = DecisionMaker(config, arm_first, 120.0, 80.0, seed=2)
    decision = maker.decide(world(0, removable=True))
    assert decision.observation.removable_in_path and decision.ga.sweep
    assert decision.joint == (maker.actions.sweep, maker.actions.hold)
    assert [m.kind for m in decision.moves] == [MoveKind.HOLD, MoveKind.SWEEP]


def test_three_robots(tiny_config):
    robots = TWO_MOBILES + (RobotSpec("r3", "mobile", True),)
    decisions, maker = run(tiny_config, 7, steps=60, robots=robots)
    assert all(len(joint) == 3 and len(moves) == 3 for _, joint, _, moves in decisions)
    assert len(maker.learner.tables) == 3 and maker.learner.tables[2].shape == (10, 10, 10)  # 4 points x 2 forces + sweep + hold


def test_retune_changes_only_what_is_given_and_tau_decays_from_the_value_set(tiny_config):
    maker = DecisionMaker(tiny_config, TWO_MOBILES, 120.0, 80.0, 0)
    learning, arbitration = tiny_config.learning, tiny_config.arbitration
    assert maker.tuning() == Tuning(learning.epsilon, learning.mu, learning.tau0, arbitration.rl_probability)
    maker.retune(mu=0.5)
    assert maker.tuning() == Tuning(learning.epsilon, 0.5, learning.tau0, arbitration.rl_probability)
    maker.retune(epsilon=1.0, tau=0.5, rl_probability=1.0)
    assert maker.tuning() == Tuning(1.0, 0.5, 0.5, 1.0)
    assert maker.learner.config == dataclasses.replace(learning, epsilon=1.0, mu=0.5)
    view = world(0)
    decisions = [maker.decide(view) for _ in range(20)]
    assert {d.mechanism for d in decisions} == {RL}  # rl_probability 1: RL always wins
    after = world(1)
    decision = maker.decide(view)
    maker.learn(decision, 2.0, after)
    assert maker.tuning().tau == pytest.approx(max(0.5 * learning.tau_decay, learning.tau_min))
    # epsilon 1, mu 0.5: Q <- r + 0.5 max Q(s') = 2 (nothing learned in s' yet)
    assert maker.learner.tables[0].value(decision.observation.index, decision.joint[:1]) == pytest.approx(2.0)
