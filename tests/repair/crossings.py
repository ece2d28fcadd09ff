"""Pairs of faces that cross: a separating-axis test of triangles, for the small meshes of the tests.

Faces sharing an edge are not tested; faces sharing one vertex are tested with that corner
pulled a millionth of the way to each one's centroid (they meet there). Touching is not
crossing: a pair is separated when the two projections on one axis are apart or meet
within ``tol``. As meshlib's ``findSelfCollidingTriangles`` counts them.
"""

from __future__ import annotations

import numpy as np
from scipy.spatial import cKDTree


def crossing_pairs(vertices: np.ndarray, faces: np.ndarray, tol: float = 1e-9) -> np.ndarray:
    """(k, 2) int64 pairs i < j of faces sharing no vertex whose triangles intersect by more than tol."""
    t = vertices[faces]
    lo, hi = t.min(axis=1), t.max(axis=1)
    centre, radius = (lo + hi) / 2, np.linalg.norm(hi - lo, axis=1) / 2
    pairs = cKDTree(centre).query_pairs(2 * float(radius.max()) + tol, output_type="ndarray")
    if len(pairs) == 0:
        return np.zeros((0, 2), dtype=np.int64)
    i, j = pairs[:, 0], pairs[:, 1]
    boxes = np.all((lo[i] <= hi[j] + tol) & (lo[j] <= hi[i] + tol), axis=1)
    same = faces[i][:, :, None] == faces[j][:, None, :]  # (k, 3, 3)
    shared = same.sum(axis=(1, 2))
    keep = boxes & (shared <= 1)
    i, j, same = i[keep], j[keep], same[keep]
    a, b = t[i].copy(), t[j].copy()
    for tri, corner in ((a, same.any(axis=2)), (b, same.any(axis=1))):
        pull = tri.mean(axis=1, keepdims=True) - tri
        tri += np.where(corner[:, :, None], 1e-6 * pull, 0.0)
    ea, eb = np.roll(a, -1, axis=1) - a, np.roll(b, -1, axis=1) - b
    na, nb = np.cross(ea[:, 0], ea[:, 1]), np.cross(eb[:, 0], eb[:, 1])
    axes = [na, nb]
    axes += [np.cross(ea[:, p], eb[:, q]) for p in range(3) for q in range(3)]
    axes += [np.cross(na, ea[:, p]) for p in range(3)] + [np.cross(nb, eb[:, p]) for p in range(3)]
    separated = np.zeros(len(i), dtype=bool)
    for ax in axes:
        length = np.linalg.norm(ax, axis=1)
        ok = length > 1e-300
        unit = np.where(ok[:, None], ax / np.where(ok, length, 1.0)[:, None], 0.0)
        pa, pb = np.einsum("kij,kj->ki", a, unit), np.einsum("kij,kj->ki", b, unit)
        gap = np.maximum(pb.min(axis=1) - pa.max(axis=1), pa.min(axis=1) - pb.max(axis=1))
        separated |= ok & (gap >= -tol)
    return np.stack([i[~separated], j[~separated]], axis=1).astype(np.int64)
