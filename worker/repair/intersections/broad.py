"""Broad phase: face pairs whose (tolerance-grown) bounding boxes overlap, found on a uniform grid.

The paper tests bounding boxes of groups of faces before faces ("Overview of the algorithm");
here the groups are grid cells: a pair is tested only if both faces' boxes touch one cell, and is
emitted once, from the cell holding the low corner of the boxes' overlap.
"""

from __future__ import annotations

import numpy as np

from .geometry import F64, I64

# Cell edge = CELL_FACTOR × median face box size: a face then spans ~2 cells per axis.
CELL_FACTOR = 2.0
# A face spanning more cells than this is tested against all faces directly (a huge face next to fine ones).
MAX_CELLS_PER_FACE = 64
# Faces spanning too many cells are tested against all others this many at a time (bounds memory).
BIG_BLOCK = 64
# Candidate pairs of one grid cell's faces expanded this many at a time (bounds memory).
CANDIDATE_BLOCK = 1 << 21
# Pairs filtered by planes this many at a time.
PAIR_CHUNK = 1 << 20


def _expand_ranges(starts: I64, counts: I64) -> tuple[I64, I64]:
    """For ranges [starts[i], starts[i]+counts[i]): (owner index per element, element value)."""
    total = int(counts.sum())
    owner = np.repeat(np.arange(len(counts)), counts)
    offsets = np.arange(total) - np.repeat(np.cumsum(counts) - counts, counts)
    return owner, starts[owner] + offsets


class TooManyPairs(RuntimeError):
    """The candidate pairs exceed the caller's limit (huge overlapping slender faces): give up early."""


def plane_straddles(lo: F64, hi: F64, normal: F64, offset: F64, slack: float) -> np.ndarray:
    """Does the box [lo, hi] (k,3) reach the plane normal·x = offset (k,) within slack? (separating axis)"""
    centre = 0.5 * (lo + hi)
    half = 0.5 * (hi - lo)
    d = np.einsum("ij,ij->i", centre, normal) - offset
    r = np.einsum("ij,ij->i", half, np.abs(normal))
    return np.abs(d) <= r + slack


def filter_by_planes(pairs: I64, lo: F64, hi: F64, normal: F64, offset: F64, slack: float) -> I64:
    """Keep the pairs whose boxes each reach the other face's plane (a face's box cannot meet a face
    whose plane it misses). Chunked: pair lists of huge slender faces can be long."""
    if len(pairs) == 0:
        return pairs
    out = []
    for s in range(0, len(pairs), PAIR_CHUNK):
        p = pairs[s:s + PAIR_CHUNK]
        a, b = p[:, 0], p[:, 1]
        ok = plane_straddles(lo[b], hi[b], normal[a], offset[a], slack)
        ok &= plane_straddles(lo[a], hi[a], normal[b], offset[b], slack)
        out.append(p[ok])
    return np.concatenate(out)


def find_box_pairs(lo: F64, hi: F64, group: I64, *, bipartite: bool,
                   planes: tuple[F64, F64, float] | None = None, limit: int | None = None) -> I64:
    """Pairs (k,2), i < j, of faces whose boxes [lo, hi] overlap; only across groups when bipartite.

    With planes = (normals, offsets, slack), pairs where one face's box misses the other's plane are
    dropped too (done per block for faces spanning many cells, before their pair lists grow)."""
    m = len(lo)
    empty = np.zeros((0, 2), np.int64)
    if m < 2:
        return empty
    active = np.arange(m)
    if bipartite:
        # only faces touching the box of some other group can pair
        keep = np.zeros(m, bool)
        for g in np.unique(group):
            mine = group == g
            if not (~mine).any():
                continue
            glo, ghi = lo[~mine].min(axis=0), hi[~mine].max(axis=0)
            keep |= mine & np.all(lo <= ghi, axis=1) & np.all(hi >= glo, axis=1)
        active = np.flatnonzero(keep)
        if len(active) < 2:
            return empty
    alo, ahi = lo[active], hi[active]
    size = float(np.median((ahi - alo).max(axis=1)))
    extent = float((ahi.max(axis=0) - alo.min(axis=0)).max())
    cell = max(CELL_FACTOR * size, extent / 2.0**20, 1e-300)
    origin = alo.min(axis=0)
    ilo = np.floor((alo - origin) / cell).astype(np.int64)
    ihi = np.floor((ahi - origin) / cell).astype(np.int64)
    span = ihi - ilo + 1
    ncell = span.prod(axis=1)
    big = ncell > MAX_CELLS_PER_FACE
    dims = ihi.max(axis=0) + 1
    pairs = [_grid_pairs(ilo[~big], span[~big], dims, active[~big], lo, hi,
                         group[active[~big]] if bipartite else None, limit)]
    total = len(pairs[0])
    big_ids = active[big]
    alo_t, ahi_t = lo[active], hi[active]
    for s0 in range(0, len(big_ids), BIG_BLOCK):
        fs = big_ids[s0:s0 + BIG_BLOCK]
        hit = np.all(alo_t[None, :, :] <= hi[fs][:, None, :], axis=2) & np.all(ahi_t[None, :, :] >= lo[fs][:, None, :],
                                                                                  axis=2)
        if planes is not None:
            nrm, off, slack = planes
            centre = 0.5 * (alo_t + ahi_t)
            half = 0.5 * (ahi_t - alo_t)
            d = nrm[fs] @ centre.T - off[fs][:, None]
            r = np.abs(nrm[fs]) @ half.T
            hit &= np.abs(d) <= r + slack
        bi, oi = np.nonzero(hit)
        f_, other = fs[bi], active[oi]
        sel = (other != f_) & (~big[oi] | (other > f_))
        pairs.append(np.column_stack([f_[sel], other[sel]]))
        total += int(sel.sum())
        if limit is not None and total > limit:
            raise TooManyPairs(f"more than {limit} candidate face pairs")
    out = np.concatenate(pairs) if pairs else empty
    out = np.sort(out, axis=1)
    if bipartite and len(out):
        out = out[group[out[:, 0]] != group[out[:, 1]]]
    if planes is not None:
        out = filter_by_planes(out, lo, hi, planes[0], planes[1], planes[2])
    return out.astype(np.int64)


def _grid_pairs(ilo: I64, span: I64, dims: I64, ids: I64, lo: F64, hi: F64, group: I64 | None,
                limit: int | None = None) -> I64:
    """Pairs of faces sharing a grid cell whose boxes overlap, each emitted once."""
    n = len(ids)
    if n < 2:
        return np.zeros((0, 2), np.int64)
    ncell = span.prod(axis=1)
    owner, local = _expand_ranges(np.zeros(n, np.int64), ncell)
    sx, sy = span[owner, 0], span[owner, 1]
    cx = ilo[owner, 0] + local % sx
    cy = ilo[owner, 1] + (local // sx) % sy
    cz = ilo[owner, 2] + local // (sx * sy)
    key = cx + dims[0] * (cy + dims[1] * cz)
    order = np.argsort(key, kind="stable")
    key, owner = key[order], owner[order]
    cells = np.stack([cx[order], cy[order], cz[order]], axis=1)
    if group is not None and len(key):
        # only cells holding faces of two groups can give a pair
        cuts = np.flatnonzero(np.diff(key)) + 1
        starts0 = np.concatenate([[0], cuts])
        g = group[owner]
        mixed = np.minimum.reduceat(g, starts0) != np.maximum.reduceat(g, starts0)
        sel = np.repeat(mixed, np.diff(np.concatenate([starts0, [len(key)]])))
        key, owner, cells = key[sel], owner[sel], cells[sel]
        if len(key) < 2:
            return np.zeros((0, 2), np.int64)
    bounds = np.flatnonzero(np.diff(key)) + 1
    starts = np.concatenate([[0], bounds])
    ends = np.concatenate([bounds, [len(key)]])
    group_end = np.repeat(ends, ends - starts)
    counts = group_end - np.arange(len(key)) - 1
    if limit is not None and int(counts.sum()) > 4 * limit:
        raise TooManyPairs(f"more than {limit} candidate face pairs")
    # the candidates in blocks of about CANDIDATE_BLOCK pairs (bounds memory: a cell of n faces has n² / 2)
    ends_at = np.cumsum(counts)
    cuts = np.searchsorted(ends_at, np.arange(CANDIDATE_BLOCK, int(ends_at[-1]) if len(ends_at) else 0,
                                              CANDIDATE_BLOCK), side="right")
    bounds_ = np.concatenate([[0], cuts, [len(key)]])
    out = []
    for i0, i1 in zip(bounds_[:-1], bounds_[1:], strict=True):
        if i1 <= i0:
            continue
        local, second = _expand_ranges(np.arange(i0, i1) + 1, counts[i0:i1])
        first = local + i0
        a, b = owner[first], owner[second]
        fa, fb = ids[a], ids[b]
        overlap = np.all(np.maximum(lo[fa], lo[fb]) <= np.minimum(hi[fa], hi[fb]), axis=1)
        # floor is monotone, so the overlap's low corner lies in cell max(ilo_a, ilo_b): emit the pair there only
        once = np.all(np.maximum(ilo[a], ilo[b]) == cells[first], axis=1)
        sel = overlap & once
        out.append(np.column_stack([fa[sel], fb[sel]]))
    return np.concatenate(out) if out else np.zeros((0, 2), np.int64)
