"""Bounded reading and atomic writing (core/files.py): what is refused unread, and all-or-none writes."""

from __future__ import annotations

import errno
import os
import signal
import stat
from contextlib import contextmanager
from pathlib import Path

import pytest

from pushlab.core import files
from pushlab.core.files import FileError, csv_bytes, open_regular, read_limited, write_atomically


@contextmanager
def within(seconds: int):
    """Fail instead of hanging when the block takes longer than ``seconds``."""

    def expired(signum, frame):
        raise TimeoutError(f"still running after {seconds} s")

    previous = signal.signal(signal.SIGALRM, expired)
    signal.alarm(seconds)
    try:
        yield
    finally:
        signal.alarm(0)
        signal.signal(signal.SIGALRM, previous)


def refusal(call) -> str:
    with pytest.raises(FileError) as info:
        call()
    text = str(info.value)
    assert "\n" not in text, text
    return text


@contextmanager
def umask(mask: int):
    previous = os.umask(mask)
    try:
        yield
    finally:
        os.umask(previous)


def temps(folder: Path) -> list[str]:
    return sorted(p.name for p in folder.glob(".*.tmp"))


# --- reading --------------------------------------------------------------------------------


def test_a_file_within_the_limit_is_read_whole(tmp_path):
    path = tmp_path / "a.yaml"
    path.write_bytes(b"x" * 100)
    assert read_limited(path, 100, "config file") == b"x" * 100


def test_a_file_one_byte_over_the_limit_is_refused(tmp_path):
    path = tmp_path / "a.yaml"
    path.write_bytes(b"x" * 101)
    assert refusal(lambda: read_limited(path, 100, "config file")) == f"{path}: larger than 100 bytes, not a config file"


def test_no_more_than_the_limit_and_one_byte_is_ever_read(monkeypatch):
    """A file that grows while it is read, or whose size says 0 (/proc), is still read only so far."""
    asked = []

    class Endless:
        def read(self, n):
            asked.append(n)
            return b"x" * n

        def __enter__(self):
            return self

        def __exit__(self, *exc):
            return False

    monkeypatch.setattr(files, "open_regular", lambda path: Endless())
    assert refusal(lambda: read_limited("growing.yaml", 1000, "scenario")) == "growing.yaml: larger than 1000 bytes, not a scenario"
    assert asked == [1001]


@pytest.mark.parametrize(
    "make, reason",
    [
        (lambda d: d / "missing.yaml", "no such file"),
        (lambda d: d, "is a folder, not a file"),
        (lambda d: (os.mkfifo(d / "pipe.yaml"), d / "pipe.yaml")[1], "is a named pipe, not a file"),
        (lambda d: Path("/dev/zero"), "is a device, not a file"),
        (lambda d: Path("/dev/null"), "is a device, not a file"),
    ],
    ids=["missing", "folder", "fifo", "dev-zero", "dev-null"],
)
def test_what_is_not_a_regular_file_is_refused_at_once(tmp_path, make, reason):
    path = make(tmp_path)
    with within(5):  # a named pipe without a writer must not block the open
        assert refusal(lambda: read_limited(path, 1 << 20, "config file")) == f"{path}: {reason}"


def test_a_symlink_to_a_regular_file_is_read(tmp_path):
    (tmp_path / "real.yaml").write_bytes(b"a: 1\n")
    (tmp_path / "link.yaml").symlink_to(tmp_path / "real.yaml")
    assert read_limited(tmp_path / "link.yaml", 100, "config file") == b"a: 1\n"


def test_a_named_pipe_swapped_in_after_the_check_is_refused_unread(tmp_path, monkeypatch):
    """The open does not wait for a writer, and the open file is checked again."""
    regular = tmp_path / "regular"
    regular.write_bytes(b"")
    pipe = tmp_path / "pipe.yaml"
    os.mkfifo(pipe)
    real_stat = os.stat
    monkeypatch.setattr(files.os, "stat", lambda path: real_stat(regular) if Path(path) == pipe else real_stat(path))
    with within(5):
        assert refusal(lambda: open_regular(pipe)) == f"{pipe}: is a named pipe, not a file"


def test_an_unreadable_file_is_refused(tmp_path, monkeypatch):
    def denied(*args, **kwargs):
        raise PermissionError(errno.EACCES, "Permission denied")

    path = tmp_path / "secret.yaml"
    path.write_bytes(b"a: 1\n")
    monkeypatch.setattr(files.os, "open", denied)
    assert refusal(lambda: read_limited(path, 100, "config file")) == f"{path}: cannot be read (Permission denied)"


# --- writing --------------------------------------------------------------------------------


def test_files_are_written_in_order_from_bytes_or_a_writer(tmp_path, monkeypatch):
    moved = []
    real_replace = os.replace
    monkeypatch.setattr(files.os, "replace", lambda src, dst: (moved.append(Path(dst).name), real_replace(src, dst)))
    write_atomically({tmp_path / "b.csv": b"bytes\n", tmp_path / "a.npz": lambda f: f.write(b"written")})
    assert (tmp_path / "b.csv").read_bytes() == b"bytes\n" and (tmp_path / "a.npz").read_bytes() == b"written"
    assert moved == ["b.csv", "a.npz"]
    assert temps(tmp_path) == []


@pytest.mark.parametrize("mask, mode", [(0o022, 0o644), (0o077, 0o600), (0o002, 0o664)])
def test_written_files_follow_the_umask(tmp_path, mask, mode):
    path = tmp_path / "summary.json"
    path.write_bytes(b"old")
    os.chmod(path, 0o600)
    with umask(mask):
        write_atomically({path: b"{}\n", tmp_path / "new.csv": b"a\n"})
    assert stat.S_IMODE(path.stat().st_mode) == mode
    assert stat.S_IMODE((tmp_path / "new.csv").stat().st_mode) == mode


def no_space_at_fsync(monkeypatch, calls: int) -> list[int]:
    """Make the ``calls``-th fsync of a file fail as on a full disk."""
    seen = []
    real_fsync = os.fsync

    def fsync(fd):
        if stat.S_ISREG(os.fstat(fd).st_mode):
            seen.append(fd)
            if len(seen) == calls:
                raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
        real_fsync(fd)

    monkeypatch.setattr(files.os, "fsync", fsync)
    return seen


@pytest.mark.parametrize("failing", [1, 2, 3])
def test_a_full_disk_writes_none_of_the_files(tmp_path, monkeypatch, failing):
    names = ["rounds.csv", "summary.json", "knowledge.npz"]
    for name in names:
        (tmp_path / name).write_bytes(b"previous run")
    no_space_at_fsync(monkeypatch, failing)
    content = {tmp_path / name: f"new {name}".encode() for name in names}
    text = refusal(lambda: write_atomically(content))
    assert text == f"{tmp_path / names[failing - 1]}: no space left on device"
    assert all((tmp_path / name).read_bytes() == b"previous run" for name in names)
    assert temps(tmp_path) == []


def test_a_full_disk_leaves_a_new_folder_empty(tmp_path, monkeypatch):
    no_space_at_fsync(monkeypatch, 2)
    refusal(lambda: write_atomically({tmp_path / "rounds.csv": b"a\n", tmp_path / "summary.json": b"{}\n"}))
    assert list(tmp_path.iterdir()) == []


def test_a_full_disk_while_a_writer_writes(tmp_path):
    def writer(f):
        raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))

    path = tmp_path / "knowledge.npz"
    assert refusal(lambda: write_atomically({path: writer})) == f"{path}: no space left on device"
    assert list(tmp_path.iterdir()) == []


def test_other_write_errors_name_their_cause(tmp_path):
    def writer(f):
        raise OSError(errno.EIO, os.strerror(errno.EIO))

    path = tmp_path / "results.json"
    assert refusal(lambda: write_atomically({path: writer})) == f"{path}: cannot be written (Input/output error)"


@pytest.mark.parametrize("exit_exception", [KeyboardInterrupt(), SystemExit(143)], ids=["KeyboardInterrupt", "SystemExit"])
def test_an_exit_while_writing_propagates_and_removes_every_temp(tmp_path, exit_exception):
    def writer(f):
        f.write(b"half")
        raise exit_exception

    (tmp_path / "summary.json").write_bytes(b"previous")
    with pytest.raises(type(exit_exception)):
        write_atomically({tmp_path / "rounds.csv": b"a\n", tmp_path / "summary.json": writer})
    assert sorted(p.name for p in tmp_path.iterdir()) == ["summary.json"]
    assert (tmp_path / "summary.json").read_bytes() == b"previous"


def test_targets_are_checked_before_anything_is_written(tmp_path):
    (tmp_path / "summary.json").mkdir()
    text = refusal(lambda: write_atomically({tmp_path / "rounds.csv": b"a\n", tmp_path / "summary.json": b"{}"}))
    assert text == f"{tmp_path / 'summary.json'}: is a folder, not a file"
    assert not (tmp_path / "rounds.csv").exists()
    missing = tmp_path / "no" / "rounds.csv"
    assert refusal(lambda: write_atomically({missing: b""})) == f"{missing}: the folder {missing.parent} does not exist"


def test_temps_of_killed_writes_are_removed(tmp_path):
    stale = tmp_path / ".rounds.csv.0123abcd.tmp"
    stale.write_bytes(b"half")
    other = tmp_path / ".summary.json.0123abcd.tmp"
    other.write_bytes(b"another file's")
    write_atomically({tmp_path / "rounds.csv": b"a\n"})
    assert not stale.exists() and other.exists()


def test_csv_bytes_are_what_the_csv_module_writes():
    assert csv_bytes([["round", "steps"], [0, 12], [1, "a,b"]]) == b'round,steps\r\n0,12\r\n1,"a,b"\r\n'
