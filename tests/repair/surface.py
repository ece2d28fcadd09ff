"""Distance from points to a triangle mesh's surface, for the tests (no rtree needed).

For each point, the exact point-triangle distance over its candidate faces: the faces with
the ``k`` nearest centroids and every face around its ``k_vertices`` nearest vertices. A
face that is missed can only make the distance come out larger, never smaller.
"""

from __future__ import annotations

import numpy as np
from scipy.spatial import cKDTree


def point_surface_distance(points: np.ndarray, vertices: np.ndarray, faces: np.ndarray, k: int = 24,
                           k_vertices: int = 4) -> np.ndarray:
    """(p,) float64 distance of each point (p, 3) to the surface of faces (m, 3) over vertices (n, 3)."""
    t = vertices[faces]
    k = min(k, len(faces))
    by_centre = cKDTree(t.mean(axis=1)).query(points, k=k)[1].reshape(len(points), -1)
    near_v = cKDTree(vertices).query(points, k=min(k_vertices, len(vertices)))[1].reshape(len(points), -1)
    corner = np.argsort(faces.ravel(), kind="stable")
    start = np.searchsorted(faces.ravel()[corner], np.arange(len(vertices) + 1))
    fan = np.arange(int(np.diff(start).max()))  # the faces around a vertex, repeated to the widest fan
    around = corner[np.minimum(start[near_v][..., None] + fan, start[near_v + 1][..., None] - 1)] // 3
    cand = np.concatenate([by_centre, around.reshape(len(points), -1)], axis=1)
    step = max(1, 2_000_000 // (9 * cand.shape[1]))  # a few tens of MB per block
    return np.concatenate([_triangle_distance(points[i:i + step], t[cand[i:i + step]]).min(axis=1)
                           for i in range(0, len(points), step)])


def _triangle_distance(p: np.ndarray, tri: np.ndarray) -> np.ndarray:
    """(p, c) distance of point p[i] to each of its c triangles tri[i] (c, 3, 3) (Ericson §5.1.5)."""
    p = p[:, None, :]
    a, b, c = tri[..., 0, :], tri[..., 1, :], tri[..., 2, :]
    ab, ac, ap = b - a, c - a, p - a
    d1, d2 = (ab * ap).sum(-1), (ac * ap).sum(-1)
    bp, cp = p - b, p - c
    d3, d4 = (ab * bp).sum(-1), (ac * bp).sum(-1)
    d5, d6 = (ab * cp).sum(-1), (ac * cp).sum(-1)
    va, vb, vc = d3 * d6 - d5 * d4, d5 * d2 - d1 * d6, d1 * d4 - d3 * d2
    denom = va + vb + vc
    with np.errstate(divide="ignore", invalid="ignore"):
        v = np.where(denom != 0, vb / denom, 0.0)
        w = np.where(denom != 0, vc / denom, 0.0)
        q = a + v[..., None] * ab + w[..., None] * ac  # inside the face
        tab = np.clip(d1 / np.where((ab * ab).sum(-1) > 0, (ab * ab).sum(-1), 1), 0, 1)
        tac = np.clip(d2 / np.where((ac * ac).sum(-1) > 0, (ac * ac).sum(-1), 1), 0, 1)
        bc = c - b
        tbc = np.clip(((p - b) * bc).sum(-1) / np.where((bc * bc).sum(-1) > 0, (bc * bc).sum(-1), 1), 0, 1)
    inside = (va >= 0) & (vb >= 0) & (vc >= 0) & (denom > 0)
    edges = np.stack([a + tab[..., None] * ab, a + tac[..., None] * ac, b + tbc[..., None] * bc], axis=-2)
    d_edge = np.linalg.norm(p[..., None, :] - edges, axis=-1).min(axis=-1)
    d_in = np.linalg.norm(p - q, axis=-1)
    return np.where(inside, np.minimum(d_in, d_edge), d_edge)
