"""Rounds (robots/lab.py, robots/rounds.py): reproducibility, the step cap, step records, the one loop of run and train."""

from __future__ import annotations

import dataclasses
import itertools
import math

import pytest
import yaml
from simtools import scenario_data, with_rounds, write_scenario

from pushlab.core.config import load_config
from pushlab.core.schema import ConfigError, to_plain
from pushlab.robots.agents import MessageKind, StepRecord
from pushlab.robots.config import DEFAULT_CONFIG, LabConfig
from pushlab.robots.lab import Lab, RoundResult, round_seed
from pushlab.robots.rounds import RoundsPlan, play_rounds, run_rounds, train_rounds
from pushlab.robots.scenario import load_scenario
from pushlab.robots.config import Approach

CAP = 12


@pytest.fixture(scope="module")
def short(tiny_config):
    return with_rounds(tiny_config, step_cap=CAP)


def _key(results):
    return [
        (r.round, r.steps, r.total_reward, r.success, r.frames, [(s.state, s.actions, s.mechanism, s.reward, s.box, s.forces) for s in r.records])
        for r in results
    ]


def test_same_seed_same_rounds_other_seed_other_rounds(short):
    scenario = load_scenario("open")
    a = run_rounds(RoundsPlan(short, scenario, rounds=2, seed=11))
    b = run_rounds(RoundsPlan(short, scenario, rounds=2, seed=11))
    c = run_rounds(RoundsPlan(short, scenario, rounds=2, seed=12))
    assert _key(a) == _key(b)
    assert [r.total_reward for r in a] != [r.total_reward for r in c]
    assert _key(a) != _key(c)
    # rounds of one run are independent draws, not copies
    assert a[0].records != a[1].records


def test_step_cap_ends_the_round_unsuccessfully(short):
    (result,) = run_rounds(RoundsPlan(short, load_scenario("paper-8b"), rounds=1, seed=3))
    assert isinstance(result, RoundResult)
    assert result.steps == CAP == len(result.records)
    assert result.success is False
    assert result.frames >= CAP * short.physics.frames_per_step
    assert result.total_reward == pytest.approx(sum(r.reward for r in result.records))


def test_round_already_at_the_goal_succeeds_at_once(short, tmp_path):
    data = scenario_data("open")
    data["goal"] = {"x": 160, "y": 130, "tolerance": 25}
    (result,) = run_rounds(RoundsPlan(short, load_scenario(str(write_scenario(tmp_path, data))), rounds=1, seed=0))
    assert (result.steps, result.success, result.total_reward) == (0, True, 0.0)


def test_step_records_hold_state_actions_mechanism_reward_box_and_forces(short):
    scenario = load_scenario("open")
    lab = Lab(short, scenario, round_seed(5, 0), log_messages=True)
    result = lab.run()
    records = result.records
    assert len(records) == CAP
    n_actions = lab.maker.actions.n_push + 2  # pushes, then sweep and hold
    n_states = short.state.n_theta * 2**short.state.n_sectors
    goal = (scenario.goal.x, scenario.goal.y)
    previous = (scenario.box.x, scenario.box.y)
    for k, r in enumerate(records):
        assert isinstance(r, StepRecord)
        assert r.step == k
        assert isinstance(r.state, int) and 0 <= r.state < n_states
        assert len(r.actions) == 2 and all(isinstance(a, int) and 0 <= a < n_actions for a in r.actions)
        assert r.mechanism in ("rl", "ga")
        # eq. 2 (our reading): r = D(t-1) - D(t)
        expected = math.dist(previous, goal) - math.dist(r.box[:2], goal)
        assert r.reward == pytest.approx(expected, abs=1e-9)
        previous = r.box[:2]
        assert len(r.box) == 3 and all(math.isfinite(v) for v in r.box)
        assert len(r.forces) == 2 and all(f >= 0 for f in r.forces)
    assert {r.mechanism for r in records} == {"rl", "ga"}  # with p(RL) = 0.7 both show up in 12 steps
    assert max(max(r.forces) for r in records) > 10  # the robots did push
    # the last record is the world as it ended, and the rewards add up to the distance gained
    x, y, a = lab.plant.world.box_pose()
    assert records[-1].box == pytest.approx((x, y, a))
    assert result.total_reward == pytest.approx(math.dist((scenario.box.x, scenario.box.y), goal) - math.dist((x, y), goal))
    # the forces are the robots' reported mean pushes over the last step
    last_feedback = {}
    for m in lab.bus.log:
        if m.kind == MessageKind.FEEDBACK and m.recipient == "learning":
            last_feedback[m.payload.name] = m.payload.mean_force_on_box
    assert records[-1].forces == pytest.approx(tuple(math.hypot(*last_feedback[n]) for n in ("r1", "r2")))


@pytest.mark.parametrize("rl_probability, mechanisms", [(1.0, {"rl"}), (0.0, {"ga"})])
def test_mechanism_follows_the_arbitrator(short, rl_probability, mechanisms):
    config = dataclasses.replace(short, arbitration=dataclasses.replace(short.arbitration, rl_probability=rl_probability))
    (result,) = run_rounds(RoundsPlan(with_rounds(config, step_cap=5), load_scenario("open"), rounds=1, seed=1))
    assert {r.mechanism for r in result.records} == mechanisms


def test_run_and_train_play_the_same_rounds_and_differ_in_what_each_starts_from(short):
    scenario = load_scenario("open")
    plan = RoundsPlan(short, scenario, rounds=3, seed=7, first=2)
    ran = run_rounds(plan)
    trained, learner = train_rounds(plan)
    assert [r.round for r in ran] == [r.round for r in trained] == [2, 3, 4]
    assert _key(ran[:1]) == _key(trained[:1])  # both start from empty tables
    assert _key(ran[1:]) != _key(trained[1:])  # then train goes on from what round 2 learned
    assert _key(ran[1:2]) == _key(run_rounds(dataclasses.replace(plan, rounds=1, first=3)))  # run's rounds are independent
    assert learner.steps == sum(r.steps for r in trained)  # one learner, carried through
    played = list(play_rounds(plan, continuous=True))
    assert _key([result for result, _ in played]) == _key(trained)
    assert [ended.steps for _, ended in played] == list(itertools.accumulate(r.steps for r in trained)) and all(ended.tables is played[0][1].tables for _, ended in played)
    assert [ended.steps for _, ended in play_rounds(plan, continuous=False)] == [r.steps for r in ran]


# -- a world source other than the ground truth (vision in the loop), and staleness -----------


def _key_of(result):
    return [(s.state, s.actions, s.mechanism, s.reward, s.box) for s in result.records]


def test_ground_truth_given_as_a_source_changes_nothing(short):
    scenario = load_scenario("open")
    default = Lab(short, scenario, round_seed(4, 0)).run()
    given = Lab(short, scenario, round_seed(4, 0), world_source=lambda world: world.view).run()
    assert _key_of(default) == _key_of(given)


def test_stale_world_state_holds_the_robots_and_is_not_learned_from(short):
    """Calls 3, 4 and 5 of the source have no world state: three held periods, then it goes on."""
    calls = []
    boxes_when_stale = []

    def source_of(world):
        def source():
            calls.append(len(calls))
            if len(calls) in (3, 4, 5):
                boxes_when_stale.append(world.box_pose())
                return None
            return world.view()

        return source

    lab = Lab(short, load_scenario("open"), round_seed(6, 0), world_source=source_of, log_messages=True)
    result = lab.run()
    assert lab.held_periods == 3
    assert result.steps == CAP == len(result.records)  # held periods are not steps
    # One observation before the first decision, one per step learned from, one per held
    # period, and one more to decide again after the pause.
    assert len(calls) == 1 + CAP + 3 + 1
    # Step 0 was learned from; the decision of step 1 met a stale view and was dropped: not
    # learned from (the learner's step count and tau moved on only for the steps recorded), not
    # counted; step 1 was decided again after the pause.
    assert [r.step for r in result.records] == list(range(CAP))
    assert lab.maker.step == CAP
    assert sum(lab.maker.counts.values()) == CAP + 1
    stale = [m for m in lab.bus.log if m.kind == MessageKind.STALE]
    assert len(stale) == 3 and all(m.sender == "vision" for m in stale)
    holds = [m for m in lab.bus.log if m.kind == MessageKind.COMMAND and m.summary == "hold"]
    assert len(holds) >= 3 * 2
    # While held, nobody pushed: the box stood still (it had settled before the first stale look).
    assert math.dist(boxes_when_stale[1][:2], boxes_when_stale[2][:2]) < 0.05
    assert abs(boxes_when_stale[1][2] - boxes_when_stale[2][2]) < 1e-3
    # After the pause, pushing resumed.
    assert max(max(r.forces) for r in result.records[1:]) > 10


def test_the_world_keeps_simulated_time(short):
    lab = Lab(short, load_scenario("open"), round_seed(1, 0))
    assert lab.plant.world.time == 0.0
    result = lab.run()
    assert lab.plant.world.time == pytest.approx(lab.plant.frames * short.physics.dt, rel=1e-9)
    assert result.frames == lab.plant.frames > 0


def test_step_returns_the_records_run_keeps_each_when_its_outcome_is_seen(short):
    scenario = load_scenario("open")
    ran = Lab(short, scenario, round_seed(5, 0)).run()
    lab = Lab(short, scenario, round_seed(5, 0))
    returned = []
    while not lab.done:
        decided = lab.decision
        record = lab.step()
        if decided is None:
            assert record is None  # the round's first call: nothing was executed yet
        else:
            assert record is not None and record.step == decided.step and record.state == decided.observation.index
            returned.append(record)
    assert lab.step() is None  # the round is over
    assert tuple(returned) == ran.records == lab.records and lab.learned_steps == ran.steps == CAP


def test_a_reading_is_the_lab_between_steps(short):
    lab = Lab(short, load_scenario("paper-8b"), round_seed(2, 0), round_index=4, log_messages=True)
    first = lab.reading()
    assert (first.round, first.step, first.decision, first.mechanism, first.joint, first.messages) == (4, 0, None, None, None, ())
    assert first.box == lab.box_pose() and len(first.obstacles) == 8 and first.counts == {"rl": 0, "ga": 0}
    assert [r.name for r in first.robots] == ["r1", "r2"] and first.tuning.tau == short.learning.tau0
    for _ in range(3):
        lab.step()
    now = lab.reading(messages=5)
    records = lab.records
    assert (now.step, now.last_reward, now.round_reward) == (2, records[-1].reward, pytest.approx(sum(r.reward for r in records)))
    assert now.decision is lab.decision and now.state == now.decision.observation.index and now.joint == now.decision.joint
    assert now.mechanism == now.decision.mechanism and sum(now.counts.values()) == 3 and len(now.messages) == 5
    assert [b.table for b in now.q] == ["r1", "r2"] and now.actions[now.sweep_action] and len(now.actions) == now.q[1].values.shape[1]
    assert now.tuning.tau == pytest.approx(short.learning.tau0 * short.learning.tau_decay**2)
    with pytest.raises(dataclasses.FrozenInstanceError):
        now.step = 0


def test_retune_reaches_the_running_lab(short):
    lab = Lab(short, load_scenario("open"), round_seed(2, 0))
    lab.retune(rl_probability=0.0, tau=0.25)
    for _ in range(4):
        lab.step()
    reading = lab.reading()
    assert reading.counts == {"rl": 0, "ga": 4} and reading.tuning.rl_probability == 0.0
    assert reading.tuning.tau == pytest.approx(0.25 * short.learning.tau_decay**3)


@pytest.mark.parametrize("word, mode", [("placed", Approach.PLACED), ("driven", Approach.DRIVEN)])
def test_the_approach_is_read_as_its_mode_and_written_back_as_its_word(word, mode):
    config = load_config(DEFAULT_CONFIG, LabConfig, [f"rounds.approach={word}"])
    assert config.rounds.approach is mode
    plain = to_plain(config)["rounds"]["approach"]
    assert type(plain) is str and plain == word
    assert f"approach: {word}\n" in yaml.safe_dump(to_plain(config))  # a recording's header, a saved config


def test_an_unknown_approach_is_refused_naming_the_key_and_the_modes():
    with pytest.raises(ConfigError) as caught:
        load_config(DEFAULT_CONFIG, LabConfig, ["rounds.approach=teleported"])
    assert str(caught.value) == "--set rounds.approach=teleported: rounds.approach: must be one of driven, placed, got 'teleported'"
