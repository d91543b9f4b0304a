"""The `pushlab` command line: its grammar (``parser.py``), what each command does
(``commands.py``, with ``main``) and where they write (``outputs.py``)."""

from .commands import main

__all__ = ["main"]
