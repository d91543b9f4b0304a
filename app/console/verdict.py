"""Compare mode's rounds set side by side, and the verdict over them.

Both labs start round k from the same seed, so round k of one is set beside round k of the
other: the rounds both have finished and both still keep (``rounds.HISTORY_ROUNDS``). Left
running for hours, the lab with the shorter rounds gets so far ahead that no round number is
kept by both; then the last rounds of each are set side by side, both labs trained by then.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .rounds import RoundsSoFar
from ...robots.experiment import confidence_interval


@dataclass(frozen=True)
class Paired:
    """Rounds of two labs, one beside the other: ``x`` numbers them on the chart."""

    x: np.ndarray
    labs: tuple[RoundsSoFar, RoundsSoFar]
    words: str  # which rounds, e.g. "the first 12 rounds of each"

    @property
    def count(self) -> int:
        return len(self.x)


def paired_rounds(first: RoundsSoFar, second: RoundsSoFar) -> Paired:
    """The rounds of ``first`` and ``second`` to set side by side (see the module)."""
    low, high = max(first.first, second.first), min(first.finished, second.finished)
    if high >= low or not (first.steps and second.steps):
        high = max(high, low - 1)
        n = high - low + 1
        if low == 1:
            words = "the first round of each" if n == 1 else f"the first {n:,} rounds of each"
        else:
            words = f"round {low:,} of each" if n == 1 else f"rounds {low:,}-{high:,} of each"
        return Paired(np.arange(low, high + 1, dtype=float), (first.numbered(low, high), second.numbered(low, high)), words)
    n = min(len(first.steps), len(second.steps))
    latest = tuple(lab.numbered(lab.finished - n + 1, lab.finished) for lab in (first, second))
    return Paired(np.arange(1, n + 1, dtype=float), latest, f"the last {n:,} rounds of each (numbered here from 1)")


def verdict(paired: Paired, names: tuple[str, str]) -> str:
    """The banner above compare mode's Rounds chart: each lab's mean steps per round over the
    same rounds, how much shorter the first lab's are, the 95 % interval of that once there are
    enough rounds, and what it means, in one line."""
    if not paired.count:
        return f"**Verdict:** none yet: it comes when both labs have finished a round ({names[0]} and {names[1]} side by side)."
    ours, theirs = (np.asarray(lab.steps, dtype=float) for lab in paired.labs)
    shorter = 100.0 * (1.0 - ours.mean() / theirs.mean())
    head = (
        f"**Over {paired.words}: {names[0]} {ours.mean():.0f}, {names[1]} {theirs.mean():.0f} steps per round; "
        f"{names[0]} {abs(shorter):.0f} % {'shorter' if shorter >= 0 else 'longer'}**"
    )
    # Round k of each starts from the same seed: the interval is of the per-round differences.
    interval = confidence_interval((100.0 * (theirs - ours) / theirs.mean()).tolist())
    if interval is None:
        return f"{head}. Too few rounds for an interval yet: the rounds vary a lot, so let a few more finish."
    low, high = interval
    if low > 0 or high < 0:
        better = names[0] if low > 0 else names[1]
        meaning = f"the difference is larger than the rounds' spread explains: {better}'s robots get the box to the goal in fewer steps."
    else:
        meaning = "the interval holds 0: the rounds vary too much yet to tell the two apart; let more rounds finish."
    return f"{head} (95 % interval {low:.0f} to {high:.0f} %): {meaning}"
