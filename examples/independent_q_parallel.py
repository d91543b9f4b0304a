"""Independent tabular Q-learning written against the parallel API: every robot keeps its own
table over (state, its action), chooses epsilon-greedily among what its mask allows, and learns
from the shared reward with eq. 1's update, knowing nothing of the other robot (the paper's
single-agent baseline, written from outside PushLab).

Rounds first from empty tables (untrained), then training rounds that carry the tables on, then
rounds with what was learned (trained, exploring less): the trained rounds are the shorter.

    python examples/independent_q_parallel.py --scenario open --train 20 --seed 0
"""

from __future__ import annotations

import argparse
from collections import defaultdict

import numpy as np

import pushlab.env

LEARNING_RATE, DISCOUNT = 0.9, 0.8  # eq. 1's epsilon and mu in the paper
EXPLORE_START, EXPLORE_DECAY, EXPLORE_MIN = 1.0, 0.998, 0.02  # epsilon-greedy's share of random choices, per step


class IndependentQ:
    """One robot's table: state -> Q over its actions."""

    def __init__(self, n_actions: int):
        self.q: defaultdict[int, np.ndarray] = defaultdict(lambda: np.zeros(n_actions))

    def choose(self, state: int, mask: np.ndarray, explore: float, rng: np.random.Generator) -> int:
        allowed = np.flatnonzero(mask)
        if rng.random() < explore:
            return int(rng.choice(allowed))
        values = self.q[state][allowed]
        return int(allowed[rng.choice(np.flatnonzero(values == values.max()))])

    def learn(self, state: int, action: int, reward: float, after: dict | None) -> None:
        """Eq. 1; ``after``: the robot's next observation (None at the goal: nothing follows)."""
        best_next = 0.0 if after is None else self.q[int(after["state"])][np.flatnonzero(after["action_mask"])].max()
        q = self.q[state]
        q[action] = (1 - LEARNING_RATE) * q[action] + LEARNING_RATE * (reward + DISCOUNT * best_next)


def play_round(env, tables: dict, explore: float, rng: np.random.Generator, seed: int | None) -> tuple[int, float]:
    """One round, learning as it goes; its steps and the exploration rate it ended with."""
    observations, _ = env.reset(seed=seed)
    steps = 0
    while env.agents:
        actions = {a: tables[a].choose(int(o["state"]), o["action_mask"], explore, rng) for a, o in observations.items()}
        after, rewards, terminations, truncations, infos = env.step(actions)
        for agent, obs in observations.items():
            if not infos[agent]["illegal"]:
                tables[agent].learn(int(obs["state"]), actions[agent], rewards[agent], None if terminations[agent] else after[agent])
        observations = after
        steps += 1
        explore = max(EXPLORE_MIN, explore * EXPLORE_DECAY)
    return steps, explore


def experiment(scenario: str, untrained: int, train: int, trained: int, seed: int, max_cycles: int | None = None) -> dict[str, list[int]]:
    """Steps per round: ``untrained`` rounds each from empty tables, then ``train`` rounds that
    learn on, then ``trained`` rounds with the tables learned (exploring at the floor rate)."""
    env = pushlab.env.parallel_env(scenario=scenario, max_cycles=max_cycles, seed=seed)
    rng = np.random.default_rng(seed)
    n_actions = env.action_space(env.possible_agents[0]).n
    steps: dict[str, list[int]] = {"untrained": [], "training": [], "trained": []}
    for _ in range(untrained):
        fresh = {agent: IndependentQ(n_actions) for agent in env.possible_agents}
        steps["untrained"].append(play_round(env, fresh, EXPLORE_START, rng, None)[0])
    tables = {agent: IndependentQ(n_actions) for agent in env.possible_agents}
    explore = EXPLORE_START
    for _ in range(train):
        n, explore = play_round(env, tables, explore, rng, None)
        steps["training"].append(n)
    for _ in range(trained):
        steps["trained"].append(play_round(env, tables, EXPLORE_MIN, rng, None)[0])
    env.close()
    return steps


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scenario", default="open")
    parser.add_argument("--untrained", type=int, default=3)
    parser.add_argument("--train", type=int, default=20)
    parser.add_argument("--trained", type=int, default=3)
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()
    steps = experiment(args.scenario, args.untrained, args.train, args.trained, args.seed)
    for phase, counts in steps.items():
        if counts:
            print(f"{phase}: {len(counts)} rounds, mean {np.mean(counts):.0f} steps ({', '.join(map(str, counts))})")


if __name__ == "__main__":
    main()
