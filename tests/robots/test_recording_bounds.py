"""Recordings are read within bounds: a file whose zip directory, arrays' declared dtypes and
shapes, or JSON declare more than a recording holds is refused in one line before its data
is inflated, in a few MB of memory and well under a second."""

from __future__ import annotations

import io
import json
import struct
import time
import tracemalloc
import zipfile
from pathlib import Path

import numpy as np
import pytest

from pushlab.core.files import write_atomically
from pushlab.core.schema import to_plain
from pushlab.robots.injection import InjectionLog
from pushlab.robots.recording import MAX_ARRAY_BYTES, Recorder, RecordingError, load_recording
from pushlab.robots.rounds import RoundsPlan, run_rounds
from pushlab.robots.scenario import load_scenario
from tests.core.test_knowledge import zip_with_a_directory_of
from tests.robots.simtools import with_rounds

MEMORY = 16 << 20  # bytes allocated while a hostile file is refused, at most


@pytest.fixture(scope="module")
def good(tiny_config, tmp_path_factory) -> Path:
    """A recording of one 30-step round of paper-8b, as `run --record` writes one."""
    recorder = Recorder()
    run_rounds(RoundsPlan(with_rounds(tiny_config, step_cap=30), load_scenario("paper-8b"), rounds=1, seed=4, recorder=recorder))
    path = tmp_path_factory.mktemp("bounds") / "good.npz"
    write_atomically({path: recorder.content({"scenario": to_plain(load_scenario("paper-8b"))}, InjectionLog())})
    return path


def members(path: Path) -> dict[str, bytes]:
    """Each member's bytes (.npy files), by name."""
    with zipfile.ZipFile(path) as archive:
        return {name: archive.read(name) for name in archive.namelist()}


def npy(array: np.ndarray) -> bytes:
    buffer = io.BytesIO()
    np.save(buffer, array)
    return buffer.getvalue()


def text(value: str) -> bytes:
    """A JSON member as the recorder writes one: the text's bytes as uint8."""
    return npy(np.frombuffer(value.encode(), dtype=np.uint8))


def rewritten(good: Path, path: Path, **replaced: bytes) -> Path:
    """``good``'s members, deflated, with those named (without .npy) replaced by the bytes given."""
    with zipfile.ZipFile(path, "w", zipfile.ZIP_DEFLATED) as archive:
        for name, data in members(good).items():
            archive.writestr(name, replaced.get(name.removesuffix(".npy"), data))
    return path


def refused(path: Path, *fragments: str) -> str:
    """The one-line refusal of ``path``, reached in under a second of CPU and ``MEMORY`` bytes."""
    started = time.process_time()
    tracemalloc.start()
    try:
        with pytest.raises(RecordingError) as error:
            load_recording(path)
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    line = str(error.value)
    assert time.process_time() - started < 1
    assert peak < MEMORY, f"{peak:,} bytes allocated"
    assert "\n" not in line and line.startswith(str(path)), line
    for fragment in fragments:
        assert fragment in line, f"{fragment!r} not in {line!r}"
    return line


def test_the_good_recording_reads(good):
    header, arrays, changes = load_recording(good)
    assert len(arrays["step"]) == 30 and arrays["robots"].shape == (30, 2, 3) and changes["rows"] == []


def test_a_member_whose_directory_says_3_gib_is_refused_unread(good, tmp_path):
    """The zip's directory gives one member 3 GiB; its data is the real few hundred bytes."""
    path = rewritten(good, tmp_path / "huge.npz")
    data = bytearray(path.read_bytes())
    entry = data.index(b"PK\x01\x02")  # the central directory's first entry: the first member's
    assert data[entry + 46 : entry + 46 + len(b"round.npy")] == b"round.npy"
    data[entry + 24 : entry + 28] = struct.pack("<L", 3 << 30)  # its uncompressed size, in the central directory
    path.write_bytes(bytes(data))
    assert zipfile.ZipFile(path).getinfo("round.npy").file_size == 3 << 30
    refused(path, "corrupt recording (its arrays declare 3,2", f"more than the {MAX_ARRAY_BYTES:,} a recording may hold)")


def test_a_declared_shape_of_10_to_the_12_in_a_small_file_is_refused(good, tmp_path):
    header = np.lib.format.header_data_from_array_1_0(np.zeros(30, dtype=np.int32))
    huge = io.BytesIO()
    np.lib.format.write_array_header_1_0(huge, {**header, "shape": (10**12,)})
    path = rewritten(good, tmp_path / "declared.npz", step=huge.getvalue() + bytes(120))
    assert path.stat().st_size < 64 << 10
    refused(path, "corrupt recording (its array round is int32 of shape (30,), where its 1,000,000,000,000 steps of 2 robots need")
    # Declared so by every per-step array, the steps agree; the sizes in the directory do not.
    shaped = {}
    for name, data in members(good).items():
        array = np.load(io.BytesIO(data))
        if name.removesuffix(".npy") in ("round", "step", "state", "removable", "mechanism", "reward", "tau"):
            head = io.BytesIO()
            np.lib.format.write_array_header_1_0(head, {**np.lib.format.header_data_from_array_1_0(array), "shape": (10**12,)})
            shaped[name.removesuffix(".npy")] = head.getvalue() + array.tobytes()
    refused(rewritten(good, tmp_path / "all.npz", **shaped), "corrupt recording (its array chosen is")


def test_a_deflate_bomb_is_refused_before_it_is_inflated(good, tmp_path):
    """64 MiB of poses, deflated to some 64 kB, for a recording of 30 steps."""
    path = tmp_path / "bomb.npz"
    with zipfile.ZipFile(path, "w", zipfile.ZIP_DEFLATED) as archive:
        for name, data in members(good).items():
            if name != "robots.npy":
                archive.writestr(name, data)
        with archive.open("robots.npy", "w", force_zip64=True) as member:
            np.lib.format.write_array_header_1_0(member, {"descr": "<f4", "fortran_order": False, "shape": (2**22, 2, 2)})
            for _ in range(64):
                member.write(bytes(1 << 20))
    assert path.stat().st_size < 1 << 20
    refused(path, "its array robots is float32 of shape (4194304, 2, 2), where its 30 steps of 2 robots need float32 of shape (30, 2, 3)")


def test_data_beyond_what_a_member_declares_is_refused(good, tmp_path):
    path = rewritten(good, tmp_path / "longer.npz", box=members(good)["box.npy"] + bytes(64))
    refused(path, "corrupt or truncated recording")


def test_a_large_zip_directory_is_refused_unread(tmp_path):
    """zipfile would read a directory of 200 MB into memory before listing it."""
    size = 200 << 20
    path = zip_with_a_directory_of(tmp_path / "directory.npz", size)
    refused(path, f"corrupt recording (its zip directory is {size:,} bytes, more than the 1,048,576 it may be)")


@pytest.mark.parametrize("member", ["header", "changes"])
def test_json_nested_100000_deep_is_refused_without_recursing(good, tmp_path, member):
    deep = "[" * 100_000 + "]" * 100_000
    value = deep if member == "header" else json.dumps({"columns": [], "rows": []})[:-1] + f', "deep": {deep}}}'
    path = rewritten(good, tmp_path / "deep.npz", **{member: text(value)})
    if member == "changes":  # the header must pass first
        header = json.loads(np.load(io.BytesIO(members(good)["header.npy"])).tobytes())
        assert header["format"] == "pushlab-recording"
    refused(path, "corrupt recording (its JSON nests deeper than 64 levels)")


def test_a_header_over_a_megabyte_is_refused(good, tmp_path):
    header = json.loads(np.load(io.BytesIO(members(good)["header.npy"])).tobytes())
    path = rewritten(good, tmp_path / "long.npz", header=text(json.dumps({**header, "note": "x" * (1 << 20)})))
    refused(path, "corrupt recording (its header is 1,049,", "bytes, more than the 1,048,576 it may be)")


def test_a_header_without_the_scenarios_robots_is_refused(good, tmp_path):
    header = json.loads(np.load(io.BytesIO(members(good)["header.npy"])).tobytes())
    path = rewritten(good, tmp_path / "robotless.npz", header=text(json.dumps({**header, "scenario": {"robots": 2}})))
    refused(path, "the recording's header has no scenario with a list of robots")


def test_an_unknown_or_misshapen_member_is_refused(good, tmp_path):
    with zipfile.ZipFile(rewritten(good, tmp_path / "extra.npz"), "a") as archive:
        archive.writestr("notes.npy", npy(np.zeros(3)))
    refused(tmp_path / "extra.npz", "corrupt recording (its members are not a recording's: notes)")
    path = rewritten(good, tmp_path / "float.npz", q_row=npy(np.zeros(len(np.load(io.BytesIO(members(good)["q_row.npy"]))))))
    refused(path, "corrupt recording (its array q_row is float64 of shape")
    path = rewritten(good, tmp_path / "pickled.npz", state=npy(np.array([object()] * 30)))
    refused(path, "corrupt recording (its array state is object of shape (30,), where its 30 steps of 2 robots need int64 of shape (30,))")
