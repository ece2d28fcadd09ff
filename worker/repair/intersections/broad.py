"""Broad phase: face pairs whose (tolerance-grown) bounding boxes overlap, found on a hierarchy of
uniform grids.

The paper tests bounding boxes of groups of faces before faces ("Overview of the algorithm");
here the groups are grid cells. Faces of mixed sizes (a few huge slender faces beside fine
tessellation) would crowd one grid's cells with pairs whose boxes miss each other, so each face
has a level: the grid whose cells are at least its size (cells double level by level), where it
spans at most two cells per axis. At each level, the faces of that level and all finer faces are
put in that level's cells; a pair is tested only if both boxes touch one cell and one face is of
that level, and is emitted once, from the cell holding the low corner of the boxes' overlap.
The tests each candidate then passes are pair_tests.PairFilter's; the pairs of a few faces only
are box_sweep.pairs_of_faces'.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .geometry import F64, I64, expand_ranges
from .pair_tests import CANDIDATE_BLOCK, PairFilter

# Cell edge of the finest level = CELL_FACTOR × the size of the 10th-percentile face box.
CELL_FACTOR = 2.0
FINEST_PERCENTILE = 10.0
# A face is put on the finest grid where its box spans at most this many cells.
MAX_CELLS_PER_FACE = 32


def find_box_pairs(lo: F64, hi: F64, group: I64, *, bipartite: bool,
                   planes: tuple[F64, F64, float] | None = None, limit: int | None = None,
                   shapes: tuple[F64, I64] | None = None) -> I64:
    """Pairs (k,2), i < j, of faces whose boxes [lo, hi] overlap; only across groups when bipartite.

    With planes = (normals, offsets, slack), pairs where one face's box misses the other's plane are
    dropped too; with shapes = (triangles (m,3,3), vertex ids (m,3)) as well, the exact test: a pair
    sharing at most one vertex is dropped when one face's corners, but a shared one, all lie beyond
    slack on one side of the other's plane (the narrow phase's first rejection, Fig. 18), or when the
    two lie farther apart than APART_FACTOR × slack in a projection (pair_tests.apart_in_projection). limit
    bounds the pairs returned (and the candidates examined, CANDIDATES_PER_PAIR times it): beyond it
    TooManyPairs."""
    m = len(lo)
    empty = np.zeros((0, 2), np.int64)
    if m < 2:
        return empty
    active = np.arange(m)
    if bipartite:
        active = _near_other_groups(lo, hi, group)
        if len(active) < 2:
            return empty
    alo, ahi = lo[active], hi[active]
    origin = alo.min(axis=0)
    extent = float((ahi.max(axis=0) - origin).max())
    width = ahi - alo
    size = np.maximum(np.maximum(width[:, 0], width[:, 1]), width[:, 2])
    finest = max(CELL_FACTOR * float(np.percentile(size, FINEST_PERCENTILE)), extent / 2.0**20, 1e-300)
    level = _levels(alo - origin, ahi - origin, finest, extent)
    state = PairFilter(lo, hi, group if bipartite else None, planes, limit, shapes)
    levels = []
    for lv in np.flatnonzero(np.bincount(level)).tolist():
        cell = finest * 2.0**lv
        members = np.flatnonzero(level <= lv)
        ilo = np.floor((alo[members] - origin) / cell).astype(np.int64)
        ihi = np.floor((ahi[members] - origin) / cell).astype(np.int64)
        levels.append(_level_entries(ilo, ihi, active[members], level[members] == lv,
                                     group if bipartite else None))
    # every level's candidates counted before any is examined: a hopeless arrangement gives up at once
    state.reserve(sum(entries.examined for entries in levels))
    for entries in levels:
        _level_pairs(entries, state)
    return state.result()


def _near_other_groups(lo: F64, hi: F64, group: I64) -> I64:
    """The faces whose boxes touch the box of some other group (only they can pair across groups)."""
    keep = np.zeros(len(lo), bool)
    g0 = int(group.min())
    groups = np.flatnonzero(np.bincount(group - g0)) + g0
    mine = [group == g for g in groups]
    # each group's box (column by column here and below: numpy's reductions over rows of 3 are slow)
    box_lo = np.array([[np.min(lo[:, ax], where=k, initial=np.inf) for ax in range(3)] for k in mine])
    box_hi = np.array([[np.max(hi[:, ax], where=k, initial=-np.inf) for ax in range(3)] for k in mine])
    for k in range(len(groups)):
        others = np.arange(len(groups)) != k
        if not others.any():
            continue
        glo, ghi = box_lo[others].min(axis=0), box_hi[others].max(axis=0)
        near = mine[k].copy()
        for ax in range(3):
            near &= (lo[:, ax] <= ghi[ax]) & (hi[:, ax] >= glo[ax])
        keep |= near
    return np.flatnonzero(keep)


def _levels(lo: F64, hi: F64, finest: float, extent: float) -> I64:
    """(m,) the finest grid (cell finest × 2**level) on which each box [lo, hi] spans at most
    MAX_CELLS_PER_FACE cells: a needle's level follows its width, not its length."""
    level = np.full(len(lo), -1, np.int64)
    lv, cell = 0, finest
    while (level < 0).any():
        todo = np.flatnonzero(level < 0)
        span = np.floor(hi[todo] / cell) - np.floor(lo[todo] / cell) + 1
        fits = span[:, 0] * span[:, 1] * span[:, 2] <= MAX_CELLS_PER_FACE
        if cell >= extent:
            fits[:] = True
        level[todo[fits]] = lv
        lv, cell = lv + 1, 2.0 * cell
    return level


@dataclass(frozen=True)
class _LevelEntries:
    """One level's (face, cell) entries sorted by cell, the faces of the level first in each cell:
    entry i pairs with the counts[i] entries after it (ends_at: their running sum). examined: the
    candidates of every cell, those of cells holding one group only (dropped, bipartite) included."""

    face: I64
    starts_here: np.ndarray
    counts: I64
    ends_at: I64
    examined: int

    @property
    def total(self) -> int:
        return int(self.ends_at[-1]) if len(self.ends_at) else 0


def _level_entries(ilo: I64, ihi: I64, ids: I64, top: np.ndarray, group: I64 | None = None) -> _LevelEntries:
    """The entries of the faces (ids) in the cells [ilo, ihi] of one level; top: faces of that level.
    With group (by face id), the cells holding faces of one group only are dropped (no pair of
    theirs crosses groups): the rest pair as before, in the same order."""
    span = ihi - ilo + 1
    owner, local = expand_ranges(np.zeros(len(ids), np.int64), span[:, 0] * span[:, 1] * span[:, 2])
    sx, sy = span[owner, 0], span[owner, 1]
    # the entry's cell offset in its box, axis by axis (columns: numpy's reductions over rows of 3 are slow)
    rest, rel_x = np.divmod(local, sx)
    rel_z, rel_y = np.divmod(rest, sy)
    dims = ihi.max(axis=0) + 1
    key = (ilo[owner, 0] + rel_x) + dims[0] * ((ilo[owner, 1] + rel_y) + dims[1] * (ilo[owner, 2] + rel_z))
    # floor is monotone, so the overlap of two boxes starts in cell max(ilo_a, ilo_b): emitted there
    # only, where per axis one of the two boxes starts (bit k: this entry's box starts here on axis k)
    starts_here = ((rel_x == 0).astype(np.int8) | ((rel_y == 0).astype(np.int8) << 1)
                   | ((rel_z == 0).astype(np.int8) << 2))
    # within a cell, the faces of this level first: each pairs with every entry after it
    order = np.lexsort((~top[owner], key))
    key, face, starts_here, is_top = key[order], ids[owner[order]], starts_here[order], top[owner[order]]
    starts, ends = _cells(key)
    counts = _cell_counts(starts, ends, is_top)
    examined = int(counts.sum())
    if group is not None and len(key):
        g = group[face]
        mixed = np.minimum.reduceat(g, starts) != np.maximum.reduceat(g, starts)
        kept = np.repeat(mixed, ends - starts)
        key, face, starts_here, is_top = key[kept], face[kept], starts_here[kept], is_top[kept]
        starts, ends = _cells(key)
        counts = _cell_counts(starts, ends, is_top)
    return _LevelEntries(face, starts_here, counts, np.cumsum(counts), examined)


def _cells(key: I64) -> tuple[I64, I64]:
    """(starts, ends) of the runs of equal cell keys in sorted key."""
    bounds = np.flatnonzero(np.diff(key)) + 1
    return np.concatenate([[0], bounds]).astype(np.int64), np.concatenate([bounds, [len(key)]]).astype(np.int64)


def _cell_counts(starts: I64, ends: I64, is_top: np.ndarray) -> I64:
    """Entries after each entry of its cell, for the entries of the level (the others pair with none)."""
    group_end = np.repeat(ends, ends - starts)
    return np.where(is_top, group_end - np.arange(len(is_top)) - 1, 0)  # type: ignore[no-any-return]


def _level_pairs(entries: _LevelEntries, state: PairFilter) -> None:
    """Pairs sharing a cell of one level with at least one face of that level, each emitted once."""
    face, starts_here, counts, ends_at = entries.face, entries.starts_here, entries.counts, entries.ends_at
    cuts = np.searchsorted(ends_at, np.arange(CANDIDATE_BLOCK, entries.total, CANDIDATE_BLOCK), side="right")
    bounds_ = np.concatenate([[0], cuts, [len(face)]])
    for i0, i1 in zip(bounds_[:-1], bounds_[1:], strict=True):
        if i1 <= i0:
            continue
        first, second = expand_ranges(np.arange(i0, i1) + 1, counts[i0:i1])
        first = first + i0
        once = (starts_here[first] | starts_here[second]) == 7
        state.add(face[first[once]], face[second[once]])
