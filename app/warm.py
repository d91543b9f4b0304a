"""Fills the kernels' cache ahead of the first run: one GA search and one state encoding.

    python -m pushlab.app.warm

``scripts/setup`` runs it after installing, so a class's first ``pushlab run`` does not stop
to compile. It prints on stderr how long that took, in CPU seconds, and whether the kernels
were compiled or read from the cache.
"""

from __future__ import annotations

import sys
import time

import numpy as np

from ..core.config import Config
from ..core.ga import GeneticSearch
from ..core.state import StateEncoder
from ..core.world import Box, Obstacle, WorldView
from ..robots.config import DEFAULT_CONFIG, load_lab_config


def warm(config: Config) -> tuple[bool, float]:
    """Runs one search and one encoding; (whether a kernel compiled, CPU seconds taken)."""
    # numba comes with the kernels: imported here, the timing counts its import.
    from ..core import ga_kernel, state_kernel
    from ..core.compiled import will_compile

    start = time.process_time()
    compiles = will_compile(ga_kernel.search) or will_compile(state_kernel.scan)
    GeneticSearch(config.ga, 2, 120.0, 80.0).search(np.random.default_rng(0), goal_angle=0.5, obstacle_angle=1.0, sweep_ok=False)
    view = WorldView(950.0, 700.0, Box(400.0, 350.0, 0.2, 120.0, 80.0), 800.0, 350.0, (Obstacle(1, "removable", "square", 420.0, 420.0, 20.0),))
    StateEncoder(config.state).encode(view)
    return compiles, time.process_time() - start


def main() -> None:
    compiled, seconds = warm(load_lab_config(DEFAULT_CONFIG))
    print(f"PushLab's kernels {'compiled and cached' if compiled else 'read from the cache'} in {seconds:.2f} s of CPU", file=sys.stderr)


if __name__ == "__main__":
    main()
