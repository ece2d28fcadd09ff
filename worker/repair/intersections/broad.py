"""Broad phase: face pairs whose (tolerance-grown) bounding boxes overlap, found on a hierarchy of
uniform grids.

The paper tests bounding boxes of groups of faces before faces ("Overview of the algorithm");
here the groups are grid cells. Faces of mixed sizes (a few huge slender faces beside fine
tessellation) would crowd one grid's cells with pairs whose boxes miss each other, so each face
has a level: the grid whose cells are at least its size (cells double level by level), where it
spans at most two cells per axis. At each level, the faces of that level and all finer faces are
put in that level's cells; a pair is tested only if both boxes touch one cell and one face is of
that level, and is emitted once, from the cell holding the low corner of the boxes' overlap.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .geometry import F64, I64
from .tolerances import FACE_FACTOR, MAX_VERTEX_FACTOR

# Cell edge of the finest level = CELL_FACTOR × the size of the 10th-percentile face box.
CELL_FACTOR = 2.0
FINEST_PERCENTILE = 10.0
# A face is put on the finest grid where its box spans at most this many cells.
MAX_CELLS_PER_FACE = 32
# Candidate pairs of grid cells expanded and filtered this many at a time (bounds memory).
CANDIDATE_BLOCK = 1 << 21
# Candidates (boxes sharing a cell) examined per pair the caller allows, beyond which it gives up
# before expanding them (a 58k-face gantry of long needles: 39M for 1.33M pairs; bench/README.md).
CANDIDATES_PER_PAIR = 32
# Faces farther apart than the maximum vertex tolerance in a projection cannot meet (paper, Fig. 19:
# no point computed from a pair lies farther off): slack is the face slab's half-width.
APART_FACTOR = MAX_VERTEX_FACTOR / FACE_FACTOR
# pairs_of_faces sweeps the boxes up to this percentile of width along an axis, the wider ones tested directly.
WIDE_PERCENTILE = 99.0


class TooManyPairs(RuntimeError):
    """The candidate pairs exceed the caller's limit (huge overlapping slender faces): give up early."""


def _expand_ranges(starts: I64, counts: I64) -> tuple[I64, I64]:
    """For ranges [starts[i], starts[i]+counts[i]): (owner index per element, element value)."""
    total = int(counts.sum())
    owner = np.repeat(np.arange(len(counts)), counts)
    offsets = np.arange(total) - np.repeat(np.cumsum(counts) - counts, counts)
    return owner, starts[owner] + offsets


def plane_straddles(lo: F64, hi: F64, normal: F64, offset: F64, slack: float) -> np.ndarray:
    """Does the box [lo, hi] (k,3) reach the plane normal·x = offset (k,) within slack? (separating axis)"""
    centre = 0.5 * (lo + hi)
    half = 0.5 * (hi - lo)
    d = np.einsum("ij,ij->i", centre, normal) - offset
    r = np.einsum("ij,ij->i", half, np.abs(normal))
    return np.abs(d) <= r + slack


def corners_reach_plane(triangles: F64, normal: F64, offset: F64, slack: float, either: np.ndarray) -> np.ndarray:
    """Do the corners of each triangle (k,3,3) not all lie beyond slack on one side of the plane
    normal·x = offset (k,)? Corners marked either (k,3) count on both sides (shared with the
    plane's face: two faces meeting only at a shared vertex touch there)."""
    d = np.einsum("kjc,kc->kj", triangles, normal) - offset[:, None]
    return ~(np.all((d > slack) | either, axis=1) | np.all((d < -slack) | either, axis=1))


def apart_in_projection(tri_a: F64, tri_b: F64, normal_a: F64, margin: float) -> np.ndarray:
    """(k,) Are the triangles (k,3,3) farther apart than margin in the plane dropping normal_a's dominant
    axis: a line there with one triangle's corners on one side and the other's beyond margin on the
    other? Dropping an axis shortens no distance, so they are then that far apart in space too: no
    segment, no touch, coplanar or not."""
    dom = np.argmax(np.abs(normal_a), axis=1)
    rows = np.arange(len(dom))[:, None, None]
    axes = np.column_stack([(dom + 1) % 3, (dom + 2) % 3])[:, None, :]  # (k,1,2)
    flat_a = tri_a[rows, np.arange(3)[None, :, None], axes]  # (k,3,2)
    flat_b = tri_b[rows, np.arange(3)[None, :, None], axes]
    return _edge_separates(flat_a, flat_b, margin) | _edge_separates(flat_b, flat_a, margin)


def _edge_separates(host: F64, guest: F64, margin: float) -> np.ndarray:
    """(k,) Does the line of some edge of the 2-D triangle host (k,3,2) have every corner of guest
    beyond margin outside it? (The separating axis test on host's edges.)"""
    edge = host[:, [1, 2, 0]] - host
    turn = np.sign(edge[:, 0, 0] * edge[:, 1, 1] - edge[:, 0, 1] * edge[:, 1, 0])  # 0: degenerate, no axis
    found = np.zeros(len(host), bool)
    for j in range(3):
        length = np.hypot(edge[:, j, 0], edge[:, j, 1])
        rel = guest - host[:, j:j + 1]
        inside = turn[:, None] * (edge[:, j:j + 1, 0] * rel[..., 1] - edge[:, j:j + 1, 1] * rel[..., 0])
        beyond = inside < -margin * length[:, None]
        found |= beyond.all(axis=1) & (turn != 0) & (length > 0)
    return found


def find_box_pairs(lo: F64, hi: F64, group: I64, *, bipartite: bool,
                   planes: tuple[F64, F64, float] | None = None, limit: int | None = None,
                   shapes: tuple[F64, I64] | None = None) -> I64:
    """Pairs (k,2), i < j, of faces whose boxes [lo, hi] overlap; only across groups when bipartite.

    With planes = (normals, offsets, slack), pairs where one face's box misses the other's plane are
    dropped too; with shapes = (triangles (m,3,3), vertex ids (m,3)) as well, the exact test: a pair
    sharing at most one vertex is dropped when one face's corners, but a shared one, all lie beyond
    slack on one side of the other's plane (the narrow phase's first rejection, Fig. 18), or when the
    two lie farther apart than APART_FACTOR × slack in a projection (apart_in_projection). limit bounds the pairs returned (and the candidates examined, CANDIDATES_PER_PAIR
    times it): beyond it TooManyPairs."""
    m = len(lo)
    empty = np.zeros((0, 2), np.int64)
    if m < 2:
        return empty
    active = np.arange(m)
    if bipartite:
        # only faces touching the box of some other group can pair
        keep = np.zeros(m, bool)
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
        active = np.flatnonzero(keep)
        if len(active) < 2:
            return empty
    alo, ahi = lo[active], hi[active]
    origin = alo.min(axis=0)
    extent = float((ahi.max(axis=0) - origin).max())
    width = ahi - alo
    size = np.maximum(np.maximum(width[:, 0], width[:, 1]), width[:, 2])
    finest = max(CELL_FACTOR * float(np.percentile(size, FINEST_PERCENTILE)), extent / 2.0**20, 1e-300)
    level = _levels(alo - origin, ahi - origin, finest, extent)
    state = _Emitter(lo, hi, group if bipartite else None, planes, limit, shapes)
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


class BoxSweep:
    """The boxes [lo, hi] (m,3) as ``pairs_of_faces`` sweeps them along each axis (the width bound,
    the wider boxes, the others sorted by their start), each axis computed once however many
    blocks of faces are swept, and their columns for the emitter's tests."""

    def __init__(self, lo: F64, hi: F64) -> None:
        self.lo, self.hi = lo, hi
        self.width = hi - lo
        self.lo_axes = [np.ascontiguousarray(lo[:, k]) for k in range(3)]
        self.hi_axes = [np.ascontiguousarray(hi[:, k]) for k in range(3)]
        self._along: dict[int, tuple[float, I64, I64, F64]] = {}

    def along(self, axis: int) -> tuple[float, I64, I64, F64]:
        """(bound, wide, order, starts): boxes wider than bound along axis (tested directly), the
        others in order of their start, and those starts."""
        if axis not in self._along:
            bound = float(np.percentile(self.width[:, axis], WIDE_PERCENTILE))
            wide = np.flatnonzero(self.width[:, axis] > bound)
            rest = np.flatnonzero(self.width[:, axis] <= bound)
            order = rest[np.argsort(self.lo[rest, axis], kind="stable")]
            self._along[axis] = (bound, wide, order, self.lo[order, axis])
        return self._along[axis]


def pairs_of_faces(lo: F64, hi: F64, chosen: I64, *, planes: tuple[F64, F64, float],
                   shapes: tuple[F64, I64], max_candidates: int = CANDIDATE_BLOCK,
                   sweep: BoxSweep | None = None) -> I64 | None:
    """The pairs (k,2), i < j, of ``find_box_pairs(lo, hi, ..., bipartite=False, planes=planes,
    shapes=shapes)`` with a face in chosen (c,): every box overlapping a chosen face's box, through
    the same tests. Swept along each chosen face's thinnest axis (a face on a wall of the part meets
    only what reaches that wall), the widest boxes tested directly: for a few faces. None when that
    sweep holds more than max_candidates boxes. sweep: the same boxes' ``BoxSweep``, kept by a
    caller that asks for several blocks of faces (else built here)."""
    sweep = BoxSweep(lo, hi) if sweep is None else sweep
    thinnest = np.argmin(sweep.width[chosen], axis=1)
    firsts, seconds = [], []
    swept = 0
    for axis in range(3):
        mine = chosen[thinnest == axis]
        if len(mine) == 0:
            continue
        bound, wide, order, starts = sweep.along(axis)
        # a box no wider than bound reaches the chosen face's box if it starts in [lo - bound, hi]
        first = np.searchsorted(starts, lo[mine, axis] - bound, side="left")
        last = np.searchsorted(starts, hi[mine, axis], side="right")
        swept += int((last - first).sum()) + len(mine) * len(wide)
        if swept > max_candidates:
            return None
        owner, at = _expand_ranges(first, last - first)
        firsts += [mine[owner], np.repeat(mine, len(wide))]
        seconds += [order[at], np.tile(wide, len(mine))]
    fa, fb = np.concatenate(firsts), np.concatenate(seconds)
    keep = fa != fb
    state = _Emitter(lo, hi, None, planes, None, shapes, axes=(sweep.lo_axes, sweep.hi_axes))
    state.add(fa[keep], fb[keep])
    pairs = state.result()
    key = np.unique(pairs[:, 0] * len(lo) + pairs[:, 1])  # a pair of two chosen faces is found twice
    return np.column_stack([key // len(lo), key % len(lo)]).astype(np.int64)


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


class _Emitter:
    """Filters candidate pairs (box overlap, groups, planes) and keeps them under the limit."""

    def __init__(self, lo: F64, hi: F64, group: I64 | None, planes: tuple[F64, F64, float] | None,
                 limit: int | None, shapes: tuple[F64, I64] | None,
                 axes: tuple[list[F64], list[F64]] | None = None) -> None:
        self.lo, self.hi, self.group, self.planes, self.limit, self.shapes = lo, hi, group, planes, limit, shapes
        # the boxes' columns (axes: already made by the caller)
        self.lo_axes, self.hi_axes = axes if axes is not None else (
            [np.ascontiguousarray(lo[:, k]) for k in range(3)], [np.ascontiguousarray(hi[:, k]) for k in range(3)])
        self.out: list[I64] = []
        self.total = 0
        self.examined = 0

    def reserve(self, n: int) -> None:
        """n more candidates (boxes sharing a cell) to examine: beyond CANDIDATES_PER_PAIR per pair allowed, give up."""
        self.examined += n
        if self.limit is not None and self.examined > CANDIDATES_PER_PAIR * self.limit:
            raise TooManyPairs(f"more than {self.limit} candidate face pairs ({self.examined} boxes sharing a grid "
                               "cell)")

    def add(self, fa: I64, fb: I64) -> None:
        if self.group is not None:  # first: most candidates of a bipartite search are faces of one solid
            ok = self.group[fa] != self.group[fb]
            fa, fb = fa[ok], fb[ok]
        for k in range(3):  # axis by axis, keeping the survivors (most candidates fail the first axis)
            lo, hi = self.lo_axes[k], self.hi_axes[k]
            ok = (lo[fa] <= hi[fb]) & (lo[fb] <= hi[fa])
            fa, fb = fa[ok], fb[ok]
        if self.planes is not None:
            nrm, off, slack = self.planes
            ok = plane_straddles(self.lo[fb], self.hi[fb], nrm[fa], off[fa], slack)
            ok &= plane_straddles(self.lo[fa], self.hi[fa], nrm[fb], off[fb], slack)
            fa, fb = fa[ok], fb[ok]
        if self.planes is not None and self.shapes is not None:
            tri, corner = self.shapes
            shared = corner[fa][:, :, None] == corner[fb][:, None, :]  # (k,3,3)
            shared_a, shared_b = shared.any(axis=2), shared.any(axis=1)
            ok = corners_reach_plane(tri[fb], nrm[fa], off[fa], slack, shared_b)
            ok &= corners_reach_plane(tri[fa], nrm[fb], off[fb], slack, shared_a)
            # slender faces beside each other in one plane reach each other's plane; faces sharing a
            # corner approach each other there, however far their other corners
            near = np.flatnonzero(ok & ~shared_a.any(axis=1))
            ok[near] = ~apart_in_projection(tri[fa[near]], tri[fb[near]], nrm[fa[near]], APART_FACTOR * slack)
            ok |= shared_a.sum(axis=1) >= 2  # neighbours across an edge, duplicates: the narrow phase's
            fa, fb = fa[ok], fb[ok]
        self.out.append(np.column_stack([np.minimum(fa, fb), np.maximum(fa, fb)]))
        self.total += len(fa)
        if self.limit is not None and self.total > self.limit:
            raise TooManyPairs(f"more than {self.limit} candidate face pairs")

    def result(self) -> I64:
        if not self.out:
            return np.zeros((0, 2), np.int64)
        return np.concatenate(self.out).astype(np.int64)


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
    owner, local = _expand_ranges(np.zeros(len(ids), np.int64), span[:, 0] * span[:, 1] * span[:, 2])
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


def _level_pairs(entries: _LevelEntries, state: _Emitter) -> None:
    """Pairs sharing a cell of one level with at least one face of that level, each emitted once."""
    face, starts_here, counts, ends_at = entries.face, entries.starts_here, entries.counts, entries.ends_at
    cuts = np.searchsorted(ends_at, np.arange(CANDIDATE_BLOCK, entries.total, CANDIDATE_BLOCK), side="right")
    bounds_ = np.concatenate([[0], cuts, [len(face)]])
    for i0, i1 in zip(bounds_[:-1], bounds_[1:], strict=True):
        if i1 <= i0:
            continue
        first, second = _expand_ranges(np.arange(i0, i1) + 1, counts[i0:i1])
        first = first + i0
        once = (starts_here[first] | starts_here[second]) == 7
        state.add(face[first[once]], face[second[once]])
