"""A scripted team brings the box to the goal in the real simulation (docs/simulation.md).

Every step both robots are told to push from the side of the box opposite the goal: the side
whose inward normal points most nearly at the goal, at +-2/3 of its half-length (no torque),
with F_high along the normal. The box zigzags towards the goal.
"""

from __future__ import annotations

import math

from simtools import make_sim, side_push, to_box_frame

from pushlab.robots.scenario import load_scenario

STEP_BOUND = 800  # the staircase path is about 1110 units at about 2 units per step: some 550 steps


def scripted_commands(world):
    hw, hh = 0.5 * world.box_size[0], 0.5 * world.box_size[1]
    lx, ly = to_box_frame(world.box_pose(), world.goal)
    sides = [  # centre of the side, inward normal, tangent, half-length
        ((-hw, 0.0), (1.0, 0.0), (0.0, 1.0), hh),
        ((hw, 0.0), (-1.0, 0.0), (0.0, 1.0), hh),
        ((0.0, -hh), (0.0, 1.0), (1.0, 0.0), hw),
        ((0.0, hh), (0.0, -1.0), (1.0, 0.0), hw),
    ]
    centre, normal, tangent, half = max(sides, key=lambda s: s[1][0] * lx + s[1][1] * ly)
    return [
        side_push((centre[0] + k * half * tangent[0], centre[1] + k * half * tangent[1]), normal, 60.0)
        for k in (-2 / 3, 2 / 3)
    ]


def test_scripted_pushing_brings_the_box_to_the_goal(paper_config):
    scenario = load_scenario("open")
    sim = make_sim(paper_config, scenario)
    world = sim.world
    rounds = paper_config.rounds
    start = math.dist(world.box_pose()[:2], world.goal)
    distances = []
    for step in range(STEP_BOUND):
        for driver, command in zip(sim.drivers, scripted_commands(world)):
            driver.send(command)
        sim.run_period(rounds.approach_max_frames, rounds.sweep_max_frames)
        distances.append(math.dist(world.box_pose()[:2], world.goal))
        if distances[-1] <= scenario.goal.tolerance:
            break
    assert distances[-1] <= scenario.goal.tolerance, f"after {len(distances)} steps the box is {distances[-1]:.0f} from the goal (from {start:.0f})"
    # it got there by steady progress: every 50 steps it came closer
    assert all(b < a for a, b in zip(distances[::50], distances[50::50]))
