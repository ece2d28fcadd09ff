"""Tests on a loop developed into the plane: which chords leave the polygon, point in polygon,
folds of a lifted patch.
"""

from __future__ import annotations

import numpy as np

from worker.repair.geometry import (
    corner_normals,
    orient2d,
)
from worker.repair.holes.surfaces import SurfaceFit


def chords_leaving(uv: np.ndarray, ids: np.ndarray | None = None) -> np.ndarray | None:
    """(n, n) bool: chord (i, k) of the closed polygon uv (n, 2) leaves it or runs along its
    boundary (leaves the interior angle at an end, crosses an edge, passes through a vertex, or
    its midpoint is outside); None if the polygon is not simple (an edge crosses another, or a
    vertex lies on a non-adjacent edge).

    Coincident vertices are allowed when adjacent (a zero-length loop edge) or, with ``ids``
    (n,), when they are one vertex twice (a seam cut to an inner loop, walked both ways).
    """
    n = len(uv)
    scale = float(np.abs(uv - uv.mean(axis=0)).max())
    if scale == 0:
        return None
    eps = 1e-9 * scale
    a_idx, b_idx = np.triu_indices(n, 1)
    same = np.linalg.norm(uv[a_idx] - uv[b_idx], axis=1) <= eps
    is_edge = (b_idx - a_idx == 1) | ((a_idx == 0) & (b_idx == n - 1))
    copies = np.zeros(len(a_idx), dtype=bool) if ids is None else ids[a_idx] == ids[b_idx]
    if (same & ~is_edge & ~copies).any():  # the polygon touches itself
        return None
    if orient2d(uv[:1], uv[1:-1], uv[2:]).sum() < 0:  # the cone test below wants it anticlockwise
        uv = uv * np.array([-1.0, 1.0])
    c, d = uv, np.roll(uv, -1, axis=0)  # edge j runs c[j] → d[j]
    leaving = np.zeros(len(a_idx), dtype=bool)
    step = max(1, 2_000_000 // max(n, 1))
    for s in range(0, len(a_idx), step):
        ia, ib = a_idx[s : s + step], b_idx[s : s + step]
        pa, pb = uv[ia][:, None, :], uv[ib][:, None, :]
        o1, o2 = orient2d(pa, pb, c[None]), orient2d(pa, pb, d[None])
        o3, o4 = orient2d(c[None], d[None], pa), orient2d(c[None], d[None], pb)
        length = np.linalg.norm(pb - pa, axis=2)
        area_eps = eps * np.maximum(length, eps)
        cross = (o1 * o2 < 0) & (o3 * o4 < 0) & (np.abs(o1) > area_eps) & (np.abs(o2) > area_eps)
        j = np.arange(n)[None, :]
        nxt = (j + 1) % n
        cross &= ~((j == ia[:, None]) | (j == ib[:, None]) | (nxt == ia[:, None]) | (nxt == ib[:, None]))
        # a vertex on the chord (other than the chord's own ends)
        t = np.einsum("kjx,kjx->kj", c[None] - pa, pb - pa) / np.maximum(length**2, eps**2)
        on = (np.abs(o1) <= area_eps) & (t > 1e-9) & (t < 1 - 1e-9)
        on &= (j != ia[:, None]) & (j != ib[:, None])
        leaving[s : s + step] = (cross | on).any(axis=1)
    mid = 0.5 * (uv[a_idx] + uv[b_idx])
    leaving |= ~inside(uv, mid)
    leaving |= ~in_cone(uv, a_idx, b_idx, eps) | ~in_cone(uv, b_idx, a_idx, eps) | same
    leaving &= ~is_edge
    # the polygon itself: no edge crosses another
    edge_a, edge_b = np.arange(n), (np.arange(n) + 1) % n
    ea, eb = uv[edge_a][:, None, :], uv[edge_b][:, None, :]
    o1, o2 = orient2d(ea, eb, c[None]), orient2d(ea, eb, d[None])
    o3, o4 = orient2d(c[None], d[None], ea), orient2d(c[None], d[None], eb)
    crossing = (o1 * o2 < 0) & (o3 * o4 < 0)
    if crossing.any():
        return None
    out = np.zeros((n, n), dtype=bool)
    out[a_idx, b_idx] = out[b_idx, a_idx] = leaving
    return out


def in_cone(uv: np.ndarray, at: np.ndarray, to: np.ndarray, eps: float) -> np.ndarray:
    """Whether the chord at → to starts into the interior angle of the anticlockwise polygon at
    ``at`` (O'Rourke, Computational Geometry in C, §1.6); neighbours at the same place as
    ``at`` are skipped."""
    n = len(uv)
    idx = np.arange(n)
    prev, nxt = (idx - 1) % n, (idx + 1) % n
    for _ in range(n):
        stuck = np.linalg.norm(uv[prev] - uv, axis=1) <= eps
        if not stuck.any():
            break
        prev = np.where(stuck, (prev - 1) % n, prev)
    for _ in range(n):
        stuck = np.linalg.norm(uv[nxt] - uv, axis=1) <= eps
        if not stuck.any():
            break
        nxt = np.where(stuck, (nxt + 1) % n, nxt)
    a, b, p, q = uv[at], uv[to], uv[prev[at]], uv[nxt[at]]
    size = np.linalg.norm(b - a, axis=1) * eps
    convex = orient2d(a, q, p) >= 0
    inside_convex = (orient2d(a, b, p) > size) & (orient2d(b, a, q) > size)
    inside_reflex = ~((orient2d(a, b, q) >= -size) & (orient2d(b, a, p) >= -size))
    return np.where(convex, inside_convex, inside_reflex)


def inside(poly: np.ndarray, points: np.ndarray) -> np.ndarray:
    """Even-odd test of points (k, 2) against the closed polygon (n, 2)."""
    (ax, ay), (bx, by) = poly.T[:, None, :], np.roll(poly, -1, axis=0).T[:, None, :]
    x, y = points[:, None, 0], points[:, None, 1]
    straddle = (ay > y) != (by > y)
    with np.errstate(divide="ignore", invalid="ignore"):
        x_cross = ax + (y - ay) * (bx - ax) / (by - ay)
    return (straddle & (x < x_cross)).sum(axis=1) % 2 == 1


def same_side(fit: SurfaceFit, flat: np.ndarray, lifted: np.ndarray, tris: np.ndarray) -> bool:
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
