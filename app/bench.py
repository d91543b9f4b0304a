"""`pushlab bench`: full decision steps and bare physics frames per second on one scene."""

from __future__ import annotations

import time

import numpy as np

from robots.rounds import Lab, round_seed
from robots.scenario import Scenario
from robots.simulation import Simulation


def run_bench(config, scenario: Scenario, *, seconds: float, seed: int) -> dict:
    """Decision steps (decide + control + physics, rounds restarting at the goal) for ``seconds``,
    then bare pymunk frames of the same scene for ``seconds``."""
    steps = frames = rounds = 0
    start = time.perf_counter()
    while time.perf_counter() - start < seconds:
        lab = Lab(config, scenario, round_seed(seed, rounds))
        rounds += 1
        while not lab.done and time.perf_counter() - start < seconds:
            lab.step()
        steps += len(lab.learning.records)
        frames += lab.sim.frames
    step_time = time.perf_counter() - start

    world = Simulation(scenario, config.physics, config.control, np.random.default_rng(seed)).world
    bare, start = 0, time.perf_counter()
    while time.perf_counter() - start < seconds:
        for _ in range(1000):
            world.step()
        bare += 1000
    bare_time = time.perf_counter() - start
    return {
        "scenario": scenario.name,
        "decision_steps_per_s": steps / step_time,
        "physics_frames_per_s": bare / bare_time,
        "physics_frames_per_step": frames / max(steps, 1),
        "rounds_started": rounds,
    }
