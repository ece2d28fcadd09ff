"""Which faces' boxes reach a few query boxes: a local broad phase, not all pairs of a mesh.

Faces are binned by size (powers of two); each bin keeps a k-d tree of its box centres, and a
query box meets a face of the bin only if their centres are within (the query's half size +
the bin's largest half size) on every axis (Chebyshev distance). Built once; queries cost
what they return, so checking the faces around a few vertices costs nothing like the mesh.
"""

from __future__ import annotations

from itertools import chain
from typing import TYPE_CHECKING

import numpy as np

from worker.repair.geometry import corner_boxes, row_max3

if TYPE_CHECKING:
    from scipy.spatial import cKDTree

# Below this many (query, face) tests a bin is tested directly rather than through its tree.
DIRECT_TESTS = 1 << 20
# Queries whose reaches into a bin differ by at most this factor are found in one pass of two trees
# (at the largest reach, then each pair checked at its own): no Python list per query.
SPREAD = 2.0


class FaceBoxes:
    """Boxes of the faces (m, 3) of vertices (n, 3); query with ``near``, ``update`` the faces that change."""

    def __init__(self, vertices: np.ndarray, faces: np.ndarray) -> None:
        # scipy.spatial (~0.3-0.5 s of imports) only when some face must be checked, not on a clean mesh
        from scipy.spatial import cKDTree

        lo, hi = corner_boxes(vertices[faces])
        self.lo, self.hi = lo, hi
        centre, half = 0.5 * (lo + hi), 0.5 * (hi - lo)
        size = row_max3(half)
        finest = max(float(size[size > 0].min()) if (size > 0).any() else 1.0, 1e-300)
        level = np.floor(np.log2(np.maximum(size, finest) / finest)).astype(np.int64)
        self._bins: list[tuple[np.ndarray, cKDTree, float]] = []
        for lv in np.unique(level):
            ids = np.flatnonzero(level == lv)
            self._bins.append((ids, cKDTree(centre[ids]), float(size[ids].max())))

    def update(self, vertices: np.ndarray, faces: np.ndarray, ids: np.ndarray) -> None:
        """Faces ids changed shape: their boxes now (the trees keep the old centres: query with a margin)."""
        self.lo[ids], self.hi[ids] = corner_boxes(vertices[faces[ids]])

    def near(self, lo: np.ndarray, hi: np.ndarray, margin: float) -> tuple[np.ndarray, np.ndarray]:
        """(query, face) int64 arrays: the faces whose boxes meet the query boxes [lo, hi] (k, 3), found
        through the boxes as built grown by margin (how far any corner has moved since)."""
        from scipy.spatial import cKDTree

        centre, half = 0.5 * (lo + hi), 0.5 * (hi - lo)
        reach = row_max3(half) + margin
        queries: list[np.ndarray] = []
        found: list[np.ndarray] = []
        query_tree = None
        for ids, tree, size in self._bins:
            if len(ids) * len(lo) <= DIRECT_TESTS:  # few faces (the big ones): every box against every query
                grid = np.ones((len(lo), len(ids)), bool)
                for k in range(3):
                    grid &= (self.lo[ids, k][None] <= hi[:, k, None] + margin)
                    grid &= (self.hi[ids, k][None] >= lo[:, k, None] - margin)
                q, j = np.nonzero(grid)
                queries.append(q)
                found.append(ids[j])
                continue
            radius = reach + size
            if radius.max() <= SPREAD * radius.min():
                if query_tree is None:
                    query_tree = cKDTree(centre)
                q, face = _within(tree, query_tree, radius)
                face = ids[face]
                meet = _meet(self.lo, self.hi, face, lo, hi, q)  # the final test, before the sort
                q, face = q[meet], face[meet]
                order = np.lexsort((face, q))
                queries.append(q[order])
                found.append(face[order])
                continue
            lists = tree.query_ball_point(centre, radius, p=np.inf)
            counts = np.fromiter((len(x) for x in lists), np.int64, len(lists))
            if counts.sum() == 0:
                continue
            queries.append(np.repeat(np.arange(len(lo)), counts))
            found.append(ids[np.fromiter(chain.from_iterable(lists), np.int64, int(counts.sum()))])
        if not queries:
            return np.zeros(0, np.int64), np.zeros(0, np.int64)
        query, face = np.concatenate(queries), np.concatenate(found)
        meet = _meet(self.lo, self.hi, face, lo, hi, query)
        return query[meet], face[meet]


def _meet(face_lo: np.ndarray, face_hi: np.ndarray, face: np.ndarray, lo: np.ndarray, hi: np.ndarray,
          query: np.ndarray) -> np.ndarray:
    """(k,) bool: the box of face meets the query box (closed boxes), pair by pair."""
    meet = np.ones(len(query), bool)
    for k in range(3):
        meet &= (face_lo[face, k] <= hi[query, k]) & (face_hi[face, k] >= lo[query, k])
    return meet


def _within(tree: cKDTree, query_tree: cKDTree, radius: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(query, point) of the tree's points within radius[query] of the query tree's points (Chebyshev),
    in no order: what ``tree.query_ball_point(queries, radius, p=inf)`` finds, from one pass at the
    largest radius, each pair then compared with its own."""
    pairs = tree.sparse_distance_matrix(query_tree, float(radius.max()), p=np.inf, output_type="ndarray")
    j, q = pairs["i"].astype(np.int64), pairs["j"].astype(np.int64)
    a, b = tree.data, query_tree.data
    gap = np.maximum(np.maximum(np.abs(a[j, 0] - b[q, 0]), np.abs(a[j, 1] - b[q, 1])), np.abs(a[j, 2] - b[q, 2]))
    keep = gap <= radius[q]
    return q[keep], j[keep]
