"""Benchmark of the learning core: prints JSON with decisions/s, GA searches/s and state encodings/s on this machine.

    python bench/bench_core.py [--config FILE] [--seconds S]

Times are CPU time of this process (time.process_time), so other work on the machine
disturbs them less than it would wall-clock time.

A sequential decision is one select (both robots, Boltzmann with exclusion) plus one
eq. 1 update and the tau step. The states follow a random walk over a few hundred
states that moves on every tenth step on average, as the box's state does in a round.
A GA search is one full search (up to the generation cap). A state encoding is one
``StateEncoder.encode`` of the paper-8b floor (seven posts, a removable block, the walls) with
the box on its way from the start to the goal, turning as it goes.

The GA and the encoder are compiled kernels: a first run with no cache compiles them before
timing starts (``pushlab.app.warm``).
"""

from __future__ import annotations

import argparse
import json
import math
import time

import numpy as np

from pushlab.core.actions import ActionSet
from pushlab.core.ga import GeneticSearch
from pushlab.core.qlearning import make_learner
from pushlab.core.state import StateEncoder
from pushlab.core.team import RobotSpec
from pushlab.core.world import Box, Obstacle, WorldView
from pushlab.robots.config import DEFAULT_CONFIG, load_lab_config

ROBOTS = (RobotSpec("r1", "mobile", True), RobotSpec("r2", "mobile", True))
# The floor of assets/scenarios/paper-8b.yaml: (x, y, radius) of its posts, and its removable block.
POSTS = ((268, 339, 30), (396, 159, 30), (490, 397, 30), (705, 439, 25), (750, 250, 35), (250, 560, 30), (480, 620, 25))
BLOCK = Obstacle(3, "removable", "square", 592.0, 433.0, 30.0)


def bench_decisions(config, seconds: float) -> dict:
    actions = ActionSet(config.actions, 120, 80)
    learner = make_learner(config.learning, actions, ROBOTS, np.random.default_rng(0), "sequential")
    rng = np.random.default_rng(1)
    moves = rng.random(1 << 16) < 0.1
    states = np.cumsum(moves * rng.integers(1, 300, 1 << 16)) % 300
    states = states.tolist()
    removable = (rng.random(1 << 16) < 0.05).tolist()
    rewards = rng.normal(0.0, 1.0, 1 << 16).tolist()
    done, start = 0, time.process_time()
    while time.process_time() - start < seconds:
        for k in range(1000):
            i = (done + k) & 0xFFFF
            s, s2 = states[i], states[(i + 1) & 0xFFFF]
            joint = learner.select(s, removable[i])
            learner.update(s, joint, rewards[i], s2, removable[(i + 1) & 0xFFFF])
            learner.end_step()
        done += 1000
    elapsed = time.process_time() - start
    return {"decisions_per_s": done / elapsed, "us_per_decision": 1e6 * elapsed / done, "states_visited": len(learner.tables[0])}


def bench_ga(config, seconds: float) -> dict:
    ga = GeneticSearch(config.ga, len(ROBOTS), 120, 80)
    rng = np.random.default_rng(2)
    done, generations, start = 0, 0, time.process_time()
    while time.process_time() - start < seconds:
        goal = float(rng.uniform(-math.pi, math.pi))
        result = ga.search(rng, goal_angle=goal, obstacle_angle=goal + 2.0, sweep_ok=False)
        done += 1
        generations += result.generations
    elapsed = time.process_time() - start
    return {
        "ga_searches_per_s": done / elapsed,
        "us_per_ga_search": 1e6 * elapsed / done,
        "mean_generations": generations / done,
    }


def bench_encoder(config, seconds: float) -> dict:
    encoder = StateEncoder(config.state)
    obstacles = tuple(Obstacle(i, "fixed", "circle", float(x), float(y), float(r)) for i, (x, y, r) in enumerate(POSTS)) + (BLOCK,)
    views = [
        WorldView(950.0, 700.0, Box(150.0 + 650.0 * t, 120.0 + 460.0 * t, 0.8 * math.sin(6.0 * t), 120.0, 80.0), 800.0, 580.0, obstacles)
        for t in np.linspace(0.0, 1.0, 1400)
    ]
    encoder.encode(views[0])  # the fixed obstacles' points are built once a round
    done, seen, start = 0, 0, time.process_time()
    while time.process_time() - start < seconds:
        for view in views:
            seen += encoder.encode(view).code != 0
        done += len(views)
    elapsed = time.process_time() - start
    return {"encodings_per_s": done / elapsed, "us_per_encoding": 1e6 * elapsed / done, "share_seeing_obstacles": seen / done}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--config", default=str(DEFAULT_CONFIG))
    parser.add_argument("--seconds", type=float, default=3.0, help="CPU time spent on each measurement")
    args = parser.parse_args()
    config = load_lab_config(args.config)
    results = {**bench_decisions(config, args.seconds), **bench_ga(config, args.seconds), **bench_encoder(config, args.seconds)}
    print(json.dumps(results, indent=2))


if __name__ == "__main__":
    main()
