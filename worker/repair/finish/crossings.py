"""Do two faces of a mesh cross? Orientation tests on the triangles, aware of the corners they share.

Faces sharing no vertex intersect when an edge of one meets the other; faces sharing one vertex
when the edge opposite it in one meets the other (away from that corner their planes meet only
along a line through it); faces sharing an edge only when they fold onto each other in one plane.
A coplanar pair is tested in the plane. ``touching`` decides whether contact counts: it does
when checking a mesh as it will be stored (the stricter side of the scorer's meshlib test), it
does not when asking whether a pair already crossed before rounding.
"""

from __future__ import annotations

import numpy as np

# An orientation (a signed volume or area) below this fraction of the product of its edge
# lengths is zero: float64 round-off of a 3x3 determinant is ~1e-15 of it, so what lies
# under 1e-13 is degenerate to the precision of the data.
ORIENT_SLACK = 1e-13


def faces_cross(vertices: np.ndarray, faces: np.ndarray, pairs: np.ndarray, *, touching: bool) -> np.ndarray:
    """(k,) bool: the faces of each pair (k, 2) cross (or touch, when ``touching``) away from their shared corners.

    vertices : (n, 3) float64; faces : (m, 3) int64. Pairs sharing all three corners are not tested.
    """
    out = np.zeros(len(pairs), bool)
    if len(pairs) == 0:
        return out
    fa, fb = faces[pairs[:, 0]], faces[pairs[:, 1]]
    same = fa[:, :, None] == fb[:, None, :]  # (k, 3, 3): corner i of a is corner j of b
    shared = same.any(axis=2).sum(axis=1)
    a, b = vertices[fa], vertices[fb]
    # no corner shared: every edge is tested; one shared: the edges opposite it, edge (i+1, i+2) for corner i
    rows = np.flatnonzero(shared <= 1)
    if len(rows):
        one = (shared[rows] == 1)[:, None]
        edges_a = np.where(one, np.roll(same[rows].any(axis=2), 1, axis=1), True)
        edges_b = np.where(one, np.roll(same[rows].any(axis=1), 1, axis=1), True)
        out[rows] = _edges_meet(a[rows], b[rows], edges_a, edges_b, touching)
    s2 = np.flatnonzero(shared == 2)
    if len(s2):
        out[s2] = _folded(a[s2], b[s2], ~same[s2].any(axis=2), ~same[s2].any(axis=1), touching)
    return out


def _orient3(a: np.ndarray, b: np.ndarray, c: np.ndarray, d: np.ndarray) -> np.ndarray:
    """(k,) int8 sign of the volume (b-a, c-a, d-a), 0 within ORIENT_SLACK."""
    u, v, w = b - a, c - a, d - a
    cx = u[:, 1] * v[:, 2] - u[:, 2] * v[:, 1]
    cy = u[:, 2] * v[:, 0] - u[:, 0] * v[:, 2]
    cz = u[:, 0] * v[:, 1] - u[:, 1] * v[:, 0]
    det = cx * w[:, 0] + cy * w[:, 1] + cz * w[:, 2]
    bound = ORIENT_SLACK * np.sqrt((u * u).sum(axis=1) * (v * v).sum(axis=1) * (w * w).sum(axis=1))
    return (np.sign(det) * (np.abs(det) > bound)).astype(np.int8)


def _sides(p: np.ndarray, t: np.ndarray) -> np.ndarray:
    """(k, 3) int8 side of each corner of p (k, 3, 3) of the plane of t: ``_orient3(t0, t1, t2, p_i)``
    with the plane's normal computed once."""
    u, v = t[:, 1] - t[:, 0], t[:, 2] - t[:, 0]
    normal = np.stack([u[:, 1] * v[:, 2] - u[:, 2] * v[:, 1], u[:, 2] * v[:, 0] - u[:, 0] * v[:, 2],
                       u[:, 0] * v[:, 1] - u[:, 1] * v[:, 0]], axis=1)
    w = p - t[:, :1]
    det = np.einsum("kj,kij->ki", normal, w)
    scale = ORIENT_SLACK * np.sqrt((u * u).sum(axis=1) * (v * v).sum(axis=1))
    bound = scale[:, None] * np.sqrt(np.einsum("kij,kij->ki", w, w))
    return (np.sign(det) * (np.abs(det) > bound)).astype(np.int8)


def _orient2(a: np.ndarray, b: np.ndarray, c: np.ndarray) -> np.ndarray:
    """(k,) int8 sign of the area (b-a, c-a) of 2D points, 0 within ORIENT_SLACK."""
    u, v = b - a, c - a
    det = u[:, 0] * v[:, 1] - u[:, 1] * v[:, 0]
    bound = ORIENT_SLACK * np.sqrt((u * u).sum(axis=1) * (v * v).sum(axis=1))
    return (np.sign(det) * (np.abs(det) > bound)).astype(np.int8)


def _edges_meet(a: np.ndarray, b: np.ndarray, edges_a: np.ndarray, edges_b: np.ndarray, touching: bool) -> np.ndarray:
    """Some edge i (from corner i to i+1) of a with edges_a[:, i] meets triangle b, or one of b's meets a."""
    k = len(a)
    hit = np.zeros(k, bool)
    if k == 0:
        return hit
    side_a, side_b = _sides(a, b), _sides(b, a)
    # the ends of the edges tested all strictly on one side of the other's plane: that face
    # meets the plane at most in the corners shared, so the pair does not meet (most pairs stop here)
    apart = _one_side(side_a, edges_a) | _one_side(side_b, edges_b)
    flat = ((side_a == 0).all(axis=1) | (side_b == 0).all(axis=1)) & ~apart
    # every edge to test at once: (row, triangle, edge) stacked
    test = ~flat & ~apart
    rows, edge = np.nonzero(np.concatenate([edges_a & test[:, None], edges_b & test[:, None]], axis=1))
    if len(rows):
        first = edge < 3
        i = edge % 3
        j = (i + 1) % 3
        tri = np.where(first[:, None, None], a[rows], b[rows])
        other = np.where(first[:, None, None], b[rows], a[rows])
        side = np.where(first[:, None], side_a[rows], side_b[rows])
        n = np.arange(len(rows))
        met = _segment_pierces(tri[n, i], tri[n, j], other, side[n, i], side[n, j], touching)
        hit[rows[met]] = True
    rows = np.flatnonzero(flat & ~hit)
    if touching and len(rows):
        hit[rows] = _coplanar_edges_meet(a[rows], b[rows], edges_a[rows], edges_b[rows])
    return hit


def _one_side(side: np.ndarray, edges: np.ndarray) -> np.ndarray:
    """(k,) the ends of the edges used (edge i: corners i, i+1) are all strictly on one side."""
    ends = edges | np.roll(edges, 1, axis=1)
    return ((side > 0) | ~ends).all(axis=1) | ((side < 0) | ~ends).all(axis=1)


def _segment_pierces(p: np.ndarray, q: np.ndarray, t: np.ndarray, sp: np.ndarray, sq: np.ndarray,
                     touching: bool) -> np.ndarray:
    """Segment pq, whose ends lie on sides sp, sq of triangle t's plane, meets t (its interior unless touching)."""
    o = np.stack([_orient3(p, q, t[:, i], t[:, (i + 1) % 3]) for i in range(3)], axis=1)
    if touching:
        crosses = (sp.astype(np.int16) * sq <= 0) & ((sp != 0) | (sq != 0))
        inside = ((o >= 0).all(axis=1) | (o <= 0).all(axis=1)) & (o != 0).any(axis=1)
    else:
        crosses = sp.astype(np.int16) * sq < 0
        inside = (o > 0).all(axis=1) | (o < 0).all(axis=1)
    return crosses & inside


def _plane_axes(a: np.ndarray, b: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(k, 3, 2) both triangles projected on the plane most nearly their common one."""
    na = np.cross(a[:, 1] - a[:, 0], a[:, 2] - a[:, 0])
    nb = np.cross(b[:, 1] - b[:, 0], b[:, 2] - b[:, 0])
    n = np.where((np.abs(na).sum(axis=1) >= np.abs(nb).sum(axis=1))[:, None], na, nb)
    drop = np.abs(n).argmax(axis=1)
    keep = np.array([[1, 2], [0, 2], [0, 1]])[drop]  # (k, 2)
    rows = np.arange(len(a))[:, None, None]
    return a[rows, np.arange(3)[None, :, None], keep[:, None, :]], b[rows, np.arange(3)[None, :, None], keep[:, None, :]]


def _coplanar_edges_meet(a: np.ndarray, b: np.ndarray, edges_a: np.ndarray, edges_b: np.ndarray) -> np.ndarray:
    """In their common plane: an edge of a with edges_a meets the closed triangle b, or one of b's meets a."""
    a2, b2 = _plane_axes(a, b)
    hit = np.zeros(len(a), bool)
    for tri, other, use in ((a2, b2, edges_a), (b2, a2, edges_b)):
        for i in range(3):
            rows = np.flatnonzero(use[:, i] & ~hit)
            if len(rows):
                hit[rows] = _segment_meets_triangle_2d(tri[rows, i], tri[rows, (i + 1) % 3], other[rows])
    return hit


def _segment_meets_triangle_2d(p: np.ndarray, q: np.ndarray, t: np.ndarray) -> np.ndarray:
    """2D segment pq meets the closed triangle t (an end inside, or an edge met)."""
    hit = _inside_2d(p, t) | _inside_2d(q, t)
    for i in range(3):
        hit |= _segments_meet_2d(p, q, t[:, i], t[:, (i + 1) % 3])
    return hit


def _inside_2d(p: np.ndarray, t: np.ndarray) -> np.ndarray:
    o = np.stack([_orient2(t[:, i], t[:, (i + 1) % 3], p) for i in range(3)], axis=1)
    return ((o >= 0).all(axis=1) | (o <= 0).all(axis=1)) & (o != 0).any(axis=1)


def _segments_meet_2d(p: np.ndarray, q: np.ndarray, r: np.ndarray, s: np.ndarray) -> np.ndarray:
    """Closed 2D segments pq and rs share a point (collinear overlap included)."""
    o1, o2 = _orient2(p, q, r), _orient2(p, q, s)
    o3, o4 = _orient2(r, s, p), _orient2(r, s, q)
    proper = (o1.astype(np.int16) * o2 <= 0) & (o3.astype(np.int16) * o4 <= 0)
    collinear = (o1 == 0) & (o2 == 0)
    lo1, hi1 = np.minimum(p, q), np.maximum(p, q)
    lo2, hi2 = np.minimum(r, s), np.maximum(r, s)
    overlap = ((lo1 <= hi2) & (lo2 <= hi1)).all(axis=1)
    return np.where(collinear, overlap, proper)


def _folded(a: np.ndarray, b: np.ndarray, apex_a: np.ndarray, apex_b: np.ndarray, touching: bool) -> np.ndarray:
    """Faces sharing an edge overlap: in one plane, their third corners on one side of the edge."""
    rows = np.arange(len(a))
    pa, pb = a[rows, apex_a.argmax(axis=1)], b[rows, apex_b.argmax(axis=1)]
    ia = apex_a.argmax(axis=1)
    u, v = a[rows, (ia + 1) % 3], a[rows, (ia + 2) % 3]
    flat = _orient3(u, v, pa, pb) == 0
    if not touching or not flat.any():
        return np.zeros(len(a), bool)
    a2, b2 = _plane_axes(np.stack([u, v, pa], axis=1), np.stack([u, v, pb], axis=1))
    sa = _orient2(a2[:, 0], a2[:, 1], a2[:, 2])
    sb = _orient2(b2[:, 0], b2[:, 1], b2[:, 2])
    return flat & (sa.astype(np.int16) * sb >= 0)


def pair_crosses_placed(local: np.ndarray, placed: np.ndarray, *, touching: bool) -> np.ndarray:
    """(k,) bool: the two faces local (2, 3), indices into c corners, cross (``faces_cross``) with their
    corners at placed (k, c, 3): one placement per row, every row at once."""
    k, c = placed.shape[:2]
    copies = local[None] + c * np.arange(k)[:, None, None]
    return faces_cross(placed.reshape(-1, 3), copies.reshape(-1, 3), np.arange(2 * k).reshape(k, 2),
                       touching=touching)
