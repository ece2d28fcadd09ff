"""Tests on a loop developed into the plane: which chords leave the polygon, point in polygon,
folds of a lifted patch.
"""

from __future__ import annotations

import numpy as np

from worker.repair.geometry import (
    corner_normals,
    orient2d,
)
from worker.repair.holes.surfaces import Developed


def chords_leaving(uv: np.ndarray, ids: np.ndarray | None = None) -> np.ndarray | None:
    """(n, n) bool: chord (i, k) of the closed polygon uv (n, 2) leaves it or runs along its
    boundary (leaves the interior angle at an end, crosses an edge, passes through a vertex, or
    its midpoint is outside); None if the polygon is not simple (an edge crosses another, or a
    vertex lies on a non-adjacent edge).

    Coincident vertices are allowed when adjacent (a zero-length loop edge) or, with ``ids``
    (n,), when they are one vertex twice (a seam cut to an inner loop, walked both ways).
    """
    simple, leaving = chords_leaving_many(uv[None], None if ids is None else ids[None])
    return leaving[0] if simple[0] else None


def chords_leaving_many(uv: np.ndarray, ids: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """``chords_leaving`` of h polygons of n vertices at once: uv (h, n, 2), ids (h, n) or None
    → simple (h,) bool, leaving (h, n, n) bool (meaningful where simple)."""
    h, n = uv.shape[:2]
    out = np.zeros((h, n, n), dtype=bool)
    scale = np.abs(uv - uv.mean(axis=1, keepdims=True)).max(axis=(1, 2)) if n else np.zeros(h)
    simple = scale > 0
    eps = 1e-9 * scale
    a_idx, b_idx = np.triu_indices(n, 1)
    same = np.linalg.norm(uv[:, a_idx] - uv[:, b_idx], axis=2) <= eps[:, None]
    is_edge = (b_idx - a_idx == 1) | ((a_idx == 0) & (b_idx == n - 1))
    copies = np.zeros((h, len(a_idx)), dtype=bool) if ids is None else ids[:, a_idx] == ids[:, b_idx]
    simple &= ~(same & ~is_edge & ~copies).any(axis=1)  # the polygon touches itself
    rows = np.flatnonzero(simple)
    if len(rows) == 0:
        return simple, out
    uv, eps, same, h = uv[rows], eps[rows], same[rows], len(rows)
    turn = orient2d(uv[:, :1], uv[:, 1:-1], uv[:, 2:]).sum(axis=1) < 0  # the cone test wants anticlockwise
    uv = np.where(turn[:, None, None], uv * np.array([-1.0, 1.0]), uv)
    c, d = uv[:, None], np.roll(uv, -1, axis=1)[:, None]  # edge j runs c[j] → d[j]
    j = np.arange(n)[None, :]
    leaving = np.zeros((h, len(a_idx)), dtype=bool)
    # each vertex against each edge's line once (h, n vertices, n edges): a chord's ends look it up
    side = orient2d(c, d, uv[:, :, None, :])
    step = max(1, 2_000_000 // max(n * h, 1))
    for s in range(0, len(a_idx), step):
        ia, ib = a_idx[s : s + step], b_idx[s : s + step]
        pa, pb = uv[:, ia][:, :, None, :], uv[:, ib][:, :, None, :]
        o1 = orient2d(pa, pb, c)
        o2 = np.roll(o1, -1, axis=2)  # edge j's end d[j] is vertex j + 1
        o3, o4 = side[:, ia], side[:, ib]
        length = np.linalg.norm(pb - pa, axis=3)
        eps_k = eps[:, None, None]
        area_eps = eps_k * np.maximum(length, eps_k)
        cross = (o1 * o2 < 0) & (o3 * o4 < 0) & (np.abs(o1) > area_eps) & (np.abs(o2) > area_eps)
        nxt = (j + 1) % n
        ends = (j == ia[:, None]) | (j == ib[:, None])
        cross &= ~(ends | (nxt == ia[:, None]) | (nxt == ib[:, None]))
        # a vertex on the chord (other than the chord's own ends)
        t = np.einsum("hkjx,hkjx->hkj", c - pa, pb - pa) / np.maximum(length**2, eps_k**2)
        on = (np.abs(o1) <= area_eps) & (t > 1e-9) & (t < 1 - 1e-9) & ~ends
        leaving[:, s : s + step] = (cross | on).any(axis=2)
    mid = 0.5 * (uv[:, a_idx] + uv[:, b_idx])
    leaving |= ~inside(uv, mid)
    leaving |= ~_in_cone(uv, a_idx, b_idx, eps) | ~_in_cone(uv, b_idx, a_idx, eps) | same
    leaving &= ~is_edge
    # the polygon itself: no edge crosses another
    ea, eb = uv[:, :, None, :], np.roll(uv, -1, axis=1)[:, :, None, :]
    o1, o2 = orient2d(ea, eb, c), orient2d(ea, eb, d)
    o3, o4 = orient2d(c, d, ea), orient2d(c, d, eb)
    simple[rows] = ~((o1 * o2 < 0) & (o3 * o4 < 0)).any(axis=(1, 2))
    out[rows[:, None], a_idx, b_idx] = out[rows[:, None], b_idx, a_idx] = leaving
    return simple, out


def _in_cone(uv: np.ndarray, at: np.ndarray, to: np.ndarray, eps: np.ndarray) -> np.ndarray:
    """(h, k) whether each chord at → to starts into the interior angle at ``at`` of each
    anticlockwise polygon uv (h, n, 2) (O'Rourke, Computational Geometry in C, §1.6); neighbours
    at the same place as ``at`` (within eps (h,)) are skipped."""
    h, n = uv.shape[:2]
    idx = np.broadcast_to(np.arange(n), (h, n))
    rows = np.arange(h)[:, None]
    near = eps[:, None]
    prev, nxt = (idx - 1) % n, (idx + 1) % n
    for _ in range(n):
        stuck = np.linalg.norm(uv[rows, prev] - uv, axis=2) <= near
        if not stuck.any():
            break
        prev = np.where(stuck, (prev - 1) % n, prev)
    for _ in range(n):
        stuck = np.linalg.norm(uv[rows, nxt] - uv, axis=2) <= near
        if not stuck.any():
            break
        nxt = np.where(stuck, (nxt + 1) % n, nxt)
    a, b, p, q = uv[:, at], uv[:, to], uv[rows, prev[:, at]], uv[rows, nxt[:, at]]
    size = np.linalg.norm(b - a, axis=2) * near
    convex = orient2d(a, q, p) >= 0
    inside_convex = (orient2d(a, b, p) > size) & (orient2d(b, a, q) > size)
    inside_reflex = ~((orient2d(a, b, q) >= -size) & (orient2d(b, a, p) >= -size))
    return np.where(convex, inside_convex, inside_reflex)


def inside(poly: np.ndarray, points: np.ndarray) -> np.ndarray:
    """Even-odd test of points (..., k, 2) against the closed polygons (..., n, 2) → (..., k)."""
    a, b = poly[..., None, :, :], np.roll(poly, -1, axis=-2)[..., None, :, :]
    ax, ay, bx, by = a[..., 0], a[..., 1], b[..., 0], b[..., 1]
    x, y = points[..., :, None, 0], points[..., :, None, 1]
    straddle = (ay > y) != (by > y)
    with np.errstate(divide="ignore", invalid="ignore"):
        x_cross = ax + (y - ay) * (bx - ax) / (by - ay)
    return (straddle & (x < x_cross)).sum(axis=-1) % 2 == 1


def same_side(fit: Developed, flat: np.ndarray, lifted: np.ndarray, tris: np.ndarray) -> bool:
    """Whether the lifted patch has no fold: every triangle that has area in the developed plane
    faces the same way as there, relative to the surface normal (flat : (N, 3) with z = 0)."""
    t2 = flat[tris][:, :, :2]
    area2 = orient2d(t2[:, 0], t2[:, 1], t2[:, 2])
    t3 = lifted[tris]
    n3 = corner_normals(t3)
    facing = np.einsum("ij,ij->i", n3, fit.normals(t3.mean(axis=1)))
    real = np.abs(area2) > 1e-9 * max(float(np.abs(area2).max(initial=0.0)), 1e-300)
    if not real.any():
        return False
    s2, s3 = np.sign(area2[real]), np.sign(facing[real])
    return bool((s2 == s2[0]).all() and (s3 == s3[0]).all())
