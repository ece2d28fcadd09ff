"""Where each face of a pair meets the other's plane: each corner's side of the plane, decided with
tolerance regions (paper, "Numerical accuracy", Fig. 18), and the interval of the intersection line the
face's boundary spans ("Endpoint determination", Figs. 4-8: for a triangle, convex with one contour,
the at most two points where its boundary meets the plane), with the keys that name those points.
"""

from __future__ import annotations

import numpy as np

from .geometry import F64, I64
from .tolerances import Tolerances

# point keys: (kind, a, b)
KIND_VERTEX = 0  # (0, vertex, 0): an input vertex
KIND_EDGE = 1  # (1, edge, face): undirected input edge crossing the plane of face
KIND_TRIPLE = 2  # (2, f, g) + h elsewhere: three planes (made in triple_points.py)


def plane_signs(d: F64, tol: Tolerances) -> tuple[I64, np.ndarray]:
    """Sign of each distance with the tolerance regions of Fig. 18, and which were ambiguous (18c)."""
    a = np.abs(d)
    inside = a <= tol.face - tol.vertex
    outside = a > tol.face + tol.vertex
    ambiguous = ~inside & ~outside
    sign = np.where(a <= tol.face, 0, np.sign(d)).astype(np.int64)  # ambiguous: decided by the centre
    return sign, ambiguous


def face_intervals(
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


def outside_by(q: F64, tri: F64, n: F64) -> F64:
    """How far each point q (k,3), taken in the plane of tri (k,3,3), lies outside it across an edge."""
    return np.maximum(0.0, -inside_by(q, tri, n))


def inside_by(q: F64, tri: F64, n: F64) -> F64:
    """How far each point q (k,3), taken in the plane of tri (k,3,3), lies inside it from its nearest
    edge (negative outside: the farthest it lies beyond an edge)."""
    best = np.full(len(q), np.inf)
    for a, b in ((0, 1), (1, 2), (2, 0)):
        e = tri[:, b] - tri[:, a]
        ln = np.linalg.norm(e, axis=1)
        side = np.einsum("ij,ij->i", np.cross(e, q - tri[:, a]), n) / np.where(ln > 0, ln, 1.0)
        best = np.minimum(best, side)
    return best
