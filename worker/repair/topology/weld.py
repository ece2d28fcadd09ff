"""Weld bit-identical vertices and drop unreferenced ones.

STL stores an unindexed triangle soup, so every shared corner arrives as separate,
bit-identical copies. Welding is exact (no tolerance): two vertices merge only when
their coordinates compare equal (so ``-0.0`` and ``0.0`` weld, as ``np.unique`` would).
Closing real gaps is the matching stage's job, never this one's.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from worker.repair.errors import InvalidMeshError
from worker.repair.topology import kernels

# splitmix64 constants.
_P1 = np.uint64(0x9E3779B97F4A7C15)
_M1 = np.uint64(0xBF58476D1CE4E5B9)
_M2 = np.uint64(0x94D049BB133111EB)
# Up to this many index bits the row index is packed under the hash in one uint64,
# so a plain value sort (much faster than argsort) yields the grouping order.
_MAX_PACKED_INDEX_BITS = 28
# Rows per block of the float32 hash's passes (1 MB of uint64: they stay in cache).
_HASH_BLOCK = 1 << 17


@dataclass(frozen=True)
class WeldResult:
    """Welded mesh.

    vertices : (k, 3) float64, the first occurrence of each distinct referenced position
    faces : (m, 3) int64 into ``vertices``
    inverse : (n,) int64, input vertex -> output vertex, -1 where the input vertex
        (and every twin of it) is referenced by no face;
        ``vertices[inverse[i]] == vertices_in[i]`` wherever ``inverse[i] >= 0``
    n_welded : referenced input vertices merged into an earlier bit-identical twin
    n_unreferenced : input vertices dropped because no face uses them (or a twin)
    """

    vertices: np.ndarray
    faces: np.ndarray
    inverse: np.ndarray
    n_welded: int
    n_unreferenced: int


def group_identical_rows(rows: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Group equal rows, numbering the groups in order of first occurrence.

    rows : (n, c) of an 8-byte dtype (float64 or int64), or (n, 3) float32 (binary STL
        coordinates, grouped as stored). Floats compare by value (``-0.0 == 0.0``); other
        dtypes bit for bit.
    returns : ``inverse`` (n,) int64 and ``first`` (k,) int64 ascending, with
        ``rows[first][inverse] == rows`` and ``first[inverse[i]] <= i``
        (``first[inverse[i]] == i`` exactly for the first row of each group).

    Rows are hashed to one uint64 and grouped by a sort of the hash; every row is then
    compared exactly with its group's first row, and the rare hash collisions are
    resolved with ``np.unique`` on just the rows involved.
    """
    rows = np.asarray(rows)
    n = len(rows)
    if n == 0:
        return np.zeros(0, np.int64), np.zeros(0, np.int64)
    compiled = kernels.group_rows(rows)  # the same arrays in one pass, when the C kernel is built
    if compiled is not None:
        return compiled
    if rows.dtype == np.float32 and rows.shape[1:] == (3,):
        bits = _float32_words(rows)
        h = _hash_float32_words(bits)
    else:
        if rows.dtype.kind == "f":
            rows = rows.astype(np.float64, copy=False) + 0.0  # -0.0 + 0.0 == +0.0
        bits = np.ascontiguousarray(rows).view(np.uint64).reshape(n, -1)
        h = _hash_columns([bits[:, j] for j in range(bits.shape[1])])

    idx_bits = max(1, (n - 1).bit_length())
    packed = idx_bits <= _MAX_PACKED_INDEX_BITS
    if packed:
        shift = np.uint64(idx_bits)
        h >>= shift
        h <<= shift
        h |= np.arange(n, dtype=np.uint64)
        h.sort()
        order = (h & np.uint64((1 << idx_bits) - 1)).astype(np.int64)
        h >>= shift
        hs = h
    else:
        order = np.argsort(h, kind="stable")
        hs = h[order]

    starts = np.empty(n, bool)
    starts[0] = True
    np.not_equal(hs[1:], hs[:-1], out=starts[1:])
    del hs, h
    group = np.cumsum(starts) - 1
    leaders = order[starts]
    inverse, first, by_leader = _rank_groups(order, group, leaders)
    # Within a hash group the sort keeps ascending row index, so its first member is
    # the group's first occurrence. A row unequal to its group's first row is a hash
    # collision; the check runs in row order against the small table of first rows.
    mismatch = np.zeros(n, bool)
    for j in range(bits.shape[1]):
        mismatch |= np.take(bits[first, j], inverse) != bits[:, j]
    if mismatch.any():
        bad = np.zeros(len(leaders), bool)
        bad[by_leader[inverse[mismatch]]] = True
        group, leaders = _split_collisions(bits, order, group, leaders, bad)
        inverse, first, _ = _rank_groups(order, group, leaders)
    return inverse, first


def _float32_words(rows: np.ndarray) -> np.ndarray:
    """(n, 3) float32 -> (n, 3) uint32, their bits with -0.0 as +0.0 (a view of ``rows``
    when no coordinate is -0.0)."""
    words = np.ascontiguousarray(rows).view(np.uint32)
    negative_zero = words == np.uint32(0x80000000)
    return np.where(negative_zero, np.uint32(0), words) if negative_zero.any() else words


def _rank_groups(
    order: np.ndarray, group: np.ndarray, leaders: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Number groups by first occurrence -> (inverse (n,), first (k,), by_leader (k,)).

    ``group`` (n,) is the group of each sorted position, ``leaders`` (k,) the first
    row of each group (``n`` for a group emptied by collision splitting).
    """
    n, k = len(order), len(leaders)
    rank_bits = max(k - 1, n).bit_length()
    if 2 * rank_bits <= 64:
        gbits = np.uint64(rank_bits)
        key = (leaders.astype(np.uint64) << gbits) | np.arange(k, dtype=np.uint64)
        key.sort()
        by_leader = (key & np.uint64((1 << rank_bits) - 1)).astype(np.int64)
    else:
        by_leader = np.argsort(leaders)
    rank = np.empty(k, np.int64)
    rank[by_leader] = np.arange(k)
    inverse = np.empty(n, np.int64)
    inverse[order] = rank[group]
    first = leaders[by_leader]
    if first[-1] >= n:  # emptied groups sort last
        first = first[: np.searchsorted(first, n)]
    return inverse, first, by_leader


def _split_collisions(
    bits: np.ndarray, order: np.ndarray, group: np.ndarray, leaders: np.ndarray, bad_group: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Regroup the hash groups marked in ``bad_group`` (k,) exactly with ``np.unique``.

    The emptied groups keep the sentinel leader ``n`` so that they sort last.
    """
    n = len(order)
    pos = np.flatnonzero(bad_group[group])
    _, sub = np.unique(bits[order[pos]], axis=0, return_inverse=True)
    sub = sub.reshape(-1)
    new_leaders = np.full(sub.max() + 1, n, np.int64)
    np.minimum.at(new_leaders, sub, order[pos])
    group = group.copy()
    group[pos] = len(leaders) + sub
    leaders = np.where(bad_group, n, leaders)
    return group, np.concatenate([leaders, new_leaders])


# (rows, group_identical_rows(rows)) made ahead: the CLI's read of a binary STL groups its corners in a
# thread while the pipeline is imported (io/stl_records.py); taken once, by the weld of that very array
_ahead: list[tuple[np.ndarray, tuple[np.ndarray, np.ndarray]]] = []


def group_ahead(rows: np.ndarray, grouping: tuple[np.ndarray, np.ndarray]) -> None:
    """Hand ``group_identical_rows(rows)``, made already, to the weld of the array ``rows`` (that object)."""
    _ahead[:] = [(rows, grouping)]


def _grouped_ahead(rows: object) -> tuple[np.ndarray, np.ndarray] | None:
    for i, (known, grouping) in enumerate(_ahead):
        if known is rows:
            del _ahead[i]
            return grouping
    return None


def weld_vertices(vertices: np.ndarray, faces: np.ndarray) -> WeldResult:
    """Merge bit-identical vertices and drop vertices no face references.

    vertices : (n, 3) float64, or float32 (a binary STL as stored: grouped in float32,
        only the distinct vertices widened)
    faces : (m, 3) int64 into ``vertices``
    returns : WeldResult, vertices float64; faces keep their order and orientation;
        ``result.vertices[result.faces] == vertices[faces]``.
    """
    given = vertices
    vertices = np.asarray(vertices).reshape(-1, 3)
    if vertices.dtype != np.float32:
        vertices = vertices.astype(np.float64, copy=False)
    faces = np.asarray(faces, dtype=np.int64).reshape(-1, 3)
    n = len(vertices)
    if len(faces) and (faces.min() < 0 or faces.max() >= n):
        raise InvalidMeshError(f"face index out of range: faces reference 0..{faces.max()}, {n} vertices")

    inverse, first = _grouped_ahead(given) or group_identical_rows(vertices)
    faces_out = inverse[faces]

    used = np.zeros(len(first), bool)
    used[faces_out.reshape(-1)] = True
    if used.all():
        vertices_out = np.take(vertices, first, axis=0)
    else:
        remap = np.cumsum(used) - 1
        faces_out = remap[faces_out]
        inverse = np.where(used[inverse], remap[inverse], -1)
        vertices_out = np.take(vertices, first[used], axis=0)
    vertices_out = vertices_out.astype(np.float64, copy=False)
    n_unreferenced = int((inverse < 0).sum())
    return WeldResult(
        vertices=vertices_out,
        faces=faces_out,
        inverse=inverse,
        n_welded=n - n_unreferenced - len(vertices_out),
        n_unreferenced=n_unreferenced,
    )


def _hash_float32_words(bits: np.ndarray) -> np.ndarray:
    """(n, 3) uint32 words of float32 rows -> (n,) uint64, multiplicative: (y·2³² + x)·K₁ ⊕ z·K₂.

    Only the hash's high bits order the sort, and a product's high bits depend on every bit of
    its odd-multiplied operand (Knuth's multiplicative hashing), so two products mix the 96 bits
    in 7 array passes where the splitmix finalizer per column takes 20 (0.24 -> 0.07 s at 3M rows).
    Collisions cost time, never correctness: rows are compared exactly afterwards.
    """
    h = np.empty(len(bits), np.uint64)
    z = np.empty(min(len(bits), _HASH_BLOCK), np.uint64)
    for s in range(0, len(bits), _HASH_BLOCK):  # a block at a time: the passes run in cache
        block, hb = bits[s : s + _HASH_BLOCK], h[s : s + _HASH_BLOCK]
        zb = z[: len(block)]
        hb[:] = block[:, 1]
        hb <<= np.uint64(32)
        hb |= block[:, 0]
        hb *= _P1
        zb[:] = block[:, 2]
        zb *= _M1
        hb ^= zb
    return h


def _hash_columns(columns: list[np.ndarray]) -> np.ndarray:
    """c columns (n,) of unsigned words -> (n,) uint64; each column goes through a full 64-bit
    mix (splitmix64 finalizer) before the next is folded in, so sign or low-bit symmetries
    between columns cannot cancel. In place, one scratch buffer."""
    h = np.zeros(len(columns[0]), np.uint64)
    tmp = np.empty_like(h)
    for column in columns:
        h ^= column
        h += _P1
        for shift, mult in ((30, _M1), (27, _M2)):
            np.right_shift(h, np.uint64(shift), out=tmp)
            h ^= tmp
            h *= mult
        np.right_shift(h, np.uint64(31), out=tmp)
        h ^= tmp
    return h
