"""Two minutes of ``bench/soak_console.py``: ten reading browsers, a stalled one, a watcher
flooding refused presses and an operator dropping and removing a block every second.

The speed aim (steps/s within 10 % of an idle console) is the benchmark's figure, quoted in
the README from a 30-minute run on a quiet machine; a test on a shared machine checks the
behaviour and memory, and bounds the operator's wait generously.
"""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

from pushlab.app.console import origin_guard

pytestmark = [pytest.mark.slow, pytest.mark.alone]  # two minutes of a console under load, its rates in wall time

SOAK = Path(__file__).resolve().parents[3] / "bench" / "soak_console.py"


def test_two_minutes_under_load():
    run = subprocess.run([sys.executable, str(SOAK), "--minutes", "2", "--span", "5"], capture_output=True, text=True, timeout=900)
    assert run.returncode == 0, run.stderr[-2000:]
    soak = json.loads(run.stdout)
    print(json.dumps({k: v for k, v in soak.items() if k != "rss_mb"}, indent=1))
    operator = soak["operator"]
    assert operator["commands"] >= 100 and operator["applied"] == operator["commands"], operator  # one a second, every one applied
    assert operator["max_s"] < 5.0, operator  # the aim is 0.5 s on a quiet machine
    watcher = soak["watcher"]
    assert watcher["presses"] > 10 * origin_guard.MESSAGE_BURST and watcher["commands_that_reached_the_lab"] == 0, watcher
    assert soak["reading_browsers_bytes_per_s"] > 10_000
    assert len(soak["steps_per_s"]["loaded"]) == 2 and min(soak["steps_per_s"]["loaded"]) > 0  # the lab kept stepping
    assert soak["rss_mb"]["growth_after_first_minute_percent"] < 10.0, soak["rss_mb"]
