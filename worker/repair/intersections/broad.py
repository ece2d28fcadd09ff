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


def _expand_ranges(starts: I64, counts: I64) -> tuple[I64, I64]:
    """For ranges [starts[i], starts[i]+counts[i]): (owner index per element, element value)."""
    total = int(counts.sum())
    owner = np.repeat(np.arange(len(counts)), counts)
    offsets = np.arange(total) - np.repeat(np.cumsum(counts) - counts, counts)
    return owner, starts[owner] + offsets


def find_box_pairs(lo: F64, hi: F64, group: I64, *, bipartite: bool) -> I64:
    """Pairs (k,2), i < j, of faces whose boxes [lo, hi] overlap; only across groups when bipartite."""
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
                         group[active[~big]] if bipartite else None)]
    for f in active[big]:
        hit = np.all(lo[active] <= hi[f], axis=1) & np.all(hi[active] >= lo[f], axis=1)
        other = active[hit]
        other = other[(other != f) & (~big[np.searchsorted(active, other)] | (other > f))]
        pairs.append(np.column_stack([np.full(len(other), f), other]))
    out = np.concatenate(pairs) if pairs else empty
    out = np.sort(out, axis=1)
    if bipartite and len(out):
        out = out[group[out[:, 0]] != group[out[:, 1]]]
    return out.astype(np.int64)


def _grid_pairs(ilo: I64, span: I64, dims: I64, ids: I64, lo: F64, hi: F64, group: I64 | None) -> I64:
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
    first, second = _expand_ranges(np.arange(len(key)) + 1, counts)
    a, b = owner[first], owner[second]
    cell_of = cells[first]
    fa, fb = ids[a], ids[b]
    overlap = np.all(np.maximum(lo[fa], lo[fb]) <= np.minimum(hi[fa], hi[fb]), axis=1)
    # floor is monotone, so the overlap's low corner lies in cell max(ilo_a, ilo_b): emit the pair there only
    once = np.all(np.maximum(ilo[a], ilo[b]) == cell_of, axis=1)
    sel = overlap & once
    return np.column_stack([fa[sel], fb[sel]])
