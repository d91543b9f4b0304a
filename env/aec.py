"""The AEC environment: the robots choose in turn, as in sequential Q-learning.

Robot i observes the world state and the actions its predecessors chose in this step, and its
mask leaves out what conflicts with them (the paper's sequential rule, as core has it); the
world advances one push period when the last robot has chosen. Because each robot's choice
depends on those before it, the environment is not parallelizable (``aec_to_parallel`` would
ask all at once): ``pushlab.env.parallel_env`` is the simultaneous setting.
"""

from __future__ import annotations

import numpy as np
from gymnasium import spaces
from gymnasium.utils import EzPickle
from pettingzoo import AECEnv
from pettingzoo.utils import AgentSelector

from .episode import Episode
from .render import METADATA, Renderer


class BoxPushAEC(AECEnv, EzPickle):
    metadata = {**METADATA, "is_parallelizable": False}

    def __init__(self, scenario="paper-8b", config=None, render_mode=None, max_cycles=None, reward="paper", human_port=None):
        EzPickle.__init__(self, scenario, config, render_mode, max_cycles, reward, human_port)
        super().__init__()
        self.episode = Episode(scenario, config, max_cycles=max_cycles, reward=reward)
        self.render_mode = render_mode
        self.renderer = Renderer(self.episode, render_mode, human_port)
        self.possible_agents = list(self.episode.agents)
        n, a = len(self.possible_agents), self.episode.actions.size
        self.none = a  # in ``predecessors``: a robot that has not chosen before this one
        extra = {"action_mask": self.episode.mask_space()}
        if n > 1:
            extra["predecessors"] = spaces.MultiDiscrete([a + 1] * (n - 1))
        space = self.episode.observation_space(**extra)
        self.observation_spaces = {agent: space for agent in self.possible_agents}
        self.action_spaces = {agent: self.episode.action_space for agent in self.possible_agents}
        self.state_space = self.episode.features_space
        self._index = {agent: i for i, agent in enumerate(self.possible_agents)}
        self._chosen: list[int] = []  # the actions executed so far in this step, in turn
        self._last: tuple[int, ...] = ()  # the last step's

    def observation_space(self, agent):
        return self.observation_spaces[agent]

    def action_space(self, agent):
        return self.action_spaces[agent]

    def reset(self, seed=None, options=None):
        self.episode.reset(seed)
        self.agents = list(self.possible_agents)
        self._chosen, self._last = [], ()
        self.rewards = dict.fromkeys(self.agents, 0.0)
        self._cumulative_rewards = dict.fromkeys(self.agents, 0.0)
        self.terminations = dict.fromkeys(self.agents, False)
        self.truncations = dict.fromkeys(self.agents, False)
        self.infos = {agent: self._info(agent) for agent in self.agents}
        self._selector = AgentSelector(self.agents)
        self.agent_selection = self._selector.reset()
        self.renderer.shown(self._last)

    def observe(self, agent):
        i = self._index[agent]
        predecessors = tuple(self._chosen[:i])
        obs = {**self.episode.observation(), "action_mask": self.episode.mask(predecessors)}
        if len(self.possible_agents) > 1:
            obs["predecessors"] = np.array(list(predecessors) + [self.none] * (len(self.possible_agents) - 1 - len(predecessors)), dtype=np.int64)
        return obs

    def state(self):
        return self.episode.state()

    def step(self, action):
        agent = self.agent_selection
        if self.terminations[agent] or self.truncations[agent]:
            self._was_dead_step(action)
            return
        i = self._index[agent]
        mask = self.episode.mask(tuple(self._chosen[:i]))
        self._chosen = self._chosen[:i] + [self.episode.executed(i, action, mask)]
        self._cumulative_rewards[agent] = 0.0
        if self._selector.is_last():
            self._last = tuple(self._chosen)
            reward, terminated, truncated = self.episode.advance(self._last)
            self._chosen = []
            self.rewards = dict.fromkeys(self.agents, reward)
            self.terminations = dict.fromkeys(self.agents, terminated)
            self.truncations = dict.fromkeys(self.agents, truncated)
            self.infos = {a: self._info(a) for a in self.agents}
            self.renderer.shown(self._last)
            self.agent_selection = self._selector.next()
        else:
            self._clear_rewards()
            self.infos[agent] = self._info(agent)
            self.agent_selection = self._selector.next()
            self.infos[self.agent_selection] = self._info(self.agent_selection)  # its mask knows its predecessors now
        self._accumulate_rewards()

    def _info(self, agent) -> dict:
        i = self._index[agent]
        return self.episode.info(i, self.episode.mask(tuple(self._chosen[:i])))

    def render(self):
        return self.renderer.render(self._last)

    def close(self):
        self.renderer.close()
