"""The boxes overlapping a few chosen faces' boxes, swept along each chosen face's thinnest axis: the
broad phase's pairs for a few faces (broad.find_box_pairs gives every pair, on grids), through the
same tests (pair_tests.PairFilter).
"""

from __future__ import annotations

import numpy as np

from .geometry import F64, I64, expand_ranges
from .pair_tests import CANDIDATE_BLOCK, PairFilter

# pairs_of_faces sweeps the boxes up to this percentile of width along an axis, the wider ones tested directly.
WIDE_PERCENTILE = 99.0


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
        owner, at = expand_ranges(first, last - first)
        firsts += [mine[owner], np.repeat(mine, len(wide))]
        seconds += [order[at], np.tile(wide, len(mine))]
    fa, fb = np.concatenate(firsts), np.concatenate(seconds)
    keep = fa != fb
    state = PairFilter(lo, hi, None, planes, None, shapes, axes=(sweep.lo_axes, sweep.hi_axes))
    state.add(fa[keep], fb[keep])
    pairs = state.result()
    key = np.unique(pairs[:, 0] * len(lo) + pairs[:, 1])  # a pair of two chosen faces is found twice
    return np.column_stack([key // len(lo), key % len(lo)]).astype(np.int64)
