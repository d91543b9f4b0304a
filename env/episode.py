"""What the three environments share: a scenario's rounds on the lab's face, observed, masked,
executed and rewarded one world step at a time.

A round is a ``Lab`` (robots/lab.py) driven through its two halves: ``act(joint)`` executes a
joint action chosen by the environment's agents (PushLab's own learners stand aside), then
``observe()`` shows its outcome, learned from as PushLab learns: the paper's reward, the goal,
the step cap. The environment reads the lab between steps with ``reading()`` only.

Rounds follow ``pushlab run``'s seeds: ``reset(seed=s)`` starts round 0 of seed s, every later
``reset()`` the next round, so that an episode is the round ``pushlab run --seed s`` plays for the
same actions.
"""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path

import cv2
import numpy as np
from gymnasium import spaces

from ..app.config import AppConfig, load_app_config
from ..core.actions import ActionSet
from ..core.state import StateEncoder
from ..core.world import REMOVABLE, Box, WorldView
from ..robots.config import LabConfig
from ..robots.drivers import Phase
from ..robots.lab import Lab, LabReading, round_seed, round_streams
from ..robots.scenario import ROBOT_RADIUS, Scenario, load_scenario
from ..vision.profile import DEFAULT_PROFILE, load_profile
from ..vision.virtual_camera import Scene, VirtualCamera

REWARDS = ("paper", "shaped")
NEAREST_OBSTACLES = 4  # obstacles in the feature vector, nearest the box first
SHAPED_STEP_COST = 0.001  # the shaped reward's cost of a step
SHAPED_GOAL_BONUS = 1.0  # ... and its bonus at the goal
GOAL_BGR = (40, 180, 230)  # the goal's ring in rendered frames: the console's yellow


def agent_names(n: int) -> list[str]:
    return [f"robot_{i}" for i in range(n)]


class Episode:
    """A scenario's rounds for an environment: spaces, observations, masks, one world step at a time.

    ``scenario``: a shipped scenario's name, a file, or a ``Scenario``; ``config``: a config
    file, a ``LabConfig``, or None (the default config); ``max_cycles``: world steps before an
    episode is truncated (None: the config's step cap, which truncates it in any case);
    ``reward``: ``"paper"`` (eq. 2: how much closer the box came to the goal, shared) or
    ``"shaped"`` (the same as a share of the start's distance to the goal, less
    ``SHAPED_STEP_COST`` a step, plus ``SHAPED_GOAL_BONUS`` at the goal).
    """

    def __init__(self, scenario: str | Path | Scenario, config: str | Path | LabConfig | None, *, max_cycles: int | None, reward: str):
        if reward not in REWARDS:
            raise ValueError(f"reward must be one of {', '.join(REWARDS)}, got {reward!r}")
        if max_cycles is not None and (isinstance(max_cycles, bool) or not isinstance(max_cycles, int) or max_cycles < 1):
            raise ValueError(f"max_cycles must be a whole number of at least 1 (or None), got {max_cycles!r}")
        self.config = config if isinstance(config, LabConfig) else load_app_config() if config is None else load_app_config(config)
        self.scenario = scenario if isinstance(scenario, Scenario) else load_scenario(str(scenario))
        self.max_cycles = max_cycles
        self.reward_kind = reward
        self.seed: int | None = None
        self.round = -1
        self.lab = Lab(self.config, self.scenario, round_seed(0, 0))
        self.robots = self.lab.robots
        self.agents = agent_names(len(self.robots))
        box = self.scenario.box
        self.actions = ActionSet(self.config.actions, box.width, box.height)  # the masks, as core builds them
        self.action_names = self.actions.names()  # each action's short name, by index ("right mid high", ..., "sweep", "hold")
        self.encoder = StateEncoder(self.config.state)
        self.reading: LabReading = self.lab.reading()
        self._shared: dict | None = None  # this world step's ``observation``
        self.cycles = 0
        self.over = True  # until the first reset
        self.illegal = [False] * len(self.robots)
        self._masks: dict[tuple[tuple[int, ...], bool], np.ndarray] = {}
        self._start_distance = 1.0
        self._camera: VirtualCamera | None = None
        self._make_spaces()

    # -- spaces ------------------------------------------------------------------------------

    def _make_spaces(self) -> None:
        n, a = len(self.robots), self.actions.size
        state = self.config.state
        self.n_features = 4 + 4 * n + 5 * NEAREST_OBSTACLES
        self.features_space = spaces.Box(-1.0, 1.0, (self.n_features,), np.float32)
        self.action_space = spaces.Discrete(a)
        self.parts = {
            "state": spaces.Discrete(state.n_states),
            "goal_bin": spaces.Discrete(state.n_theta),
            "sectors": spaces.MultiBinary(state.n_sectors),
            "features": self.features_space,
        }

    def observation_space(self, **extra: spaces.Space) -> spaces.Dict:
        """The state and its parts, the features, and ``extra`` (a mask, the predecessors)."""
        return spaces.Dict({**self.parts, **extra})

    def mask_space(self, *shape: int) -> spaces.Box:
        return spaces.Box(0, 1, (*shape, self.actions.size), np.int8)

    # -- rounds ------------------------------------------------------------------------------

    def preset(self, seed: int) -> None:
        """The seed the first ``reset()`` without one starts from (``env(seed=...)``)."""
        self.seed = _checked_seed(seed)

    def reset(self, seed: int | None) -> None:
        """Round 0 of ``seed``, or (None) the next round of the seed last given; a new
        environment never given one draws its seed from the operating system."""
        if seed is not None:
            self.seed, self.round = _checked_seed(seed), 0
        else:
            if self.seed is None:
                self.seed = int(np.random.SeedSequence().entropy % 2**63)
            self.round += 1
        self.lab = Lab(self.config, self.scenario, round_seed(self.seed, self.round), round_index=self.round)
        self.lab.observe()
        self.cycles = 0
        self.over = False
        self.illegal = [False] * len(self.robots)
        self.reading, self._shared = self.lab.reading(), None
        self._start_distance = max(self._distance(), 1e-9)

    @property
    def decision_seed(self) -> np.random.SeedSequence:
        """The seed PushLab's own ``DecisionMaker`` draws from in this round: what lets a learner
        reproduce ``pushlab run`` (examples/pushlab_learner_aec.py)."""
        return round_streams(round_seed(self.seed if self.seed is not None else 0, max(self.round, 0)))[1]

    def advance(self, joint: tuple[int, ...]) -> tuple[float, bool, bool]:
        """Execute ``joint`` for one push period; the reward, and whether the episode is
        terminated (the goal) or truncated (``max_cycles`` or the step cap)."""
        lab = self.lab
        if self.over:
            raise ValueError("the episode is over (the goal, max_cycles or the step cap): call reset() first")
        lab.act(joint)
        record = lab.observe()
        while record is None and not lab.done:  # no current world state: the robots hold until one comes
            lab.act()
            record = lab.observe()
        self.cycles += 1
        self.reading, self._shared = lab.reading(), None
        reward = record.reward if record is not None else 0.0
        terminated = lab.done and lab.success
        truncated = not terminated and (lab.done or (self.max_cycles is not None and self.cycles >= self.max_cycles))
        self.over = terminated or truncated
        if self.reward_kind == "shaped":
            reward = reward / self._start_distance - SHAPED_STEP_COST + (SHAPED_GOAL_BONUS if terminated else 0.0)
        return float(reward), terminated, truncated

    # -- what the agents see ------------------------------------------------------------------

    def observation(self) -> dict:
        """The parts every robot shares: the state, its goal bin and sector bits, the features;
        made once a world step (the arrays are read-only: every robot is handed the same)."""
        if self._shared is None:
            r = self.reading
            cell = self.encoder.cell(r.state)
            sectors = np.array(cell.sectors, dtype=np.int8)
            features = self.features()
            for array in (sectors, features):
                array.setflags(write=False)
            self._shared = {"state": r.state, "goal_bin": cell.theta_bin, "sectors": sectors, "features": features}
        return self._shared

    def features(self) -> np.ndarray:
        """The box's pose against the goal, each robot's against the box, the nearest obstacles
        (present, where against the box, size, removable): lengths as shares of the arena, in [-1, 1]."""
        r = self.reading
        w, h = r.arena
        (bx, by, ba), (gx, gy) = r.box, r.goal
        values = [(bx - gx) / w, (by - gy) / h, math.cos(ba), math.sin(ba)]
        for robot in r.robots:
            x, y, heading = robot.pose
            values += [(x - bx) / w, (y - by) / h, math.cos(heading), math.sin(heading)]
        near = sorted(r.obstacles, key=lambda o: (math.hypot(o.x - bx, o.y - by), o.id))[:NEAREST_OBSTACLES]
        for o in near:
            values += [1.0, (o.x - bx) / w, (o.y - by) / h, o.size / max(w, h), float(o.kind == REMOVABLE)]
        values += [0.0] * (self.n_features - len(values))
        return np.clip(np.array(values, dtype=np.float32), -1.0, 1.0)

    def mask(self, predecessors: tuple[int, ...], robot: int | None = None) -> np.ndarray:
        """What a robot may choose (``int8``, 1 = allowed), as core decides it: after its
        ``predecessors``' choices, the team sweeping if any robot can (sequential Q-learning);
        or with ``robot`` given, on its own, sweeping only if it can itself (single-agent
        Q-learning: ``predecessors`` is then empty)."""
        sweep_ok = self.reading.sweep_ok and (robot is None or self.robots[robot].can_sweep)
        key = (predecessors, sweep_ok)
        mask = self._masks.get(key)
        if mask is None:
            mask = self._masks[key] = self.actions.available(predecessors, sweep_ok).astype(np.int8)
            mask.setflags(write=False)
        return mask

    def executed(self, robot: int, action, mask: np.ndarray) -> int:
        """The action a robot executes: its own if the mask allows it, else hold (``illegal``)."""
        if isinstance(action, np.ndarray) and action.shape == () and np.issubdtype(action.dtype, np.integer):
            action = action.item()  # a 0-d array, as vectorised learners hand actions over
        if isinstance(action, bool) or not isinstance(action, int | np.integer) or not 0 <= action < self.actions.size:
            raise ValueError(f"{self.agents[robot]}'s action must be a whole number in 0..{self.actions.size - 1}, got {action!r}")
        self.illegal[robot] = not mask[action]
        return self.actions.hold if self.illegal[robot] else int(action)

    def info(self, robot: int, mask: np.ndarray) -> dict:
        """What a robot is told besides its observation (no clock: the same seed, the same infos)."""
        r = self.reading
        return {
            "action_mask": mask, "illegal": self.illegal[robot], "blocked": r.robots[robot].phase == Phase.BLOCKED,
            "box": tuple(float(v) for v in r.box), "round": r.round, "step": r.step,
        }  # fmt: skip

    def state(self) -> np.ndarray:
        """The global state, for centralised critics: the features."""
        return self.features()

    def _distance(self) -> float:
        (bx, by, _), (gx, gy) = self.reading.box, self.reading.goal
        return math.hypot(bx - gx, by - gy)

    # -- rendering ----------------------------------------------------------------------------

    def rgb(self) -> np.ndarray:
        """The floor through the virtual camera, clean (no noise, blur or tilt): H x W x 3 RGB."""
        if self._camera is None:
            path = self.config.vision_profile if isinstance(self.config, AppConfig) else DEFAULT_PROFILE
            profile = load_profile(path)
            clean = dataclasses.replace(profile.virtual_camera, noise_sigma=0.0, blur_sigma=0.0, gain=1.0, gradient=0.0, tilt_deg=0.0)
            self._camera = VirtualCamera(lambda: None, profile.markers, clean, np.random.default_rng(0), clock=lambda: 0.0)
        r = self.reading
        view = WorldView(*r.arena, Box(*r.box, *r.box_size), *r.goal, r.obstacles)
        scene = Scene(view, tuple((robot.pose[0], robot.pose[1], ROBOT_RADIUS) for robot in r.robots))
        frame = self._camera.render(scene)
        # The goal, which the camera does not film: its ring, as the console draws it.
        (u, v), (edge, _) = self._camera.calibration(*r.arena).to_pixels(np.array([r.goal, (r.goal[0] + r.goal_tolerance, r.goal[1])]))
        cv2.circle(frame, (round(u), round(v)), max(1, round(edge - u)), GOAL_BGR, 2, cv2.LINE_AA)
        return cv2.cvtColor(frame, cv2.COLOR_BGR2RGB)

    def text(self, chosen: tuple[int, ...] | None) -> str:
        """One line: the round and step, the box against the goal, the actions ``chosen`` last (executed) and the reward."""
        r = self.reading
        x, y, angle = r.box
        line = f"round {r.round} step {r.step}: box at ({x:.0f}, {y:.0f}) {math.degrees(angle):.0f} deg, {self._distance():.0f} from the goal"
        if chosen:
            line += "; " + ", ".join(f"{agent} {self.action_names[a]}" for agent, a in zip(self.agents, chosen))
        return line + f"; reward {r.last_reward:+.2f}"


def _checked_seed(seed) -> int:
    if isinstance(seed, bool) or not isinstance(seed, int | np.integer) or not 0 <= seed < 2**63:
        raise ValueError(f"seed must be a whole number in [0, 2^63), got {seed!r}")
    return int(seed)
