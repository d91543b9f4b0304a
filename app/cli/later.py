"""A command's function imported when the command runs, so that `pushlab --help` and the light
commands do not load what the heavy ones need (viser, matplotlib, OpenCV, the simulator)."""

from __future__ import annotations

import argparse
import importlib
from collections.abc import Callable


def later(module: str, function: str) -> Callable[[argparse.Namespace], int]:
    """``module.function``, imported at its first call."""

    def run(args: argparse.Namespace) -> int:
        return getattr(importlib.import_module(module), function)(args)

    return run
