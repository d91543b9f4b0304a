"""The finished rounds a console keeps: the last ``HISTORY_ROUNDS`` of them one by one, for the
Rounds charts, and totals over all of them, so that a console left running for a day stays the
same size (the session's ``rounds.csv`` on disk keeps every round)."""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass

HISTORY_ROUNDS = 1_000  # rounds drawn one by one: about 5 minutes at full speed, hours at 10 steps/s


@dataclass(frozen=True)
class RoundsSoFar:
    """The rounds finished so far: the last ones (at most ``HISTORY_ROUNDS``), oldest first,
    numbered on from ``first``, and every round's untrained totals."""

    steps: tuple[int, ...]
    rewards: tuple[float, ...]
    untrained: tuple[bool, ...]  # per round kept: it started from empty tables
    finished: int  # all rounds finished, the ones no longer kept included
    untrained_rounds: int = 0  # of all finished rounds, those that started from empty tables
    untrained_steps: int = 0  # and their steps

    @classmethod
    def of(cls, steps, rewards, untrained) -> RoundsSoFar:
        """Every round finished, each kept (a replay's: a recording is bounded)."""
        steps, untrained = tuple(int(s) for s in steps), tuple(bool(u) for u in untrained)
        fresh = [s for s, u in zip(steps, untrained) if u]
        return cls(steps, tuple(float(r) for r in rewards), untrained, len(steps), len(fresh), sum(fresh))

    @property
    def first(self) -> int:
        """The number of the first round kept (rounds count from 1)."""
        return self.finished - len(self.steps) + 1

    @property
    def untrained_mean(self) -> float | None:
        """The mean steps of the rounds that started from empty tables (None: there were none)."""
        return self.untrained_steps / self.untrained_rounds if self.untrained_rounds else None

    def numbered(self, first: int, last: int) -> RoundsSoFar:
        """The rounds kept from number ``first`` to ``last`` (both included), the totals as they are."""
        start, stop = max(first - self.first, 0), max(last - self.first + 1, 0)
        return RoundsSoFar(self.steps[start:stop], self.rewards[start:stop], self.untrained[start:stop], self.finished, self.untrained_rounds, self.untrained_steps)


NO_ROUNDS = RoundsSoFar((), (), (), 0)


class RoundLog:
    """The live lab's finished rounds, as ``RoundsSoFar`` shows them."""

    def __init__(self, keep: int = HISTORY_ROUNDS):
        self._kept: deque[tuple[int, float, bool]] = deque(maxlen=keep)
        self._so_far = NO_ROUNDS

    def add(self, steps: int, reward: float, untrained: bool) -> None:
        self._kept.append((steps, reward, untrained))
        was = self._so_far
        steps_kept, rewards, fresh = zip(*self._kept)
        self._so_far = RoundsSoFar(
            steps_kept, rewards, fresh, was.finished + 1, was.untrained_rounds + untrained, was.untrained_steps + steps * untrained
        )  # fmt: skip

    def clear(self) -> None:
        self._kept.clear()
        self._so_far = NO_ROUNDS

    @property
    def finished(self) -> int:
        return self._so_far.finished

    @property
    def so_far(self) -> RoundsSoFar:
        return self._so_far
