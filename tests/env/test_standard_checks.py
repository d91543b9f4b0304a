"""PettingZoo's and Gymnasium's own checks on the three environments, and their registrations."""

from __future__ import annotations

import functools
import warnings

import gymnasium
import numpy as np
import pettingzoo
import pytest
from gymnasium.utils.env_checker import check_env
from pettingzoo.test import api_test, max_cycles_test, parallel_api_test, parallel_seed_test, render_test, seed_test

import pushlab.env

OPEN = "open"  # an empty floor: short rounds


def test_aec_api(recwarn):
    api_test(pushlab.env.env(scenario=OPEN), num_cycles=1000)
    # api_test warns about what it dislikes (unbounded spaces, agent names, zero observations); none here.
    assert not [str(w.message) for w in recwarn if "pettingzoo" in str(w.filename)]


def test_parallel_api():
    parallel_api_test(pushlab.env.parallel_env(scenario=OPEN), num_cycles=1000)


def test_seeds():
    seed_test(functools.partial(pushlab.env.env, scenario=OPEN), num_cycles=200)
    parallel_seed_test(functools.partial(pushlab.env.parallel_env, scenario=OPEN), num_cycles=200)


def test_max_cycles():
    """PettingZoo's test builds both environments with their defaults (paper-8b) and max_cycles=4."""
    max_cycles_test(pushlab.env)


def test_render_modes():
    render_test(functools.partial(pushlab.env.env, scenario=OPEN))


def test_team_env_passes_gymnasium_check_env():
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # any warning of the checker's is a failure
        check_env(gymnasium.make(pushlab.env.TEAM_ID, scenario=OPEN).unwrapped, skip_render_check=True)


def test_registered_names_make_the_environments():
    aec = pettingzoo.make("aec", pushlab.env.AEC_ID, scenario=OPEN, max_cycles=3)
    aec.reset(seed=1)
    assert aec.agents == ["robot_0", "robot_1"] and aec.unwrapped.metadata["is_parallelizable"] is False
    par = pettingzoo.make("parallel", pushlab.env.PARALLEL_ID, scenario=OPEN, max_cycles=3)
    obs, _ = par.reset(seed=1)
    for _ in range(3):
        obs, *_ = par.step({a: int(np.flatnonzero(o["action_mask"])[0]) for a, o in obs.items()})
    assert par.agents == []  # truncated at max_cycles
    team = gymnasium.make(pushlab.env.TEAM_ID, scenario=OPEN)
    assert team.action_space == gymnasium.spaces.MultiDiscrete([26, 26])


@pytest.mark.parametrize("make", [pushlab.env.env, pushlab.env.parallel_env])
def test_spaces_are_the_same_objects_and_bounded(make):
    environment = make(scenario=OPEN)
    for agent in environment.possible_agents:
        assert environment.observation_space(agent) is environment.observation_space(agent)
        assert environment.action_space(agent) is environment.action_space(agent)
        features = environment.observation_space(agent)["features"]
        assert np.isfinite(features.low).all() and np.isfinite(features.high).all() and features.dtype == np.float32
        assert environment.action_space(agent).n == 26
