"""The intersection segments after merging, which faces each one must appear inside, and the points a
segment shares with the input edge it lies along.

Paper, "Edge-induced endpoints" (Fig. 9): an edge lying in another face partitions that face; and
"Cuts" (Fig. 12): all uses of a split edge are split at once, so a segment along an edge and the edge
hold the same points.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .geometry import I64
from .points import PointTable
from .tolerances import Tolerances


@dataclass
class Segments:
    """Intersection segments after merging: faces f[s], g[s]; point ids p0[s] -> p1[s]."""

    f: I64
    g: I64
    p0: I64
    p1: I64
    onedge_f: I64
    onedge_g: I64
    interior: dict[int, set[int]] = field(default_factory=dict)  # seg -> point ids inside it
    by_pair: dict[tuple[int, int], int] = field(default_factory=dict)
    coplanar: np.ndarray = field(default_factory=lambda: np.zeros(0, bool))  # (s,) along an edge of a coplanar face

    def partner(self, s: int, face: int) -> int:
        return int(self.g[s]) if int(self.f[s]) == face else int(self.f[s])


def constraints_by_face(seg: Segments) -> dict[int, list[int]]:
    """Segments that must appear inside each face (those lying along one of its edges only split it)."""
    out: dict[int, list[int]] = {}
    for s in range(len(seg.f)):
        if seg.p0[s] == seg.p1[s]:
            continue
        if seg.onedge_f[s] < 0:
            out.setdefault(int(seg.f[s]), []).append(s)
        if seg.onedge_g[s] < 0:
            out.setdefault(int(seg.g[s]), []).append(s)
    return out


def share_edge_points(table: PointTable, edges: I64, seg: Segments, tol: Tolerances) -> None:
    """A segment lying along an input edge (onedge) and that edge hold the same points: every point on
    the edge within the segment's span is inside the segment, and every point inside the segment is
    on the edge, so the face it cuts and the faces of the edge are split at the same vertices."""
    coords = table.all_coords()
    for s in np.flatnonzero((seg.onedge_f >= 0) | (seg.onedge_g >= 0)):
        p, q = int(seg.p0[s]), int(seg.p1[s])
        a, b = coords[p], coords[q]
        d = b - a
        ll = float(d @ d)
        if ll <= 0:
            continue
        inner = seg.interior.setdefault(int(s), set())
        for e in {int(seg.onedge_f[s]), int(seg.onedge_g[s])} - {-1}:
            ends = {int(table.vertex_remap[edges[e, 0]]), int(table.vertex_remap[edges[e, 1]])}
            on_edge = table.edge_points.setdefault(e, set())
            for x in on_edge - {p, q}:
                t = float((coords[x] - a) @ d) / ll
                if 0.0 < t < 1.0 and np.linalg.norm(a + t * d - coords[x]) <= tol.merge:
                    inner.add(x)
            on_edge.update(inner - ends - {p, q})
            on_edge.update({p, q} - ends)
