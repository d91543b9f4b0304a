"""NumPy ``.npz`` archives read within bounds: nothing is inflated or allocated before the
zip's directory and each member's ``.npy`` header say that it fits.

A ``.npz`` is a zip of ``.npy`` files, and whatever a zip or an ``.npy`` header says of sizes
is its writer's word: a file of a few kB can declare gigabytes, or inflate to them. So the
zip's directory must be small before ``zipfile`` reads it whole (``check_directory``); a
member's ``.npy`` header, its length bounded, gives the dtype and shape it declares for the
reader to check (``declared``); and the size the directory gives the member must be that
header's and that data's exactly. ``zipfile`` stops reading a member at the directory's size,
so reading the data (``read_member``) allocates what was checked and no more, however the
member was compressed. JSON kept in a member (a file's header) is bounded in nesting depth
before it is parsed (``parse_json``): ``json.loads`` recurses, and a list nested deep
enough ends it in a ``RecursionError``.

Knowledge bases (``core/knowledge.py``) and recordings (``robots/recording.py``) are read
through these.
"""

from __future__ import annotations

import json
import math
import zipfile
from collections.abc import Callable
from dataclasses import dataclass
from typing import BinaryIO

import numpy as np

ZIP_MAGIC = b"PK\x03\x04"
# The .npy versions read, with the bytes of their header-length field and their header's reader.
NPY_HEADER_READERS = {(1, 0): (2, np.lib.format.read_array_header_1_0), (2, 0): (4, np.lib.format.read_array_header_2_0)}
MAX_NPY_HEADER_BYTES = 1 << 14  # numpy writes about 120; its own reader refuses beyond 10,000


class OutOfBounds(ValueError):
    """An archive, a member or a JSON text that declares more than its reader allows; the
    message says what, in words that follow "<file>: "."""


@dataclass(frozen=True)
class Declared:
    """What a member's ``.npy`` header declares of the array it holds."""

    name: str
    dtype: np.dtype
    shape: tuple[int, ...]
    header_bytes: int  # the .npy header's, magic included
    stored_bytes: int  # the member's, as the zip's directory gives it

    @property
    def nbytes(self) -> int:
        """The bytes of the array's data (Python's integers: a declared 10^15 elements does not overflow)."""
        return math.prod(self.shape) * self.dtype.itemsize

    def check_size(self) -> None:
        """Refuse (``zipfile.BadZipFile``) a member whose size in the zip's directory is not its
        ``.npy`` header's and its declared data's: reading stops at the directory's."""
        if self.stored_bytes != self.header_bytes + self.nbytes:
            raise zipfile.BadZipFile(f"{self.name}: its size in the directory is not what its .npy header declares")


def check_directory(f: BinaryIO, limit: int) -> None:
    """Refuse a zip whose directory (its list of members) is larger than ``limit`` bytes
    (``OutOfBounds``), or that has no end record (``zipfile.BadZipFile``): ``zipfile`` reads
    the whole directory into memory before anything else."""
    end = zipfile._EndRecData(f)  # zipfile's own (private) reader of the end record; None: there is none
    if end is None:
        raise zipfile.BadZipFile("no end record")
    if end[zipfile._ECD_SIZE] > limit:
        raise OutOfBounds(f"its zip directory is {end[zipfile._ECD_SIZE]:,} bytes, more than the {limit:,} it may be")


def declared(archive: zipfile.ZipFile, name: str) -> Declared:
    """What member ``name``'s ``.npy`` header declares, read without its data (the caller
    checks it, then ``check_size``); a member that is no ``.npy`` is ``ValueError``."""
    info = archive.getinfo(name)
    with archive.open(info) as member:
        version = np.lib.format.read_magic(member)
        if version not in NPY_HEADER_READERS:
            raise ValueError(f"{name}: an unknown .npy format version")
        length_bytes, reader = NPY_HEADER_READERS[version]
        start = member.tell()
        length = int.from_bytes(member.read(length_bytes), "little")
        if length > MAX_NPY_HEADER_BYTES:
            raise OutOfBounds(f"its member {name} has an .npy header of {length:,} bytes")
        member.seek(start)
        shape, _fortran_order, dtype = reader(member)
        header_bytes = member.tell()
    return Declared(name, dtype, shape, header_bytes, info.file_size)


def read_member(archive: zipfile.ZipFile, name: str, check: Callable[[Declared], None]) -> np.ndarray:
    """The array of member ``name``, read once ``check`` (which raises to refuse it) has passed
    what its ``.npy`` header declares, and its size in the zip's directory is just that: the
    data ends where the directory says the member does, and reading it to there has the zip
    check its CRC."""
    found = declared(archive, name)
    check(found)
    found.check_size()
    with archive.open(name) as member:
        return np.lib.format.read_array(member, allow_pickle=False)


def parse_json(data: bytes, max_depth: int):
    """``data`` (UTF-8) parsed as JSON, refused (``OutOfBounds``) when its lists and mappings
    nest deeper than ``max_depth``: counted first, in one pass and without recursion, leaving
    out what lies inside strings."""
    if _depth(np.frombuffer(data, dtype=np.uint8)) > max_depth:
        raise OutOfBounds(f"its JSON nests deeper than {max_depth} levels")
    return json.loads(data.decode())


def _depth(text: np.ndarray) -> int:
    """The deepest nesting of brackets and braces outside strings in the bytes ``text``.

    A quote is escaped when an odd number of backslashes runs up to it; a backslash outside a
    string is invalid JSON, and ``json.loads`` stops there, before any bracket this count
    could have misread after it."""
    positions = np.arange(len(text))
    last_plain = np.maximum.accumulate(np.where(text != ord("\\"), positions, -1)) if len(text) else positions
    before = np.concatenate(([-1], last_plain[:-1]))  # the last byte that is no backslash, before each
    escaped = (positions - 1 - before) % 2 == 1
    quotes = (text == ord('"')) & ~escaped
    outside = np.cumsum(quotes) % 2 == 0
    opened = outside & ((text == ord("[")) | (text == ord("{")))
    closed = outside & ((text == ord("]")) | (text == ord("}")))
    depth = np.cumsum(opened, dtype=np.int64) - np.cumsum(closed, dtype=np.int64)
    return int(depth.max()) if len(depth) else 0
