"""A command's function imported when the command runs, so that `pushlab --help` and the light
commands do not load what the heavy ones need (viser, matplotlib, OpenCV, the simulator)."""

from __future__ import annotations

import argparse
import importlib
from collections.abc import Callable
from dataclasses import dataclass


@dataclass(frozen=True)
class Later:
    """``module.function``, imported at its first call."""

    module: str
    function: str

    def resolve(self) -> Callable[[argparse.Namespace], int]:
        """The function itself (imports its module)."""
        return getattr(importlib.import_module(self.module), self.function)

    def __call__(self, args: argparse.Namespace) -> int:
        return self.resolve()(args)
