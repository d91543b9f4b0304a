"""What the environments do beyond the standard checks: the same seed gives the same episode,
the masks are core's rules, an action outside them is held and flagged, PushLab's own learner
through the AEC env plays `pushlab run`'s rounds, pickling, the rewards, the infos, rendering
and bad input."""

from __future__ import annotations

import importlib.util
import math
import pickle
from pathlib import Path

import cv2
import numpy as np
import pytest
from gymnasium.utils.env_checker import data_equivalence

import pushlab.env
from pushlab.app.cli import main
from pushlab.core.qlearning import SequentialQLearner, SingleAgentQLearner
from pushlab.core.schema import ConfigError
from pushlab.core.state import StateEncoder
from pushlab.robots.drivers import Phase
from pushlab.vision.detector import BlobDetector
from pushlab.vision.profile import load_profile

ROOT = Path(__file__).resolve().parents[2]
HOLD, SWEEP = 25, 24

# The open floor with a removable block on the box's way to the goal and a post beside it: the sweep comes and goes.
BLOCKED_FLOOR = """
name: blocked-open
arena: {width: 950, height: 700}
box: {width: 120, height: 80, x: 150, y: 120, angle_deg: 0}
goal: {x: 800, y: 580, tolerance: 25}
robots:
  - {name: r1, kind: mobile, x: 150, y: 55}
  - {name: r2, kind: mobile, x: 80, y: 120}
obstacles:
  - {kind: removable, shape: square, x: 265, y: 205, size: 30}
  - {kind: fixed, shape: circle, x: 330, y: 120, radius: 25}
"""


def example(name: str):
    spec = importlib.util.spec_from_file_location(name, ROOT / "examples" / f"{name}.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


@pytest.fixture
def blocked_floor(tmp_path) -> Path:
    path = tmp_path / "blocked-open.yaml"
    path.write_text(BLOCKED_FLOOR)
    return path


def random_actions(observations: dict, rng: np.random.Generator) -> dict:
    return {agent: int(rng.choice(np.flatnonzero(obs["action_mask"]))) for agent, obs in observations.items()}


def test_the_parallel_env_repeats_200_steps_for_a_seed_and_differs_for_another():
    def play(seed: int) -> list:
        environment = pushlab.env.parallel_env(scenario="paper-8b")
        observations, infos = environment.reset(seed=seed)
        rng = np.random.default_rng(7)
        trace = [(observations, infos)]
        for _ in range(200):
            out = environment.step(random_actions(observations, rng))
            observations = out[0]
            trace.append(out)
            assert environment.agents, "a round of paper-8b lasts longer than 200 random steps"
        return trace

    first, again, other = play(5), play(5), play(6)
    assert len(first) == 201
    for a, b in zip(first, again):
        assert data_equivalence(a, b)
    assert not data_equivalence(first[-1][0], other[-1][0])


def test_aec_masks_are_the_sequential_learners_choices_and_parallel_masks_the_single_learners(blocked_floor):
    aec = pushlab.env.env(scenario=str(blocked_floor))
    raw = aec.unwrapped
    episode = raw.episode
    robots, actions = episode.robots, episode.actions
    rng = np.random.default_rng(3)
    sequential = SequentialQLearner(episode.config.learning, actions, robots, rng)
    encoder = StateEncoder(episode.config.state)
    aec.reset(seed=2)
    sweep_seen = set()
    chosen = ()
    for turn, agent in enumerate(aec.agent_iter(max_iter=600)):
        obs, _, terminated, truncated, info = aec.last()
        if terminated or truncated:
            aec.step(None)
            continue
        i = raw.possible_agents.index(agent)
        chosen = chosen[:i]
        truth = encoder.encode(episode.lab.plant.view())  # the ground truth, encoded afresh
        assert obs["state"] == truth.index
        sweep_ok = truth.removable_in_path and any(r.can_sweep for r in robots)
        row = np.isfinite(sequential.tables[i].template[chosen])  # what the learner can ever choose after the predecessors
        row[SWEEP] &= sweep_ok
        assert np.array_equal(obs["action_mask"].astype(bool), row), (turn, chosen)
        assert np.array_equal(info["action_mask"], obs["action_mask"])
        assert list(obs["predecessors"][:i]) == list(chosen) and all(v == 26 for v in obs["predecessors"][i:])
        sweep_seen.add(bool(obs["action_mask"][SWEEP]))
        action = int(rng.choice(np.flatnonzero(obs["action_mask"])))
        chosen += (action,)
        aec.step(action)
    assert sweep_seen == {True, False}, "the sweep was allowed in some states and not in others"

    parallel = pushlab.env.parallel_env(scenario=str(blocked_floor))
    single = SingleAgentQLearner(episode.config.learning, actions, robots, rng)
    observations, infos = parallel.reset(seed=2)
    sweep_seen = set()
    for _ in range(300):
        if not parallel.agents:
            break
        truth = encoder.encode(parallel.unwrapped.episode.lab.plant.view())
        for i, agent in enumerate(parallel.agents):
            row = np.isfinite(single.tables[i].template)
            row[SWEEP] &= truth.removable_in_path and robots[i].can_sweep
            assert np.array_equal(observations[agent]["action_mask"].astype(bool), row)
            sweep_seen.add(bool(row[SWEEP]))
        observations, *_ = parallel.step(random_actions(observations, rng))
    assert sweep_seen == {True, False}


def test_an_action_outside_the_mask_is_held_and_flagged():
    aec = pushlab.env.env(scenario="open")
    aec.reset(seed=0)
    lab = lambda: aec.unwrapped.episode.lab  # noqa: E731 - a new lab every round
    obs, *_ = aec.last()
    assert obs["action_mask"][HOLD] == 0
    aec.step(HOLD)  # robot_0 may not hold: no one swept
    push = 0  # right side, first point, low force
    obs, *_ = aec.last()
    assert obs["action_mask"][push] == 1
    aec.step(push)
    record = lab().records[-1]
    assert record.actions == (HOLD, push)
    assert aec.infos["robot_0"]["illegal"] is True and aec.infos["robot_1"]["illegal"] is False
    assert lab().reading().robots[0].phase != Phase.PUSH

    aec.step(push)  # robot_0 pushes at the point robot_1 then picks too: a conflict, held
    obs, *_ = aec.last()
    assert obs["action_mask"][push] == 0 and list(obs["predecessors"]) == [push]
    aec.step(np.int32(push))
    assert lab().records[-1].actions == (push, HOLD)
    assert aec.infos["robot_1"]["illegal"] is True and aec.infos["robot_0"]["illegal"] is False

    parallel = pushlab.env.parallel_env(scenario="open")
    parallel.reset(seed=0)
    _, _, _, _, infos = parallel.step({"robot_0": SWEEP, "robot_1": 3})  # no block in the way: no sweep
    assert infos["robot_0"]["illegal"] and not infos["robot_1"]["illegal"]
    assert parallel.unwrapped.episode.lab.records[-1].actions == (HOLD, 3)


def test_actions_outside_the_space_are_refused_in_one_line():
    parallel = pushlab.env.parallel_env(scenario="open")
    parallel.reset(seed=0)
    for bad in (26, -1, 2.5, "push", None):
        with pytest.raises(ValueError, match=r"robot_0's action must be a whole number in 0\.\.25") as error:
            parallel.step({"robot_0": bad, "robot_1": 0})
        assert "\n" not in str(error.value)
    with pytest.raises(ValueError, match="no action for robot_1"):
        parallel.step({"robot_0": 0})
    with pytest.raises(ValueError, match="not in the episode: robot_9"):
        parallel.step({"robot_0": 0, "robot_1": 1, "robot_9": 0})
    parallel.step({"robot_0": 0, "robot_1": 7})  # and the episode goes on
    assert parallel.unwrapped.episode.cycles == 1
    team = pushlab.env.team_env(scenario="open")
    team.reset(seed=0)
    with pytest.raises(ValueError, match="a joint action is 2 actions"):
        team.step([1, 2, 3])


def test_pushlab_learner_through_the_aec_env_writes_pushlab_runs_rounds_csv(tmp_path):
    """examples/pushlab_learner_aec.py: PushLab's sequential learner choosing robot by robot gives
    the rounds `pushlab run` plays with the GA off, to the last digit of rounds.csv."""
    learner = example("pushlab_learner_aec")
    rows = learner.play("open", 2, 4)
    assert main(["run", "--scenario", "open", "--rounds", "2", "--seed", "4", "--set", "arbitration.rl_probability=1", "--out", str(tmp_path / "run")]) == 0
    lines = (tmp_path / "run" / "rounds.csv").read_text().splitlines()[1:]
    assert [line.split(",") for line in lines] == [[str(r), str(s), f"{t:.6f}", str(int(ok))] for r, s, t, ok in rows]
    assert all(ok for *_, ok in rows) and rows[0][1] > 50


@pytest.mark.parametrize("make", [pushlab.env.env, pushlab.env.parallel_env, pushlab.env.team_env])
def test_a_pickled_env_plays_the_same_episode(make):
    def first_steps(environment) -> list:
        rng = np.random.default_rng(0)
        if make is pushlab.env.env:
            environment.reset(seed=3)
            out = []
            for agent in environment.agent_iter(max_iter=40):
                obs, reward, *_ = environment.last()
                out.append((obs["state"], reward))
                environment.step(int(rng.choice(np.flatnonzero(obs["action_mask"]))))
            return out
        if make is pushlab.env.parallel_env:
            observations, _ = environment.reset(seed=3)
            out = []
            for _ in range(20):
                observations, rewards, *_ = environment.step(random_actions(observations, rng))
                out.append((observations["robot_0"]["state"], rewards["robot_0"]))
            return out
        obs, _ = environment.reset(seed=3)
        out = []
        for _ in range(20):
            joint = [int(rng.choice(np.flatnonzero(row))) for row in obs["action_mask"]]
            obs, reward, *_ = environment.step(joint)
            out.append((obs["state"], reward))
        return out

    original = make(scenario="open")
    copy = pickle.loads(pickle.dumps(original))
    assert first_steps(copy) == first_steps(original)


# The box starts a short way from the goal: random pushes get it there.
NEAR_GOAL = """
name: near-goal
arena: {width: 950, height: 700}
box: {width: 120, height: 80, x: 740, y: 540, angle_deg: 0}
goal: {x: 800, y: 580, tolerance: 25}
robots:
  - {name: r1, kind: mobile, x: 740, y: 470}
  - {name: r2, kind: mobile, x: 660, y: 540}
"""


def test_the_shaped_reward_is_the_papers_as_a_share_of_the_start_distance_less_a_step_cost_plus_the_goal(tmp_path):
    floor = tmp_path / "near-goal.yaml"
    floor.write_text(NEAR_GOAL)

    def play(reward: str) -> tuple[list[float], bool, float]:
        environment = pushlab.env.parallel_env(scenario=str(floor), reward=reward)
        observations, infos = environment.reset(seed=1)
        (bx, by, _), goal = infos["robot_0"]["box"], environment.unwrapped.episode.scenario.goal
        rng = np.random.default_rng(1)
        rewards, terminated = [], False
        while environment.agents:
            observations, r, terms, _, _ = environment.step(random_actions(observations, rng))
            rewards.append(r["robot_0"])
            terminated = terms["robot_0"]
        return rewards, terminated, math.hypot(bx - goal.x, by - goal.y)

    paper, reached, start = play("paper")
    shaped, _, _ = play("shaped")
    assert reached and len(paper) == len(shaped) > 5
    expected = [p / start - 0.001 for p in paper]
    expected[-1] += 1.0
    assert np.allclose(shaped, expected, rtol=0, atol=1e-12)
    assert start - 25.0 <= sum(paper) <= start  # the box came from the start to within the goal's tolerance


def test_infos_tell_the_box_the_blocked_robots_and_no_clock():
    parallel = pushlab.env.parallel_env(scenario="open")
    observations, infos = parallel.reset(seed=0)
    assert set(infos["robot_0"]) == {"action_mask", "illegal", "blocked", "box", "round", "step"}
    rng = np.random.default_rng(0)
    blocked_steps = 0
    for _ in range(150):
        joint = random_actions(observations, rng)
        joint["robot_1"] = joint["robot_0"]  # the same spot: one of them is kept off it
        observations, _, _, _, infos = parallel.step(joint)
        lab = parallel.unwrapped.episode.lab
        assert infos["robot_0"]["box"] == pytest.approx(lab.box_pose())
        assert sum(infos[a]["blocked"] for a in infos) == lab.records[-1].blocked
        blocked_steps += lab.records[-1].blocked > 0
    assert blocked_steps > 10


def test_rgb_render_shows_the_box_where_it_is_and_ansi_says_so():
    environment = pushlab.env.parallel_env(scenario="open", render_mode="rgb_array")
    observations, _ = environment.reset(seed=0)
    rng = np.random.default_rng(0)
    for _ in range(30):
        observations, *_ = environment.step(random_actions(observations, rng))
    frame = environment.render()
    assert frame.dtype == np.uint8 and frame.ndim == 3 and frame.shape[2] == 3
    detections = BlobDetector(load_profile(), arena=(950, 700)).detect(cv2.cvtColor(frame, cv2.COLOR_RGB2BGR))
    x, y, _ = environment.unwrapped.episode.lab.box_pose()
    assert detections.box is not None and math.hypot(detections.box.x - x, detections.box.y - y) < 3.0
    assert len(detections.robots) == 2

    text = pushlab.env.parallel_env(scenario="open", render_mode="ansi")
    text.reset(seed=0)
    text.step({"robot_0": 0, "robot_1": 7})
    line = text.render()
    assert line.startswith("round 0 step 1: box at (") and "robot_0 right" in line and "\n" not in line


def test_bad_arguments_are_refused_in_one_line():
    for kwargs, message in (
        ({"scenario": "no-such-floor"}, "no-such-floor"),
        ({"reward": "dense"}, "reward must be one of paper, shaped"),
        ({"max_cycles": 0}, "max_cycles must be a whole number of at least 1"),
        ({"render_mode": "window"}, "render_mode must be one of human, rgb_array, ansi"),
        ({"human_port": 8080}, "human_port serves the console for render_mode='human' only"),
    ):
        with pytest.raises((ValueError, ConfigError), match=message) as error:
            pushlab.env.parallel_env(**kwargs)
        assert "\n" not in str(error.value)
    environment = pushlab.env.parallel_env(scenario="open")
    with pytest.raises(ValueError, match=r"seed must be a whole number in \[0, 2\^63\)"):
        environment.reset(seed=-3)


def test_seeds_follow_pushlab_runs_rounds():
    """reset(seed=s) is round 0 of seed s; each reset() after it the next round, drawing from the
    streams `pushlab run --seed s` gives that round; env(seed=s) presets it."""
    from pushlab.robots.lab import round_seed, round_streams

    def streams(environment) -> tuple:
        seed = environment.unwrapped.episode.decision_seed
        return seed.entropy, seed.spawn_key

    def run_streams(seed: int, round_index: int) -> tuple:
        decisions = round_streams(round_seed(seed, round_index))[1]
        return decisions.entropy, decisions.spawn_key

    a = pushlab.env.parallel_env(scenario="open", max_cycles=3)
    a.reset(seed=9)
    assert streams(a) == run_streams(9, 0)
    a.reset()
    b = pushlab.env.parallel_env(scenario="open", max_cycles=3, seed=9)
    b.reset()
    assert streams(b) == run_streams(9, 0)
    b.reset()
    assert a.unwrapped.episode.round == b.unwrapped.episode.round == 1
    assert streams(a) == streams(b) == run_streams(9, 1) != run_streams(9, 0)
    assert a.unwrapped.episode.lab.round_index == 1


def test_a_finished_episode_asks_for_reset_and_a_0d_array_is_an_action():
    parallel = pushlab.env.parallel_env(scenario="open", max_cycles=2)
    with pytest.raises(ValueError, match=r"call reset\(\) first"):
        parallel.step({"robot_0": 0, "robot_1": 7})  # before the first reset
    parallel.reset(seed=0)
    for _ in range(2):
        parallel.step({"robot_0": np.array(0), "robot_1": np.array(7, dtype=np.int32)})
    assert parallel.agents == []
    with pytest.raises(ValueError, match=r"the episode is over .*: call reset\(\) first"):
        parallel.step({"robot_0": 0, "robot_1": 7})
    team = pushlab.env.team_env(scenario="open", max_cycles=1)
    team.reset(seed=0)
    assert team.step(np.array([0, 7]))[3] is True  # truncated
    with pytest.raises(ValueError, match=r"call reset\(\) first"):
        team.step(np.array([0, 7]))


def test_a_taken_human_port_is_one_line():
    import socket

    with socket.socket() as taken:
        taken.bind(("127.0.0.1", 0))
        taken.listen()
        port = taken.getsockname()[1]
        with pytest.raises(ValueError, match=rf"human_port={port}: the console cannot serve there") as error:
            pushlab.env.parallel_env(scenario="open", render_mode="human", human_port=port)
        assert "\n" not in str(error.value)
