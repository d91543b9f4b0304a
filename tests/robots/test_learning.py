"""Learning works (the paper's section 6): after a short training, trained rounds are shorter than untrained
ones, by a margin chance cannot explain. A real run on paper-8b, where the block and the posts
make untrained rounds long; on the open floor an untrained team already pushes about as well as
it can, so there is little to learn."""

from __future__ import annotations

import itertools
import statistics

import pytest

from pushlab.core.knowledge import save_knowledge
from pushlab.robots.rounds import RoundsPlan, run_rounds, train_rounds
from pushlab.robots.scenario import load_scenario


def mann_whitney_p(longer: list[int], shorter: list[int]) -> float:
    """Exact one-sided p of the Mann-Whitney U test that ``longer`` tends to exceed ``shorter``:
    the share of all relabellings of the pooled rounds whose U is at least the observed one.
    (Round lengths have a heavy tail, so a rank test rather than a t test.)"""

    def u(a, b):
        return sum((x > y) + 0.5 * (x == y) for x in a for y in b)

    pooled, n = longer + shorter, len(longer)
    observed = u(longer, shorter)
    splits = list(itertools.combinations(range(len(pooled)), n))
    at_least = 0
    for chosen in splits:
        a = [pooled[i] for i in chosen]
        b = [pooled[i] for i in range(len(pooled)) if i not in chosen]
        at_least += u(a, b) >= observed
    return at_least / len(splits)


@pytest.mark.slow
def test_trained_rounds_are_shorter_than_untrained_ones(paper_config, tmp_path):
    scenario = load_scenario("paper-8b")
    untrained = [r.steps for r in run_rounds(RoundsPlan(paper_config, scenario, rounds=8, seed=0))]
    _, learner = train_rounds(RoundsPlan(paper_config, scenario, rounds=20, seed=1))
    path = tmp_path / "kb.npz"
    save_knowledge(path, learner, paper_config.state)
    trained = [r.steps for r in run_rounds(RoundsPlan(paper_config, scenario, rounds=8, seed=0, knowledge=path))]
    assert paper_config.learning.tau_on_load == "restart"  # the default reading, as the experiment runs it
    assert statistics.median(trained) < 0.6 * statistics.median(untrained), (trained, untrained)
    assert mann_whitney_p(untrained, trained) < 0.01, (trained, untrained)
