"""Reading input files within a size limit, and writing output files atomically.

Input files (configs, scenarios, vision profiles, knowledge bases) come from users, so they
are read only when they are regular files: a folder, a named pipe (which would block the
open) or a device such as ``/dev/zero`` (which never ends) is refused before it is opened,
and no more than a set limit is ever read.

Outputs are written through a temporary file in the target's folder, flushed to disk and
moved over the target with ``os.replace``, so a target is always a complete old or new
version. Several files written together are all written to temporary files first and moved
into place only once every one of them is complete, in the order given: a full disk or a
crash while writing leaves the previous files as they were. Ctrl-C and SIGTERM arriving
meanwhile take effect right after, so that no temporary file is left behind; a write also
removes the temporary files of writes that were killed before they could clean up.
"""

from __future__ import annotations

import csv
import errno
import glob
import io
import os
import secrets
import signal
import stat
import threading
from collections.abc import Callable, Iterable, Mapping
from contextlib import contextmanager, suppress
from pathlib import Path
from typing import BinaryIO

from .errors import InputError

TEMP_SUFFIX = ".tmp"

# What a file is written from: its bytes, or a function that writes them to the open file.
Content = bytes | Callable[[BinaryIO], None]

# What an input that is not a regular file is, by its stat.S_IFMT.
_NOT_FILES = {stat.S_IFDIR: "a folder", stat.S_IFIFO: "a named pipe", stat.S_IFSOCK: "a socket", stat.S_IFCHR: "a device", stat.S_IFBLK: "a device"}


class FileError(InputError):
    """A file that cannot be read or written: ``<path>: <reason>``, in one line."""

    def __init__(self, path: str | Path, reason: str):
        self.reason = reason
        shown = str(path) if str(path).isprintable() else repr(str(path))
        super().__init__(f"{shown}: {reason}")


def open_regular(path: str | Path) -> BinaryIO:
    """``path`` open for reading in binary, refused unless it is a regular file.

    The kind of file is checked before the open, so that no device is opened at all, and again
    on the open file, in case another took its place meanwhile; the open does not wait for a
    writer even if that other is a named pipe.
    """
    try:
        _check_regular(path, os.stat(path).st_mode)
        fd = os.open(path, os.O_RDONLY | os.O_NONBLOCK | os.O_CLOEXEC)
    except FileNotFoundError:
        raise FileError(path, "no such file") from None
    except OSError as err:
        raise FileError(path, f"cannot be read ({err.strerror})") from None
    try:
        _check_regular(path, os.fstat(fd).st_mode)
    except BaseException:
        os.close(fd)
        raise
    return os.fdopen(fd, "rb")


def _check_regular(path: str | Path, mode: int) -> None:
    if not stat.S_ISREG(mode):
        raise FileError(path, f"is {_NOT_FILES.get(stat.S_IFMT(mode), 'a special file')}, not a file")


def read_limited(path: str | Path, limit: int, what: str) -> bytes:
    """The bytes of the regular file ``path``, refused when it holds more than ``limit``: at
    most ``limit + 1`` bytes are read, whatever the file claims its size is."""
    with open_regular(path) as f:
        try:
            data = f.read(limit + 1)
        except OSError as err:
            raise FileError(path, f"cannot be read ({err.strerror})") from None
    if len(data) > limit:
        raise FileError(path, f"larger than {limit} bytes, not a {what}")
    return data


def csv_bytes(rows: Iterable[Iterable]) -> bytes:
    """``rows`` as the bytes of a CSV file, to be written with ``write_atomically`` (None: an
    empty cell)."""
    text = io.StringIO(newline="")
    csv.writer(text).writerows(rows)
    return text.getvalue().encode("utf-8")


def append_csv_row(path: Path, columns: Iterable[str], row: Iterable) -> None:
    """Append ``row`` to the CSV file ``path``, which is created with its header if new: a
    record that grows as things happen (a crash loses at most the row being written)."""
    new = not path.exists()
    with open(path, "ab") as f:
        f.write(csv_bytes(([list(columns)] if new else []) + [list(row)]))


def write_atomically(files: Mapping[Path, Content]) -> None:
    """Write every file of ``files`` (path -> content): each to a temporary file first, and
    only once all are complete are they moved into place, one after the other in the given
    order (the file that marks a folder as holding results goes last). A failure before that
    leaves every target as it was; the moves themselves take microseconds and no signal but
    SIGKILL can come between them."""
    for path in files:
        _check_target(path)
    temps: list[tuple[str, Path]] = []
    with _signals_deferred():
        try:
            for path, content in files.items():
                temps.append((_write_temp(path, content), path))
            for temp, path in temps:
                try:
                    os.replace(temp, path)
                except OSError as err:
                    raise FileError(path, _write_problem(err)) from None
        except BaseException:
            for temp, _ in temps:
                with suppress(FileNotFoundError):
                    os.unlink(temp)
            raise
    for folder in dict.fromkeys(path.parent for path in files):
        _sync_folder(folder)


def _check_target(path: Path) -> None:
    """Refuse, before anything is written, a target that could not be replaced."""
    if not path.parent.is_dir():
        raise FileError(path, f"the folder {path.parent} does not exist")
    if path.is_dir():
        raise FileError(path, "is a folder, not a file")


def _write_temp(path: Path, content: Content) -> str:
    """A complete, flushed temporary copy of ``path`` with ``content``; its name."""
    _remove_stale_temps(path)
    temp = str(path.parent / f".{path.name}.{secrets.token_hex(8)}{TEMP_SUFFIX}")
    try:
        # Created like any other file, 0666 less the umask (mkstemp's would be 0600).
        fd = os.open(temp, os.O_WRONLY | os.O_CREAT | os.O_EXCL | os.O_CLOEXEC, 0o666)
    except OSError as err:
        raise FileError(path, f"cannot write in {path.parent} ({err.strerror})") from None
    try:
        with os.fdopen(fd, "wb") as f:
            if isinstance(content, bytes):
                f.write(content)
            else:
                content(f)
            f.flush()
            os.fsync(f.fileno())
    except BaseException as err:
        with suppress(FileNotFoundError):
            os.unlink(temp)
        if isinstance(err, OSError):
            raise FileError(path, _write_problem(err)) from None
        raise
    return temp


def _write_problem(err: OSError) -> str:
    if err.errno in (errno.ENOSPC, errno.EDQUOT):
        return "no space left on device"
    return f"cannot be written ({err.strerror})"


@contextmanager
def _signals_deferred():
    """Hold back SIGINT and SIGTERM until the block ends, then deliver them as usual.

    Python runs signal handlers in the main thread only, so a write in another thread cannot
    be interrupted by one and needs nothing held back.
    """
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    caught: list[int] = []
    previous = {sig: signal.signal(sig, lambda signum, frame: caught.append(signum)) for sig in (signal.SIGINT, signal.SIGTERM)}
    try:
        yield
    finally:
        for sig, handler in previous.items():
            signal.signal(sig, signal.SIG_DFL if handler is None else handler)
        for signum in caught:
            signal.raise_signal(signum)


def _remove_stale_temps(path: Path) -> None:
    for stale in path.parent.glob(f".{glob.escape(path.name)}.*{TEMP_SUFFIX}"):
        with suppress(OSError):
            stale.unlink()


def _sync_folder(folder: Path) -> None:
    """Make the renames themselves durable."""
    with suppress(OSError):
        fd = os.open(folder, os.O_RDONLY)
        try:
            os.fsync(fd)
        finally:
            os.close(fd)
