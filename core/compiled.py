"""Compiled kernels: numba's ``njit`` with an on-disk cache, and the notice of a first compile.

numba compiles a kernel on its first call and keeps the machine code in a cache: in the
``__pycache__`` folder beside the kernel's source where that folder is writable, else in the
user's cache (``~/.cache/numba``, or ``NUMBA_CACHE_DIR`` when that is set). Only the first
call in a process whose cache holds no entry for the kernel compiles it, for several seconds,
and that call says so on stderr first. With ``NUMBA_DISABLE_JIT=1`` the kernels run as the
plain Python they are written in.

Only the kernel modules import this one (and so numba): the command line's ``--help`` and
``--version`` never load it.
"""

from __future__ import annotations

import sys
from collections.abc import Callable

from numba import njit
from numba.core.dispatcher import Dispatcher

kernel = njit(cache=True)  # the decorator of every kernel: compiled once, cached on disk


def will_compile(function: Callable) -> bool:
    """Whether calling ``function`` now compiles it: a numba kernel not yet compiled in this
    process whose cache holds no compiled entry (a missing, stale or other-version index)."""
    if not isinstance(function, Dispatcher) or function.signatures:
        return False
    try:
        return not function._cache._cache_file._load_index()
    except (AttributeError, OSError, EOFError, ValueError):  # no cache to read: it compiles
        return True


class Announced:
    """A kernel whose first call, when it is about to compile, says so on stderr once:
    "compiling <what> (once, about <seconds> s)"."""

    def __init__(self, function: Callable, what: str, seconds: int):
        self.function, self.what, self.seconds = function, what, seconds
        self._checked = False

    def __call__(self, *args):
        if not self._checked:
            self._checked = True
            if will_compile(self.function):
                print(f"compiling {self.what} (once, about {self.seconds} s)", file=sys.stderr, flush=True)
        return self.function(*args)
