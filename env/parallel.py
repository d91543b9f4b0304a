"""The parallel environment: every robot chooses at once, the single-agent Q-learning setting.

Each robot's mask holds what it may do on its own (the sweep only if it can sweep); two robots
that pick one contact spot are settled as the lab settles them: one of them waits the period out
(``infos[robot]["blocked"]``).
"""

from __future__ import annotations

from gymnasium.utils import EzPickle
from pettingzoo import ParallelEnv

from .episode import Episode
from .render import METADATA, Renderer


class BoxPushParallel(ParallelEnv, EzPickle):
    metadata = {**METADATA, "is_parallelizable": True}

    def __init__(self, scenario="paper-8b", config=None, render_mode=None, max_cycles=None, reward="paper", human_port=None):
        EzPickle.__init__(self, scenario, config, render_mode, max_cycles, reward, human_port)
        self.episode = Episode(scenario, config, max_cycles=max_cycles, reward=reward)
        self.render_mode = render_mode
        self.renderer = Renderer(self.episode, render_mode, human_port)
        self.possible_agents = list(self.episode.agents)
        self.agents = []
        space = self.episode.observation_space(action_mask=self.episode.mask_space())
        self.observation_spaces = {agent: space for agent in self.possible_agents}
        self.action_spaces = {agent: self.episode.action_space for agent in self.possible_agents}
        self.state_space = self.episode.features_space
        self._last: tuple[int, ...] = ()

    def observation_space(self, agent):
        return self.observation_spaces[agent]

    def action_space(self, agent):
        return self.action_spaces[agent]

    def reset(self, seed=None, options=None):
        self.episode.reset(seed)
        self.agents = list(self.possible_agents)
        self._last = ()
        self.renderer.shown(self._last)
        return self._observations(), self._infos()

    def step(self, actions):
        if not self.agents:
            raise ValueError("the episode is over (the goal, max_cycles or the step cap): call reset() first")
        unknown = set(actions) - set(self.agents)
        if unknown:
            raise ValueError(f"actions for agents not in the episode: {', '.join(sorted(map(str, unknown)))}")
        missing = [agent for agent in self.agents if agent not in actions]
        if missing:
            raise ValueError(f"no action for {', '.join(missing)}: every robot acts at every step")
        episode = self.episode
        self._last = tuple(episode.executed(i, actions[agent], episode.mask((), i)) for i, agent in enumerate(self.agents))
        reward, terminated, truncated = episode.advance(self._last)
        observations, infos = self._observations(), self._infos()
        rewards = dict.fromkeys(self.agents, reward)
        terminations = dict.fromkeys(self.agents, terminated)
        truncations = dict.fromkeys(self.agents, truncated)
        self.renderer.shown(self._last)
        if terminated or truncated:
            self.agents = []
        return observations, rewards, terminations, truncations, infos

    def _observations(self) -> dict:
        shared = self.episode.observation()
        return {agent: {**shared, "action_mask": self.episode.mask((), i)} for i, agent in enumerate(self.agents)}

    def _infos(self) -> dict:
        return {agent: self.episode.info(i, self.episode.mask((), i)) for i, agent in enumerate(self.agents)}

    def state(self):
        return self.episode.state()

    def render(self):
        return self.renderer.render(self._last)

    def close(self):
        self.renderer.close()
