"""`pushlab bench`: decision steps per second on one scene, what a step costs against its bare
physics, where the time goes, and the checks of the quasi-static floor and the controller (worst case of each).

All times are CPU time of this process (``time.process_time``), so other work on the machine
does not count. Three measurements, each for ``seconds``:

1. full decision steps (decide + control + physics), rounds restarting at the goal: the
   headline ``decision_steps_per_s``;
2. the same rounds again with each part timed (``breakdown_us_per_step``; the timers add a
   little, which lands in the parts they wrap);
3. bare ``space.step`` of the same scene, as many frames as a step took.

The compiled kernels are compiled (or read from their cache) before any timing starts.
"""

from __future__ import annotations

import time
from collections import defaultdict

import numpy as np

from ..robots.physics_checks import AIMS, physics_checks
from ..robots.lab import Lab, round_seed
from ..robots.scenario import Scenario, load_scenario
from ..robots.simulation import Simulation
from .warm import warm

CHECK_SCENARIO = "open"  # the physics checks push the box across an empty floor
PARTS = ("physics", "control", "encode", "decide", "ga", "bus", "other")


def run_bench(config, scenario: Scenario, *, seconds: float, seed: int) -> dict:
    warm(config)
    steps, frames, rounds, step_time = _rounds(config, scenario, seconds, seed)
    frames_per_step = frames / max(steps, 1)
    breakdown = _breakdown(config, scenario, seconds, seed)

    world = Simulation(scenario, config.physics, config.control, np.random.default_rng(seed)).world
    space_step, dt = world.space.step, config.physics.dt
    bare, start = 0, time.process_time()
    while time.process_time() - start < seconds:
        for _ in range(1000):
            space_step(dt)
        bare += 1000
    bare_time = time.process_time() - start

    us_per_step = 1e6 * step_time / max(steps, 1)
    bare_us_per_step = 1e6 * bare_time / bare * frames_per_step
    checks = physics_checks(config, load_scenario(CHECK_SCENARIO))
    return {
        "scenario": scenario.name,
        "decision_steps_per_s": steps / step_time,
        "physics_frames_per_s": bare / bare_time,
        "physics_frames_per_step": frames_per_step,
        "rounds_started": rounds,
        "us_per_step": us_per_step,
        "bare_physics_us_per_step": bare_us_per_step,
        "step_cost_over_bare_physics": us_per_step / bare_us_per_step,
        "breakdown_us_per_step": breakdown,
        # Each check's worst case over the standard pushes, the push it came from, and whether all meet their aims.
        "physics_checks": {key: checks[key] for key in AIMS},
        "physics_checks_worst_push": checks["worst_push"],
        "physics_checks_within_aims": checks["within_aims"],
    }


def _rounds(config, scenario: Scenario, seconds: float, seed: int, spent: dict | None = None):
    """Untrained rounds from round 0 on, restarting at the goal, for ``seconds`` of CPU time:
    steps, frames, rounds started and the time taken. ``spent``: time each part into it."""
    steps = frames = rounds = 0
    start = time.process_time()
    while time.process_time() - start < seconds:
        lab = Lab(config, scenario, round_seed(seed, rounds))
        rounds += 1
        if spent is not None:
            _time_parts(lab, spent)
        while not lab.done and time.process_time() - start < seconds:
            lab.step()
        steps += lab.learned_steps
        frames += lab.frames
    return steps, frames, rounds, time.process_time() - start


def _breakdown(config, scenario: Scenario, seconds: float, seed: int) -> dict:
    """Microseconds per step in each part: the lab's calls wrapped in timers."""
    spent: dict[str, float] = defaultdict(float)
    n = max(_rounds(config, scenario, seconds, seed, spent)[0], 1)
    physics = spent["world.step"]
    control = spent["run_period"] - physics
    decide = spent["decide"] + spent["learn"] - spent["encode"] - spent["ga"]
    # What is left of a step: the agents' messages and records, the world view the vision agent
    # reads, and random blocks.
    other = spent["view"] + spent["drop"]
    bus = spent["step"] - spent["run_period"] - spent["decide"] - spent["learn"] - other
    parts = {"physics": physics, "control": control, "encode": spent["encode"], "decide": decide, "ga": spent["ga"], "bus": bus, "other": other}
    return {name: 1e6 * parts[name] / n for name in PARTS}


def _time_parts(lab: Lab, spent: dict) -> None:
    _timed(lab, "step", spent, "step")
    for key, (owner, name) in lab.timed_parts().items():
        _timed(owner, name, spent, key)


def _timed(owner, name: str, spent: dict, key: str) -> None:
    """Replace ``owner.name`` (on the instance) by a wrapper that adds its CPU time to ``spent[key]``."""
    inner = getattr(owner, name)

    def wrapper(*args, **kwargs):
        t = time.process_time()
        try:
            return inner(*args, **kwargs)
        finally:
            spent[key] += time.process_time() - t

    setattr(owner, name, wrapper)
