"""Two robots claiming one spot (robots/simulation.py ``_claim_spots``), what a blocked robot is
credited with (core/qlearning.py ``credit``), and robots as bodies to each other."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from simtools import push_at, with_rounds

from pushlab.robots.drivers import Phase
from pushlab.robots.rounds import RoundsPlan, run_rounds
from pushlab.robots.scenario import ROBOT_RADIUS, load_scenario
from pushlab.robots.config import Approach
from pushlab.robots.simulation import Simulation


def claim_sim(config, claims_seed: int) -> Simulation:
    return Simulation(load_scenario("open"), config.physics, config.control, np.random.default_rng(0), np.random.SeedSequence(claims_seed))


def test_a_draw_decides_between_two_newcomers_and_the_one_standing_there_keeps_the_spot(paper_config):
    rounds = paper_config.rounds
    first_winners = set()
    for seed in range(12):
        sim = claim_sim(paper_config, seed)
        same = push_at(0.0, 60.0)
        for driver in sim.drivers:
            driver.send(same)
        sim.run_period(rounds.approach_max_frames, rounds.sweep_max_frames, approach=Approach.PLACED)
        phases = [d.phase for d in sim.drivers]
        assert sorted(phases) == [Phase.BLOCKED, Phase.PUSH]
        winner = phases.index(Phase.PUSH)
        first_winners.add(winner)
        assert sim.drivers[1 - winner].feedback().mean_force_on_box == (0.0, 0.0)  # it pushed nothing
        for _ in range(3):  # the same claims again: the robot pushing from there keeps its spot
            sim.run_period(rounds.approach_max_frames, rounds.sweep_max_frames, approach=Approach.PLACED)
            assert sim.drivers[winner].phase == Phase.PUSH and sim.drivers[1 - winner].phase == Phase.BLOCKED
    assert first_winners == {0, 1}  # not the sequence's order


def test_under_single_a_same_spot_pick_blocks_one_robot_which_pushes_and_learns_nothing(paper_config):
    rl_only = dataclasses.replace(paper_config, arbitration=dataclasses.replace(paper_config.arbitration, rl_probability=1.0))
    config = with_rounds(rl_only, step_cap=300)
    hold = 25  # the paper action set's hold index: 24 pushes, then sweep and hold
    losers = []
    for result in run_rounds(RoundsPlan(config, load_scenario("open"), rounds=2, seed=4, algorithm="single")):
        picks = [r for r in result.records if r.same_spot]
        assert result.diagnostics.same_spot_picks == len(picks) > 0
        assert result.diagnostics.blocked_robot_periods == sum(r.blocked for r in result.records)
        for record in picks:
            assert record.blocked == 1
            assert record.actions.count(hold) == 1  # the blocked robot is credited with holding
            loser = record.actions.index(hold)
            assert record.forces[loser] == 0.0 and record.forces[1 - loser] > 0.0
            losers.append(loser)
    assert set(losers) == {0, 1}


def test_sequential_robots_never_pick_one_spot(paper_config):
    config = with_rounds(paper_config, step_cap=200)
    (result,) = run_rounds(RoundsPlan(config, load_scenario("open"), rounds=1, seed=4, algorithm="sequential"))
    assert result.diagnostics.same_spot_picks == 0
    assert not any(r.same_spot for r in result.records)


def test_robots_collide_with_each_other(paper_config):
    from pushlab.robots.drivers import HoldCommand

    sim = claim_sim(paper_config, 0)
    world = sim.world
    a, b = world.robots
    world.put_robot(a, (500.0, 400.0), 0.0)
    world.put_robot(b, (540.0, 400.0), 0.0)
    sim.drivers[1].send(HoldCommand((540.0, 400.0)))
    sim.drivers[0].send(HoldCommand((545.0, 400.0)))  # told to go to a point beyond the other robot
    sim.run_period(0, 1)  # one period: free, the robot would be there (45 units at its top speed of 120/s)
    assert a.position[0] < b.position[0] - ROBOT_RADIUS  # held up at the other robot
    assert b.position[0] > 540.05  # which it shoved
    assert not world.robot_fits(a, b.position)  # nor may a robot be put where another stands


@pytest.mark.parametrize("tau_on_load", ["restart", "restore"])
def test_the_trained_phase_starts_at_tau0_or_at_the_saved_tau(tiny_config, tmp_path, tau_on_load):
    from pushlab.core.knowledge import save_knowledge
    from pushlab.robots.rounds import RoundsPlan, train_rounds

    config = dataclasses.replace(tiny_config, learning=dataclasses.replace(tiny_config.learning, tau_on_load=tau_on_load))
    config = with_rounds(config, step_cap=60)
    scenario = load_scenario("open")
    _, learner = train_rounds(RoundsPlan(config, scenario, rounds=2, seed=0))
    assert learner.tau < 0.95 * config.learning.tau0
    path = tmp_path / "kb.npz"
    save_knowledge(path, learner, config.state)
    first_taus = [r.records[0].tau for r in run_rounds(RoundsPlan(config, scenario, rounds=2, seed=5, knowledge=path))]
    expected = config.learning.tau0 if tau_on_load == "restart" else learner.tau
    assert first_taus == [expected, expected]
