"""The clean path's sequential passes in compiled code (``_kernels.c``), when it was built.

The weld's grouping (a hash table of the distinct rows), the edge sort (a counting sort of the half-edges
by their lower vertex), the face components, the one-fan-per-vertex walk, the duplicate-face and zero-area
tests, and the binary STL's corners on read and write: each one pass that numpy can only express as a
dozen whole-array passes (bench/README.md, branches speed2, torus7, speed4, speed5). Each function here
returns exactly its numpy counterpart's arrays (float results: each operation rounded on its own, as
numpy's; what numpy's reduction order decides is left to numpy), or None / False when the kernel is absent
(no C compiler at install: ``optional``) or the input is outside what it handles; the caller then runs the
numpy path.
"""

from __future__ import annotations

import numpy as np

try:
    from worker.repair.topology import _kernels  # type: ignore[attr-defined]
except ImportError:  # built only where a C compiler was found (setup.py: optional)
    _kernels = None

# Whether the compiled kernels are used when present (the tests set it to compare both paths).
ENABLED = True


def available() -> bool:
    return _kernels is not None and ENABLED


def group_rows(rows: np.ndarray) -> tuple[np.ndarray, np.ndarray] | None:
    """``weld.group_identical_rows(rows)`` for (n, 3) float32 or (n, c) 8-byte rows, else None.

    Float rows compare by value as there: float32 words with -0.0 read as +0.0 in the kernel, float64
    rows with ``+ 0.0`` applied first, as the numpy path does."""
    if not available() or rows.ndim != 2 or len(rows) == 0:
        return None
    float_words = rows.dtype == np.float32 and rows.shape[1] == 3
    if not float_words:
        if rows.dtype.itemsize != 8 or rows.dtype.kind not in "fiu":
            return None
        if rows.dtype.kind == "f":
            rows = rows.astype(np.float64, copy=False) + 0.0  # -0.0 + 0.0 == +0.0
    words = np.ascontiguousarray(rows).view(np.uint32).reshape(len(rows), -1)
    n = len(words)
    inverse = np.empty(n, np.int64)
    first = np.empty(n, np.int64)  # only the first k entries are written (and so mapped)
    k = _kernels.group_rows(words, n, words.shape[1], float_words, inverse, first)
    if k < 0:
        return None
    return inverse, first[:k].copy()


def edge_adjacency(faces: np.ndarray, n: int) -> tuple[np.ndarray, ...] | None:
    """``adjacency.edge_face_adjacency``'s arrays (edges, edge_index, count, twin, pairs, consistent) for
    (m, 3) int64 faces on vertices 0..n-1, or None."""
    if not available() or len(faces) == 0:
        return None
    f = np.ascontiguousarray(faces, dtype=np.int64)
    m = len(f)
    packed = np.empty(3 * m, np.uint64)
    ends = np.empty(n, np.int64)
    sizes = _kernels.edge_sort(f, m, n, packed, ends)
    if sizes is None:
        return None
    e, k = sizes
    edges = np.empty((e, 2), np.int64)
    count = np.empty(e, np.int64)
    edge_index = np.empty(3 * m, np.int64)
    twin = np.empty(3 * m, np.int64)
    pairs = np.empty((k, 2), np.int64)
    consistent = np.empty(k, bool)
    _kernels.edge_collect(packed, m, n, e, k, ends, edges, count, edge_index, twin, pairs, consistent)
    return edges, edge_index, count, twin, pairs, consistent


def connected_labels(lo: np.ndarray, hi: np.ndarray, n: int) -> tuple[int, np.ndarray] | None:
    """``components.connected_labels(lo, hi, n)`` by union-find for contiguous int64 ``lo``, ``hi`` with
    every end in 0..n-1, else None."""
    if not available() or len(lo) != len(hi):
        return None
    labels = np.empty(n, np.int64)
    c = _kernels.connected_labels(lo, hi, len(lo), n, labels)
    return None if c < 0 else (c, labels)


def one_fan_each(corner_vertex: np.ndarray, twin: np.ndarray, n: int, max_walk: int) -> bool | None:
    """``nonmanifold._one_fan_each(next_halfedge(twin), corner_vertex, n)`` for a closed, consistently oriented
    mesh (every half-edge's twin running the other way), walked in one pass without the (3m,) ``around``;
    None when the kernel is absent or the input is not such a mesh."""
    if not available() or len(corner_vertex) != len(twin) or len(twin) % 3:
        return None
    result = _kernels.one_fan_each(np.ascontiguousarray(corner_vertex, dtype=np.int64),
                                   np.ascontiguousarray(twin, dtype=np.int64), len(twin) // 3, n, max_walk)
    return None if result < 0 else bool(result)


def stl_fill(records: np.ndarray, v32: np.ndarray, faces: np.ndarray, start: int, stop: int,
             cross: np.ndarray) -> bool:
    """Binary STL records ``start:stop`` (``io.stl._RECORD``) of float32 ``v32`` (n, 3) and int64 ``faces``
    (m, 3): their corners and zero attribute written, and ``cross[:stop - start]`` (float64, contiguous)
    set to each face's (b - a) × (c - a) of the corners widened to float64, as numpy computes it.
    False (nothing written) when the kernel is absent or an argument is not of those types."""
    if not available() or v32.dtype != np.float32 or faces.dtype != np.int64 or cross.dtype != np.float64:
        return False
    if not (v32.flags.c_contiguous and faces.flags.c_contiguous and records.flags.c_contiguous
            and cross.flags.c_contiguous) or records.dtype.itemsize != 50 or len(cross) < stop - start:
        return False
    _kernels.stl_fill(v32, len(v32), faces, records.view(np.uint8).reshape(-1), start, stop, cross)
    return True


def faces_distinct(faces: np.ndarray) -> bool | None:
    """Whether no two of the (m, 3) int64 ``faces`` are on the same three vertices (either orientation), in one
    pass over a hash set; None when the kernel is absent or the indices are negative or too large to pack
    three in a word (``cleanup._first_with_same_vertices`` then tests with numpy)."""
    if not available() or faces.dtype != np.int64 or faces.ndim != 2 or faces.shape[1] != 3:
        return None
    result = _kernels.faces_distinct(np.ascontiguousarray(faces), len(faces))
    return None if result < 0 else bool(result)


def stl_vertices(data: np.ndarray | bytes, offset: int, count: int) -> tuple[np.ndarray, tuple[float, ...] | None] | None:
    """The corners of ``count`` binary STL records from byte ``offset`` of ``data``, (3 count, 3) float32, and
    their per-column bounds (xmin, ymin, zmin, xmax, ymax, zmax), or None for the bounds where numpy's must
    decide (a coordinate not finite, a bound at ±0); None when the kernel is absent."""
    if not available():
        return None
    vertices = np.empty((3 * count, 3), np.float32)
    bounds = _kernels.stl_vertices(data, offset, count, vertices)
    return vertices, bounds


def near_collinear_soup(corners: np.ndarray, bound: float) -> np.ndarray | None:
    """``cleanup._near_collinear`` of a plain soup's (3m, 3) float32 corners (face i = rows 3i..3i+2): (m,) bool,
    or None when the kernel is absent or the corners are not float32."""
    if not available() or corners.dtype != np.float32 or corners.ndim != 2 or corners.shape[1] != 3:
        return None
    near = np.empty(len(corners) // 3, bool)
    _kernels.near_collinear_soup(np.ascontiguousarray(corners), len(near), bound, near)
    return near


def column_means(rows: np.ndarray) -> np.ndarray | None:
    """``rows.mean(axis=0)`` of (n, c) float64 rows, n >= 1, the same numbers (each column summed row after row,
    as numpy's reduction over axis 0 of a C-contiguous array does, then divided by n) in one pass; None when the
    kernel is absent or the rows are not such an array."""
    if not available() or rows.dtype != np.float64 or rows.ndim != 2 or not 1 <= rows.shape[1] <= 16 or not len(rows):
        return None
    sums = np.empty(rows.shape[1], np.float64)
    _kernels.column_sums(np.ascontiguousarray(rows), len(rows), rows.shape[1], sums)
    return sums / len(rows)
