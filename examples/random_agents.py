"""Random agents on PushLab's box-pushing: in the AEC environment each robot picks at random
among what its mask allows (knowing its predecessors' picks); in the parallel one all at once.

    python examples/random_agents.py --scenario open --rounds 2 --seed 0
"""

from __future__ import annotations

import argparse

import numpy as np

import pushlab.env


def aec_round(env, rng: np.random.Generator, seed: int | None) -> tuple[int, float, bool]:
    """One round of random masked choices in turn: world steps, total reward, reached the goal."""
    env.reset(seed=seed)
    steps, total, success = 0, 0.0, False
    first, last = env.possible_agents[0], env.possible_agents[-1]
    for agent in env.agent_iter():
        obs, _, terminated, truncated, _ = env.last()
        if terminated or truncated:
            success = terminated
            env.step(None)
            continue
        env.step(int(rng.choice(np.flatnonzero(obs["action_mask"]))))
        if agent == last:  # the world has stepped: the shared reward is everyone's
            steps, total = steps + 1, total + env.rewards[first]
    return steps, total, success


def parallel_round(env, rng: np.random.Generator, seed: int | None) -> tuple[int, float, bool]:
    """One round of random masked choices, all robots at once."""
    observations, _ = env.reset(seed=seed)
    steps, total, success = 0, 0.0, False
    while env.agents:
        actions = {agent: int(rng.choice(np.flatnonzero(obs["action_mask"]))) for agent, obs in observations.items()}
        observations, rewards, terminations, _, _ = env.step(actions)
        steps, total, success = steps + 1, total + rewards["robot_0"], any(terminations.values())
    return steps, total, success


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scenario", default="open")
    parser.add_argument("--rounds", type=int, default=2)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--max-cycles", type=int, default=None, help="world steps before a round is cut short (default: the step cap)")
    args = parser.parse_args()
    rng = np.random.default_rng(args.seed)
    for name, make, play in (("AEC", pushlab.env.env, aec_round), ("parallel", pushlab.env.parallel_env, parallel_round)):
        env = make(scenario=args.scenario, max_cycles=args.max_cycles)
        for r in range(args.rounds):
            steps, total, success = play(env, rng, args.seed if r == 0 else None)
            print(f"{name} round {r}: {steps} steps, reward {total:.1f}, {'at the goal' if success else 'cut short'}")
        env.close()


if __name__ == "__main__":
    main()
