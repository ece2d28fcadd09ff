"""Where the segments inside one face meet: an end within tolerance of another segment (a T-contact)
or a proper crossing of two segments, whose point all three faces share (a triple point); and
segment ends within tolerance of an edge of the face, put on that edge.

Paper, "Numerical accuracy": a point within tolerance of a plane is on it, and vertices within
tolerance of one another are one; "Cuts" (Fig. 12): a point on an edge splits every use of it.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .broad import find_box_pairs
from .flags import Flag, pt
from .geometry import F64, I64
from .points import PointTable
from .segments import Segments
from .small_faces import Contact, Cross, small_face_events
from .tolerances import Tolerances

# Beyond this many segments in one face the face is a pathological fan of crossings and the
# arrangement gives up (resolve returns its input); the work budget's own limit is lower.
MAX_SEGMENTS_PER_FACE = 4000
# Up to this many segments a face's pairs are compared in Python, above it all at once in numpy.
SMALL_FACE_SEGMENTS = 6


def register_crossings(
    table: PointTable, faces: I64, face_edges: I64, seg: Segments, cons: dict[int, list[int]],
    tol: Tolerances, flags: list[Flag],
) -> None:
    """Pass over faces with segments: snap endpoints onto nearby edges, T-contacts onto segments,
    and create the triple points where two segments of one face cross (shared by all three faces).

    The three faces of a triple decide it each in their own plane, one by tolerance (an end of one
    segment within tolerance of the other: a T-contact) where another finds the segments crossing
    (nearly coplanar faces, whose lines on a third face are nearly parallel). The contact's point is
    then the triple point for all three (paper, "Numerical accuracy": a point within tolerance of the
    planes is on them), so every face is split at the same vertex: the contacts are found first."""
    remap = table.vertex_remap
    _snap_to_edges(table, faces, face_edges, seg, cons, tol)
    coords = table.all_coords()
    contacts: dict[tuple[int, int, int], int] = {}
    crossings: list[_Crossing] = []
    crossed = [(f, segs) for f, segs in cons.items() if len(segs) >= 2]
    # each face's projection: dropping its normal's dominant axis
    cxyz = coords[remap[faces[[f for f, _ in crossed]]]].reshape(-1, 3, 3)
    dom = np.argmax(np.abs(np.cross(cxyz[:, 1] - cxyz[:, 0], cxyz[:, 2] - cxyz[:, 0])), axis=1)
    axes = np.column_stack([(dom + 1) % 3, (dom + 2) % 3])
    small = [k for k, (_, segs) in enumerate(crossed) if len(segs) <= SMALL_FACE_SEGMENTS]
    events = dict(zip(small, small_face_events(coords, [crossed[k][1] for k in small], axes[small], seg.p0, seg.p1,
                                               tol.merge), strict=True))
    for k, (f, segs) in enumerate(crossed):
        if k in events:
            _replay(coords, f, events[k], seg, contacts, crossings)
        else:
            _face_crossings(coords, f, np.asarray(segs, np.int64), seg, (int(axes[k, 0]), int(axes[k, 1])), tol,
                            contacts, crossings)
    for c in crossings:
        _add_triple_point(table, seg, c, contacts, tol, flags)


@dataclass(frozen=True)
class _Crossing:
    """Segments sa (from start to end) and sb cross inside face f at fraction ta of sa."""

    f: int
    sa: int
    sb: int
    start: F64
    end: F64
    ta: float


def _triple_key(seg: Segments, f: int, sa: int, sb: int) -> tuple[int, int, int]:
    """The key of the point where segments sa and sb of face f meet: the three faces, or for a
    coplanar pair (which meets a third face at several points, along several edges) the two segments."""
    if len(seg.coplanar) and (seg.coplanar[sa] or seg.coplanar[sb]):
        return (-1, min(sa, sb), max(sa, sb))
    a, b, c = sorted((f, seg.partner(sa, f), seg.partner(sb, f)))
    return (a, b, c)


def _replay(coords: F64, f: int, events: list[Contact | Cross], seg: Segments,
            contacts: dict[tuple[int, int, int], int], crossings: list[_Crossing]) -> None:
    """A face's T-contacts (an end within tolerance of another segment: an interior point of that
    segment, the pair's triple point unless one came first) and proper crossings (for triple points),
    in order (small_face_events)."""
    for ev in events:
        if isinstance(ev, Contact):
            seg.interior.setdefault(ev.target, set()).add(ev.p)
            contacts.setdefault(_triple_key(seg, f, ev.sa, ev.sb), ev.p)
        else:
            crossings.append(_Crossing(f, ev.sa, ev.sb, coords[seg.p0[ev.sa]], coords[seg.p1[ev.sa]], ev.ta))


def _add_triple_point(
    table: PointTable, seg: Segments, c: _Crossing, contacts: dict[tuple[int, int, int], int], tol: Tolerances,
    flags: list[Flag],
) -> None:
    """The crossing c's point, which the three faces share: made once (or the point of a T-contact of
    the same two segments' faces in another face, where within the maximum vertex tolerance of the
    crossing) and put on both segments and on the third face pair's segment."""
    f, sa, sb = c.f, c.sa, c.sb
    ga, gb = seg.partner(sa, f), seg.partner(sb, f)
    key = _triple_key(seg, f, sa, sb)
    tp = table.triple.get(key)
    if tp is None:
        at = c.start + (c.end - c.start) * c.ta
        touch = contacts.get(key)
        if touch is not None and np.linalg.norm(table.coords(touch) - at) <= tol.max_vertex:
            tp = touch
        else:
            tp = table.add(at)
        table.triple[key] = tp
    seg.interior.setdefault(sa, set()).add(tp)
    seg.interior.setdefault(sb, set()).add(tp)
    third = seg.by_pair.get((min(ga, gb), max(ga, gb)))
    if third is None:
        flags.append(Flag("triple_point_unpaired", [f, ga, gb], pt(table.coords(tp)),
                          "two segments cross in a face but the other two faces have no segment"))
    else:
        seg.interior.setdefault(third, set()).add(tp)


def _face_crossings(
    coords: F64, f: int, segs: I64, seg: Segments, axes: tuple[int, int], tol: Tolerances,
    contacts: dict[tuple[int, int, int], int], crossings: list[_Crossing],
) -> None:
    """The segment pairs of one face whose boxes meet (broad phase), at once: T-contacts (an end
    within tolerance of another segment) become interior points of that segment; proper crossings
    are listed for triple points."""
    k = len(segs)
    if k > MAX_SEGMENTS_PER_FACE:
        raise RuntimeError(f"face {f} is crossed by {k} intersection segments (more than {MAX_SEGMENTS_PER_FACE})")
    p0, p1 = seg.p0[segs], seg.p1[segs]
    a0, a1 = coords[p0], coords[p1]  # (k,3)
    pairs = find_box_pairs(np.minimum(a0, a1) - tol.merge, np.maximum(a0, a1) + tol.merge, np.zeros(k, np.int64),
                           bipartite=False)
    pairs = pairs[np.lexsort((pairs[:, 1], pairs[:, 0]))]
    i, j = pairs[:, 0], pairs[:, 1]
    share = (p0[i] == p0[j]) | (p0[i] == p1[j]) | (p1[i] == p0[j]) | (p1[i] == p1[j])
    i, j = i[~share], j[~share]
    end_ids = np.stack([p0, p1], axis=1)
    near_i = _ends_near(a0, a1, i, j, tol.merge)  # (n,2): end e of segment j within tolerance of segment i
    near_j = _ends_near(a0, a1, j, i, tol.merge)
    for rows, host, guest in ((near_i, i, j), (near_j, j, i)):
        for r, e in zip(*np.nonzero(rows), strict=True):
            seg.interior.setdefault(int(segs[host[r]]), set()).add(int(end_ids[guest[r], e]))
            contacts.setdefault(_triple_key(seg, f, int(segs[host[r]]), int(segs[guest[r]])),
                                int(end_ids[guest[r], e]))
    contact = near_i.any(axis=1) | near_j.any(axis=1)
    i1, i2 = axes

    def side(line: I64, pts: F64) -> F64:
        """Side of the points (n,3) with respect to the projected line of each segment."""
        x0, y0 = a0[line, i1], a0[line, i2]
        dx, dy = a1[line, i1] - x0, a1[line, i2] - y0
        return dx * (pts[:, i2] - y0) - dy * (pts[:, i1] - x0)

    o_i = [side(i, a0[j]), side(i, a1[j])]  # ends of j about the line of i
    o_j = [side(j, a0[i]), side(j, a1[i])]
    cross = (o_i[0] * o_i[1] < 0) & (o_j[0] * o_j[1] < 0) & ~contact
    for r in np.flatnonzero(cross).tolist():
        o3, o4 = float(o_j[0][r]), float(o_j[1][r])
        crossings.append(_Crossing(f, int(segs[i[r]]), int(segs[j[r]]), a0[i[r]], a1[i[r]], o3 / (o3 - o4)))


def _ends_near(a0: F64, a1: F64, line: I64, other: I64, reach: float) -> np.ndarray:
    """(n,2) bool: is end e of segment other[r] within reach of segment line[r]?"""
    d = a1[line] - a0[line]
    ll = np.einsum("ij,ij->i", d, d)
    out = np.zeros((len(line), 2), bool)
    for e, end in enumerate((a0[other], a1[other])):
        t = np.einsum("ij,ij->i", end - a0[line], d) / np.where(ll > 0, ll, 1.0)
        foot = a0[line] + d * np.clip(t, 0.0, 1.0)[:, None]
        out[:, e] = np.linalg.norm(end - foot, axis=1) <= reach
    return out


def _snap_to_edges(
    table: PointTable, faces: I64, face_edges: I64, seg: Segments, cons: dict[int, list[int]], tol: Tolerances,
) -> None:
    """Segment endpoints within tolerance of an edge of the face are put on that edge (all faces at once)."""
    inc_f: list[int] = []
    inc_p: list[int] = []
    for f, segs in cons.items():
        regs = [table.edge_points.get(int(e), set()) for e in face_edges[f]]
        for s in segs:
            for p in (int(seg.p0[s]), int(seg.p1[s])):
                if not any(p in r for r in regs):
                    inc_f.append(f)
                    inc_p.append(p)
    if not inc_f:
        return
    fa = np.asarray(inc_f, np.int64)
    pa = np.asarray(inc_p, np.int64)
    corners = table.vertex_remap[faces[fa]]
    keep = np.all(corners != pa[:, None], axis=1)
    fa, pa, corners = fa[keep], pa[keep], corners[keep]
    coords = table.all_coords()
    q = coords[pa]
    c = coords[corners]
    for k in range(3):
        a, b = c[:, k], c[:, (k + 1) % 3]
        d = b - a
        t = np.einsum("ij,ij->i", q - a, d) / np.maximum(np.einsum("ij,ij->i", d, d), 1e-300)
        foot = a + d * np.clip(t, 0.0, 1.0)[:, None]
        near = (np.linalg.norm(q - foot, axis=1) <= tol.merge) & (t > 0.0) & (t < 1.0)
        for f, p in zip(fa[near], pa[near], strict=True):
            table.edge_points.setdefault(int(face_edges[f, k]), set()).add(int(p))
        fa, pa, c, q = fa[~near], pa[~near], c[~near], q[~near]


