"""The measurement that chose the push period and frame rate: the physics checks for each candidate.

    python bench/calibrate_floor.py [--config FILE] [--frames 14 15 16 17 18 20] [--dts 60 30]

For every frame rate (frames per second) and number of frames per push period, the box's drag
is scaled with the period T as the config has it (box_drag / T, so the box moves as far per step
whatever the period, see paper.yaml) and the checks of robots/physics_checks.py run on the
standard pushes.
Prints one JSON line per candidate, and which is the fewest frames that passes them all.
"""

from __future__ import annotations

import argparse
import dataclasses
import json

from pushlab.robots.config import DEFAULT_CONFIG, load_lab_config
from pushlab.robots.physics_checks import AIMS, physics_checks
from pushlab.robots.scenario import load_scenario

def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--config", default=str(DEFAULT_CONFIG))
    parser.add_argument("--frames", type=int, nargs="+", default=[12, 14, 15, 16, 17, 18, 20])
    parser.add_argument("--dts", type=int, nargs="+", default=[60, 30], help="frame rates to try, frames per second")
    args = parser.parse_args()
    config = load_lab_config(args.config)
    p = config.physics
    drag_per_second = p.box_drag / (p.frames_per_step * p.dt)
    scenario = load_scenario("open")
    best = None
    for rate in args.dts:
        for frames in args.frames:
            period = frames / rate
            physics = dataclasses.replace(config.physics, dt=1 / rate, frames_per_step=frames, box_drag=period * drag_per_second)
            checks = physics_checks(dataclasses.replace(config, physics=physics), scenario)
            ok = checks["within_aims"]
            row = {"fps": rate, "frames": frames, "period_s": round(period, 4), "box_drag": round(physics.box_drag, 3), "passes": ok}
            row.update({k: round(checks[k], 4) for k in AIMS})
            print(json.dumps(row), flush=True)
            if ok and (best is None or frames < best["frames"]):
                best = row
    print(json.dumps({"fewest_frames_passing": best}))


if __name__ == "__main__":
    main()
