"""One decision step of the learning/evolution agent: RL + GA + arbitrator (paper sections 4.1-4.3).

RL proposes every step (GA needs its proposal, and its Q tables learn from whatever is
executed); the arbitrator draws the winner first and the GA runs only when it wins. The
GA's randomness for step t comes from a stream of its own for that step, so whether the
GA ran on other steps (for instance to show its population) never changes a result.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from enum import Enum

import numpy as np

from .actions import ActionSet
from .arbitration import GA, RL, Arbitrator
from .config import Config
from .ga import GeneticSearch, SearchResult
from .qlearning import QLearner, make_learner
from .sampling import StepStreams
from .state import Observation, StateEncoder
from .team import RobotSpec, sweep_roles
from .world import WorldView


class MoveKind(Enum):
    """What a robot is told to do in a step (a driver reports what it is doing as its ``Phase``)."""

    PUSH = "push"
    SWEEP = "sweep"
    HOLD = "hold"


@dataclass(frozen=True)
class Move:
    """What one robot is told to do: push at (alpha, beta) with force F in the box frame, sweep or hold."""

    kind: MoveKind
    alpha: float = 0.0
    beta: float = 0.0
    force: float = 0.0


@dataclass(frozen=True)
class Decision:
    """Everything decided in one step, kept for the step record and the console."""

    step: int
    observation: Observation
    mechanism: str
    joint: tuple[int, ...]  # the discrete actions chosen: RL's proposal, or the GA's nearest to them
    rl_joint: tuple[int, ...]  # RL's proposal, whoever won
    moves: tuple[Move, ...]  # what each robot executes
    ga: SearchResult | None
    blind: tuple[bool, ...] = ()  # per table: RL drew from a row learning had never set (``QLearner.blind``)


@dataclass(frozen=True)
class Tuning:
    """The parameters an operator may change while the lab runs: eq. 1's rates, the Boltzmann
    temperature in force, and the arbitrator's odds for RL."""

    epsilon: float
    mu: float
    tau: float
    rl_probability: float


OUTSIDE = "outside"  # who chose a step's actions when it was neither RL nor GA: an environment's agents


def reward(before: WorldView, after: WorldView) -> float:
    """Eq. 2 (our reading): r = D(t-1) - D(t), how much closer the box centre came to the goal."""
    return before.goal_distance - after.goal_distance


class DecisionMaker:
    """Builds the state, runs RL, GA and the arbitrator, and learns from the outcome."""

    def __init__(
        self,
        config: Config,
        robots: tuple[RobotSpec, ...],
        box_width: float,
        box_height: float,
        seed: int | np.random.SeedSequence,
        *,
        algorithm: str | None = None,
    ):
        self.config = config
        self.robots = robots
        self.encoder = StateEncoder(config.state)
        self.actions = ActionSet(config.actions, box_width, box_height)
        seeds = seed if isinstance(seed, np.random.SeedSequence) else np.random.SeedSequence(seed)
        learner_seed, arbiter_seed, ga_seed = seeds.spawn(3)
        self.learner: QLearner = make_learner(
            config.learning, self.actions, robots, np.random.default_rng(learner_seed), algorithm
        )
        self.arbitrator = Arbitrator(config.arbitration.rl_probability, np.random.default_rng(arbiter_seed))
        self.ga = GeneticSearch(config.ga, len(robots), box_width, box_height)
        self._ga_streams = StepStreams(ga_seed)
        self.counts = {RL: 0, GA: 0}
        self._encoded: tuple[WorldView, Observation] | None = None

    def observe(self, view: WorldView) -> Observation:
        """The encoded state of ``view``; the view a step ends in is the next one's start, so the
        last encoding is kept."""
        if self._encoded is None or self._encoded[0] is not view:
            self._encoded = (view, self.encoder.encode(view))
        return self._encoded[1]

    @property
    def step(self) -> int:
        return self.learner.steps

    def tuning(self) -> Tuning:
        """The parameters in force now."""
        learning = self.learner.config
        return Tuning(learning.epsilon, learning.mu, self.learner.tau, self.arbitrator.rl_probability)

    def retune(
        self, *, epsilon: float | None = None, mu: float | None = None, tau: float | None = None, rl_probability: float | None = None
    ) -> None:
        """Change the parameters given, from the next decision on (None: as they are); the one
        place they change from outside. tau goes on decaying from the value set."""
        learning = self.learner.config
        self.learner.config = dataclasses.replace(
            learning, epsilon=learning.epsilon if epsilon is None else epsilon, mu=learning.mu if mu is None else mu
        )
        if tau is not None:
            self.learner.tau = tau
        if rl_probability is not None:
            self.arbitrator.rl_probability = rl_probability

    def decide(self, view: WorldView) -> Decision:
        obs = self.observe(view)
        rl_joint = self.learner.select(obs.index, obs.removable_in_path)
        mechanism = self.arbitrator.choose()
        result = None
        joint = rl_joint
        if mechanism == GA:
            result = self.search(view, obs, rl_joint)
            joint = self.learner.sweep_joint() if result.sweep else self.learner.snap(result.moves())
        self.counts[mechanism] += 1
        moves = self.moves_of(joint) if result is None or result.sweep else self._pushes(result)
        return Decision(self.step, obs, mechanism, joint, rl_joint, moves, result, self.learner.blind(obs.index, rl_joint))

    def execute(self, view: WorldView, joint: tuple[int, ...]) -> Decision:
        """A joint action chosen outside PushLab (an environment's agents, ``pushlab.env``),
        executed as chosen: nothing is drawn, and ``learn`` leaves the tables alone (the agents
        that chose it learn for themselves)."""
        return Decision(self.step, self.observe(view), OUTSIDE, joint, joint, self.moves_of(joint), None)

    def search(self, view: WorldView, obs: Observation, rl_joint: tuple[int, ...]) -> SearchResult:
        """The GA's proposal for this step, seeded with RL's (the same whenever it is asked for)."""
        obstacle_angle = None
        if obs.nearest_obstacle is not None:
            obstacle_angle = math.atan2(obs.nearest_obstacle[1], obs.nearest_obstacle[0]) - view.box.angle
        return self.ga.search(
            self._ga_streams.at(self.step),
            goal_angle=obs.goal_angle,
            obstacle_angle=obstacle_angle,
            sweep_ok=self.learner.sweep_ok(obs.removable_in_path),
            seed_genes=self._genes_of(rl_joint),
        )

    def learn(self, decision: Decision, reward_value: float, after: WorldView, blocked: tuple[bool, ...] | None = None) -> tuple[int, ...]:
        """Eq. 1 for the executed step (not for one chosen outside), then the tau schedule;
        returns the joint action credited.

        ``blocked``: which robots another robot kept off their spot (default: none)."""
        credited = self.learner.credit(decision.joint, blocked or (False,) * len(decision.joint))
        if decision.mechanism != OUTSIDE:
            next_obs = self.observe(after)
            self.learner.update(decision.observation.index, credited, reward_value, next_obs.index, next_obs.removable_in_path)
        self.learner.end_step()
        return credited

    def moves_of(self, joint: tuple[int, ...]) -> tuple[Move, ...]:
        """The robots' moves for a discrete joint action (who sweeps and who holds: ``sweep_roles``)."""
        acts = self.actions
        moves = []
        for a in sweep_roles(joint, acts.sweep, acts.hold, self.robots):
            if a == acts.sweep:
                moves.append(Move(MoveKind.SWEEP))
            elif a == acts.hold:
                moves.append(Move(MoveKind.HOLD))
            else:
                p = acts.pushes[a]
                moves.append(Move(MoveKind.PUSH, p.alpha, p.beta, p.force))
        return tuple(moves)

    @staticmethod
    def _pushes(result: SearchResult) -> tuple[Move, ...]:
        """The GA's push strategy, executed as found (continuous, not snapped)."""
        return tuple(Move(MoveKind.PUSH, a, b, f) for a, b, f in result.moves())

    def _genes_of(self, joint: tuple[int, ...]) -> tuple[tuple[float, float, float], ...] | None:
        if any(a >= self.actions.n_push for a in joint):
            return None
        return tuple((p.alpha, p.beta, p.force) for p in (self.actions.pushes[a] for a in joint))
