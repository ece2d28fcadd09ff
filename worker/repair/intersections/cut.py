"""Cutting: each face touched by a segment or by a split edge is re-triangulated over the planar
arrangement of its (split) edges and its segments.

Paper, "Cuts" / "Notches and slits" and Figs. 11-16: a face is partitioned along its cutting
intervals; where the paper relinks contours, we take the arrangement's regions (with slits and
holes) and triangulate each. Consistency with the neighbours comes from the shared registries:
edge points (one list per undirected input edge, Fig. 12) and segment points (one list per face
pair, so both faces split an intersection segment at the same vertices).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .broad import find_box_pairs
from .geometry import F64, I64
from .narrow import Flag, pt
from .points import PointTable
from .small_faces import Contact, Cross, small_face_events
from .tolerances import Tolerances
from .triangulate import FaceRegions, face_regions, finish_faces

# Beyond this many segments in one face the face is a pathological fan of crossings and the
# arrangement gives up (resolve returns its input); the work budget's own limit is lower.
MAX_SEGMENTS_PER_FACE = 4000
# Up to this many segments a face's pairs are compared in Python, above it all at once in numpy.
SMALL_FACE_SEGMENTS = 6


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


@dataclass
class CutFaces:
    triangles: I64  # (t,3) point ids
    source: I64  # (t,) input face
    faces_cut: I64  # input faces replaced by their triangles
    segment_edges: I64  # (c,2) point-id pairs on intersection segments (the patch borders)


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


def _order_along(coords: F64, pts: set[int], a: F64, b: F64) -> list[int]:
    if len(pts) < 2:
        return list(pts)
    ids = np.fromiter(pts, np.int64, len(pts))
    return [int(i) for i in ids[np.argsort((coords[ids] - a) @ (b - a), kind="stable")]]


def cut_faces(
    table: PointTable, faces: I64, face_edges: I64, edge_faces: dict[int, list[int]], seg: Segments,
    cons: dict[int, list[int]], tol: Tolerances, flags: list[Flag],
) -> CutFaces:
    """Re-triangulate every face with a constraint segment or a split edge."""
    remap = table.vertex_remap
    coords = table.all_coords()
    todo = set(cons)
    for e in table.edge_points:
        todo.update(edge_faces.get(e, ()))
    tris: list[I64] = []
    src: list[I64] = []
    seg_edges: list[tuple[int, int]] = []
    done = []
    pending: list[tuple[int, I64 | FaceRegions]] = []  # (face, its triangles or its regions to finish), in order
    simple: list[tuple[int, ...]] = []  # (face, c0, c1, c2, edge of p, p, edge of q, q): cut in bulk below
    order = np.asarray(sorted(todo), np.int64)
    tri = coords[remap[faces[order]]] if len(order) else np.zeros((0, 3, 3))
    normal = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    dom = np.argmax(np.abs(normal), axis=1)
    positive = normal[np.arange(len(order)), dom] > 0
    # projection dropping the dominant axis, orientation kept (cyclic order when that axis is positive)
    ax1 = np.where(positive, (dom + 1) % 3, (dom + 2) % 3).tolist()
    ax2 = np.where(positive, (dom + 2) % 3, (dom + 1) % 3).tolist()
    corner_rows = remap[faces[order]].tolist()
    edge_rows = face_edges[order].tolist()
    for idx, f in enumerate(order.tolist()):
        corners = corner_rows[idx]
        if len(set(corners)) < 3:
            continue
        e_ids = edge_rows[idx]
        chord = _single_chord(table, corners, e_ids, cons.get(f, ()), seg)
        if chord is not None:
            simple.append((f, *corners, *chord))
            continue
        cxyz = [coords[c] for c in corners]
        on_edge: list[set[int]] = []
        chain: list[int] = []
        for k in range(3):
            pts = table.edge_points.get(e_ids[k], set()) - set(corners)
            on_edge.append(pts | {corners[k], corners[(k + 1) % 3]})
            chain.append(corners[k])
            chain.extend(_order_along(coords, pts, cxyz[k], cxyz[(k + 1) % 3]))
        edges: set[tuple[int, int]] = set()
        for i in range(len(chain)):
            a, b = chain[i], chain[(i + 1) % len(chain)]
            if a != b:
                edges.add((min(a, b), max(a, b)))
        n_boundary = len(edges)
        for s in cons.get(f, ()):
            p, q = int(seg.p0[s]), int(seg.p1[s])
            if any(p in oe and q in oe for oe in on_edge):
                continue  # lies along an edge: splitting the edge is all it does here
            inner = seg.interior.get(s, set()) - {p, q}
            line = [p, *_order_along(coords, inner, coords[p], coords[q]), q]
            for a, b in zip(line[:-1], line[1:], strict=True):
                if a != b:
                    edges.add((min(a, b), max(a, b)))
                    seg_edges.append((min(a, b), max(a, b)))
        if len(edges) == n_boundary and _needle(cxyz, tol):
            # a face of no width (within tolerance: collinear corners, a sliver left by stitching) split
            # only on its edges: fans over its boundary keep every edge shared; the loops of a
            # zero-area polygon have no inside to triangulate
            pending.append((f, _fan_boundary(chain)))
        else:
            pending.append((f, face_regions(coords, f, corners, cxyz, edges, tol, (ax1[idx], ax2[idx]))))
    parts = [t for _, t in pending if isinstance(t, FaceRegions)]
    finished = iter(finish_faces(parts, tol, flags))
    for f, t in pending:
        tf = next(finished) if isinstance(t, FaceRegions) else t
        if tf is None:
            continue
        tris.append(tf)
        src.append(np.full(len(tf), f, np.int64))
        done.append(f)
    if simple:
        t, src_s, done_s, chords = _cut_single_chords(coords, np.asarray(simple, np.int64))
        tris.append(t)
        src.append(src_s)
        done.extend(done_s.tolist())
        seg_edges.extend(map(tuple, chords.tolist()))  # type: ignore[arg-type]
    return CutFaces(
        triangles=np.concatenate(tris).astype(np.int64) if tris else np.zeros((0, 3), np.int64),
        source=np.concatenate(src) if src else np.zeros(0, np.int64),
        faces_cut=np.asarray(done, np.int64),
        segment_edges=np.asarray(sorted(set(seg_edges)), np.int64).reshape(-1, 2),
    )


def _needle(cxyz: list[F64], tol: Tolerances) -> bool:
    """Is the triangle narrower than the vertex tolerance (its height over the longest side)?"""
    a, b, c = cxyz
    longest = max(float(np.linalg.norm(b - a)), float(np.linalg.norm(c - b)), float(np.linalg.norm(a - c)))
    return float(np.linalg.norm(np.cross(b - a, c - a))) <= tol.vertex * longest


def _fan_boundary(chain: list[int]) -> I64:
    """Triangles over a closed boundary walk: steps back along the edge just taken (a, b, a: a needle
    whose edge points merged with its other edges') cancel, the rest splits at repeated points into
    simple cycles, each fanned from its first point (orientation kept)."""
    ring = [c for i, c in enumerate(chain) if c != chain[i - 1]]
    changed = True
    while changed and len(ring) >= 3:
        changed = False
        n = len(ring)
        for i in range(n):
            if ring[i - 1] == ring[(i + 1) % n]:
                drop = {i, (i + 1) % n}
                ring = [c for k, c in enumerate(ring) if k not in drop]
                changed = True
                break
    cycles: list[list[int]] = []
    stack: list[int] = []
    for c in ring:
        if c in stack:
            k = stack.index(c)
            cycles.append(stack[k:])
            stack = stack[:k + 1]
        else:
            stack.append(c)
    cycles.append(stack)
    tris = [(cy[0], cy[i], cy[i + 1]) for cy in cycles if len(cy) >= 3 for i in range(1, len(cy) - 1)]
    return np.asarray(tris, np.int64).reshape(-1, 3)


def _single_chord(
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


def _cut_single_chords(coords: F64, rows: I64) -> tuple[I64, I64, I64, I64]:
    """Faces cut by one chord (rows from _single_chord): a triangle at the corner between the chord's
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
