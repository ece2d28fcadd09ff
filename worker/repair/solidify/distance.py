"""Unsigned distance from points to a triangle set: candidates from dense surface samples
(``scipy.spatial.cKDTree``), then the exact point–triangle distance to each candidate.

The nearest sample's triangle is always a candidate, so a result is never more than the
sample spacing ``delta`` above the true distance, and never below it; it is exact whenever
the true nearest triangle owns one of the ``k`` nearest samples (nearly always).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.spatial import cKDTree

# Samples per query point whose triangles are measured exactly.
CANDIDATES = 6
# Query points per chunk: bounds the (chunk, CANDIDATES, 3) temporaries to some tens of MB.
CHUNK = 100_000
# A triangle is cut into at most this many steps per edge; beyond it its samples are sparser
# (the bound above loosens to its edge / this for that triangle only).
MAX_STEPS = 256


def point_triangle_distance(p: np.ndarray, a: np.ndarray, b: np.ndarray, c: np.ndarray) -> np.ndarray:
    """(k,) float64 distance from each point p[i] to the triangle (a[i], b[i], c[i]); all (k, 3).

    Ericson's closest-point regions (vertex, edge, face), in his order of precedence; a
    degenerate triangle falls back to its nearest corner.
    """
    ab, ac, ap = b - a, c - a, p - a
    bp, cp = p - b, p - c
    d1, d2 = _dot(ab, ap), _dot(ac, ap)
    d3, d4 = _dot(ab, bp), _dot(ac, bp)
    d5, d6 = _dot(ab, cp), _dot(ac, cp)
    va, vb, vc = d3 * d6 - d5 * d4, d5 * d2 - d1 * d6, d1 * d4 - d3 * d2
    regions = [
        (d1 <= 0) & (d2 <= 0),
        (d3 >= 0) & (d4 <= d3),
        (vc <= 0) & (d1 >= 0) & (d3 <= 0),
        (d6 >= 0) & (d5 <= d6),
        (vb <= 0) & (d2 >= 0) & (d6 <= 0),
        (va <= 0) & (d4 >= d3) & (d5 >= d6),
    ]
    with np.errstate(divide="ignore", invalid="ignore"):  # a region's parameters are used only inside it
        t_ab = d1 / (d1 - d3)
        t_ac = d2 / (d2 - d6)
        t_bc = (d4 - d3) / ((d4 - d3) + (d5 - d6))
        inv = 1.0 / (va + vb + vc)
        # closest point = a + s·ab + t·ac in every region
        s = np.select(regions, [0.0, 1.0, t_ab, 0.0, 0.0, 1.0 - t_bc], vb * inv)
        t = np.select(regions, [0.0, 0.0, 0.0, 1.0, t_ac, t_bc], vc * inv)
        gap = ap - s[:, None] * ab - t[:, None] * ac
        d = np.sqrt(_dot(gap, gap))
    bad = ~np.isfinite(d)
    if np.any(bad):
        corners = np.stack([_dot(q[bad], q[bad]) for q in (ap, bp, cp)])
        d[bad] = np.sqrt(corners.min(axis=0))
    return d


def _dot(u: np.ndarray, w: np.ndarray) -> np.ndarray:
    return np.einsum("ij,ij->i", u, w)


@dataclass(frozen=True)
class SurfaceDistance:
    """The unsigned distance to a triangle set, ready to query.

    corners : (m, 3, 3) float64 triangle corners; delta : sample spacing (the error bound);
    tree : cKDTree over the samples; owner : (s,) int64 triangle of each sample.
    """

    corners: np.ndarray
    delta: float
    tree: cKDTree
    owner: np.ndarray

    def __call__(self, points: np.ndarray, reach: float = np.inf) -> np.ndarray:
        """(q,) float64 distance from points (q, 3) to the surface; inf beyond ``reach``."""
        points = np.asarray(points, dtype=np.float64).reshape(-1, 3)
        out = np.full(len(points), np.inf)
        for start in range(0, len(points), CHUNK):
            out[start:start + CHUNK] = self._chunk(points[start:start + CHUNK], reach)
        return out

    def _chunk(self, p: np.ndarray, reach: float) -> np.ndarray:
        k = min(CANDIDATES, len(self.owner))
        _, idx = self.tree.query(p, k=k, distance_upper_bound=reach + self.delta)
        idx = np.asarray(idx).reshape(len(p), k)
        found = idx < len(self.owner)
        rows, cols = np.nonzero(found)
        tri = self.owner[idx[rows, cols]]
        c = self.corners[tri]
        d = np.full((len(p), k), np.inf)
        d[rows, cols] = point_triangle_distance(p[rows], c[:, 0], c[:, 1], c[:, 2])
        best = d.min(axis=1)
        best[best > reach] = np.inf
        return best


def surface_distance(vertices: np.ndarray, faces: np.ndarray, delta: float) -> SurfaceDistance:
    """The distance function to the faces (m, 3) int64 over vertices (n, 3) float64, sampled
    at most ``delta`` apart along each triangle (at least its corners and centroid)."""
    corners = np.ascontiguousarray(vertices[faces], dtype=np.float64)
    samples, owner = _samples(corners, delta)
    return SurfaceDistance(corners, float(delta), cKDTree(samples), owner)


def _samples(corners: np.ndarray, delta: float) -> tuple[np.ndarray, np.ndarray]:
    """Barycentric grid points of each triangle, n steps per edge (n = longest edge / delta),
    with the owning triangle of each: one batch per distinct n."""
    edges = np.linalg.norm(corners - np.roll(corners, 1, axis=1), axis=2).max(axis=1)
    steps = np.clip(np.ceil(edges / delta), 1, MAX_STEPS).astype(np.int64)
    points, owners = [corners.mean(axis=1)], [np.arange(len(corners))]
    for n in np.unique(steps):
        tris = np.flatnonzero(steps == n)
        i, j = np.nonzero(np.add.outer(np.arange(n + 1), np.arange(n + 1)) <= n)
        weights = np.stack([n - i - j, i, j], axis=1) / n  # (w, 3)
        points.append(np.einsum("wk,tkd->twd", weights, corners[tris]).reshape(-1, 3))
        owners.append(np.repeat(tris, len(weights)))
    return np.concatenate(points), np.concatenate(owners)


def points_within(points: np.ndarray, tri: np.ndarray, reach: float) -> np.ndarray:
    """(p,) bool: points (p, 3) within reach of some triangle of tri (t, 3, 3): exact distances to
    the triangles whose box comes that near (found through the boxes, ``FaceBoxes``)."""
    from worker.repair.finish.face_boxes import FaceBoxes

    near = np.zeros(len(points), bool)
    if len(tri) == 0 or len(points) == 0:
        return near
    boxes = FaceBoxes(tri.reshape(-1, 3), np.arange(3 * len(tri)).reshape(-1, 3))
    query, face = boxes.near(points - reach, points + reach, 0.0)
    d = point_triangle_distance(points[query], tri[face, 0], tri[face, 1], tri[face, 2])
    near[query[d <= reach]] = True
    return near
