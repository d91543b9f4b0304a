"""Signals held while pymunk may call back (robots/signals.py)."""

import importlib.util
import os
import threading

import pytest

from pushlab.robots.signals import raise_held, raise_when_safe, signals_held


def test_a_signal_is_raised_at_once_while_pymunk_is_busy_in_another_thread():
    """The console steps the world in a runner thread; Ctrl-C (handled in the main thread)
    must not be held for it, nor handed to that thread."""
    inside, leave = threading.Event(), threading.Event()
    raised_in_runner: list[BaseException] = []

    def runner():
        try:
            with signals_held():
                inside.set()
                leave.wait(5)
            raise_held()
        except BaseException as error:  # noqa: BLE001 - what the runner would have received
            raised_in_runner.append(error)

    thread = threading.Thread(target=runner)
    thread.start()
    assert inside.wait(5)
    try:
        with pytest.raises(KeyboardInterrupt):
            raise_when_safe(KeyboardInterrupt())
    finally:
        leave.set()
        thread.join(5)
    assert raised_in_runner == []


def test_a_signal_inside_pymunk_in_the_main_thread_is_held_until_pymunk_is_done():
    with pytest.raises(KeyboardInterrupt):
        with signals_held():
            raise_when_safe(KeyboardInterrupt())
            reached = True  # held: the block runs to its end
    assert reached


def test_a_signal_inside_an_llvmlite_callback_is_held_until_raise_held():
    """numba loads the kernels through llvmlite's ctypes callbacks, which print and drop any
    exception: a signal coming then is held, and raised when the world steps next."""
    where = os.path.join(os.path.dirname(importlib.util.find_spec("llvmlite").origin), "binding", "executionengine.py")
    callback = compile("raise_when_safe(SystemExit(143))\nreached = True\n", where, "exec")  # code that runs as llvmlite's file
    scope = {"raise_when_safe": raise_when_safe}
    exec(callback, scope)
    assert scope["reached"]  # held, not raised inside the callback
    with pytest.raises(SystemExit) as stopped:
        raise_held()
    assert stopped.value.code == 143
    raise_held()  # raised once only
