"""The rounds a console keeps: a window of the last ones, totals over all (``rounds``), and
compare mode's rounds side by side with its verdict (``verdict``)."""

from __future__ import annotations

import numpy as np
import pytest

from pushlab.app.console.rounds import RoundLog, RoundsSoFar
from pushlab.app.console.verdict import paired_rounds, verdict


def test_the_log_keeps_the_last_rounds_and_totals_over_all():
    log = RoundLog(keep=4)
    for k in range(1, 11):  # round k: 100 k steps; rounds 1 and 2 started from empty tables
        log.add(100 * k, float(k), untrained=k <= 2)
    rounds = log.so_far
    assert rounds.steps == (700, 800, 900, 1000) and rounds.rewards == (7.0, 8.0, 9.0, 10.0) and rounds.untrained == (False,) * 4
    assert (rounds.finished, rounds.first) == (10, 7)
    assert rounds.untrained_mean == pytest.approx(150.0)  # rounds 1 and 2, long gone from the window
    assert rounds.numbered(8, 9).steps == (800, 900) and rounds.numbered(1, 7).steps == (700,) and rounds.numbered(11, 12).steps == ()
    log.clear()
    assert log.so_far == RoundsSoFar((), (), (), 0) and log.so_far.untrained_mean is None and log.so_far.first == 1


def test_a_day_of_rounds_stays_the_same_size():
    log = RoundLog()
    rng = np.random.default_rng(3)
    for steps in rng.integers(100, 900, 30_000).tolist():
        log.add(steps, 1.0, untrained=False)
    assert log.finished == 30_000 and len(log.so_far.steps) == 1_000 and log.so_far.first == 29_001


def rounds_of(steps, first=1):
    """Rounds numbered on from ``first`` (the ones before no longer kept)."""
    return RoundsSoFar(tuple(steps), (1.0,) * len(steps), (False,) * len(steps), first + len(steps) - 1)


def test_rounds_both_labs_finished_are_set_side_by_side_by_number():
    paired = paired_rounds(rounds_of([300, 200, 100]), rounds_of([400, 300]))
    assert paired.x.tolist() == [1.0, 2.0] and [lab.steps for lab in paired.labs] == [(300, 200), (400, 300)]
    assert paired.words == "the first 2 rounds of each"
    assert paired_rounds(rounds_of([300]), rounds_of([400, 300])).words == "the first round of each"
    assert paired_rounds(rounds_of([5, 6], first=11), rounds_of([1, 2, 3], first=10)).words == "rounds 11-12 of each"
    later = paired_rounds(rounds_of([5, 6, 7, 8], first=11), rounds_of([1, 2, 3], first=9))
    assert later.x.tolist() == [11.0] and [lab.steps for lab in later.labs] == [(5,), (3,)] and later.words == "round 11 of each"


def test_labs_too_far_apart_are_compared_over_their_last_rounds():
    paired = paired_rounds(rounds_of([10, 20, 30], first=2001), rounds_of([40, 50, 60, 70], first=997))
    assert paired.x.tolist() == [1.0, 2.0, 3.0] and [lab.steps for lab in paired.labs] == [(10, 20, 30), (50, 60, 70)]
    assert paired.words.startswith("the last 3 rounds of each")


def test_the_verdict_names_the_means_the_difference_and_its_interval():
    assert verdict(paired_rounds(rounds_of([]), rounds_of([400])), ("sequential", "single")).startswith("**Verdict:** none yet")
    two = verdict(paired_rounds(rounds_of([300, 100]), rounds_of([400, 400])), ("sequential", "single"))
    assert two.startswith("**Over the first 2 rounds of each: sequential 200, single 400 steps per round; sequential 50 % shorter**")
    assert "Too few rounds for an interval" in two
    # Differences 100, 200, 300 steps of a 400-step mean: 25, 50, 75 %; t(2) = 4.303: 50 +- 4.303 * 25 / sqrt(3).
    clear = verdict(paired_rounds(rounds_of([300, 200, 100]), rounds_of([400, 400, 400])), ("sequential", "single"))
    half = 4.303 * 25.0 / np.sqrt(3)
    assert f"(95 % interval {50 - half:.0f} to {50 + half:.0f} %)" in clear and "holds 0" in clear
    wide = verdict(paired_rounds(rounds_of([300, 500, 350, 420]), rounds_of([400, 400, 400, 400])), ("sequential", "single"))
    assert "holds 0: the rounds vary too much" in wide and "sequential 392, single 400" in wide and "2 % shorter" in wide
    longer = verdict(paired_rounds(rounds_of([500, 510, 520, 530]), rounds_of([400, 400, 410, 400])), ("sequential", "single"))
    assert "sequential 515, single 402 steps per round; sequential 28 % longer" in longer and "single's robots get the box to the goal in fewer steps" in longer
