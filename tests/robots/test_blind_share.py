"""The blind share of a round: at its first step from empty tables every table's row is blind,
and the round's diagnostics count the blind steps of its records, under both readings of
sequential's tables."""

from __future__ import annotations

import dataclasses

import pytest

from pushlab.robots.lab import Lab, RoundDiagnostics, round_seed
from pushlab.robots.scenario import load_scenario


@pytest.mark.parametrize("tables", ["conditioned", "own"])
def test_a_round_counts_its_blind_steps(tiny_config, tables):
    config = dataclasses.replace(tiny_config, learning=dataclasses.replace(tiny_config.learning, sequential_tables=tables))
    lab = Lab(config, load_scenario("open"), round_seed(0, 0))
    for _ in range(60):
        lab.step()
    records = lab.records
    assert records[0].blind == (True, True)  # empty tables: nothing was ever set
    diagnostics = RoundDiagnostics.of(records, lab.learner)
    assert diagnostics.blind_steps == tuple(sum(r.blind[i] for r in records) for i in range(2))
    assert 0 < diagnostics.blind_steps[0] < len(records)  # states come back, and their rows are no longer blind
    n = lab.learner.actions.size
    assert [t.shape for t in lab.learner.tables] == [(n,), (n, n) if tables == "conditioned" else (n,)]
