"""Move apart distinct vertices that would land on the same float32 point.

Splitting non-manifold edges and pinch vertices (two cubes touching along an edge, a
bow-tie) gives each side its own copy of the shared vertices. Written to STL, copies
with bit-identical coordinates become one vertex again for any reader, and the edge is
non-manifold once more. So each copy is pushed a tiny distance into its own fan of faces
(towards the centroid of the faces that use it), which separates copies on two touching
solids and copies at a pinch of one surface alike: far below any print tolerance, far
above float32 resolution.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

# the push: this fraction of the bounding-box diagonal, and at least this many float32 ulps
PUSH_DIAGONAL_FRACTION = 1e-6
PUSH_MIN_ULPS = 32


@dataclass(frozen=True)
class SeparateResult:
    """vertices : (n, 3) float64 with coincident copies pushed apart; faces unchanged."""

    vertices: np.ndarray
    moved: int
    distance: float


def separate_coincident_vertices(vertices: np.ndarray, faces: np.ndarray) -> SeparateResult:
    """Push apart referenced vertices whose float32 coordinates coincide.

    vertices : (n, 3) float64; faces : (m, 3) int64 (closed, outward-oriented shells).
    """
    used = np.unique(faces)
    if len(used) == 0:
        return SeparateResult(vertices, 0, 0.0)
    rounded = vertices[used].astype(np.float32)
    _, inverse, counts = np.unique(rounded, axis=0, return_inverse=True, return_counts=True)
    twins = used[counts[inverse.ravel()] > 1]
    if len(twins) == 0:
        return SeparateResult(vertices, 0, 0.0)

    diag = float(np.linalg.norm(vertices[used].max(axis=0) - vertices[used].min(axis=0)))
    magnitude = float(np.abs(vertices[used]).max())
    ulp = float(np.spacing(np.float32(max(magnitude, 1e-30))))
    distance = max(PUSH_DIAGONAL_FRACTION * diag, PUSH_MIN_ULPS * ulp)

    centroid = vertices[faces].mean(axis=1)
    pull = np.zeros_like(vertices)
    for k in range(3):
        np.add.at(pull, faces[:, k], centroid - vertices[faces[:, k]])
    d = pull[twins]
    length = np.linalg.norm(d, axis=1, keepdims=True)
    into_fan = np.divide(d, length, out=np.zeros_like(d), where=length > 0)
    out = vertices.copy()
    out[twins] += distance * into_fan
    return SeparateResult(out, int(len(twins)), distance)
