"""A binary STL file's records read into a numpy buffer, now or ahead in a thread.

Only numpy and the compiled kernels: no report, so no pydantic. ``printprep repair`` imports the
pipeline (pydantic and the report models, ≈ 0.15–0.2 s of one core) before it reads anything;
``read_ahead(path)``, started first, reads the file, copies the corners out of its records
(``kernels.stl_vertices``) and groups them for the weld (``kernels.group_rows``) in a thread
meanwhile, when a core is free for it, and ``records_of(path)`` hands that read over once, if the
file is still the one read (same size, mtime and inode), or else reads it now. Either way the
numbers are the file's bytes and the grouping theirs.
"""

from __future__ import annotations

import os
from typing import NamedTuple

import numpy as np

from worker.repair.background import Background, core_to_spare
from worker.repair.topology import kernels

HEADER_BYTES = 80
RECORD_BYTES = 50
# The magic words of the formats ``formats._sniff`` looks for before the size equation: a file
# starting with one is not read as binary STL by its size alone.
ZIP_MAGIC = b"PK\x03\x04"  # a 3MF is a zip archive
GLB_MAGIC = b"glTF"
_OTHER_MAGIC = (ZIP_MAGIC, GLB_MAGIC)


class Records(NamedTuple):
    """data : the whole file, (size,) uint8; declared : its triangle count (the size equation holds);
    corners : ``kernels.stl_vertices`` of the records (corners, bounds), or None without the kernel;
    grouping : ``kernels.group_rows`` of those corners (the weld's), when read ahead."""

    data: np.ndarray
    declared: int
    corners: tuple[np.ndarray, tuple[float, ...] | None] | None
    grouping: tuple[np.ndarray, np.ndarray] | None = None


_ahead: dict[tuple[str, int, int, int, int], Background[Records | None]] = {}  # by _key


def read_records(path: str | os.PathLike[str], *, corners: bool = False) -> Records | None:
    """The file at ``path`` when it is a binary STL by the size equation (and does not start with another
    format's magic), else None (read it as bytes); its corners copied out too when ``corners``.

    The records go straight into a numpy buffer: numpy asks for huge pages for big arrays, so a
    1M-triangle file is 450 page faults instead of the 12,200 of a ``bytes`` object (0.02 s of CPU).
    """
    with open(path, "rb") as fh:
        size = os.fstat(fh.fileno()).st_size
        head = fh.read(HEADER_BYTES + 4)
        if len(head) < HEADER_BYTES + 4 or head[:4] in _OTHER_MAGIC:
            return None
        declared = int.from_bytes(head[HEADER_BYTES:], "little")
        if HEADER_BYTES + 4 + RECORD_BYTES * declared != size:
            return None
        data = np.empty(size, dtype=np.uint8)
        data[: len(head)] = np.frombuffer(head, dtype=np.uint8)
        if fh.readinto(data[len(head) :].data) != size - len(head):  # the file changed meanwhile
            return None
    return Records(data, declared, kernels.stl_vertices(data, HEADER_BYTES + 4, declared) if corners else None)


def read_ahead(path: str | os.PathLike[str]) -> bool:
    """Start reading ``path``'s records (and copying its corners out) in a thread, when a core is free for it;
    True when started. ``records_of`` takes the result."""
    key = _key(path)
    if key is None or not core_to_spare():
        return False
    _ahead[key] = Background(lambda: _read_quietly(path))
    return True


def records_of(path: str | os.PathLike[str]) -> Records | None:
    """``read_records(path, corners=True)``, from the read started ahead when it read this very file."""
    ahead = _ahead.pop(_key(path) or ("", 0, 0, 0, 0), None)
    done = ahead.result() if ahead is not None else None
    return done if done is not None else read_records(path, corners=True)


def forget_ahead() -> None:
    """Drop the reads started ahead that no ``records_of`` took (their threads end on their own)."""
    _ahead.clear()


def _read_quietly(path: str | os.PathLike[str]) -> Records | None:
    try:
        records = read_records(path, corners=True)
        if records is None or records.corners is None:
            return records
        return records._replace(grouping=kernels.group_rows(records.corners[0]))
    except (OSError, MemoryError):  # read again where it is needed, and failing there as it does
        return None


def _key(path: str | os.PathLike[str]) -> tuple[str, int, int, int, int] | None:
    try:
        st = os.stat(path)
    except (OSError, ValueError):
        return None
    return os.fsdecode(path), st.st_size, st.st_mtime_ns, st.st_ino, st.st_dev
