"""Read and write STL, binary and ASCII, as a raw triangle soup.

Binary STL: an 80-byte header, a uint32 triangle count, then 50-byte records
(normal, three vertices as float32, a uint16 attribute). Many binary files have a
header that starts with ``solid``, so the size equation ``84 + 50·count == size``
decides binary before any look at the header text; ASCII files are parsed in
``stl_ascii``. The reader keeps the soup as it is (three vertices per triangle, nothing
merged); welding is a later stage.
"""

from __future__ import annotations

import logging
import os

import numpy as np

from worker.repair.background import Background, core_to_spare
from worker.repair.errors import EmptyMeshError, TruncatedMeshError, UnsupportedFormatError
from worker.repair.geometry import FACE_BLOCK
from worker.repair.io.soup import ReadResult, soup_result
from worker.repair.io.stl_ascii import looks_ascii, read_ascii_stl
from worker.repair.io.stl_records import HEADER_BYTES, RECORD_BYTES, records_of
from worker.repair.topology import kernels
from worker.repair.topology.weld import group_ahead

log = logging.getLogger(__name__)

# From this many faces the records are filled on two threads (below, a thread buys little).
PARALLEL_MIN_FACES = 200_000

_RECORD = np.dtype([("normal", "<f4", (3,)), ("vertices", "<f4", (3, 3)), ("attr", "<u2")])
assert _RECORD.itemsize == RECORD_BYTES
# Coordinates beyond this (in mm: 1000 km) only come from bytes that are not mesh data.
_IMPLAUSIBLE_COORDINATE = 1e9
_WRITE_HEADER = b"printprep binary STL (float32, little endian)".ljust(HEADER_BYTES, b" ")


def read_stl(data: bytes) -> ReadResult:
    """Parse binary or ASCII STL bytes into a triangle soup.

    Raises EmptyMeshError (no bytes / no triangles), TruncatedMeshError (the file ends
    inside its triangle records), NonFiniteMeshError (NaN/inf coordinates),
    UnsupportedFormatError or InvalidMeshError (not STL) -- one line each.
    """
    size = len(data)
    if size == 0:
        raise EmptyMeshError("empty file: 0 bytes")
    if size >= HEADER_BYTES + 4:
        declared = int(np.frombuffer(data, "<u4", 1, HEADER_BYTES)[0])
        if HEADER_BYTES + 4 + RECORD_BYTES * declared == size:
            return _read_binary(data, declared, declared, [])
    else:
        declared = None
    if looks_ascii(data):
        return read_ascii_stl(data)
    if declared is None:
        raise TruncatedMeshError(
            f"file of {size} bytes is shorter than the 84-byte binary STL header and is not ASCII STL"
        )
    return _read_binary_inconsistent(data, declared)


def read_binary_stl_file(path: str | os.PathLike[str]) -> ReadResult | None:
    """The file at ``path`` read as ``read_stl`` reads its bytes when it is a binary STL by the size
    equation (and does not start with another format's magic), else None (read it as bytes).

    Read by ``stl_records``: into a numpy buffer, or taken from the read it started ahead of the imports.
    """
    records = records_of(path)
    if records is None:
        return None
    read = _read_binary(records.data, records.declared, records.declared, [], corners=records.corners)
    if records.grouping is not None:  # the weld's grouping of these very corners, made ahead with them
        group_ahead(read.vertices, records.grouping)
    return read


def write_stl(path: str | os.PathLike[str], vertices: np.ndarray, faces: np.ndarray) -> None:
    """Write a binary STL (float32, little endian, unit normals from the float32 corners).

    vertices : (n, 3) float64; faces : (m, 3) int64. Degenerate faces get a zero normal.
    """
    records = stl_records(vertices, faces)
    with open(path, "wb") as fh:
        fh.write(_WRITE_HEADER)
        fh.write(np.uint32(len(records)).astype("<u4").tobytes())
        records.tofile(fh)


def stl_records(vertices: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """The binary STL's records of (vertices (n, 3) float64, faces (m, 3) int64): (m,) of ``_RECORD``.

    On a big mesh the second half of the blocks is filled in a thread (numpy releases the GIL): the same
    numbers, block for block, in half the wall time on two cores and the same CPU.
    """
    vertices = np.asarray(vertices, dtype=np.float64).reshape(-1, 3)
    faces = np.asarray(faces, dtype=np.int64).reshape(-1, 3)
    records = np.empty(len(faces), _RECORD)
    records["attr"] = 0
    with np.errstate(over="ignore"):
        v32 = vertices.astype(np.float32)
    if len(faces) and (faces.min() < 0 or faces.max() >= len(v32)):
        raise IndexError(f"face index out of range: faces reference 0..{faces.max()}, {len(v32)} vertices")
    if len(faces) < PARALLEL_MIN_FACES or not core_to_spare():
        _fill_records(records, v32, faces, 0, len(faces))
        return records
    half = (len(faces) // 2 // FACE_BLOCK) * FACE_BLOCK
    second = Background(lambda: _fill_records(records, v32, faces, half, len(faces)))
    _fill_records(records, v32, faces, 0, half)
    second.result()
    return records


def _fill_records(records: np.ndarray, v32: np.ndarray, faces: np.ndarray, start: int, stop: int) -> None:
    """Records ``start:stop`` (``start`` a whole number of blocks): corners and unit normals."""
    # a block of faces at a time: the corners gathered into a contiguous buffer that stays in cache
    # (a gather straight into the records' 50-byte stride is twice as slow), copied into the records,
    # and the normals computed in float64 from those float32 corners; the compiled kernel, when built,
    # gathers them straight into the records and gives the same cross products (numpy scales them)
    gathered = np.empty((min(stop - start, FACE_BLOCK), 3, 3), np.float32)
    cross = np.empty((len(gathered), 3), np.float64)
    for s in range(start, stop, FACE_BLOCK):
        block = slice(s, min(s + FACE_BLOCK, stop))
        normal = cross[: block.stop - s]
        if not kernels.stl_fill(records, v32, faces, s, block.stop, normal):
            corners = gathered[: block.stop - s]
            np.take(v32, faces[block], axis=0, out=corners, mode="clip")
            records["vertices"][block] = corners
            _cross_products(corners, normal)
        records["normal"][block] = _unit_length(normal)


def _unit_normals(corners: np.ndarray) -> np.ndarray:
    """(k, 3) float64 unit normals of triangles (k, 3, 3) float32, computed in float64; 0 where degenerate."""
    return _unit_length(_cross_products(corners, np.empty((len(corners), 3), np.float64)))


def _cross_products(corners: np.ndarray, out: np.ndarray) -> np.ndarray:
    """``out`` (k, 3) float64 set to (b − a) × (c − a) of triangles (k, 3, 3) float32, in float64."""
    a, b, c = ([corners[:, k, j].astype(np.float64) for j in range(3)] for k in range(3))
    u = [b[j] - a[j] for j in range(3)]
    w = [c[j] - a[j] for j in range(3)]
    out[:, 0] = u[1] * w[2] - u[2] * w[1]
    out[:, 1] = u[2] * w[0] - u[0] * w[2]
    out[:, 2] = u[0] * w[1] - u[1] * w[0]
    return out


def _unit_length(normal: np.ndarray) -> np.ndarray:
    """(k, 3) float64 cross products scaled to unit length in place; 0 where degenerate."""
    length = np.sqrt(np.einsum("ij,ij->i", normal, normal))
    if np.all(length > 0):  # the usual block: the same quotients without the masked divide (a third faster)
        normal /= length[:, None]
        return normal
    np.divide(normal, length[:, None], out=normal, where=length[:, None] > 0)
    normal[length == 0] = 0.0
    return normal


def _read_binary(data: bytes | np.ndarray, declared: int, count: int, warnings: list[str], *,
                 corners: tuple[np.ndarray, tuple[float, ...] | None] | None = None) -> ReadResult:
    """The soup of ``count`` records; ``corners``: ``kernels.stl_vertices`` of them, when made already."""
    # copied and bounded in one pass, when the kernel is built
    compiled = corners if corners is not None else kernels.stl_vertices(data, HEADER_BYTES + 4, count)
    if compiled is not None:
        vertices, bounds = compiled
        return soup_result(vertices, "stl-binary", len(data), declared, warnings, bounds=bounds)
    records = np.frombuffer(data, _RECORD, count, HEADER_BYTES + 4)
    vertices = np.ascontiguousarray(records["vertices"]).reshape(-1, 3)
    return soup_result(vertices, "stl-binary", len(data), declared, warnings)


def _read_binary_inconsistent(data: bytes, declared: int) -> ReadResult:
    """A binary STL whose header count disagrees with its size."""
    size = len(data)
    body = size - HEADER_BYTES - 4
    expected = HEADER_BYTES + 4 + RECORD_BYTES * declared
    whole, partial = divmod(body, RECORD_BYTES)
    if partial == 0 and whole > 0:
        count = whole
        warning = (
            f"header declares {declared} triangles but the file holds {whole} whole records; read {whole}"
        )
    elif size > expected and declared > 0:
        count = declared
        warning = f"{size - expected} bytes after the {declared} declared triangles were ignored"
    else:
        _require_plausible(data, whole)
        raise TruncatedMeshError(
            f"binary STL truncated: header declares {declared} triangles ({expected} bytes) "
            f"but the file has {size} bytes ({whole} whole records + {partial} bytes)"
        )
    _require_plausible(data, count)
    log.warning("%s", warning)
    return _read_binary(data, declared, count, [warning])


def _require_plausible(data: bytes, count: int) -> None:
    """Raise UnsupportedFormatError when the records do not look like coordinates.

    Used only where the size equation already failed: random bytes read as float32
    give huge magnitudes or NaN in a large share of the values, real meshes none.
    """
    sample = min(count, 10_000)
    if sample == 0:
        return
    values = np.frombuffer(data, _RECORD, sample, HEADER_BYTES + 4)["vertices"].reshape(-1)
    with np.errstate(invalid="ignore"):
        bad = ~(np.abs(values) < _IMPLAUSIBLE_COORDINATE)
    if bad.mean() > 0.01:
        raise UnsupportedFormatError(
            f"not a mesh file: not ASCII STL, size {len(data)} bytes does not fit binary STL, "
            f"and {bad.mean():.0%} of the values read as coordinates are NaN or beyond 1e9"
        )
