"""Signals held while pymunk may call back into Python, and raised as soon as it is done.

An exception raised inside a pymunk callback (a query's hits, or the clean-up of a space that
the garbage collector frees, which may happen at any moment) is printed and dropped by cffi,
and the program goes on; so is one raised inside llvmlite's callbacks (ctypes), which run while
numba compiles the kernels or reads them from its cache. Signal handlers therefore hand their exception (KeyboardInterrupt,
SystemExit) to ``raise_when_safe``: while pymunk may call back it is held, and raised as soon
as pymunk is done, or at the latest when the world steps next. Python runs signal handlers in
the main thread only, so only the main thread holds and raises: pymunk busy in the console's
runner thread must neither delay Ctrl-C nor receive it.
"""

from __future__ import annotations

import contextlib
import importlib.util
import os
import sys
import threading

import pymunk

_solving = [False]
_held: list[BaseException] = []
_PYMUNK = os.path.dirname(pymunk.__file__)
# Where llvmlite's callbacks are, found without importing it (``pushlab --help`` loads no compiler).
_LLVMLITE = os.path.dirname(importlib.util.find_spec("llvmlite").origin)
_CALLING_BACK = (_PYMUNK + os.sep, _LLVMLITE + os.sep)


def _in_main_thread() -> bool:
    return threading.current_thread() is threading.main_thread()


@contextlib.contextmanager
def signals_held():
    """Hold a signal's exception while pymunk runs (it may call back into Python); raise it after."""
    if not _in_main_thread():
        yield
        return
    _solving[0] = True
    try:
        yield
    finally:
        _solving[0] = False
    raise_held()


def raise_held() -> None:
    """Raise a signal's exception that came while pymunk was calling back (main thread only)."""
    if _held and _in_main_thread():
        raise _held.pop()


def raise_when_safe(error: BaseException) -> None:
    """Raise ``error`` now, or right after pymunk's current call (or llvmlite's callback: then at
    the latest when the world steps next)."""
    if _solving[0] or _in_callback(sys._getframe(1)):
        _held[:] = [error]
        return
    raise error


def _in_callback(frame) -> bool:
    """Is the code running a callback of pymunk's or llvmlite's, which would drop the exception?"""
    while frame is not None:
        if frame.f_code.co_filename.startswith(_CALLING_BACK):
            return True
        frame = frame.f_back
    return False
