"""Narrow phase: the intersection segment of every candidate face pair, all pairs at once.

Segal & Sequin, "Intersection classification" and "Intersecting transversal face pairs": signed
distances of each face's vertices to the other's plane, decided with tolerance regions
(Fig. 18); for a triangle (convex, one contour) the endpoint cases of Figs. 4-8 reduce to the
at most two points where its boundary meets the other plane; the cutting interval is the overlap
of the two faces' intervals on the intersection line (the sorted-endpoint traversal with two
inside flags, for two segments).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .geometry import F64, I64
from .tolerances import MAX_MERGE_SPAN_FACTOR, Tolerances

# point keys: (kind, a, b)
KIND_VERTEX = 0  # (0, vertex, 0): an input vertex
KIND_EDGE = 1  # (1, edge, face): undirected input edge crossing the plane of face
KIND_TRIPLE = 2  # (2, f, g) + h elsewhere: three planes (made in triple_points.py)


def pt(x: F64) -> tuple[float, float, float]:
    """A point as a plain triple for reports."""
    return (float(x[0]), float(x[1]), float(x[2]))


@dataclass
class Flag:
    kind: str
    faces: list[int]
    point: tuple[float, float, float]
    note: str = ""


@dataclass
class NarrowResult:
    """Segments s: the cutting interval of faces seg_f[s] and seg_g[s], from key0 to key1."""

    seg_f: I64
    seg_g: I64
    key0: I64  # (s,3)
    key1: I64
    p0: F64  # (s,3) coordinates of the keys
    p1: F64
    onedge_f: I64  # (s,) undirected edge of seg_f the segment lies along, or -1 (Fig. 9's edge in the plane)
    onedge_g: I64
    hint_a: I64  # (h,3) keys that coincide along the line within tolerance (to merge)
    hint_b: I64
    hint_pa: F64  # (h,3) their coordinates
    hint_pb: F64
    coplanar: I64  # (c,2) coplanar pairs (recorded for classification, paper "Coplanar faces")
    pairs_tested: int = 0
    pairs_adjacent: int = 0
    flags: list[Flag] = field(default_factory=list)


def _classify(d: F64, tol: Tolerances) -> tuple[I64, np.ndarray]:
    """Sign of each distance with the tolerance regions of Fig. 18, and which were ambiguous (18c)."""
    a = np.abs(d)
    inside = a <= tol.face - tol.vertex
    outside = a > tol.face + tol.vertex
    ambiguous = ~inside & ~outside
    sign = np.where(a <= tol.face, 0, np.sign(d)).astype(np.int64)  # ambiguous: decided by the centre
    return sign, ambiguous


def _face_intervals(
    tri: F64, dist: F64, sign: I64, corner_ids: I64, edge_ids: I64, plane_face: I64, u: F64,
) -> tuple[F64, F64, I64, I64, F64, F64, I64]:
    """Where each face's boundary meets the other plane: (t_lo, t_hi, key_lo, key_hi, p_lo, p_hi, onedge)."""
    k = len(tri)
    nxt = np.array([1, 2, 0])
    # candidate points: 3 vertices, then 3 edges (corner j -> j+1)
    s_a, s_b = sign, sign[:, nxt]
    vert_ok = sign == 0
    edge_ok = s_a * s_b < 0
    # edge point from the canonical (lower vertex id first) direction, so both faces of an edge agree bitwise
    ida, idb = corner_ids, corner_ids[:, nxt]
    swap = ida > idb
    pa = np.where(swap[:, :, None], tri[:, nxt], tri)
    pb = np.where(swap[:, :, None], tri, tri[:, nxt])
    da = np.where(swap, dist[:, nxt], dist)
    db = np.where(swap, dist, dist[:, nxt])
    denom = np.where(edge_ok, da - db, 1.0)
    lam = np.where(edge_ok, da / denom, 0.0)
    epts = pa + (pb - pa) * lam[:, :, None]
    pts = np.concatenate([tri, epts], axis=1)  # (k,6,3)
    ok = np.concatenate([vert_ok, edge_ok], axis=1)
    t = np.einsum("kjc,kc->kj", pts, u)
    keys = np.zeros((k, 6, 3), np.int64)
    keys[:, :3, 0] = KIND_VERTEX
    keys[:, :3, 1] = corner_ids
    keys[:, 3:, 0] = KIND_EDGE
    keys[:, 3:, 1] = edge_ids
    keys[:, 3:, 2] = plane_face[:, None]
    big = np.where(ok, t, np.inf)
    small = np.where(ok, t, -np.inf)
    i_lo = np.argmin(big, axis=1)
    i_hi = np.argmax(small, axis=1)
    rows = np.arange(k)
    # the interval is an edge of this face when two of its vertices lie in the other plane
    onedge = np.full(k, -1, np.int64)
    two = vert_ok.sum(axis=1) == 2
    if two.any():
        missing = np.argmin(vert_ok[two], axis=1)  # the off-plane corner; the edge opposite it is (j+1 -> j+2)
        onedge[two] = edge_ids[two, (missing + 1) % 3]
    return (t[rows, i_lo], t[rows, i_hi], keys[rows, i_lo], keys[rows, i_hi], pts[rows, i_lo], pts[rows, i_hi],
            onedge)


def intersect_pairs(
    vertices: F64, faces: I64, face_edges: I64, normals: F64, offsets: F64, pairs: I64, shell: I64,
    tol: Tolerances,
) -> NarrowResult:
    """Intersection segments of the candidate pairs (k,2); see the module docstring."""
    flags: list[Flag] = []
    f_all, g_all = pairs[:, 0], pairs[:, 1]
    vf, vg = faces[f_all], faces[g_all]
    shared = vf[:, :, None] == vg[:, None, :]  # (k,3,3)
    n_shared = shared.any(axis=2).sum(axis=1)
    # faces sharing an edge meet along it; beyond it only a coplanar fold can overlap (checked below)
    adjacent = n_shared == 2
    duplicate = n_shared == 3
    coplanar_list = [pairs[duplicate]]
    if adjacent.any():
        fa, ga = f_all[adjacent], g_all[adjacent]
        sh = shared[adjacent]
        g_third = np.argmin(sh.any(axis=1), axis=1)  # corner of g not shared
        f_third = np.argmin(sh.any(axis=2), axis=1)
        apex_g = vertices[faces[ga, g_third]]
        apex_f = vertices[faces[fa, f_third]]
        d_apex = np.einsum("ij,ij->i", apex_g, normals[fa]) - offsets[fa]
        flat = np.abs(d_apex) <= tol.face
        if flat.any():
            # coplanar neighbours: a fold if both apexes lie on the same side of the shared edge
            e0 = vertices[faces[fa, (f_third + 1) % 3]]
            e1 = vertices[faces[fa, (f_third + 2) % 3]]
            side_f = np.einsum("ij,ij->i", np.cross(e1 - e0, apex_f - e0), normals[fa])
            side_g = np.einsum("ij,ij->i", np.cross(e1 - e0, apex_g - e0), normals[fa])
            fold = flat & (side_f * side_g > 0)
            coplanar_list.append(np.column_stack([fa[flat], ga[flat]]))
            for i in np.flatnonzero(fold)[:50]:
                flags.append(Flag("coplanar_fold", [int(fa[i]), int(ga[i])], pt(apex_g[i]),
                                  "neighbouring faces fold onto each other"))
    test = ~adjacent & ~duplicate
    pairs_t = pairs[test]
    f, g = pairs_t[:, 0], pairs_t[:, 1]
    sh = shared[test]
    tri_f, tri_g = vertices[faces[f]], vertices[faces[g]]
    d_f = np.einsum("kjc,kc->kj", tri_f, normals[g]) - offsets[g][:, None]
    d_g = np.einsum("kjc,kc->kj", tri_g, normals[f]) - offsets[f][:, None]
    d_f[sh.any(axis=2)] = 0.0  # a shared vertex lies in both planes exactly
    d_g[sh.any(axis=1)] = 0.0
    s_f, amb_f = _classify(d_f, tol)
    s_g, amb_g = _classify(d_g, tol)
    # a shared vertex counts on either side: faces meeting only there (their other corners strictly on
    # one side of the other's plane) touch at that vertex and have no segment
    sh_f, sh_g = sh.any(axis=2), sh.any(axis=1)
    crosses_f = ~(np.all((s_f > 0) | sh_f, axis=1) | np.all((s_f < 0) | sh_f, axis=1))
    crosses_g = ~(np.all((s_g > 0) | sh_g, axis=1) | np.all((s_g < 0) | sh_g, axis=1))
    meet = crosses_f & crosses_g
    cop = meet & (np.all(s_f == 0, axis=1) | np.all(s_g == 0, axis=1))
    coplanar_list.append(pairs_t[cop])
    u = np.cross(normals[f], normals[g])
    ulen = np.linalg.norm(u, axis=1)
    parallel = meet & ~cop & (ulen < 1e-12)
    if parallel.any():
        coplanar_list.append(pairs_t[parallel])
        for i in np.flatnonzero(parallel)[:50]:
            flags.append(Flag("parallel_planes", [int(f[i]), int(g[i])], pt(tri_f[i, 0]),
                              "planes parallel but not within tolerance; treated as coplanar"))
    trans = meet & ~cop & ~parallel
    amb = (amb_f.any(axis=1) | amb_g.any(axis=1)) & meet
    for i in np.flatnonzero(amb)[:50]:
        j = int(np.argmax(amb_f[i])) if amb_f[i].any() else int(np.argmax(amb_g[i]))
        p = tri_f[i, j] if amb_f[i].any() else tri_g[i, j]
        flags.append(Flag("ambiguous_vertex_plane", [int(f[i]), int(g[i])], pt(p),
                          "vertex tolerance region partly inside the face slab (Fig. 18c); decided by its centre"))
    idx = np.flatnonzero(trans)
    f, g = f[idx], g[idx]
    u = u[idx] / ulen[idx][:, None]
    ia = _face_intervals(tri_f[idx], d_f[idx], s_f[idx], faces[f], face_edges[f], g, u)
    ib = _face_intervals(tri_g[idx], d_g[idx], s_g[idx], faces[g], face_edges[g], f, u)
    t0f, t1f, k0f, k1f, p0f, p1f, onf = ia
    t0g, t1g, k0g, k1g, p0g, p1g, ong = ib
    start_f = t0f >= t0g
    end_f = t1f <= t1g
    t0 = np.maximum(t0f, t0g)
    t1 = np.minimum(t1f, t1g)
    seg = t1 - t0 > tol.merge
    # the interval is found along the line only; on nearly parallel planes a face's boundary point can
    # share the other face's parameter range while lying outside it across the line (a vertex "in" a
    # plane within tolerance is then far from the line, Fig. 19): such a segment is no intersection
    p0 = np.where(start_f[:, None], p0f, p0g)
    p1 = np.where(end_f[:, None], p1f, p1g)
    inside = np.ones(len(seg), bool)
    for tri, nrm in ((tri_f[idx], normals[f]), (tri_g[idx], normals[g])):
        for q in (p0, p1):
            inside &= _outside_by(q, tri, nrm) <= tol.max_vertex
    for i in np.flatnonzero(seg & ~inside)[:50]:
        flags.append(Flag("ill_conditioned_pair", [int(f[i]), int(g[i])], pt(p0[i]),
                          "planes nearly parallel: the interval lies outside a face; no segment"))
    seg &= inside
    key0 = np.where(start_f[:, None], k0f, k0g)
    key1 = np.where(end_f[:, None], k1f, k1g)
    wedge = _outside_wedge(tri_f[idx], tri_g[idx], normals[f], normals[g], sh[idx], start_f, end_f, key0, key1,
                           p0, p1, tol)
    for i in np.flatnonzero(seg & wedge)[:50]:
        flags.append(Flag("ill_conditioned_pair", [int(f[i]), int(g[i])], pt(p0[i]),
                          "faces sharing a vertex, planes nearly parallel: the interval ends at a vertex of one "
                          "face outside the other; they touch at the shared vertex only"))
    seg &= ~wedge
    # endpoints from both faces at one place along the line are one vertex (paper: merged)
    # (and close in space: on nearly parallel planes the two faces' points can share a parameter along
    # the line while lying far apart across it, and merging them would move a vertex off its edge)
    span = MAX_MERGE_SPAN_FACTOR * tol.merge
    near0 = seg & (np.abs(t0f - t0g) <= tol.merge) & (np.linalg.norm(p0f - p0g, axis=1) <= span)
    near1 = seg & (np.abs(t1f - t1g) <= tol.merge) & (np.linalg.norm(p1f - p1g, axis=1) <= span)
    # a segment shorter than the merge span is two faces touching at a point within tolerance: its ends
    # are one vertex, and it cuts nothing
    stub = seg & (t1 - t0 <= span) & (np.linalg.norm(p1 - p0, axis=1) <= span)
    hint_a = np.concatenate([k0f[near0], k1f[near1], key0[stub]])
    hint_b = np.concatenate([k0g[near0], k1g[near1], key1[stub]])
    hint_pa = np.concatenate([p0f[near0], p1f[near1], p0[stub]])
    hint_pb = np.concatenate([p0g[near0], p1g[near1], p1[stub]])
    seg &= ~stub
    # Fig. 19: a new vertex where an edge meets a plane at a small angle has a large tolerance region
    _grazing(vertices, faces, f, g, normals, s_f[idx], seg, tol, flags, p0f, p1f)
    return NarrowResult(
        seg_f=f[seg], seg_g=g[seg], key0=key0[seg], key1=key1[seg], p0=p0[seg], p1=p1[seg],
        onedge_f=onf[seg], onedge_g=ong[seg], hint_a=hint_a, hint_b=hint_b, hint_pa=hint_pa, hint_pb=hint_pb,
        coplanar=np.concatenate(coplanar_list).astype(np.int64).reshape(-1, 2),
        pairs_tested=len(pairs), pairs_adjacent=int(adjacent.sum()), flags=flags,
    )


def _outside_wedge(
    tri_f: F64, tri_g: F64, n_f: F64, n_g: F64, shared: np.ndarray, start_f: np.ndarray, end_f: np.ndarray,
    key0: I64, key1: I64, p0: F64, p1: F64, tol: Tolerances,
) -> np.ndarray:
    """(k,) bool: pairs sharing a vertex whose interval ends at an input vertex of one face lying outside
    the other by more than that vertex's tolerance region (Fig. 18: an input vertex keeps its own
    tolerance; only new points on edges grow theirs, Fig. 19). Both intervals start at the shared
    vertex, so the line leaves the other face's wedge there: the faces touch at that vertex only. This
    is the nearly coplanar fan (two wedges at one apex, a fraction of a degree apart), where a vertex
    within tolerance of the other plane lies up to tol / sin θ off the planes' common line."""
    out = np.zeros(len(p0), bool)
    one = shared.any(axis=2).sum(axis=1) == 1
    if not one.any():
        return out
    span = MAX_MERGE_SPAN_FACTOR * tol.merge
    for q, key, from_f in ((p0, key0, start_f), (p1, key1, end_f)):
        vertex = one & (key[:, 0] == KIND_VERTEX)
        tri = np.where(from_f[:, None, None], tri_g, tri_f)  # the other face
        nrm = np.where(from_f[:, None], n_g, n_f)
        out |= vertex & (_outside_by(q, tri, nrm) > span)
    return out


def _outside_by(q: F64, tri: F64, n: F64) -> F64:
    """How far each point q (k,3), taken in the plane of tri (k,3,3), lies outside it across an edge."""
    return np.maximum(0.0, -_inside_by(q, tri, n))


def _inside_by(q: F64, tri: F64, n: F64) -> F64:
    """How far each point q (k,3), taken in the plane of tri (k,3,3), lies inside it from its nearest
    edge (negative outside: the farthest it lies beyond an edge)."""
    best = np.full(len(q), np.inf)
    for a, b in ((0, 1), (1, 2), (2, 0)):
        e = tri[:, b] - tri[:, a]
        ln = np.linalg.norm(e, axis=1)
        side = np.einsum("ij,ij->i", np.cross(e, q - tri[:, a]), n) / np.where(ln > 0, ln, 1.0)
        best = np.minimum(best, side)
    return best


def _grazing(
    vertices: F64, faces: I64, f: I64, g: I64, normals: F64, s_f: I64, seg: np.ndarray, tol: Tolerances,
    flags: list[Flag], p0: F64, p1: F64,
) -> None:
    """Flag crossing edges whose new vertex's tolerance ellipse (tol / sin angle) exceeds the maximum."""
    if not seg.any():
        return
    tri = vertices[faces[f]]
    e = tri[:, [1, 2, 0]] - tri
    elen = np.linalg.norm(e, axis=2)
    sin = np.abs(np.einsum("kjc,kc->kj", e, normals[g])) / np.where(elen > 0, elen, 1.0)
    crossing = (s_f * s_f[:, [1, 2, 0]] < 0) & seg[:, None]
    radius = tol.vertex / np.maximum(sin, 1e-300)
    bad = crossing & (radius > tol.max_vertex)
    for i in np.flatnonzero(bad.any(axis=1))[:50]:
        flags.append(Flag("grazing_edge", [int(f[i]), int(g[i])], pt(p0[i]),
                          f"edge meets the plane at sin {float(sin[i][bad[i]].min()):.2e}; new vertex tolerance "
                          "exceeds the maximum (Fig. 19)"))
