"""Benchmark of recordings: what recording costs a run, and what it takes on disk. Prints JSON.

    python bench/bench_recording.py [--pairs N] [--rounds R] [--scenario NAME]

The same rounds (paper-8b, seed 1, untrained) run without and with a ``Recorder``, in turn,
``--pairs`` times, the order swapped every other pair so neither goes first throughout. Times
are CPU time of this process (time.process_time), the recording's compression included;
the ratio is taken pair by pair and its median reported, beside the min and max: a slow or
lucky run moves neither the pairs nor the median much. On a machine whose speed drifts, the
ratio still scatters; ``recorder_us_per_step`` is steadier: the CPU time of the recorder's
own calls (each step's, each table write's, each round's end), timed as they happen.
"""

from __future__ import annotations

import argparse
import io
import json
import statistics
import time

from pushlab.robots.config import DEFAULT_CONFIG, load_lab_config
from pushlab.robots.injection import InjectionLog
from pushlab.robots.recording import Recorder
from pushlab.robots.rounds import RoundsPlan, run_rounds
from pushlab.robots.scenario import load_scenario


class TimedRecorder(Recorder):
    """A recorder that adds up the CPU time of its own calls."""

    def __init__(self):
        super().__init__()
        self.cpu_s = 0.0

    def after_step(self, lab) -> None:
        started = time.process_time()
        super().after_step(lab)
        self.cpu_s += time.process_time() - started

    def round_finished(self, round_index: int, records) -> None:
        started = time.process_time()
        super().round_finished(round_index, records)
        self.cpu_s += time.process_time() - started

    def _written(self, *args) -> None:
        started = time.process_time()
        super()._written(*args)
        self.cpu_s += time.process_time() - started


def timed(config, scenario, rounds: int, record: bool) -> tuple[float, int, int]:
    """CPU seconds of ``rounds`` rounds (recorded and written to memory, if ``record``), their
    steps, and the recording's bytes."""
    recorder = Recorder() if record else None
    started = time.process_time()
    results = run_rounds(RoundsPlan(config, scenario, rounds=rounds, seed=1, recorder=recorder))
    size = 0
    if recorder is not None:
        out = io.BytesIO()
        recorder.content({}, InjectionLog())(out)
        size = out.tell()
    return time.process_time() - started, sum(r.steps for r in results), size


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--pairs", type=int, default=10)
    parser.add_argument("--rounds", type=int, default=1)
    parser.add_argument("--scenario", default="paper-8b")
    args = parser.parse_args()
    config, scenario = load_lab_config(DEFAULT_CONFIG), load_scenario(args.scenario)
    timed(config, scenario, 1, True)  # warm-up: imports, caches
    ratios, plain, recorded = [], [], []
    for k in range(args.pairs):
        order = (False, True) if k % 2 == 0 else (True, False)
        run = {record: timed(config, scenario, args.rounds, record) for record in order}
        plain.append(run[False][0])
        recorded.append(run[True][0])
        ratios.append(run[True][0] / run[False][0])
        steps, size = run[True][1], run[True][2]
    own = TimedRecorder()
    run_rounds(RoundsPlan(config, scenario, rounds=args.rounds, seed=1, recorder=own))
    print(json.dumps({
        "scenario": args.scenario, "rounds": args.rounds, "steps": steps, "pairs": args.pairs,
        "plain_cpu_s_median": round(statistics.median(plain), 3), "recorded_cpu_s_median": round(statistics.median(recorded), 3),
        "recorded_over_plain": {"median": round(statistics.median(ratios), 3), "min": round(min(ratios), 3), "max": round(max(ratios), 3)},
        "recorder_us_per_step": round(own.cpu_s / steps * 1e6, 1),
        "recorder_share_of_plain": round(own.cpu_s / statistics.median(plain), 4),
        "recording_bytes": size, "mb_per_10000_steps": round(size / steps * 10_000 / 1e6, 3),
    }, indent=2))  # fmt: skip


if __name__ == "__main__":
    main()
