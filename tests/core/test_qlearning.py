"""Sequential Q-learning (paper section 4.1, eq. 1) and the single and team baselines."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from pushlab.core.actions import ActionSet
from pushlab.core.qlearning import make_learner
from pushlab.core.team import RobotSpec
from tests.conftest import TWO_MOBILES


def learner(config, algorithm="sequential", robots=TWO_MOBILES, seed=0, **learning):
    actions = ActionSet(config.actions, 120.0, 80.0)
    cfg = dataclasses.replace(config.learning, **learning) if learning else config.learning
    return make_learner(cfg, actions, robots, np.random.default_rng(seed), algorithm)


def test_equation_1_on_a_hand_computed_sequence(paper_config):
    q = learner(paper_config)  # eps 0.9, mu 0.8
    q1, q2 = q.tables
    q.update(5, (3, 10), 2.0, 7, False)  # s' = 7 never visited: max is 0
    assert q1.value(5, (3,)) == pytest.approx(0.9 * 2.0)
    assert q2.value(5, (3, 10)) == pytest.approx(1.8)
    q.update(7, (4, 9), -1.0, 5, False)  # max over s = 5 is 1.8 for both tables
    assert q1.value(7, (4,)) == pytest.approx(0.9 * (-1.0 + 0.8 * 1.8))
    assert q2.value(7, (4, 9)) == pytest.approx(0.396)
    q.update(5, (3, 10), 1.0, 7, False)
    assert q1.value(5, (3,)) == pytest.approx(0.1 * 1.8 + 0.9 * (1.0 + 0.8 * 0.396))
    assert q2.value(5, (3, 10)) == pytest.approx(1.36512)
    # The maximum of state 5 fell with its best entry; it must follow.
    assert q1.best(5, False) == pytest.approx(1.36512)
    q.update(7, (4, 9), -5.0, 7, False)
    assert q1.value(7, (4,)) == pytest.approx(0.1 * 0.396 + 0.9 * (-5.0 + 0.8 * 0.396))
    # Every other feasible entry of state 7 is still 0, so that is now the maximum.
    assert q1.best(7, False) == 0.0 and q2.best(7, False) == 0.0
    # Untouched entries stay 0; conflicting ones are never feasible.
    assert q2.value(5, (3, 11)) == 0.0
    assert q2.value(5, (3, 3)) == -math.inf


def test_cached_maxima_always_equal_a_fresh_max(paper_config):
    q = learner(paper_config)
    rng = np.random.default_rng(3)
    for _ in range(3000):
        s, s2 = int(rng.integers(0, 4)), int(rng.integers(0, 4))
        removable = bool(rng.random() < 0.3)
        joint = q.select(s, removable)
        q.update(s, joint, float(rng.normal()), s2, bool(rng.random() < 0.3))
        for table in q.tables:
            for state, block in table.blocks.items():
                assert table.best(state, False) == block[: table.n_without_sweep].max()
                assert table.best(state, True) == block.max()


def test_max_includes_the_sweep_only_when_it_is_available(paper_config):
    q = learner(paper_config)
    sweep_first = (q.actions.sweep, q.actions.hold)
    q.update(4, sweep_first, 10.0, 4, True)
    assert q.tables[0].best(4, True) == pytest.approx(9.0)
    assert q.tables[0].best(4, False) == 0.0
    assert q.tables[1].value(4, sweep_first) == pytest.approx(9.0)


def test_tau_decays_per_step_down_to_its_floor(paper_config):
    q = learner(paper_config, tau0=0.99, tau_decay=0.999, tau_min=0.5)
    q.end_step()
    assert q.tau == pytest.approx(0.99 * 0.999)
    for _ in range(2000):
        q.end_step()
    assert q.tau == 0.5 and q.steps == 2001


def test_low_tau_picks_the_best_action(paper_config):
    q = learner(paper_config, tau0=0.02, tau_min=0.02)
    q.update(1, (7, 12), 5.0, 1, False)
    choices = {q.select(1, False) for _ in range(50)}
    assert choices == {(7, 12)}


def test_tables_hold_only_visited_states(paper_config):
    q = learner(paper_config)
    for s in (3, 2**16 * 5 + 77, 3):
        q.update(s, q.select(s, False), 1.0, s, False)
    assert [sorted(t.blocks) for t in q.tables] == [[3, 2**16 * 5 + 77]] * 2
    assert q.tables[1].nbytes == 2 * 26 * 26 * 8


@st.composite
def teams(draw):
    n = draw(st.integers(1, 4))
    return tuple(RobotSpec(f"r{i}", "mobile", draw(st.booleans())) for i in range(n))


@settings(max_examples=60, deadline=None)
@given(
    robots=teams(),
    exclusion=st.sampled_from(["location", "exact"]),
    seed=st.integers(0, 2**32 - 1),
    removable=st.booleans(),
)
def test_no_robot_picks_an_action_conflicting_with_a_predecessor(paper_config, robots, exclusion, seed, removable):
    config = dataclasses.replace(paper_config, actions=dataclasses.replace(paper_config.actions, exclusion=exclusion))
    q = learner(config, robots=robots, seed=seed, tau0=0.3)
    rng = np.random.default_rng(seed)
    acts = q.actions
    for step in range(15):
        state = int(rng.integers(0, 3))
        joint = q.select(state, removable)
        assert len(joint) == len(robots)
        if acts.sweep in joint:
            assert removable and q.can_sweep
            assert joint == (acts.sweep,) + (acts.hold,) * (len(robots) - 1)
        else:
            assert acts.hold not in joint
            keys = [acts.pushes[a].location if exclusion == "location" else a for a in joint]
            assert len(set(keys)) == len(keys)
        q.update(state, joint, float(rng.normal()), int(rng.integers(0, 3)), removable)


def test_team_learner_uses_the_same_exclusion(paper_config):
    q = learner(paper_config, "team")
    assert len(q.joints) == 24 * 22 + 1
    assert q.joints[-1] == (q.actions.sweep, q.actions.hold)
    for _ in range(200):
        a1, a2 = q.select(0, True)
        if a1 != q.actions.sweep:
            assert q.actions.pushes[a1].location != q.actions.pushes[a2].location


def test_single_agents_choose_without_exclusion(paper_config):
    q = learner(paper_config, "single", tau0=5.0)
    joints = [q.select(0, False) for _ in range(2000)]
    same_point = sum(q.actions.pushes[a].location == q.actions.pushes[b].location for a, b in joints)
    # Independent uniform-ish choices share a point about 1 time in 12.
    assert 100 < same_point < 250
    cannot_sweep = (RobotSpec("arm", "arm", False), RobotSpec("r2", "mobile", True))
    q = learner(paper_config, "single", robots=cannot_sweep, tau0=5.0)
    picks = [q.select(0, True) for _ in range(500)]
    assert all(a != q.actions.sweep for a, _ in picks)
    assert any(b == q.actions.sweep for _, b in picks)


def test_single_update_uses_each_robots_own_action(paper_config):
    q = learner(paper_config, "single")
    q.update(2, (1, 9), 3.0, 2, False)
    assert q.tables[0].value(2, (1,)) == pytest.approx(2.7)
    assert q.tables[1].value(2, (9,)) == pytest.approx(2.7)
    assert q.tables[0].value(2, (9,)) == 0.0


@pytest.mark.parametrize("algorithm", ["sequential", "single", "team"])
def test_same_seed_same_decisions(paper_config, algorithm):
    def run(seed):
        q = learner(paper_config, algorithm, seed=seed)
        rng = np.random.default_rng(11)
        out = []
        for _ in range(300):
            s = int(rng.integers(0, 5))
            joint = q.select(s, bool(rng.random() < 0.2))
            q.update(s, joint, float(rng.normal()), int(rng.integers(0, 5)), False)
            q.end_step()
            out.append(joint)
        return out, [t.to_arrays()[1].tobytes() for t in q.tables]

    assert run(1) == run(1)
    assert run(1)[0] != run(2)[0]


@pytest.mark.parametrize("algorithm", ["sequential", "single"])
def test_snap_never_credits_two_robots_with_one_spot(paper_config, algorithm):
    q = learner(paper_config, algorithm)
    both_at_right_centre = ((0.0, 0.0, 60.0), (0.01, 0.0, 60.0))
    a1, a2 = q.snap(both_at_right_centre)
    assert q.actions.pushes[a1].location == 1 and q.actions.pushes[a2].location in (0, 2)


def test_single_credits_a_ga_sweep_to_the_robot_that_sweeps(paper_config):
    arm_first = (RobotSpec("arm", "arm", False), RobotSpec("r2", "mobile", True))
    q = learner(paper_config, "single", robots=arm_first)
    joint = q.credit(q.sweep_joint(), (False, False))
    assert joint == (q.actions.hold, q.actions.sweep)
    q.update(3, joint, 5.0, 3, True)
    assert q.tables[1].value(3, (q.actions.sweep,)) == pytest.approx(4.5)
    assert 3 not in q.tables[0].blocks  # the holding arm learned nothing


@pytest.mark.parametrize("algorithm", ["sequential", "single", "team"])
def test_a_blocked_robot_is_credited_with_holding_and_learns_nothing(paper_config, algorithm):
    q = learner(paper_config, algorithm)
    pushes = (0, 8)  # two pushes at different spots
    credited = q.credit(pushes, (False, True))
    assert credited == (0, q.actions.hold)
    q.update(3, credited, 5.0, 3, False)
    learned = [table.updated.get(3) for table in q.tables]
    if algorithm == "single":
        assert q.tables[0].value(3, (0,)) == pytest.approx(4.5)
        assert learned[1] is None  # the blocked robot's table was not touched
    elif algorithm == "sequential":
        assert q.tables[0].value(3, (0,)) == pytest.approx(4.5)
        assert learned[1] is None  # (0, hold) is no entry of robot 2's table
    else:
        assert learned[0] is None  # the team executed no joint action it could choose


def test_single_executes_a_sweep_as_a_team_sweep(paper_config):
    """Who sweeps and who holds is one rule for every algorithm: a robot's sweep makes the
    others hold; the robot that pushed instead is credited with holding."""
    q = learner(paper_config, "single")
    acts = q.actions
    assert q.credit((0, acts.sweep), (False, False)) == (acts.hold, acts.sweep)
    assert q.credit((acts.sweep, acts.sweep), (False, False)) == (acts.sweep, acts.hold)


def test_coverage_counts_the_entries_learning_updated(paper_config):
    q = learner(paper_config, "single")
    table = q.tables[0]
    assert table.coverage() == 0.0
    q.update(3, (0, 1), 1.0, 4, False)
    q.update(3, (2, 1), 1.0, 4, False)
    feasible = int(np.isfinite(table.template).sum())
    assert table.coverage() == pytest.approx(2 / feasible)
    assert q.tables[1].coverage() == pytest.approx(1 / feasible)  # (1,) twice is one entry


@pytest.mark.parametrize("algorithm", ["sequential", "single", "team"])
def test_q_blocks_lay_each_table_out_over_the_robots_actions(paper_config, algorithm):
    q = learner(paper_config, algorithm)
    table = q.tables[-1]
    entry = (len(q.joints) - 2,) if algorithm == "team" else tuple(np.argwhere(np.isfinite(table.template))[-1])
    table.set(7, entry, 2.5)
    blocks = q.q_blocks_at(7)
    size = q.actions.size
    if algorithm == "team":
        (block,) = blocks
        assert block.table == "team" and block.values.shape == (size, size)
        assert block.values[q.joints[-2]] == 2.5 and np.isfinite(block.values).sum() == len(q.joints)
        assert all(block.values[j] == 0.0 for j in q.joints[:-2])
    else:
        assert [b.table for b in blocks] == ["r1", "r2"]
        assert [b.values.shape for b in blocks] == ([(size,), (size, size)] if algorithm == "sequential" else [(size,), (size,)])
        assert blocks[-1].values[entry] == 2.5
        blocks[-1].values[entry] = 0.0  # a copy: the table keeps its value
        assert table.value(7, entry) == 2.5
