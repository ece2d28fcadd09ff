"""The common cut, all such faces at once: one segment from inside one edge of a triangle to inside
another, and no other point on its edges (paper, "Cuts", Fig. 11: the cut splits the face's one
contour in two), which leaves a triangle at the corner between the two edges and a quadrilateral.
"""

from __future__ import annotations

import numpy as np

from .geometry import F64, I64
from .points import PointTable
from .segments import Segments


def single_chord(
    table: PointTable, corners: list[int], e_ids: list[int], segs: list[int] | tuple[()], seg: Segments,
) -> tuple[int, int, int, int] | None:
    """The common case: one segment from inside one edge to inside another, and no other point on the
    face's edges. Returns (edge index of p, p, edge index of q, q), or None for the general cut."""
    if len(segs) != 1:
        return None
    s = segs[0]
    p, q = int(seg.p0[s]), int(seg.p1[s])
    if seg.interior.get(s, set()) - {p, q} or p in corners or q in corners:
        return None
    where: dict[int, int] = {}
    for k in range(3):
        pts = table.edge_points.get(e_ids[k], set())
        for x in pts:
            if x in corners:
                continue
            if x not in (p, q) or x in where:
                return None
            where[x] = k
    if len(where) != 2 or where[p] == where[q]:
        return None
    return where[p], p, where[q], q


def cut_single_chords(coords: F64, rows: I64) -> tuple[I64, I64, I64, I64]:
    """Faces cut by one chord (rows from single_chord): a triangle at the corner between the chord's
    edges and the rest, a quadrilateral, split along its better diagonal; all faces at once."""
    f = rows[:, 0]
    c = rows[:, 1:4]
    ei, p, ej, q = rows[:, 4], rows[:, 5], rows[:, 6], rows[:, 7]
    # orient so that q's edge follows p's: the corner between them is c[(i + 1) % 3]
    swap = ej == (ei + 2) % 3
    i = np.where(swap, ej, ei)
    p, q = np.where(swap, q, p), np.where(swap, p, q)
    r = np.arange(len(rows))
    ci, cm, cn = c[r, i], c[r, (i + 1) % 3], c[r, (i + 2) % 3]
    corner = np.column_stack([p, cm, q])
    # quad q, cn, ci, p: diagonal q-ci or cn-p, whichever keeps the smaller triangle larger
    a1, a2 = np.column_stack([q, cn, ci]), np.column_stack([q, ci, p])
    b1, b2 = np.column_stack([cn, ci, p]), np.column_stack([cn, p, q])

    def area(t: I64) -> F64:
        x = coords[t]
        return np.linalg.norm(np.cross(x[:, 1] - x[:, 0], x[:, 2] - x[:, 0]), axis=1)

    use_a = np.minimum(area(a1), area(a2)) >= np.minimum(area(b1), area(b2))
    t1 = np.where(use_a[:, None], a1, b1)
    t2 = np.where(use_a[:, None], a2, b2)
    tris = np.concatenate([corner, t1, t2])
    source = np.concatenate([f, f, f])
    chords = np.sort(np.column_stack([p, q]), axis=1)
    return tris.astype(np.int64), source.astype(np.int64), f.astype(np.int64), chords.astype(np.int64)
