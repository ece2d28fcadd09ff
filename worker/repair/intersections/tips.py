"""Needle tips through a face: a vertex beyond another face's plane on a face too thin to cut there.

A needle (a face far narrower at one corner than long) whose tip pokes a few tolerances through
another face meets that face's plane in an interval narrower than the merge tolerance: its two
edge points are one vertex (Segal & Sequin, "vertices that fall within tolerance are merged"), so
there is no segment, nothing is cut and the tip stays through the face (prusa_extruder_idler_quads,
bench/README.md). The tip's region beyond the plane has no width at the tolerance: the tip vertex
is moved to that merged point, on both planes, when it lies within the maximum vertex tolerance
of it (Fig. 19's bound), so the faces touch there instead of crossing. Likewise a corner inside
another face's slab (Fig. 18: in its plane) with the rest of its face on one side touches that
face, but lies up to two tolerances through it: it is projected onto the plane. The float32
rounding stage then mends what rounding makes cross (finish/rounding.py), as it only mends
pairs that did not cross before.
"""

from __future__ import annotations

import numpy as np

from .endpoints import face_intervals, inside_by, outside_by, plane_signs
from .geometry import F64, I64
from .tolerances import MAX_MERGE_SPAN_FACTOR, Tolerances


def needle_tips(vertices: F64, faces: I64, face_edges: I64, normals: F64, offsets: F64, pairs: I64,
                tol: Tolerances) -> tuple[I64, F64]:
    """Tip vertices (k,) to move and where to (k,3): of each candidate pair (p,2) of faces sharing no
    vertex, a face with one corner beyond the other's plane, the rest on the far side, whose interval
    in that plane (its two edge points) is no longer than tol.merge and lies inside the other face,
    the corner within tol.max_vertex of the interval's midpoint. A vertex tipped through several
    faces is moved for the one it reaches deepest through."""
    if len(pairs) == 0:
        return np.zeros(0, np.int64), np.zeros((0, 3))
    no_shared = ~(faces[pairs[:, 0]][:, :, None] == faces[pairs[:, 1]][:, None, :]).any(axis=(1, 2))
    pairs = pairs[no_shared]
    found_v, found_p, found_d = [], [], []
    for needle, plane in ((pairs[:, 0], pairs[:, 1]), (pairs[:, 1], pairs[:, 0])):
        v, p, d = _tips_of(vertices, faces, face_edges, normals, offsets, needle, plane, tol)
        found_v.append(v)
        found_p.append(p)
        found_d.append(d)
    vertex, point, depth = np.concatenate(found_v), np.concatenate(found_p), np.concatenate(found_d)
    order = np.lexsort((-depth, vertex))
    first = np.ones(len(order), bool)
    first[1:] = vertex[order][1:] != vertex[order][:-1]
    pick = order[first]
    return vertex[pick], point[pick]


def _tips_of(vertices: F64, faces: I64, face_edges: I64, normals: F64, offsets: F64, needle: I64, plane: I64,
             tol: Tolerances) -> tuple[I64, F64, F64]:
    """Tips of the faces needle (k,) through the faces plane (k,): vertex ids, targets, depths."""
    tri_n, tri_p = vertices[faces[needle]], vertices[faces[plane]]
    d_n = np.einsum("kjc,kc->kj", tri_n, normals[plane]) - offsets[plane][:, None]
    d_p = np.einsum("kjc,kc->kj", tri_p, normals[needle]) - offsets[needle][:, None]
    s_n, _ = plane_signs(d_n, tol)
    s_p, _ = plane_signs(d_p, tol)
    pos, neg = (s_n > 0).sum(axis=1), (s_n < 0).sum(axis=1)
    lone = ((pos == 1) & (neg == 2)) | ((neg == 1) & (pos == 2))
    plane_crossed = (s_p > 0).any(axis=1) & (s_p < 0).any(axis=1)
    u = np.cross(normals[needle], normals[plane])
    ulen = np.linalg.norm(u, axis=1)
    ok = lone & plane_crossed & (ulen > 1e-12)
    idx = np.flatnonzero(ok)
    touching = _touching(vertices, faces, normals, needle, plane, d_n, s_n, tol)
    if len(idx) == 0:
        return touching
    u = u[idx] / ulen[idx][:, None]
    t0n, t1n, _, _, p0n, p1n, _ = face_intervals(tri_n[idx], d_n[idx], s_n[idx], faces[needle[idx]],
                                                   face_edges[needle[idx]], plane[idx], u)
    t0p, t1p, *_ = face_intervals(tri_p[idx], d_p[idx], s_p[idx], faces[plane[idx]], face_edges[plane[idx]],
                                    needle[idx], u)
    short = (t1n - t0n <= tol.merge) & (t0n >= t0p) & (t1n <= t1p)
    mid = 0.5 * (p0n + p1n)
    short &= outside_by(mid, tri_p[idx], normals[plane[idx]]) <= 0.0
    sign = s_n[idx]
    corner = np.where((sign > 0).sum(axis=1) == 1, np.argmax(sign, axis=1), np.argmin(sign, axis=1))
    rows = np.arange(len(idx))
    tip = faces[needle[idx], corner]
    move = np.linalg.norm(vertices[tip] - mid, axis=1)
    short &= move <= tol.max_vertex
    depth = np.abs(d_n[idx][rows, corner])
    t_v, t_p, t_d = touching
    return (np.concatenate([tip[short], t_v]), np.concatenate([mid[short], t_p]),
            np.concatenate([depth[short], t_d]))


def _touching(vertices: F64, faces: I64, normals: F64, needle: I64, plane: I64, d_n: F64, s_n: I64,
              tol: Tolerances) -> tuple[I64, F64, F64]:
    """A corner in the other face's slab (Fig. 18: in its plane), the rest strictly on one side, over
    the other face's interior: the faces touch at that corner, which is projected onto the plane."""
    zero = s_n == 0
    one = (zero.sum(axis=1) == 1) & ((s_n > 0).sum(axis=1) == 2) | (zero.sum(axis=1) == 1) & ((s_n < 0).sum(axis=1) == 2)
    idx = np.flatnonzero(one)
    corner = np.argmax(zero[idx], axis=1)
    d = d_n[idx, corner]
    tip = faces[needle[idx], corner]
    target = vertices[tip] - d[:, None] * normals[plane[idx]]
    inside = inside_by(target, vertices[faces[plane[idx]]], normals[plane[idx]]) >= MAX_MERGE_SPAN_FACTOR * tol.merge
    inside &= d != 0.0
    return tip[inside], target[inside], np.abs(d[inside])

