"""Rounds of box-pushing: from the scenario's start until the box is at the goal or a step cap.

One step is one decision (paper sections 4.1-4.3) and its execution: the vision agent broadcasts the
world state, the learning agent learns from the last step and decides, the assistants
command the robots, the robots execute for one push period and report back.
"""

from __future__ import annotations

import json
import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..core.arbitration import GA
from ..core.decision import DecisionMaker
from ..core.files import Content, csv_bytes, write_atomically
from ..core.knowledge import load_knowledge
from ..core.qlearning import QLearner
from ..core.schema import bounded
from ..core.team import RobotSpec
from ..core.world import WorldView
from .agents import AssistantAgent, LearningAgent, PhysicalAgent, StepRecord, VisionAgent
from .bus import MessageBus
from .injection import InjectionLog, Injector, Schedule, round_injector
from .recording import Recorder
from .scenario import Scenario
from .simulation import Approach, Simulation
from .world import SimWorld

# Builds, from a round's simulated world, the vision agent's source of world states (None: no current one).
WorldSource = Callable[[SimWorld], Callable[[], WorldView | None]]


@dataclass(frozen=True)
class RoundConfig:
    """How rounds run."""

    step_cap: int = bounded(ge=1, le=10_000_000, doc="a round that has not reached the goal after this many steps fails")
    approach: Approach = bounded(doc="robots drive around the box to their contact points, or are put there")
    approach_max_frames: int = bounded(ge=0, le=1_000_000, doc="longest the robots may take to reach their contact points")
    sweep_max_frames: int = bounded(ge=1, le=1_000_000, doc="longest a sweep may take, in physics frames")
    message_log: int = bounded(ge=10, le=1_000_000, doc="messages kept in the bus's log")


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

    @classmethod
    def of(cls, records: tuple[StepRecord, ...], learner: QLearner) -> RoundDiagnostics:
        return cls(
            steps=len(records),
            same_spot_picks=sum(r.same_spot for r in records),
            blocked_robot_periods=sum(r.blocked for r in records),
            ga_steps=sum(r.mechanism == GA for r in records),
            still_steps=sum(r.still for r in records),
            tau_sum=float(sum(r.tau for r in records)),
            coverage=tuple(table.coverage() for table in learner.tables),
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


class Lab:
    """One round's world, agents and learner, wired through one message bus."""

    def __init__(
        self,
        config,
        scenario: Scenario,
        seed: np.random.SeedSequence,
        *,
        algorithm: str | None = None,
        knowledge: str | Path | None = None,
        learned: QLearner | None = None,
        world_source: WorldSource | None = None,
        injector: Injector | None = None,
        recorder: Recorder | None = None,
    ):
        """``knowledge``: a knowledge-base file to start from; ``learned``: a learner (of the last
        round) whose tables, tau and step count this round takes over. Neither: empty tables.
        ``world_source``: what the vision agent reads the world state from, built from the
        world (e.g. a camera on it); default: the simulator's ground truth. ``injector``: the
        round's scheduled injections, and the log of them and of the random blocks; ``recorder``:
        is told of each step as it ends."""
        self.injector = injector
        self.recorder = recorder
        self.config = config
        self.scenario = scenario
        world_seed, decision_seed, claims_seed = seed.spawn(3)
        self.sim = Simulation(scenario, config.physics, config.control, np.random.default_rng(world_seed), claims_seed)
        world = self.sim.world
        robots = tuple(RobotSpec(d.name, d.kind, d.can_sweep) for d in self.sim.drivers)
        self.maker = DecisionMaker(config, robots, *world.box_size, seed=decision_seed, algorithm=algorithm)
        if knowledge is not None:
            load_knowledge(knowledge, self.maker.learner, config.state)
        if learned is not None:
            self.maker.learner.continue_from(learned)
        self.bus = MessageBus(config.rounds.message_log)
        self.vision = VisionAgent(self.bus, world.view if world_source is None else world_source(world))
        self.held_periods = 0  # push periods the robots held for want of a current world state
        self.learning = LearningAgent(self.bus, self.maker, scenario.goal.tolerance, config.rounds.step_cap)
        self.assistants = [AssistantAgent(self.bus, d.name, i, world.box_size) for i, d in enumerate(self.sim.drivers)]
        self.physical = [PhysicalAgent(self.bus, d) for d in self.sim.drivers]
        for agent in self.physical:
            agent.report()

    @property
    def done(self) -> bool:
        return self.learning.done

    def step(self) -> None:
        """Observe (the learning agent learns from the last step, then decides), execute, report."""
        step = self.bus.step = self.learning.upcoming_step
        if self.injector is not None:
            self.injector.before_step(self.sim.world, step)
        seen = self.vision.observe() is not None
        if self.learning.done:
            return
        rounds = self.config.rounds
        # Without a current world state the robots hold for a period (time goes on, so frames can return).
        self.sim.run_period(rounds.approach_max_frames, rounds.sweep_max_frames, approach=rounds.approach)
        if self.recorder is not None:
            self.recorder.after_step(self)
        for agent in self.physical:
            agent.report()
        if seen:
            block = self.sim.maybe_drop_block()
            if block is not None and self.injector is not None:
                self.injector.random_block(self.sim.world, self.learning.upcoming_step, block)
        else:
            self.held_periods += 1

    def run(self, round_index: int = 0) -> RoundResult:
        while not self.learning.done:
            self.step()
        records = tuple(self.learning.records)
        return RoundResult(
            round=round_index,
            steps=len(records),
            total_reward=float(sum(r.reward for r in records)),
            success=self.learning.success,
            frames=self.sim.frames,
            records=records,
            diagnostics=RoundDiagnostics.of(records, self.maker.learner),
        )


def round_seed(seed: int, round_index: int) -> np.random.SeedSequence:
    """Round r of a run with seed s draws from its own stream: rounds are independent."""
    return np.random.SeedSequence([seed, round_index])


def run_rounds(
    config,
    scenario: Scenario,
    *,
    rounds: int,
    seed: int,
    algorithm: str | None = None,
    knowledge: str | Path | None = None,
    first: int = 0,
    on_round: Callable[[RoundResult], None] | None = None,
    world_source: WorldSource | None = None,
    schedule: Schedule | None = None,
    injections: InjectionLog | None = None,
    recorder: Recorder | None = None,
) -> list[RoundResult]:
    """N independent rounds (``first`` .. ``first + rounds - 1``), each from the knowledge base
    given (or empty tables), learning within it; with the ``schedule``'s injections, logged
    with the random blocks in ``injections``; every step into ``recorder``."""
    results = []
    for r in range(first, first + rounds):
        lab = Lab(
            config, scenario, round_seed(seed, r), algorithm=algorithm, knowledge=knowledge, world_source=world_source,
            injector=round_injector(schedule, r, injections), recorder=recorder,
        )  # fmt: skip
        result = lab.run(r)
        if recorder is not None:
            recorder.round_finished(r, result.records)
        results.append(result)
        if on_round is not None:
            on_round(result)
    return results


def train_rounds(
    config,
    scenario: Scenario,
    *,
    rounds: int,
    seed: int,
    algorithm: str | None = None,
    knowledge: str | Path | None = None,
    first: int = 0,
    on_round: Callable[[RoundResult, QLearner], None] | None = None,
    world_source: WorldSource | None = None,
    schedule: Schedule | None = None,
    injections: InjectionLog | None = None,
    recorder: Recorder | None = None,
) -> tuple[list[RoundResult], QLearner]:
    """Continuous learning (paper section 6): rounds ``first`` .. ``first + rounds - 1``, each starting
    from the tables, tau and step count the last one ended with (the first from ``knowledge``,
    or empty tables). Returns the rounds and the learner, to be saved.

    Round r draws from ``round_seed(seed, r)`` whichever chunk it runs in, so training in chunks
    that hand the knowledge base on gives the same result as one long run. ``schedule``,
    ``injections``, ``recorder``: as for ``run_rounds``.
    """
    results: list[RoundResult] = []
    learner = None
    for r in range(first, first + rounds):
        lab = Lab(
            config, scenario, round_seed(seed, r), algorithm=algorithm, knowledge=knowledge if learner is None else None, learned=learner,
            world_source=world_source, injector=round_injector(schedule, r, injections), recorder=recorder,
        )
        results.append(lab.run(r))
        if recorder is not None:
            recorder.round_finished(r, results[-1].records)
        learner = lab.maker.learner
        if on_round is not None:
            on_round(results[-1], learner)
    return results, learner


def summarize(results: list[RoundResult]) -> dict:
    steps = np.array([r.steps for r in results], dtype=float)
    rewards = np.array([r.total_reward for r in results], dtype=float)
    return {
        "rounds": len(results),
        "success_rate": float(np.mean([r.success for r in results])) if results else 0.0,
        "steps": {
            "mean": float(steps.mean()) if len(steps) else math.nan,
            "median": float(np.median(steps)) if len(steps) else math.nan,
            "std": float(steps.std()) if len(steps) else math.nan,
            "std_ddof": 0,  # the rounds' own spread, not an estimate of a population's
        },
        "reward": {"mean": float(rewards.mean()) if len(rewards) else math.nan},
    }


def write_results(out: Path, results: list[RoundResult], extra: dict | None = None, last: Mapping[str, Content] | None = None) -> dict:
    """``rounds.csv`` (round, steps, total_reward, success) and ``summary.json`` in ``out``, then
    the files of ``last`` (name -> content; ``train``'s knowledge base), written together by
    ``write_atomically``: all of them, or none on a full disk. Returns the summary."""
    out.mkdir(parents=True, exist_ok=True)
    rows = [["round", "steps", "total_reward", "success"]]
    rows += [[r.round, r.steps, f"{r.total_reward:.6f}", int(r.success)] for r in results]
    summary = {**summarize(results), **(extra or {})}
    files = {out / "rounds.csv": csv_bytes(rows), out / "summary.json": (json.dumps(summary, indent=2) + "\n").encode()}
    write_atomically({**files, **{out / name: content for name, content in (last or {}).items()}})
    return summary
