"""PushLab as a PettingZoo environment (and a Gymnasium one for the team): box-pushing for any
multi-agent learner (docs/env.md). Needs the ``env`` extra (``pip install 'pushlab[env]'``).

- ``env(...)``: AEC, the robots choosing in turn as in sequential Q-learning;
- ``parallel_env(...)``: all robots at once, the single-agent Q-learning setting;
- ``team_env(...)``: Gymnasium, one agent choosing the joint action (team Q-learning).

Every one takes ``scenario`` (default ``"paper-8b"``), ``config`` (a file or a ``LabConfig``;
None: the default), ``render_mode`` (``human``, ``rgb_array``, ``ansi`` or None),
``max_cycles`` (None: the config's step cap), ``reward`` (``"paper"`` or ``"shaped"``) and
``human_port`` (with ``render_mode="human"``: the console on 127.0.0.1 at that port).
Registered as ``pushlab/BoxPush-v0`` (``pettingzoo.make("aec" | "parallel", ...)``) and
``pushlab/BoxPushTeam-v0`` (``gymnasium.make``).
"""

from __future__ import annotations

import gymnasium
from pettingzoo.utils import OrderEnforcingWrapper

from .aec import BoxPushAEC
from .parallel import BoxPushParallel
from .team import BoxPushTeam

raw_env = BoxPushAEC
AEC_ID = PARALLEL_ID = "pushlab/BoxPush-v0"
TEAM_ID = "pushlab/BoxPushTeam-v0"


def env(scenario="paper-8b", config=None, render_mode=None, max_cycles=None, seed=None, reward="paper", human_port=None):
    """The AEC environment, behind PettingZoo's order-enforcing wrapper; ``seed``: the first
    ``reset()``'s, when it is given none (``reset(seed=...)`` seeds it too)."""
    return _seeded(OrderEnforcingWrapper(BoxPushAEC(scenario, config, render_mode, max_cycles, reward, human_port)), seed)


def parallel_env(scenario="paper-8b", config=None, render_mode=None, max_cycles=None, seed=None, reward="paper", human_port=None):
    """The parallel environment (all robots at once); ``seed`` as for ``env``."""
    return _seeded(BoxPushParallel(scenario, config, render_mode, max_cycles, reward, human_port), seed)


def team_env(scenario="paper-8b", config=None, render_mode=None, max_cycles=None, seed=None, reward="paper", human_port=None):
    """The team environment (Gymnasium, one agent, the joint action); ``seed`` as for ``env``."""
    return _seeded(BoxPushTeam(scenario, config, render_mode, max_cycles, reward, human_port), seed)


def _seeded(environment, seed):
    if seed is not None:
        environment.unwrapped.episode.preset(seed)
    return environment


def _register() -> None:
    """``pettingzoo.make`` and ``gymnasium.make`` find the environments by name."""
    try:
        from pettingzoo import register
    except ImportError:  # a PettingZoo without a registry: env() and parallel_env() still work
        register = None
    if register is not None:
        register("aec", AEC_ID, entry_point=env)
        register("parallel", PARALLEL_ID, entry_point=parallel_env)
    if TEAM_ID not in gymnasium.registry:
        gymnasium.register(TEAM_ID, entry_point=team_env)


_register()

__all__ = ["env", "parallel_env", "raw_env", "team_env", "BoxPushAEC", "BoxPushParallel", "BoxPushTeam"]
