"""Narrow phase: the intersection segment of every candidate face pair, all pairs at once.

Segal & Sequin, "Intersection classification" and "Intersecting transversal face pairs": signed
distances of each face's vertices to the other's plane, decided with tolerance regions
(Fig. 18); for a triangle (convex, one contour) the endpoint cases of Figs. 4-8 reduce to the
at most two points where its boundary meets the other plane (both in endpoints.py); the cutting
interval is the overlap of the two faces' intervals on the intersection line (the sorted-endpoint
traversal with two inside flags, for two segments).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .endpoints import KIND_VERTEX, face_intervals, outside_by
from .flags import Flag, pt
from .geometry import F64, I64, B
from .pair_sides import PairSides, flag_ambiguous, flat_neighbours, meeting, plane_sides
from .tolerances import MAX_MERGE_SPAN_FACTOR, Tolerances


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


def intersect_pairs(
    vertices: F64, faces: I64, face_edges: I64, normals: F64, offsets: F64, pairs: I64, shell: I64,
    tol: Tolerances,
) -> NarrowResult:
    """Intersection segments of the candidate pairs (k,2); see the module docstring."""
    flags: list[Flag] = []
    shared = faces[pairs[:, 0]][:, :, None] == faces[pairs[:, 1]][:, None, :]  # (k,3,3)
    n_shared = shared.any(axis=2).sum(axis=1)
    # faces sharing an edge meet along it; beyond it only a coplanar fold can overlap (checked below)
    adjacent = n_shared == 2
    duplicate = n_shared == 3
    coplanar_list = [pairs[duplicate]]
    if adjacent.any():
        coplanar_list.extend(flat_neighbours(vertices, faces, normals, offsets, pairs[adjacent], shared[adjacent],
                                              tol, flags))
    test = ~adjacent & ~duplicate
    pairs_t = pairs[test]
    sides = plane_sides(vertices, faces, normals, offsets, pairs_t, shared[test], tol)
    f, g = sides.f, sides.g
    meet = meeting(sides)
    cop = meet & (np.all(sides.s_f == 0, axis=1) | np.all(sides.s_g == 0, axis=1))
    coplanar_list.append(pairs_t[cop])
    u = np.cross(normals[f], normals[g])
    ulen = np.linalg.norm(u, axis=1)
    parallel = meet & ~cop & (ulen < 1e-12)
    if parallel.any():
        coplanar_list.append(pairs_t[parallel])
        for i in np.flatnonzero(parallel)[:50]:
            flags.append(Flag("parallel_planes", [int(f[i]), int(g[i])], pt(sides.tri_f[i, 0]),
                              "planes parallel but not within tolerance; treated as coplanar"))
    trans = meet & ~cop & ~parallel
    flag_ambiguous(sides, meet, flags)
    idx = np.flatnonzero(trans)
    iv = _cutting_intervals(faces, face_edges, sides, idx, u[idx] / ulen[idx][:, None])
    seg = iv.t1 - iv.t0 > tol.merge
    seg &= ~_ill_conditioned(sides, idx, normals, iv, seg, tol, flags)
    hint_a, hint_b, hint_pa, hint_pb, stub = _merge_hints(iv, seg, tol)
    seg &= ~stub
    # Fig. 19: a new vertex where an edge meets a plane at a small angle has a large tolerance region
    _grazing(vertices, faces, iv.f, iv.g, normals, sides.s_f[idx], seg, tol, flags, iv.f_ends.p0, iv.f_ends.p1)
    return NarrowResult(
        seg_f=iv.f[seg], seg_g=iv.g[seg], key0=iv.key0[seg], key1=iv.key1[seg], p0=iv.p0[seg], p1=iv.p1[seg],
        onedge_f=iv.f_ends.onedge[seg], onedge_g=iv.g_ends.onedge[seg], hint_a=hint_a, hint_b=hint_b,
        hint_pa=hint_pa, hint_pb=hint_pb, coplanar=np.concatenate(coplanar_list).astype(np.int64).reshape(-1, 2),
        pairs_tested=len(pairs), pairs_adjacent=int(adjacent.sum()), flags=flags,
    )


@dataclass(frozen=True)
class _FaceEnds:
    """Where one face's boundary meets the other plane, along the line: parameters t0 <= t1, point keys
    (k,3), points (k,3), and the edge the interval lies along or -1 (face_intervals)."""

    t0: F64
    t1: F64
    k0: I64
    k1: I64
    p0: F64
    p1: F64
    onedge: I64


@dataclass(frozen=True)
class _Intervals:
    """The cutting interval of each transversal pair f[i], g[i]: the overlap [t0, t1] of the faces'
    intervals, its ends p0, p1 and their keys, and whether each end is f's (start_f, end_f)."""

    f: I64
    g: I64
    f_ends: _FaceEnds
    g_ends: _FaceEnds
    start_f: B
    end_f: B
    t0: F64
    t1: F64
    p0: F64
    p1: F64
    key0: I64
    key1: I64


def _cutting_intervals(faces: I64, face_edges: I64, sides: PairSides, idx: I64, u: F64) -> _Intervals:
    """The sorted-endpoint traversal with two inside flags, for two segments: the later start and the
    earlier end of the faces' intervals along the line of direction u (k,3)."""
    f, g = sides.f[idx], sides.g[idx]
    fe = _FaceEnds(*face_intervals(sides.tri_f[idx], sides.d_f[idx], sides.s_f[idx], faces[f], face_edges[f], g, u))
    ge = _FaceEnds(*face_intervals(sides.tri_g[idx], sides.d_g[idx], sides.s_g[idx], faces[g], face_edges[g], f, u))
    start_f = fe.t0 >= ge.t0
    end_f = fe.t1 <= ge.t1
    return _Intervals(
        f=f, g=g, f_ends=fe, g_ends=ge, start_f=start_f, end_f=end_f, t0=np.maximum(fe.t0, ge.t0),
        t1=np.minimum(fe.t1, ge.t1), p0=np.where(start_f[:, None], fe.p0, ge.p0),
        p1=np.where(end_f[:, None], fe.p1, ge.p1), key0=np.where(start_f[:, None], fe.k0, ge.k0),
        key1=np.where(end_f[:, None], fe.k1, ge.k1))


def _ill_conditioned(sides: PairSides, idx: I64, normals: F64, iv: _Intervals, seg: B, tol: Tolerances,
                     flags: list[Flag]) -> B:
    """(k,) intervals of nearly parallel planes that are no intersection, flagged where seg: one lying
    outside a face, or (faces sharing a vertex) one ending at a vertex of one face outside the other."""
    # the interval is found along the line only; on nearly parallel planes a face's boundary point can
    # share the other face's parameter range while lying outside it across the line (a vertex "in" a
    # plane within tolerance is then far from the line, Fig. 19): such a segment is no intersection
    inside = np.ones(len(seg), bool)
    for tri, nrm in ((sides.tri_f[idx], normals[iv.f]), (sides.tri_g[idx], normals[iv.g])):
        for q in (iv.p0, iv.p1):
            inside &= outside_by(q, tri, nrm) <= tol.max_vertex
    for i in np.flatnonzero(seg & ~inside)[:50]:
        flags.append(Flag("ill_conditioned_pair", [int(iv.f[i]), int(iv.g[i])], pt(iv.p0[i]),
                          "planes nearly parallel: the interval lies outside a face; no segment"))
    seg = seg & inside
    wedge = _outside_wedge(sides.tri_f[idx], sides.tri_g[idx], normals[iv.f], normals[iv.g], sides.shared[idx],
                           iv.start_f, iv.end_f, iv.key0, iv.key1, iv.p0, iv.p1, tol)
    for i in np.flatnonzero(seg & wedge)[:50]:
        flags.append(Flag("ill_conditioned_pair", [int(iv.f[i]), int(iv.g[i])], pt(iv.p0[i]),
                          "faces sharing a vertex, planes nearly parallel: the interval ends at a vertex of one "
                          "face outside the other; they touch at the shared vertex only"))
    return ~inside | wedge


def _merge_hints(iv: _Intervals, seg: B, tol: Tolerances) -> tuple[I64, I64, F64, F64, B]:
    """Pairs of point keys (and their points) to merge, and the stubs (k,): segments whose ends are one."""
    # endpoints from both faces at one place along the line are one vertex (paper: merged)
    # (and close in space: on nearly parallel planes the two faces' points can share a parameter along
    # the line while lying far apart across it, and merging them would move a vertex off its edge)
    fe, ge = iv.f_ends, iv.g_ends
    span = MAX_MERGE_SPAN_FACTOR * tol.merge
    near0 = seg & (np.abs(fe.t0 - ge.t0) <= tol.merge) & (np.linalg.norm(fe.p0 - ge.p0, axis=1) <= span)
    near1 = seg & (np.abs(fe.t1 - ge.t1) <= tol.merge) & (np.linalg.norm(fe.p1 - ge.p1, axis=1) <= span)
    # a segment shorter than the merge span is two faces touching at a point within tolerance: its ends
    # are one vertex, and it cuts nothing
    stub = seg & (iv.t1 - iv.t0 <= span) & (np.linalg.norm(iv.p1 - iv.p0, axis=1) <= span)
    hint_a = np.concatenate([fe.k0[near0], fe.k1[near1], iv.key0[stub]])
    hint_b = np.concatenate([ge.k0[near0], ge.k1[near1], iv.key1[stub]])
    hint_pa = np.concatenate([fe.p0[near0], fe.p1[near1], iv.p0[stub]])
    hint_pb = np.concatenate([ge.p0[near0], ge.p1[near1], iv.p1[stub]])
    return hint_a, hint_b, hint_pa, hint_pb, stub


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
        out |= vertex & (outside_by(q, tri, nrm) > span)
    return out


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
