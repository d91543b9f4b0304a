"""A series of rounds of box-pushing (``lab.Lab`` is one round).

A series is a ``RoundsPlan``, played by one loop (``play_rounds``): independent rounds
(``run_rounds``), each from the knowledge base, or continuous learning (``train_rounds``), each
from where the last one left the learner. What a series leaves behind, its summary and files,
is ``robots/results.py``.
"""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import KW_ONLY, dataclass
from pathlib import Path

from ..core.qlearning import QLearner
from .config import LabConfig
from .injection import InjectionLog, Schedule, round_injector
from .lab import Lab, RoundResult, WorldSource, round_seed
from .recording import Recorder
from .plant import PlantMaker
from .scenario import Scenario
from .simulation import Simulation


@dataclass(frozen=True)
class RoundsPlan:
    """Which rounds to play and with what: rounds ``first`` .. ``first + rounds - 1`` of the
    ``scenario``, round r drawing from ``round_seed(seed, r)``.

    ``algorithm``: the learner's (None: the config's); ``knowledge``: the knowledge base rounds
    start from (None: empty tables); ``world_source``: what the vision agent reads (``Lab``);
    ``schedule``: injections carried out, logged with the random blocks in ``injections``;
    ``recorder``: told of every step and every finished round; ``plant``: builds each round's
    robots and floor (default: simulated in this process; ``NetworkRobots``: over the network).
    """

    config: LabConfig
    scenario: Scenario
    _: KW_ONLY
    rounds: int
    seed: int
    algorithm: str | None = None
    knowledge: str | Path | None = None
    first: int = 0
    world_source: WorldSource | None = None
    schedule: Schedule | None = None
    injections: InjectionLog | None = None
    recorder: Recorder | None = None
    plant: PlantMaker = Simulation.of_round


def play_rounds(plan: RoundsPlan, *, continuous: bool) -> Iterator[tuple[RoundResult, QLearner]]:
    """The plan's rounds, in order, each as it finishes with the learner it ended with.

    ``continuous``: continuous learning (paper section 6), each round starting from the tables,
    tau and step count the last one ended with (the first from the plan's knowledge base, or
    empty tables); else every round starts from the knowledge base (or empty tables).
    """
    learned = None
    for r in range(plan.first, plan.first + plan.rounds):
        lab = Lab(
            plan.config, plan.scenario, round_seed(plan.seed, r), algorithm=plan.algorithm,
            knowledge=plan.knowledge if learned is None else None, learned=learned, world_source=plan.world_source,
            injector=round_injector(plan.schedule, r, plan.injections), recorder=plan.recorder, round_index=r,
            plant=plan.plant,
        )  # fmt: skip
        result, ended = lab.run(), lab.learner
        if plan.recorder is not None:
            plan.recorder.round_finished(r, result.records)
        if continuous:
            learned = ended
        yield result, ended


def run_rounds(plan: RoundsPlan) -> list[RoundResult]:
    """The plan's rounds, independent: each from the knowledge base (or empty tables), learning within it."""
    return [result for result, _ in play_rounds(plan, continuous=False)]


def train_rounds(plan: RoundsPlan) -> tuple[list[RoundResult], QLearner | None]:
    """Continuous learning over the plan's rounds (``play_rounds``); returns them and the
    learner, to be saved (None for no rounds).

    Round r draws from ``round_seed(seed, r)`` whichever chunk it runs in, so training in chunks
    that hand the knowledge base on gives the same result as one long run.
    """
    results, learner = [], None
    for result, learner in play_rounds(plan, continuous=True):
        results.append(result)
    return results, learner
