"""The console's runner: its rounds are `pushlab train`'s, commands change the lab at once and
refusals change nothing, the thread runs, pauses and keeps its speed, snapshots show the tables."""

from __future__ import annotations

import csv
import math
import re
import time

import numpy as np
import pytest

from pushlab.app.console import commands as cmd
from pushlab.app.console.live import LiveLab
from pushlab.app.console.replay import ReplayRunner
from pushlab.app.console.runner import LabRunner
from pushlab.core.arbitration import GA, RL
from pushlab.core.knowledge import save_knowledge
from pushlab.robots.rounds import RoundsPlan, run_rounds, train_rounds
from pushlab.robots.scenario import load_scenario
from tests.robots.simtools import ALL_SHAPES, with_physics, with_rounds

CAP = 25  # steps per round: short rounds keep these tests quick
SEED = 3
SCENARIOS = ("open", "paper-8b")
POST_NEAR_BOX = (240.0, 190.0, 10.0)  # a post 32 off the box's top-right corner, in sector 1 (37.9 deg)


@pytest.fixture(scope="module")
def config(tiny_config):
    return with_rounds(tiny_config, step_cap=CAP)


@pytest.fixture(scope="module")
def open_floor():
    return load_scenario("open")


def make_runner(config, tmp_path, *, scenario="open", seed=SEED, **options) -> LabRunner:
    return LabRunner(
        config, load_scenario(scenario), scenario_name=scenario, scenarios=SCENARIOS, seed=seed,
        knowledge_dir=tmp_path / "kb", **options,
    )  # fmt: skip


def step_rounds(runner: LabRunner, rounds: int) -> None:
    """Step until ``rounds`` more rounds have finished."""
    target = runner.live.round + rounds
    for _ in range(rounds * (CAP + 1)):
        runner.live.step()
        if runner.live.round == target:
            return
    raise AssertionError(f"round {target} never came")


def tables(learner) -> list[dict[int, np.ndarray]]:
    return [{s: b.copy() for s, b in t.blocks.items()} for t in learner.tables]


def same_tables(a, b) -> bool:
    return len(a) == len(b) and all(x.keys() == y.keys() and all(np.array_equal(x[s], y[s]) for s in x) for x, y in zip(a, b))


def last_reply(runner: LabRunner):
    return runner.replies[-1]


def obstacle_shapes(world) -> int:
    return sum(1 for s in world.space.shapes if any(s.body is o.body for o in world._obstacles.values()))


# -- rounds ------------------------------------------------------------------------------------


def test_train_mode_rounds_are_train_rounds(config, open_floor, tmp_path):
    runner = make_runner(config, tmp_path)
    step_rounds(runner, 3)
    results, learner = train_rounds(RoundsPlan(config, open_floor, rounds=3, seed=SEED))
    assert list(runner.live.rounds.so_far.steps) == [r.steps for r in results]
    assert list(runner.live.rounds.so_far.rewards) == [r.total_reward for r in results]
    assert len(set(list(runner.live.rounds.so_far.rewards))) == 3  # three different rounds, not one repeated
    assert same_tables(tables(runner.live.lab.maker.learner), tables(learner))  # round 3 starts where training ended
    assert runner.live.lab.maker.learner.tau == learner.tau and runner.live.lab.maker.learner.steps == learner.steps == 3 * CAP


def test_evaluate_mode_starts_every_round_from_the_knowledge_base(config, open_floor, tmp_path):
    runner = make_runner(config, tmp_path)
    step_rounds(runner, 1)
    runner.apply(cmd.SaveKnowledge(None, "kb.npz"))
    runner.apply(cmd.SetMode(None, cmd.EVALUATE))
    assert last_reply(runner).ok and runner.live.mode == cmd.EVALUATE
    saved = tables(runner.live.knowledge)
    first = runner.live.round
    starts = []
    for _ in range(2):  # round 1 goes on from the tables the base was taken from; round 2 reloads it
        starts.append((tables(runner.live.lab.maker.learner), runner.live.lab.maker.learner.tau))
        step_rounds(runner, 1)
    assert same_tables(starts[0][0], saved) and same_tables(starts[1][0], saved)
    assert starts[0][1] == starts[1][1] == runner.live.knowledge.tau
    assert same_tables(tables(runner.live.knowledge), saved)  # learning within a round leaves the base alone
    # The same rounds as `pushlab run --kb` from the file saved.
    expected = run_rounds(RoundsPlan(config, open_floor, rounds=2, seed=SEED, knowledge=tmp_path / "kb" / "kb.npz", first=first))
    assert list(runner.live.rounds.so_far.rewards)[first:] == [r.total_reward for r in expected]
    assert list(runner.live.rounds.so_far.steps)[first:] == [r.steps for r in expected]


def test_learning_within_an_evaluate_round_changes_its_tables(config, tmp_path):
    runner = make_runner(config, tmp_path)
    step_rounds(runner, 1)
    runner.apply(cmd.SetMode(None, cmd.EVALUATE))
    runner.apply(cmd.ResetRound(None))
    for _ in range(5):
        runner.live.step()
    assert not same_tables(tables(runner.live.lab.maker.learner), tables(runner.live.knowledge))


def test_reset_round_starts_the_round_again_keeping_what_was_learned(config, tmp_path):
    runner = make_runner(config, tmp_path)
    start = runner.live.lab.plant.world.box_pose()
    for _ in range(6):
        runner.live.step()
    learned = tables(runner.live.lab.maker.learner)
    tau = runner.live.lab.maker.learner.tau
    assert runner.live.lab.plant.world.box_pose() != start
    runner.apply(cmd.ResetRound(None))
    assert runner.live.round == 0 and runner.live.lab.plant.world.box_pose() == start
    assert same_tables(tables(runner.live.lab.maker.learner), learned) and runner.live.lab.maker.learner.tau == tau


def test_the_visited_map_counts_each_state_once(config, tmp_path):
    runner = make_runner(config, tmp_path)
    for _ in range(30):
        runner.live.step()
    snap = runner.live.build_snapshot()
    assert snap.visited.sum() == len(runner.live.visited) > 0
    n_sectors = config.state.n_sectors
    for state in runner.live.visited:
        theta, code = divmod(state, 2**n_sectors)
        assert snap.visited[theta, bin(code).count("1")] >= 1


# -- obstacles ---------------------------------------------------------------------------------


def test_add_obstacle_is_in_the_physics_and_the_next_observation(config, tmp_path):
    runner, twin = make_runner(config, tmp_path), make_runner(config, tmp_path)
    world = runner.live.lab.plant.world
    before = len(world.obstacles())
    x, y, r = POST_NEAR_BOX
    runner.apply(cmd.AddObstacle(7, "fixed", x, y, r))
    reply = last_reply(runner)
    assert reply.ok and reply.client == 7 and "fixed obstacle" in reply.text
    added = [o for o in world.obstacles() if (o.x, o.y) == (x, y)]
    assert len(world.obstacles()) == before + 1 and len(added) == 1 and added[0].size == r
    hit = world.space.point_query_nearest((x, y), 0.0, ALL_SHAPES)
    assert hit is not None and hit.shape.body is world._obstacles[added[0].id].body
    runner.live.step()
    twin.live.step()
    seen, unseen = runner.live.lab.learning.decision.observation, twin.live.lab.learning.decision.observation
    assert unseen.code == 0  # the open floor: nothing within range of the box at its start
    assert (seen.code >> 1) & 1 == 1  # sector 1: 22.5 .. 45 deg in the box frame
    snap = runner.live.build_snapshot()
    assert added[0] in snap.obstacles and snap.sectors[1] == 1 and snap.state == seen.index != unseen.index


@pytest.mark.parametrize(
    "drop, reason",
    [((150.0, 120.0, 10.0), "overlap the box"), ((-50.0, 300.0, 10.0), "outside the arena"),
     ((945.0, 300.0, 20.0), "outside the arena"), ((940.0, 300.0, 20.0), "too close to a wall"),
     ((500.0, 500.0, 1000.0), "size must be")],
)  # fmt: skip
def test_refused_drops_change_nothing(config, tmp_path, drop, reason):
    runner = make_runner(config, tmp_path)
    world = runner.live.lab.plant.world
    obstacles, shapes = world.obstacles(), len(world.space.shapes)
    runner.apply(cmd.AddObstacle(4, "removable", *drop))
    reply = last_reply(runner)
    assert not reply.ok and reply.client == 4 and reason in reply.text
    assert world.obstacles() == obstacles and len(world.space.shapes) == shapes


def test_drops_over_the_cap_refused(config, tmp_path):
    runner = make_runner(with_physics(config, max_obstacles=2), tmp_path)
    world = runner.live.lab.plant.world
    for x in (500.0, 600.0):
        runner.apply(cmd.AddObstacle(None, "fixed", x, 500.0, 10.0))
        assert last_reply(runner).ok
    obstacles, shapes = world.obstacles(), len(world.space.shapes)
    runner.apply(cmd.AddObstacle(None, "fixed", 700.0, 500.0, 10.0))
    assert not last_reply(runner).ok and "too many obstacles (the cap is 2)" in last_reply(runner).text
    assert world.obstacles() == obstacles and len(world.space.shapes) == shapes


def test_remove_and_move(config, tmp_path):
    runner = make_runner(config, tmp_path)
    world = runner.live.lab.plant.world
    runner.apply(cmd.AddObstacle(None, "removable", 500.0, 400.0, 20.0))
    (block,) = world.obstacles()
    runner.apply(cmd.MoveObstacle(None, block.id, 520.0, 410.0))
    assert last_reply(runner).ok
    (moved,) = world.obstacles()
    assert (moved.id, moved.x, moved.y) == (block.id, 520.0, 410.0)
    assert world.space.point_query_nearest((520.0, 410.0), 0.0, ALL_SHAPES).shape.body is world._obstacles[block.id].body
    runner.apply(cmd.RemoveObstacle(None, block.id))
    assert last_reply(runner).ok and world.obstacles() == () and obstacle_shapes(world) == 0


def test_unknown_ids_and_bad_moves_refused(config, tmp_path):
    runner = make_runner(config, tmp_path, scenario="paper-8b")
    world = runner.live.lab.plant.world
    obstacles, shapes = world.obstacles(), len(world.space.shapes)
    for command in (cmd.RemoveObstacle(2, 99), cmd.MoveObstacle(2, 99, 500.0, 500.0)):
        runner.apply(command)
        assert not last_reply(runner).ok and "no obstacle with id 99" in last_reply(runner).text
    post = obstacles[0]
    runner.apply(cmd.MoveObstacle(2, post.id, 150.0, 120.0))  # onto the box
    assert not last_reply(runner).ok and "overlap the box" in last_reply(runner).text
    assert world.obstacles() == obstacles and len(world.space.shapes) == shapes


# -- parameters and restarts -------------------------------------------------------------------


def test_set_parameters_reach_the_learner_and_the_arbitrator(config, tmp_path):
    runner = make_runner(config, tmp_path)
    runner.live.step()
    runner.apply(cmd.SetParameters(None, rl_probability=1.0, epsilon=1.0, mu=0.0, tau=0.5))
    maker = runner.live.lab.maker
    assert (maker.learner.config.epsilon, maker.learner.config.mu, maker.learner.tau) == (1.0, 0.0, 0.5)
    assert maker.arbitrator.rl_probability == 1.0
    snap = runner.live.build_snapshot()
    assert (snap.epsilon, snap.mu, snap.tau, snap.rl_probability) == (1.0, 0.0, 0.5, 1.0)
    runner.live.step()
    runner.live.step()
    # Eq. 1 with eps = 1, mu = 0: Q(s, a1..ai) = r, exactly; only RL won (probability 1).
    record = runner.live.lab.learning.records[-1]
    assert record.mechanism == RL
    for i, table in enumerate(maker.learner.tables):
        assert table.value(record.state, record.actions[: i + 1]) == record.reward
    assert maker.learner.tau == pytest.approx(0.5 * config.learning.tau_decay ** 2)
    # The next round keeps them.
    step_rounds(runner, 1)
    for _ in range(5):
        runner.live.step()
    maker = runner.live.lab.maker
    assert (maker.learner.config.epsilon, maker.learner.config.mu, maker.arbitrator.rl_probability) == (1.0, 0.0, 1.0)
    assert maker.counts == {RL: 5, GA: 0}


def test_parameters_left_out_stay(config, tmp_path):
    runner = make_runner(config, tmp_path)
    runner.apply(cmd.SetParameters(None, mu=0.5))
    learner = runner.live.lab.maker.learner
    assert (learner.config.epsilon, learner.config.mu, learner.tau) == (config.learning.epsilon, 0.5, config.learning.tau0)
    assert runner.live.lab.maker.arbitrator.rl_probability == config.arbitration.rl_probability


@pytest.mark.parametrize(
    "command, check",
    [
        (cmd.SetAlgorithm(1, "single"), lambda r: r.live.algorithm == "single" and r.live.lab.maker.learner.algorithm == "single"),
        (cmd.SetScenario(1, "paper-8b", SCENARIOS), lambda r: r.live.scenario_name == "paper-8b" and len(r.live.lab.plant.world.obstacles()) == 8),
        (cmd.SetSeed(1, 11), lambda r: r.live.seed == 11),
    ],
)
def test_restarts_at_round_zero_with_empty_tables(config, tmp_path, command, check):
    runner = make_runner(config, tmp_path)
    step_rounds(runner, 1)
    runner.apply(cmd.SetMode(None, cmd.EVALUATE))
    runner.live.step()
    assert runner.live.round == 1 and any(len(t) for t in runner.live.lab.maker.learner.tables)
    runner.apply(command)
    assert last_reply(runner).ok and "empty tables, round 0" in last_reply(runner).text
    assert check(runner)
    assert runner.live.round == 0 and list(runner.live.rounds.so_far.steps) == [] and list(runner.live.rounds.so_far.rewards) == [] and runner.live.visited == set()
    assert all(len(t) == 0 for t in runner.live.lab.maker.learner.tables) and runner.live.lab.learning.records == []
    assert runner.live.mode == cmd.TRAIN and runner.live.knowledge is None
    snap = runner.live.build_snapshot()
    assert (snap.round, snap.step, snap.rounds.steps) == (0, 0, ())


def test_new_seed_gives_that_seeds_rounds(config, open_floor, tmp_path):
    runner = make_runner(config, tmp_path)
    step_rounds(runner, 1)
    runner.apply(cmd.SetSeed(None, 12))
    step_rounds(runner, 2)
    results, _ = train_rounds(RoundsPlan(config, open_floor, rounds=2, seed=12))
    assert list(runner.live.rounds.so_far.rewards) == [r.total_reward for r in results]


# -- knowledge -----------------------------------------------------------------------------------


def test_save_and_load_round_trip(config, tmp_path):
    runner = make_runner(config, tmp_path)
    step_rounds(runner, 1)
    runner.apply(cmd.SaveKnowledge(5, "first.npz"))
    reply = last_reply(runner)
    path = tmp_path / "kb" / "first.npz"
    assert reply.ok and reply.client == 5 and str(path) in reply.text and path.is_file()
    saved, saved_tau = tables(runner.live.lab.maker.learner), runner.live.lab.maker.learner.tau
    step_rounds(runner, 1)
    assert not same_tables(tables(runner.live.lab.maker.learner), saved)
    runner.apply(cmd.LoadKnowledge(5, "first.npz"))
    assert last_reply(runner).ok and "evaluate" in last_reply(runner).text and runner.live.mode == cmd.EVALUATE
    assert same_tables(tables(runner.live.knowledge), saved)
    # Rounds from a knowledge base start at tau0 (learning.tau_on_load: restart), not at the saved tau.
    assert saved_tau < config.learning.tau0 and runner.live.knowledge.tau == config.learning.tau0
    assert same_tables(tables(runner.live.lab.maker.learner), saved) and runner.live.lab.learning.records == []


def test_loading_a_missing_or_mismatched_base_changes_nothing(config, tmp_path):
    runner = make_runner(config, tmp_path)
    step_rounds(runner, 1)
    runner.live.step()
    before, lab, steps = tables(runner.live.lab.maker.learner), runner.live.lab, len(runner.live.lab.learning.records)
    # The demos were trained under paper.yaml, these tests run tiny.yaml.
    for name, reason in (("paper-8b-sequential", "another setup"), ("missing.npz", "no knowledge base")):
        runner.apply(cmd.LoadKnowledge(3, name))
        reply = last_reply(runner)
        assert not reply.ok and reply.client == 3 and reason in reply.text and name in reply.text
        assert runner.live.mode == cmd.TRAIN and runner.live.knowledge is None and runner.live.lab is lab
        assert same_tables(tables(runner.live.lab.maker.learner), before) and len(runner.live.lab.learning.records) == steps


def test_another_algorithms_tables_load_under_their_algorithm(config, tmp_path):
    team = make_runner(config, tmp_path, algorithm="team")
    team.live.step()
    team.apply(cmd.SaveKnowledge(None, "team.npz"))
    saved = tables(team.live.lab.maker.learner)
    runner = make_runner(config, tmp_path)
    step_rounds(runner, 1)
    runner.apply(cmd.LoadKnowledge(3, "team.npz"))
    assert last_reply(runner).ok and "(team)" in last_reply(runner).text
    assert (runner.live.algorithm, runner.live.mode, runner.live.round, list(runner.live.rounds.so_far.steps)) == ("team", cmd.EVALUATE, 0, [])  # its own history
    assert same_tables(tables(runner.live.lab.maker.learner), saved) and runner.live.build_snapshot().algorithm == "team"


def test_the_knowledge_menu_offers_the_demos_then_the_files_here(config, tmp_path):
    runner = make_runner(config, tmp_path)
    assert runner.live.build_snapshot().knowledge_bases == ("paper-8b-sequential", "paper-8b-single")
    runner.apply(cmd.SaveKnowledge(None, "mine.npz"))
    assert runner.live.build_snapshot().knowledge_bases == ("paper-8b-sequential", "paper-8b-single", "mine.npz")  # at once
    (tmp_path / "kb" / "copied.npz").write_bytes((tmp_path / "kb" / "mine.npz").read_bytes())  # by hand, while paused
    runner.start()
    try:
        wait_for(runner, lambda s: s.knowledge_bases == ("paper-8b-sequential", "paper-8b-single", "copied.npz", "mine.npz"), timeout=5.0)
    finally:
        runner.stop()


@pytest.mark.parametrize("demo, algorithm", [("paper-8b-sequential", "sequential"), ("paper-8b-single", "single")])
def test_a_ready_trained_demo_loads_as_its_algorithm_with_its_provenance(paper_config, tmp_path, demo, algorithm):
    runner = make_runner(paper_config, tmp_path, scenario="paper-8b", algorithm="team")
    runner.apply(cmd.LoadKnowledge(1, demo))
    reply = last_reply(runner)
    assert reply.ok, reply.text
    assert f"({algorithm}, trained by `pushlab train --scenario paper-8b --rounds 1000 --algorithm {algorithm}" in reply.text
    assert (runner.live.algorithm, runner.live.mode) == (algorithm, cmd.EVALUATE)
    assert sum(len(t.blocks) for t in runner.live.knowledge.tables) > 100  # trained: many states have values


def test_knowledge_base_given_at_start_means_evaluate(config, tmp_path):
    source = make_runner(config, tmp_path)
    step_rounds(source, 1)
    path = tmp_path / "given.npz"
    save_knowledge(path, source.live.lab.maker.learner, config.state)
    runner = make_runner(config, tmp_path, knowledge=path)
    assert runner.live.mode == cmd.EVALUATE
    assert same_tables(tables(runner.live.lab.maker.learner), tables(source.live.lab.maker.learner))


# -- the thread ----------------------------------------------------------------------------------


def wait_for(runner: LabRunner, condition, timeout: float = 20.0):
    """The first snapshot that satisfies ``condition``; fails after ``timeout`` seconds."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        snap = runner.snapshot()
        if condition(snap):
            return snap
        time.sleep(0.005)
    raise AssertionError("the runner never got there")


def done(snap) -> int:
    """Decision steps made: the finished rounds', this round's recorded ones, and the one
    decided but not yet recorded (a round's first step is recorded when its second begins)."""
    return sum(snap.rounds.steps) + snap.step + (snap.mechanism is not None)


def calls(snap) -> int:
    """The lab's steps taken (``Lab.step`` calls): each decides a step, but the one that ends a
    round only learns from the round's last step (the goal is reached or the cap), deciding none."""
    return done(snap) + len(snap.rounds.steps)


@pytest.fixture
def running(config, tmp_path):
    runner = make_runner(config, tmp_path)
    runner.start()
    yield runner
    runner.stop()
    assert not runner._thread.is_alive()


def test_run_pause_single_step(running):
    runner = running
    assert done(runner.snapshot()) == 0 and not runner.snapshot().running
    runner.submit(cmd.SetSpeed(None, None))
    runner.submit(cmd.Run(None))
    wait_for(runner, lambda s: s.running and done(s) >= 10)
    runner.submit(cmd.Pause(None))
    paused = wait_for(runner, lambda s: not s.running)
    # Paused: a single step advances by exactly one (which ends the round if the pause came
    # just before its end), and the next command's effect is seen with no step in between
    # (commands and steps go through the same loop, in order).
    runner.submit(cmd.SingleStep(None))
    runner.submit(cmd.SetParameters(None, mu=0.77))
    stepped = wait_for(runner, lambda s: s.mu == 0.77)
    assert calls(stepped) == calls(paused) + 1 and not stepped.running
    runner.submit(cmd.SetParameters(None, mu=0.66))
    later = wait_for(runner, lambda s: s.mu == 0.66)
    assert calls(later) == calls(stepped)


def test_speed_limit(running):
    runner = running

    def seconds_for(steps: int) -> float:
        runner.submit(cmd.Pause(None))
        start = done(wait_for(runner, lambda s: not s.running))
        began = time.perf_counter()
        runner.submit(cmd.Run(None))
        wait_for(runner, lambda s: done(s) >= start + steps)
        return time.perf_counter() - began

    runner.submit(cmd.SetSpeed(None, None))
    unlimited = seconds_for(20)
    runner.submit(cmd.SetSpeed(None, 20.0))
    limited = seconds_for(20)
    assert limited >= 19 / 20 - 0.05  # 20 steps at 20 steps/s: 19 intervals of 50 ms at least
    assert unlimited < limited / 2
    assert runner.snapshot().steps_per_s == 20.0


def test_submit_never_blocks_and_a_full_queue_is_refused(config, tmp_path):
    runner = make_runner(config, tmp_path)  # not started: nothing takes commands off the queue
    for _ in range(1000):
        runner.submit(cmd.Pause(None))
    runner.submit(cmd.Run(9))
    assert last_reply(runner) == type(last_reply(runner))(9, False, "the lab is busy; try again")


@pytest.mark.parametrize("error", [MemoryError(), RuntimeError("the disk\nmelted")], ids=["MemoryError", "RuntimeError"])
def test_the_runner_outlives_a_command_that_fails_unexpectedly(running, monkeypatch, error):
    """A Load of a huge file can raise MemoryError inside the runner's thread: the browser that
    asked is told, and the run goes on."""
    runner = running

    def fail(path):
        raise error

    monkeypatch.setattr(runner.live, "_load_learner", fail)
    runner.live.knowledge_dir.mkdir(parents=True)
    (runner.live.knowledge_dir / "huge.npz").write_bytes(b"\0" * 64)
    runner.submit(cmd.LoadKnowledge(6, "huge.npz"))
    runner.submit(cmd.SetSpeed(None, None))
    runner.submit(cmd.Run(None))
    wait_for(runner, lambda s: s.running and done(s) >= 5)
    reply = next(r for r in runner.replies if r.client == 6)
    text = "MemoryError" if isinstance(error, MemoryError) else "RuntimeError: the disk melted"
    assert reply == type(reply)(6, False, f"LoadKnowledge failed ({text}); the run goes on")
    assert runner._thread.is_alive() and runner.live.mode == cmd.TRAIN


def test_a_drop_on_the_goal_is_refused(config, tmp_path):
    runner = make_runner(config, tmp_path)
    world = runner.live.lab.plant.world
    runner.apply(cmd.AddObstacle(4, "fixed", *world.goal, 10.0))
    assert last_reply(runner) == type(last_reply(runner))(4, False, "it would block the goal")
    assert world.obstacles() == ()


# -- snapshots -----------------------------------------------------------------------------------


N_ACTIONS = 4 * 2 + 2  # tiny.yaml: 4 contact points x 2 forces, sweep, hold


@pytest.mark.parametrize(
    "algorithm, shapes",
    [("sequential", [(N_ACTIONS,), (N_ACTIONS, N_ACTIONS)]), ("single", [(N_ACTIONS,), (N_ACTIONS,)]), ("team", [(N_ACTIONS, N_ACTIONS)])],
)
def test_q_views(config, tmp_path, algorithm, shapes):
    runner = make_runner(config, tmp_path, algorithm=algorithm)
    for _ in range(3):
        runner.live.step()
    snap = runner.live.build_snapshot()
    assert len(snap.actions) == N_ACTIONS and snap.actions[-2:] == ("sweep", "hold")
    assert [v.values.shape for v in snap.q] == shapes
    joint = runner.live.lab.learning.decision.joint
    for view in snap.q:
        assert view.probabilities.shape == view.values.shape and len(view.chosen) == view.values.ndim
        p = view.probabilities if view.values.ndim == 1 else view.probabilities[view.chosen[0]]  # the row drawn from
        row = view.values if view.values.ndim == 1 else view.values[view.chosen[0]]
        assert math.isclose(p.sum(), 1.0, abs_tol=1e-9) and (p >= 0).all()
        assert (p[np.isneginf(row)] == 0).all()
        assert p[view.chosen[-1]] > 0  # the action taken could be drawn
        for q_row, p_row in zip(np.atleast_2d(view.values), np.atleast_2d(view.probabilities)):  # every row: P given it
            assert math.isclose(p_row.sum(), 1.0, abs_tol=1e-9) if np.isfinite(q_row).any() else not p_row.any()
    assert snap.q[0].chosen[-1] == joint[0 if algorithm != "team" else -1]
    if algorithm == "sequential":
        assert snap.q[1].chosen == (joint[0], joint[1])
        assert np.isneginf(snap.q[1].values[joint[0], joint[0]])  # robot 2 cannot take robot 1's contact point
    labels = [v.robot for v in snap.q]
    assert labels == (["team"] if algorithm == "team" else ["r1", "r2"])


# -- the floor: obstacles that stay -----------------------------------------------------------------


def placed(runner: LabRunner) -> list[tuple]:
    """The obstacles of the round running now, as (kind, shape, x, y, size), in id order."""
    return [(o.kind, o.shape, round(o.x, 3), round(o.y, 3), o.size) for o in runner.live.lab.plant.world.obstacles()]


def test_the_operators_obstacles_stay_in_the_next_rounds(config, tmp_path):
    runner = make_runner(config, tmp_path, scenario="paper-8b")
    shipped = placed(runner)
    runner.apply(cmd.AddObstacle(None, "fixed", 560.0, 150.0, 12.0))
    runner.apply(cmd.RemoveObstacle(None, 0))
    runner.apply(cmd.MoveObstacle(None, 7, 330.0, 640.0))
    assert all(reply.ok for reply in runner.replies)
    expected = [*shipped[1:7], ("fixed", "circle", 330.0, 640.0, shipped[7][4]), ("fixed", "circle", 560.0, 150.0, 12.0)]
    for _ in range(2):
        step_rounds(runner, 1)
        assert placed(runner) == expected  # where the operator left them, round after round
    runner.apply(cmd.ResetRound(None))
    assert placed(runner) == expected


def test_a_kept_obstacle_keeps_its_id_so_a_command_naming_it_finds_it_after_a_restart(config, tmp_path):
    runner = make_runner(config, tmp_path, scenario="paper-8b")
    ids = [o.id for o in runner.live.lab.plant.world.obstacles()]
    runner.apply(cmd.RemoveObstacle(None, ids[0]))
    runner.apply(cmd.AddObstacle(None, "removable", 925.0, 30.0, 20.0))
    dropped = max(o.id for o in runner.live.lab.plant.world.obstacles())
    assert dropped == max(ids) + 1
    runner.apply(cmd.SetSeed(None, 3))  # a restart: round 0 is built from the floor as left
    step_rounds(runner, 1)
    assert [o.id for o in runner.live.lab.plant.world.obstacles()] == [*ids[1:], dropped]
    runner.apply(cmd.RemoveObstacle(None, dropped))
    assert runner.replies[-1].ok, runner.replies[-1].text
    runner.apply(cmd.AddObstacle(None, "removable", 925.0, 30.0, 20.0))
    assert max(o.id for o in runner.live.lab.plant.world.obstacles()) == dropped + 1  # ids are not reused


def test_without_keeping_the_next_round_has_the_scenarios_obstacles(config, tmp_path):
    runner = make_runner(config, tmp_path, scenario="paper-8b")
    shipped = placed(runner)
    runner.apply(cmd.SetKeepObstacles(None, False))
    runner.apply(cmd.AddObstacle(None, "fixed", 560.0, 150.0, 12.0))
    assert len(placed(runner)) == len(shipped) + 1  # the drop is in this round
    step_rounds(runner, 1)
    assert placed(runner) == shipped and runner.live.build_snapshot().keep_obstacles is False


def test_a_saved_floor_is_a_scenario_for_the_menu_and_every_command(config, tmp_path):
    runner = make_runner(config, tmp_path, scenario="open")
    runner.apply(cmd.AddObstacle(None, "removable", 500.0, 400.0, 20.0))
    runner.apply(cmd.AddObstacle(None, "fixed", 300.0, 500.0, 15.0))
    runner.apply(cmd.SaveFloor(None, "two-blocks.yaml"))
    path = tmp_path / "kb" / "two-blocks.yaml"
    assert runner.replies[-1].ok and str(path) in runner.replies[-1].text
    saved = load_scenario(str(path))
    assert saved.name == "two-blocks" and "open" in saved.description
    assert [(o.kind, o.x, o.y, o.extent) for o in saved.obstacles] == [("removable", 500.0, 400.0, 20.0), ("fixed", 300.0, 500.0, 15.0)]
    menu = runner.live.build_snapshot().scenarios
    assert menu[-1] == str(path)
    runner.apply(cmd.SetScenario(None, str(path), menu))
    assert runner.live.scenario_name == str(path) and [o[:2] for o in placed(runner)] == [("removable", "square"), ("fixed", "circle")]
    with pytest.raises(cmd.BadCommand):
        cmd.SaveFloor(None, "../outside.yaml")


def test_the_session_is_recorded_as_it_happens(config, tmp_path):
    runner = make_runner(config, tmp_path, scenario="paper-8b")
    assert not (tmp_path / "kb").exists()  # made at the first row
    runner.live.step()
    runner.apply(cmd.AddObstacle(3, "removable", 925.0, 30.0, 20.0))
    runner.apply(cmd.MoveObstacle(3, 0, 2000.0, 30.0))  # refused: outside the arena
    runner.apply(cmd.RemoveObstacle(3, 0))
    (folder,) = (tmp_path / "kb" / "sessions").iterdir()
    assert re.fullmatch(r"\d{4}-\d\d-\d\dT\d\d-\d\d-\d\d", folder.name)
    logged = list(csv.DictReader((folder / "injections.csv").open()))
    assert [(r["round"], r["step"], r["source"], r["action"], r["obstacle_id"], r["kind"], r["accepted"]) for r in logged] == [
        ("0", "1", "console", "add", "8", "removable", "1"),  # after the scenario's 0-7
        ("0", "1", "console", "move", "0", "fixed", "0"),
        ("0", "1", "console", "remove", "0", "fixed", "1"),
    ]  # fmt: skip
    assert logged[1]["reason"] == "outside the arena" and float(logged[0]["x"]) == 925.0
    step_rounds(runner, 2)
    rounds = list(csv.DictReader((folder / "rounds.csv").open()))
    assert [int(r["steps"]) for r in rounds] == list(runner.live.rounds.so_far.steps) and [r["round"] for r in rounds] == ["1", "2"]


def test_every_command_has_its_handler():
    commands = [c for c in vars(cmd).values() if isinstance(c, type) and issubclass(c, cmd.Command) and c is not cmd.Command]
    assert len(commands) >= 18
    live = [c for c in commands if c not in cmd.REPLAY_ONLY]
    assert [c.__name__ for c in live if c not in LiveLab.commands] == []
    assert [c.__name__ for c in cmd.REPLAY_ONLY if c in LiveLab.commands or c not in ReplayRunner.commands] == []


def test_a_command_table_finds_handlers_by_type_and_refuses_a_second_handler():
    table = cmd.CommandTable()

    @table.handles(cmd.Run, cmd.Pause)
    def run_or_pause(owner, c):
        return f"{owner}: {type(c).__name__}"

    assert table.find(cmd.Pause(1))("lab", cmd.Pause(1)) == "lab: Pause" and table.find(cmd.SingleStep(1)) is None
    assert cmd.Run in table and cmd.SingleStep not in table
    with pytest.raises(ValueError, match="two handlers of Run"):
        table.handles(cmd.Run)(run_or_pause)
