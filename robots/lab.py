"""One round of box-pushing: from the scenario's start until the box is at the goal or a step cap.

One step is one decision (paper sections 4.1-4.3) and its execution: the vision agent broadcasts the
world state, the learning agent learns from the last step and decides, the assistants
command the robots, the robots execute for one push period and report back. A ``Lab`` is one
round's world, agents and learner; callers use its face (``step``, ``reading``, ``retune``,
``change_floor``), not its insides. A series of rounds is ``robots/rounds.py``.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..core.arbitration import GA
from ..core.decision import Decision, DecisionMaker, Tuning
from ..core.knowledge import load_knowledge
from ..core.qlearning import QBlock, QLearner
from ..core.team import RobotSpec
from ..core.world import Obstacle, WorldView
from .agents import AssistantAgent, LearningAgent, PhysicalAgent, StepRecord, VisionAgent
from .bus import Message, MessageBus
from .config import LabConfig
from .drivers import Phase
from .injection import InjectionLog, Injector, change_floor
from .plant import PlantMaker
from .recording import Recorder
from .scenario import Scenario
from .simulation import Simulation
from .world import SimWorld

# Builds, from a round's simulated world, the vision agent's source of world states (None: no current one).
WorldSource = Callable[[SimWorld], Callable[[], WorldView | None]]


def round_seed(seed: int, round_index: int) -> np.random.SeedSequence:
    """Round r of a run with seed s draws from its own stream: rounds are independent."""
    return np.random.SeedSequence([seed, round_index])


def round_streams(seed: np.random.SeedSequence) -> tuple[np.random.SeedSequence, ...]:
    """The streams a round of ``seed`` draws from: the world's, the decisions' (the
    ``DecisionMaker``'s) and the claims' on one spot. New objects at every call."""
    return tuple(seed.spawn(3))


@dataclass(frozen=True)
class RoundDiagnostics:
    """What explains a round's step count (the experiment's diagnostics, docs/experiments.md), summed over its steps."""

    steps: int  # decision steps of the round
    same_spot_picks: int  # steps in which two robots picked the same contact spot
    blocked_robot_periods: int  # robot-periods in which a robot pushed nothing because another held its spot
    ga_steps: int  # steps won by the GA
    still_steps: int  # steps in which the box did not move (net force below friction)
    tau_sum: float  # sum over the steps of the Boltzmann temperature in force
    coverage: tuple[float, ...]  # per robot table, at the round's end (``QTable.coverage``)
    blind_steps: tuple[int, ...]  # per robot table: steps at which RL drew from a row learning had never set

    @classmethod
    def of(cls, records: tuple[StepRecord, ...], learner: QLearner) -> RoundDiagnostics:
        blind = [r.blind for r in records if r.blind]  # (steps chosen outside say nothing)
        return cls(
            steps=len(records),
            same_spot_picks=sum(r.same_spot for r in records),
            blocked_robot_periods=sum(r.blocked for r in records),
            ga_steps=sum(r.mechanism == GA for r in records),
            still_steps=sum(r.still for r in records),
            tau_sum=float(sum(r.tau for r in records)),
            coverage=tuple(table.coverage() for table in learner.tables),
            blind_steps=tuple(map(sum, zip(*blind))) if blind else (0,) * len(learner.tables),
        )


@dataclass(frozen=True)
class RoundResult:
    round: int
    steps: int
    total_reward: float
    success: bool
    frames: int
    records: tuple[StepRecord, ...]
    diagnostics: RoundDiagnostics


@dataclass(frozen=True)
class RobotReading:
    """One robot as the lab reads it between steps: its body and its last feedback."""

    name: str
    kind: str
    pose: tuple[float, float, float]  # x, y, heading
    base: tuple[float, float] | None  # an arm's fixed base
    force: tuple[float, float]  # its mean push on the box over the last push period
    phase: Phase | None  # what it is doing (None where it is not known: a replay)


@dataclass(frozen=True)
class LabReading:
    """The lab between two steps (``Lab.reading``): plain data, safe to hand to another thread."""

    round: int
    step: int  # steps of this round learned from so far (the one running is learned from when it ends)
    arena: tuple[float, float]
    goal: tuple[float, float]
    goal_tolerance: float
    box: tuple[float, float, float]  # x, y, angle
    box_size: tuple[float, float]
    robots: tuple[RobotReading, ...]
    obstacles: tuple[Obstacle, ...]
    tuning: Tuning
    last_reward: float  # of the last step learned from (0 before the first)
    round_reward: float
    state: int  # the last decision's state; before the first decision (or after a stale view) the state now
    decision: Decision | None  # the last decision, while it is still to be learned from
    mechanism: str | None  # who won the last decision
    joint: tuple[int, ...] | None  # the last decision's discrete joint action
    q: tuple[QBlock, ...]  # the tables' Q values in ``state``
    sweep_ok: bool  # the sweep may be chosen in ``state``
    sweep_action: int  # the sweep's index among the actions
    actions: tuple[str, ...]  # each action's short name, by index
    counts: Mapping[str, int]  # decisions of this lab won by RL and by GA
    agents: tuple[str, ...]  # the agents on the bus
    messages: tuple[Message, ...]  # the bus's last messages, oldest first


class Lab:
    """One round's world, agents and learner, wired through one message bus.

    ``step()`` runs one decision step and returns what was learned in it; ``reading()`` reads
    the lab between steps; ``retune`` changes the learning parameters while it runs,
    ``change_floor`` and ``set_random_block_rate`` the floor. Callers need nothing of its insides.
    """

    def __init__(
        self,
        config: LabConfig,
        scenario: Scenario,
        seed: np.random.SeedSequence,
        *,
        algorithm: str | None = None,
        knowledge: str | Path | None = None,
        learned: QLearner | None = None,
        world_source: WorldSource | None = None,
        injector: Injector | None = None,
        recorder: Recorder | None = None,
        round_index: int = 0,
        plant: PlantMaker = Simulation.of_round,
        log_messages: bool = False,
    ):
        """``knowledge``: a knowledge-base file to start from; ``learned``: a learner (of the last
        round) whose tables, tau and step count this round takes over. Neither: empty tables.
        ``world_source``: what the vision agent reads the world state from, built from the
        world (e.g. a camera on it); default: the simulator's ground truth. ``injector``: the
        round's scheduled injections, and the log of them and of the random blocks; ``recorder``:
        is told of each step as it ends; ``round_index``: the round this lab runs, as readings and
        ``run`` name it; ``plant``: builds the round's robots and floor (default: simulated here); ``log_messages``:
        the bus keeps its last ``rounds.message_log`` messages for ``reading`` to show (the
        console's; without it the bus keeps none)."""
        self.round_index = round_index
        self.injector = injector
        self.recorder = recorder
        self.config = config
        self.scenario = scenario
        world_seed, decision_seed, claims_seed = round_streams(seed)
        self.plant = plant(scenario, config, world_seed, claims_seed)
        drivers = self.plant.drivers
        robots = tuple(RobotSpec(d.name, d.kind, d.can_sweep) for d in drivers)
        box_size = (scenario.box.width, scenario.box.height)
        self.maker = DecisionMaker(config, robots, *box_size, seed=decision_seed, algorithm=algorithm)
        if knowledge is not None:
            load_knowledge(knowledge, self.maker.learner, config.state)
        if learned is not None:
            self.maker.learner.continue_from(learned)
        self.bus = MessageBus(config.rounds.message_log if log_messages else 0)
        self.vision = VisionAgent(self.bus, self.plant.view_source(world_source))
        self.held_periods = 0  # push periods the robots held for want of a current world state
        self._seen = False  # the last observation had a current world state
        self._view: WorldView | None = None  # the world state ``observe`` saw, until ``act`` or a floor change
        self.learning = LearningAgent(self.bus, self.maker, scenario.goal.tolerance, config.rounds.step_cap)
        self.assistants = [AssistantAgent(self.bus, d.name, i, box_size) for i, d in enumerate(drivers)]
        self.physical = [PhysicalAgent(self.bus, d) for d in drivers]
        for agent in self.physical:
            agent.report()

    @property
    def done(self) -> bool:
        return self.learning.done

    @property
    def success(self) -> bool:
        """The box reached the goal (the round is ``done``)."""
        return self.learning.success

    @property
    def robots(self) -> tuple[RobotSpec, ...]:
        """The team in its sequence, as the learning core sees it."""
        return self.maker.robots

    @property
    def learner(self) -> QLearner:
        """The learner (to save, to hand on to the next round, to fingerprint)."""
        return self.maker.learner

    @property
    def decision(self) -> Decision | None:
        """The last decision, while it is still to be learned from (None before the first, after a stale view, at the end)."""
        return self.learning.decision

    @property
    def records(self) -> tuple[StepRecord, ...]:
        """The steps of this round learned from so far."""
        return tuple(self.learning.records)

    @property
    def learned_steps(self) -> int:
        """How many steps of this round have been learned from."""
        return len(self.learning.records)

    @property
    def upcoming_step(self) -> int:
        """The step of this round the next decision belongs to."""
        return self.learning.upcoming_step

    def box_pose(self) -> tuple[float, float, float]:
        """The box's centre and angle now."""
        return self.plant.box_pose()

    @property
    def frames(self) -> int:
        """Physics frames simulated in this round so far."""
        return self.plant.frames

    @property
    def view_source(self) -> Callable[[], WorldView | None]:
        """What the vision agent reads the world state from (the ground truth, or a camera)."""
        return self.vision.source

    @property
    def scenario_obstacle_ids(self) -> list[int]:
        """The world ids of the scenario's obstacles, in the scenario's order."""
        return self.plant.floor.scenario_obstacle_ids

    @property
    def random_block_rate(self) -> float:
        """Random blocks dropped per 1000 steps, as the world drops them now."""
        return self.plant.floor.scenario.dynamic.removable_rate_per_1000_steps

    def set_random_block_rate(self, rate: float) -> None:
        """Random blocks drop at ``rate`` per 1000 steps from now on."""
        world = self.plant.floor
        world.scenario = dataclasses.replace(world.scenario, dynamic=dataclasses.replace(world.scenario.dynamic, removable_rate_per_1000_steps=rate))

    def retune(
        self, *, epsilon: float | None = None, mu: float | None = None, tau: float | None = None, rl_probability: float | None = None
    ) -> None:
        """The learning parameters given, from the next decision on (``DecisionMaker.retune``)."""
        self.maker.retune(epsilon=epsilon, mu=mu, tau=tau, rl_probability=rl_probability)

    def change_floor(self, log: InjectionLog | None, source: str, action: str, **obstacle) -> int | None:
        """``injection.change_floor`` on this lab's world now, logged at (round, upcoming step)."""
        self._view = None
        return change_floor(self.plant.floor, log, (self.round_index, self.learning.upcoming_step), source, action, **obstacle)

    def timed_parts(self) -> dict[str, tuple[object, str]]:
        """The calls a step's time is spent in, for a profiler to wrap (``pushlab bench``): part ->
        (owner, method name). ``world.step`` runs inside ``run_period``, ``encode`` inside
        ``decide`` and ``learn``, ``ga`` inside ``decide``; ``view`` is the vision agent's source."""
        sim, maker = self.plant, self.maker
        return {
            "world.step": (sim.world, "step"), "run_period": (sim, "run_period"), "drop": (sim, "maybe_drop_block"),
            "encode": (maker.encoder, "encode"), "ga": (maker.ga, "search"), "decide": (maker, "decide"), "learn": (maker, "learn"),
            "view": (self.vision, "source"),
        }  # fmt: skip

    def step(self) -> StepRecord | None:
        """One decision step: observe (the learning agent learns from the last step), then
        decide and execute for one push period (``observe`` then ``act``).

        Returns the record of the step learned from in this call: the one the last call
        executed, whose outcome this call's observation shows. None when nothing was learned
        from: the round's first call, a call whose world state was stale (or followed one), or
        a call after the round was over. The records returned, in order, are ``run()``'s.
        """
        record = self.observe()
        if not self.learning.done:
            self.act()
        return record

    def observe(self) -> StepRecord | None:
        """A step's first half: the scheduled injections, then the vision agent broadcasts the
        world state and the learning agent learns from the last step and watches for the goal
        and the step cap (``done``). Returns the record learned from, as ``step`` does."""
        if self.learning.done:
            return None
        learned = len(self.learning.records)
        self.bus.step = self.learning.upcoming_step
        if self.injector is not None:
            self.injector.before_step(self.plant.floor, self.bus.step)
        self._view = self.vision.observe()
        self._seen = self._view is not None
        return self.learning.records[-1] if len(self.learning.records) > learned else None

    def act(self, joint: tuple[int, ...] | None = None) -> None:
        """A step's second half, after ``observe`` and before the round is ``done``: the learning agent decides
        (or executes ``joint``, chosen outside: an environment's agents), the robots execute for
        one push period and report. Without a current world state nothing is decided and the robots hold for a period
        (time goes on, so frames can return)."""
        self._view = None
        if self._seen:
            self.learning.decide(joint)
        rounds = self.config.rounds
        self.plant.run_period(rounds.approach_max_frames, rounds.sweep_max_frames, approach=rounds.approach)
        if self.recorder is not None:
            self.recorder.after_step(self)
        for agent in self.physical:
            agent.report()
        if self._seen:
            block = self.plant.maybe_drop_block()
            if block is not None and self.injector is not None:
                self.injector.random_block(self.plant.floor, self.learning.upcoming_step, block)
        else:
            self.held_periods += 1

    def reading(self, *, messages: int = 0) -> LabReading:
        """The lab as it stands between steps; ``messages``: how many of the bus's last messages to include
        (a lab made without ``log_messages`` has none)."""
        plant, maker, learning, scenario = self.plant, self.maker, self.learning, self.scenario
        decision, records = learning.decision, learning.records
        robots = []
        for (pose, base), driver in zip(plant.robot_poses(), plant.drivers):
            fb = driver.feedback()
            robots.append(RobotReading(driver.name, driver.kind, pose, base, fb.mean_force_on_box, fb.phase))
        # Between a step's halves (``observe`` done, ``act`` to come) the state is that of the world state just seen.
        obs = decision.observation if decision is not None else maker.observe(self._view if self._view is not None else plant.view())
        log = self.bus.log
        return LabReading(
            round=self.round_index,
            step=len(records),
            arena=(scenario.arena.width, scenario.arena.height),
            goal=(scenario.goal.x, scenario.goal.y),
            goal_tolerance=scenario.goal.tolerance,
            box=plant.box_pose(),
            box_size=(scenario.box.width, scenario.box.height),
            robots=tuple(robots),
            obstacles=plant.obstacles(),
            tuning=maker.tuning(),
            last_reward=records[-1].reward if records else 0.0,
            round_reward=learning.total_reward,
            state=obs.index,
            decision=decision,
            mechanism=decision.mechanism if decision is not None else None,
            joint=decision.joint if decision is not None else None,
            q=maker.learner.q_blocks_at(obs.index, decision.joint if decision is not None else None),
            sweep_ok=maker.learner.sweep_ok(obs.removable_in_path),
            sweep_action=maker.actions.sweep,
            actions=maker.actions.names(),
            counts=dict(maker.counts),
            agents=tuple(self.bus.agents),
            messages=tuple(log)[len(log) - min(messages, len(log)) :],
        )

    def run(self) -> RoundResult:
        """Step to the round's end."""
        while not self.learning.done:
            self.step()
        records = tuple(self.learning.records)
        return RoundResult(
            round=self.round_index,
            steps=len(records),
            total_reward=float(sum(r.reward for r in records)),
            success=self.learning.success,
            frames=self.plant.frames,
            records=records,
            diagnostics=RoundDiagnostics.of(records, self.maker.learner),
        )

