"""Benchmark of the environments: world steps per second through PettingZoo's parallel and AEC
APIs and Gymnasium's team API, against `pushlab bench`'s decision steps per second on the same
floor, interleaved in one process and repeated.

    python bench/bench_env.py [--scenario paper-8b] [--seconds 4] [--repeats 3]

Times are CPU time of this process (time.process_time). The lab's figure is `pushlab bench`'s
headline: PushLab's own decisions (RL, GA and the arbitrator) from untrained tables, rounds
restarting at the goal. The environments' agents pick at random among what their masks allow
(the agents' own cost stays out of the figure as far as it can: one draw per robot), rounds
restarting at the end. Prints a table and, with --json, the figures as JSON.
"""

from __future__ import annotations

import argparse
import json
import statistics
import time

import numpy as np

import pushlab.env
from pushlab.app.bench import _rounds
from pushlab.app.warm import warm
from pushlab.robots.config import load_lab_config
from pushlab.robots.scenario import load_scenario


def random_index(mask: np.ndarray, rng: np.random.Generator) -> int:
    allowed = np.flatnonzero(mask)
    return int(allowed[int(rng.random() * len(allowed))])


def parallel_steps(scenario: str, seconds: float, seed: int) -> float:
    environment = pushlab.env.parallel_env(scenario=scenario)
    rng = np.random.default_rng(seed)
    steps, start = 0, time.process_time()
    observations, _ = environment.reset(seed=seed)
    while time.process_time() - start < seconds:
        if not environment.agents:
            observations, _ = environment.reset()
        observations, *_ = environment.step({a: random_index(o["action_mask"], rng) for a, o in observations.items()})
        steps += 1
    return steps / (time.process_time() - start)


def aec_steps(scenario: str, seconds: float, seed: int) -> float:
    environment = pushlab.env.env(scenario=scenario)
    rng = np.random.default_rng(seed)
    last = environment.possible_agents[-1]
    steps, start = 0, time.process_time()
    environment.reset(seed=seed)
    while time.process_time() - start < seconds:
        for agent in environment.agent_iter():
            obs, _, terminated, truncated, _ = environment.last()
            environment.step(None if terminated or truncated else random_index(obs["action_mask"], rng))
            steps += agent == last and not (terminated or truncated)
            if time.process_time() - start >= seconds:
                break
        else:
            environment.reset()
    return steps / (time.process_time() - start)


def team_steps(scenario: str, seconds: float, seed: int) -> float:
    environment = pushlab.env.team_env(scenario=scenario)
    rng = np.random.default_rng(seed)
    steps, start = 0, time.process_time()
    obs, _ = environment.reset(seed=seed)
    while time.process_time() - start < seconds:
        obs, _, terminated, truncated, _ = environment.step([random_index(row, rng) for row in obs["action_mask"]])
        steps += 1
        if terminated or truncated:
            obs, _ = environment.reset()
    return steps / (time.process_time() - start)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scenario", default="paper-8b")
    parser.add_argument("--seconds", type=float, default=4.0)
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--json", action="store_true")
    args = parser.parse_args()
    config = load_lab_config()
    warm(config)
    floor = load_scenario(args.scenario)
    figures: dict[str, list[float]] = {"lab": [], "parallel": [], "aec": [], "team": []}
    for r in range(args.repeats):
        steps, _, _, spent = _rounds(config, floor, args.seconds, r)
        figures["lab"].append(steps / spent)
        figures["parallel"].append(parallel_steps(args.scenario, args.seconds, r))
        figures["aec"].append(aec_steps(args.scenario, args.seconds, r))
        figures["team"].append(team_steps(args.scenario, args.seconds, r))
    if args.json:
        print(json.dumps(figures, indent=2))
        return
    lab = figures["lab"]
    print(f"{args.scenario}, {args.repeats} repeats of {args.seconds:g} s each, CPU time")
    width = 7 * args.repeats
    print(f"{'':10} {'steps/s (median)':>17}  {'each repeat':<{width}} {'/ lab, each repeat (median)'}")
    for name, values in figures.items():
        ratios = [v / l for v, l in zip(values, lab)]
        each = ", ".join(f"{v:,.0f}" for v in values)
        print(f"{name:10} {statistics.median(values):17,.0f}  {each:<{width}} {', '.join(f'{r:.2f}' for r in ratios)} ({statistics.median(ratios):.2f})")


if __name__ == "__main__":
    main()
