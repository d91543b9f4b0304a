"""The team environment (Gymnasium): one agent chooses the joint action, team Q-learning's view.

The action is every robot's at once (``MultiDiscrete``). ``action_mask[i]`` holds what robot i
may choose on its own; the joint action is then checked robot by robot in their sequence, as
sequential Q-learning's rule has it (and team Q-learning's table holds only the joint actions
that pass): a robot whose action conflicts with its predecessors' holds, flagged in
``info["illegal"]`` (one flag per robot).
"""

from __future__ import annotations

import gymnasium
import numpy as np
from gymnasium import spaces
from gymnasium.utils import EzPickle

from .episode import Episode
from .render import METADATA, Renderer


class BoxPushTeam(gymnasium.Env, EzPickle):
    metadata = METADATA

    def __init__(self, scenario="paper-8b", config=None, render_mode=None, max_cycles=None, reward="paper", human_port=None):
        EzPickle.__init__(self, scenario, config, render_mode, max_cycles, reward, human_port)
        self.episode = Episode(scenario, config, max_cycles=max_cycles, reward=reward)
        self.render_mode = render_mode
        self.renderer = Renderer(self.episode, render_mode, human_port)
        n, a = len(self.episode.agents), self.episode.actions.size
        self.observation_space = self.episode.observation_space(action_mask=self.episode.mask_space(n))
        self.action_space = spaces.MultiDiscrete([a] * n)
        self._last: tuple[int, ...] = ()

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        self.episode.reset(seed)
        self._last = ()
        self.renderer.shown(self._last)
        return self._observation(), self._info()

    def step(self, action):
        episode = self.episode
        joint = np.asarray(action).reshape(-1).tolist()
        if len(joint) != len(episode.agents):
            raise ValueError(f"a joint action is {len(episode.agents)} actions, one per robot, got {action!r}")
        chosen: tuple[int, ...] = ()
        for i, a in enumerate(joint):
            chosen += (episode.executed(i, a, episode.mask(chosen)),)
        self._last = chosen
        reward, terminated, truncated = episode.advance(chosen)
        self.renderer.shown(self._last)
        return self._observation(), reward, terminated, truncated, self._info()

    def _observation(self) -> dict:
        mask = np.stack([self.episode.mask(())] * len(self.episode.agents))
        return {**self.episode.observation(), "action_mask": mask}

    def _info(self) -> dict:
        """The first robot's info, with ``illegal`` and ``blocked`` for every robot."""
        infos = [self.episode.info(i, self.episode.mask(())) for i in range(len(self.episode.agents))]
        return {**infos[0], "action_mask": np.stack([info["action_mask"] for info in infos]),
                "illegal": tuple(info["illegal"] for info in infos), "blocked": tuple(info["blocked"] for info in infos)}  # fmt: skip

    def render(self):
        return self.renderer.render(self._last)

    def close(self):
        self.renderer.close()
