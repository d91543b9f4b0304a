"""Sequential's tables in the paper's two readings (`learning.sequential_tables`: conditioned
as eq. 1 writes them, own as the listing declares them), the two next-state values of eq. 1
(`learning.sequential_next_max`), and the blind share that explains how fast each fills."""

from __future__ import annotations

import numpy as np
import pytest

from pushlab.core.knowledge import KnowledgeError, load_knowledge, save_knowledge
from tests.core.test_qlearning import learner

EPS, MU = 0.9, 0.8  # paper.yaml's eq. 1 rates
SWEEP, HOLD = 24, 25


def test_under_own_robot_2s_table_is_the_size_of_singles(paper_config):
    own, single, conditioned = learner(paper_config, sequential_tables="own"), learner(paper_config, "single"), learner(paper_config)
    assert [t.shape for t in own.tables] == [t.shape for t in single.tables] == [(26,), (26,)]
    assert [t.shape for t in conditioned.tables] == [(26,), (26, 26)]
    feasible = [int(np.isfinite(t.template).sum()) for t in own.tables]
    assert feasible == [25, 25]  # robot 1: the 24 pushes and the sweep; robot 2: the 24 pushes and the hold after a sweep
    assert np.isneginf(own.tables[1].template[SWEEP]) and np.isfinite(own.tables[1].template[HOLD])
    assert [int(np.isfinite(t.template).sum()) for t in conditioned.tables] == [25, 529]


def test_under_own_robot_2_never_takes_robot_1s_spot_and_holds_after_a_sweep(paper_config):
    q = learner(paper_config, sequential_tables="own", seed=3)
    actions = q.actions
    rng = np.random.default_rng(0)
    for state in range(40):  # tables full of values, some of them on robot 1's spot
        for table in q.tables:
            for a in np.flatnonzero(np.isfinite(table.template)):
                table.set(state, (int(a),), float(rng.normal()))
    q.tau = 0.05  # nearly greedy: the exclusion has to be what keeps robot 2 off robot 1's spot
    spots = 0
    for state in range(40):
        for _ in range(20):
            a1, a2 = q.select(state, False)
            assert a1 < actions.n_push and a2 < actions.n_push
            assert actions.pushes[a1].location != actions.pushes[a2].location
            spots += 1
        q.tables[0].set(state, (SWEEP,), 100.0)  # robot 1 sweeps for sure
        assert q.select(state, True) == (SWEEP, HOLD)
    assert spots == 800


def test_equation_1_under_own_on_hand_computed_numbers(paper_config):
    q = learner(paper_config, sequential_tables="own")
    q1, q2 = q.tables
    q.update(5, (3, 10), 2.0, 7, False)  # s' never visited: max 0
    assert (q1.value(5, (3,)), q2.value(5, (10,))) == (pytest.approx(EPS * 2.0), pytest.approx(EPS * 2.0))
    q.update(7, (4, 9), -1.0, 5, False)  # robot 1's max in s=5 is 1.8 (action 3), robot 2's 1.8 (action 10)
    assert q1.value(7, (4,)) == pytest.approx(EPS * (-1.0 + MU * 1.8))
    assert q2.value(7, (9,)) == pytest.approx(EPS * (-1.0 + MU * 1.8))
    q2.set(9, (HOLD,), 50.0)  # the hold after a sweep counts in s' only when the sweep can be chosen there
    q.update(8, (0, 1), 1.0, 9, False)
    assert q2.value(8, (1,)) == pytest.approx(EPS * 1.0)
    q.update(8, (0, 1), 1.0, 9, True)
    assert q2.value(8, (1,)) == pytest.approx((1 - EPS) * EPS + EPS * (1.0 + MU * 50.0))


def test_along_sequence_takes_each_robots_best_along_its_predecessors_greedy_choices(paper_config):
    for tables in ("conditioned", "own"):
        joint = learner(paper_config, sequential_tables=tables)
        along = learner(paper_config, sequential_tables=tables, sequential_next_max="along_sequence")
        for q in (joint, along):
            q1, q2 = q.tables
            q1.set(7, (2,), 1.0)  # robot 1's greedy choice in s' = 7: action 2, at contact point 1
            q1.set(7, (6,), 0.5)
            if tables == "conditioned":
                q2.set(7, (2, 8), 2.0)  # robot 2's best after action 2
                q2.set(7, (6, 8), 9.0)  # its best anywhere, after an action robot 1 would not choose
            else:
                q2.set(7, (3,), 9.0)  # robot 2's best of all, at robot 1's greedy spot (action 3 is contact point 1 too)
                q2.set(7, (8,), 2.0)  # its best elsewhere
        for q in (joint, along):
            q.update(5, (0, 4), 0.0, 7, False)
        assert joint.tables[1].value(5, (0, 4) if tables == "conditioned" else (4,)) == pytest.approx(EPS * MU * 9.0)
        assert along.tables[1].value(5, (0, 4) if tables == "conditioned" else (4,)) == pytest.approx(EPS * MU * 2.0)
        assert along.tables[0].value(5, (0,)) == joint.tables[0].value(5, (0,)) == pytest.approx(EPS * MU * 1.0)


@pytest.mark.parametrize("tables", ["conditioned", "own"])
def test_the_blind_share_is_all_at_first_and_falls_as_a_table_fills(paper_config, tables):
    q = learner(paper_config, sequential_tables=tables)
    assert q.blind(5, (3, 10)) == (True, True)
    q.update(5, (3, 10), 1.0, 6, False)
    assert q.blind(5, (3, 10)) == (False, False)
    # Robot 2's row under robot 1's other choices: still blind when conditioned on them, not under own.
    assert q.blind(5, (7, 10)) == (False, tables == "conditioned")
    assert q.blind(6, (3, 10)) == (True, True)  # another state
    rows = [(a,) for a in range(24)]
    blind = [q.blind(5, (a, 11))[1] for (a,) in rows]
    for (a,) in rows[:12]:
        q.update(5, (a, 11 if a not in (10, 11) else 0), 0.5, 6, False)
    after = [q.blind(5, (a, 11))[1] for (a,) in rows]
    if tables == "conditioned":
        assert sum(blind) == 23 and sum(after) == 12  # the rows of robot 1's 12 other choices
    else:
        assert sum(blind) == sum(after) == 0


def test_a_knowledge_base_of_one_reading_refuses_to_load_under_the_other(paper_config, tmp_path):
    for saved, loading in (("conditioned", "own"), ("own", "conditioned")):
        q = learner(paper_config, sequential_tables=saved)
        q.update(5, (3, 10), 1.0, 6, False)
        path = tmp_path / f"{saved}.npz"
        save_knowledge(path, q, paper_config.state)
        with pytest.raises(KnowledgeError) as error:
            load_knowledge(path, learner(paper_config, sequential_tables=loading), paper_config.state)
        assert str(error.value) == (
            f"{path}: learned with sequential's {saved} tables; this setup reads them {loading} (learning.sequential_tables)"
        )
        same = learner(paper_config, sequential_tables=saved)
        load_knowledge(path, same, paper_config.state)
        assert same.tables[1].value(5, (3, 10) if saved == "conditioned" else (10,)) == pytest.approx(EPS)


def test_under_own_the_console_sees_the_row_robot_2_drew_from(paper_config):
    q = learner(paper_config, sequential_tables="own")
    q.tables[1].set(5, (3,), 4.0)  # at robot 1's spot when robot 1 chooses action 2 (both contact point 1)
    q.tables[1].set(5, (8,), 1.0)
    plain = q.q_blocks_at(5)
    drawn = q.q_blocks_at(5, (2, 8))
    assert plain[1].values[3] == 4.0 and np.isneginf(drawn[1].values[[2, 3]]).all() and drawn[1].values[8] == 1.0
    assert np.array_equal(plain[0].values, drawn[0].values)  # robot 1 has no predecessor
    conditioned = learner(paper_config)
    assert conditioned.q_blocks_at(5, (2, 8))[1].values.shape == (26, 26)
