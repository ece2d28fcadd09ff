"""Geometry helpers the stages share: triangle areas, normals and volumes, loop lengths,
integer edge keys and vectorized ranges (one home, as trimesh keeps ``triangles.py`` and
``grouping.py``).

Each function does the same floating-point operations in the same order as the code it
replaced, so every stage's output is bit for bit what it was.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

# ---------------------------------------------------------------- triangles


def corner_normals(corners: np.ndarray) -> np.ndarray:
    """Unnormalized normals (b − a) × (c − a) of triangles given by their corners.

    corners : (..., 3, 3) float64, corner k at [..., k, :]
    returns : (..., 3) float64, twice the vector area
    """
    return np.cross(corners[..., 1, :] - corners[..., 0, :], corners[..., 2, :] - corners[..., 0, :])


def corner_areas(corners: np.ndarray) -> np.ndarray:
    """Areas of triangles given by their corners: (..., 3, 3) float64 → (...,) float64."""
    return 0.5 * np.linalg.norm(corner_normals(corners), axis=-1)


def corner_boxes(corners: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(lo, hi), each (m, 3) float64: the bounding boxes of triangles given by their corners (m, 3, 3),
    ``corners.min(axis=1)`` and ``corners.max(axis=1)`` taken corner against corner (the same values,
    a third of the reduction's time over its axis of three)."""
    a, b, c = corners[:, 0], corners[:, 1], corners[:, 2]
    return np.minimum(np.minimum(a, b), c), np.maximum(np.maximum(a, b), c)


def row_max3(x: np.ndarray) -> np.ndarray:
    """(m,) ``x.max(axis=1)`` of x (m, 3), column against column (the same values, several times faster)."""
    return np.maximum(np.maximum(x[:, 0], x[:, 1]), x[:, 2])


def norm3(x: np.ndarray) -> np.ndarray:
    """(...) ``np.linalg.norm(x, axis=-1)`` of x (..., 3): the same squares summed in the same order,
    (x0² + x1²) + x2², column by column (a third of the time: no reduction over an axis of three)."""
    a, b, c = x[..., 0], x[..., 1], x[..., 2]
    return np.sqrt(a * a + b * b + c * c)


def pair_distances(points: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """(k,) ``np.linalg.norm(points[a] - points[b], axis=1)`` for points (n, 3), a, b (k,) int: the
    same sums in the same order, column by column (3× less CPU on millions of pairs: no (k, 3)
    gathers, no reduction over an axis of three)."""
    d = [points[a, c] - points[b, c] for c in range(3)]
    return np.sqrt(d[0] * d[0] + d[1] * d[1] + d[2] * d[2])


def triangle_areas(vertices: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """(m,) float64 area of each face; vertices (n, 3) float64, faces (m, 3) int64."""
    a, b, c = (vertices[faces[:, k]] for k in range(3))
    return 0.5 * np.linalg.norm(np.cross(b - a, c - a), axis=1)


# Faces per block of the per-face formulas below: their dozen temporaries stay in cache (≈ 2 MB)
# instead of streaming through memory; 2.5× less CPU at 1M faces, and only the per-face results
# are whole-mesh arrays. Elementwise, so every value is the one the whole-array code gives.
FACE_BLOCK = 1 << 14


def face_blocks(m: int) -> range:
    """Starts of the ``FACE_BLOCK``-face blocks of m faces: ``faces[s : s + FACE_BLOCK]``."""
    return range(0, m, FACE_BLOCK)


def triangle_volumes_areas(vertices: np.ndarray, faces: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(6 × signed volume a·(b×c), area) of each face, (m,) float64 each, column by column
    (a third of the time of row-wise ``np.cross`` on (m, 3) gathers), block by block."""
    columns = np.ascontiguousarray(np.asarray(vertices, dtype=np.float64).T)
    faces = np.asarray(faces).reshape(-1, 3)
    six, area = np.empty(len(faces)), np.empty(len(faces))
    for s in face_blocks(len(faces)):
        block = slice(s, s + FACE_BLOCK)
        six[block], area[block] = _volumes_areas(columns, faces[block])
    return six, area


def _volumes_areas(columns: np.ndarray, faces: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    (ax, ay, az), (bx, by, bz), (cx, cy, cz) = (
        [np.take(columns[j], faces[:, k]) for j in range(3)] for k in range(3)
    )
    six = ax * (by * cz - bz * cy) + ay * (bz * cx - bx * cz) + az * (bx * cy - by * cx)
    ux, uy, uz = bx - ax, by - ay, bz - az
    wx, wy, wz = cx - ax, cy - ay, cz - az
    nx, ny, nz = uy * wz - uz * wy, uz * wx - ux * wz, ux * wy - uy * wx
    return six, 0.5 * np.sqrt(nx * nx + ny * ny + nz * nz)


def six_volumes_rowwise(vertices: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """(m,) float64 a·(b×c) of each face, row-wise (``einsum`` of ``np.cross``) as mesh readers
    sum it; rounds differently from ``triangle_volumes_areas``."""
    a, b, c = (vertices[faces[:, k]] for k in range(3))
    return np.asarray(np.einsum("ij,ij->i", a, np.cross(b, c)))


def signed_volume_and_area(vertices: np.ndarray, faces: np.ndarray) -> tuple[float, float]:
    """(signed volume Σ a·(b×c) / 6, surface area) of a mesh in float64, column by column.

    Same operations in the same order as ``np.cross`` / ``einsum`` / ``norm`` on rows, so the
    numbers agree bit for bit with a row-wise scorer, at a fraction of the cost. The per-face
    terms are computed block by block (``FACE_BLOCK``) and summed whole, as before.
    """
    six, area = six_volumes_and_areas(vertices, faces)
    return mesh_volume_and_area(six, area)


def six_volumes_and_areas(vertices: np.ndarray, faces: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The per-face terms of ``signed_volume_and_area``: (a·(b×c), area) of each face, (m,) each."""
    f = faces.reshape(-1, 3)
    rows = vertices.reshape(-1, 3)
    cols = np.ascontiguousarray(rows.T)
    # a·(b×c) is float64 (b×c is stored in float64), the area in the coordinates' own precision
    six, area = np.empty(len(f)), np.empty(len(f), np.result_type(cols.dtype, 0.5))
    for s in face_blocks(len(f)):
        block = slice(s, s + FACE_BLOCK)
        six[block], area[block] = _six_volume_and_area(rows, cols, f[block])
    return six, area


def mesh_volume_and_area(six: np.ndarray, area: np.ndarray) -> tuple[float, float]:
    """``signed_volume_and_area`` from its per-face terms (``six_volumes_and_areas``)."""
    return float(six.sum() / 6.0), float(area.sum())


@dataclass(frozen=True)
class MeshMeasures:
    """``signed_volume_and_area(vertices, faces)``, kept with the arrays it was computed on, so a later
    stage given the same mesh takes it instead of a second pass over the faces."""

    vertices: np.ndarray
    faces: np.ndarray
    volume: float
    area: float

    def of(self, vertices: np.ndarray, faces: np.ndarray) -> bool:
        """Are these the measures of exactly this mesh (the same numbers, bit for bit)?"""
        same = vertices.shape == self.vertices.shape and faces.shape == self.faces.shape
        same = same and vertices.dtype == self.vertices.dtype == np.float64
        return same and (faces is self.faces or np.array_equal(faces, self.faces)) and (
            vertices is self.vertices or np.array_equal(vertices.view(np.uint64), self.vertices.view(np.uint64)))


def _six_volume_and_area(rows: np.ndarray, cols: np.ndarray, f: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Per face: a·(b×c) (``einsum`` of rows) and the area (column by column)."""
    a = [np.take(cols[j], f[:, 0]) for j in range(3)]
    b = [np.take(cols[j], f[:, 1]) for j in range(3)]
    c = [np.take(cols[j], f[:, 2]) for j in range(3)]
    bxc = np.empty((len(f), 3))
    for j, col in enumerate(cross_columns(b, c)):
        bxc[:, j] = col
    six = np.einsum("ij,ij->i", np.take(rows, f[:, 0], axis=0), bxc)
    ab = [b[j] - a[j] for j in range(3)]
    ac = [c[j] - a[j] for j in range(3)]
    n = cross_columns(ab, ac)
    return six, 0.5 * np.sqrt(n[0] * n[0] + n[1] * n[1] + n[2] * n[2])


def cross_columns(p: list[np.ndarray], q: list[np.ndarray]) -> list[np.ndarray]:
    """p × q for vectors stored as three coordinate columns (x, y, z), each (k,) float64."""
    return [p[1] * q[2] - p[2] * q[1], p[2] * q[0] - p[0] * q[2], p[0] * q[1] - p[1] * q[0]]


def cross_rows(u: np.ndarray, v: np.ndarray) -> np.ndarray:
    """u × v for (k, 3) float64 rows, by coordinate (faster than ``np.cross`` on small k)."""
    return np.stack(
        [
            u[:, 1] * v[:, 2] - u[:, 2] * v[:, 1],
            u[:, 2] * v[:, 0] - u[:, 0] * v[:, 2],
            u[:, 0] * v[:, 1] - u[:, 1] * v[:, 0],
        ],
        axis=1,
    )


def loop_edge_lengths(points: np.ndarray) -> np.ndarray:
    """Edge lengths of closed polylines: points (..., k, d) → (..., k), edge i from point i to i + 1 (mod k)."""
    return np.asarray(np.linalg.norm(np.roll(points, -1, axis=-2) - points, axis=-1))


def loop_perimeters(points: np.ndarray) -> np.ndarray:
    """Length of closed polylines: points (..., k, 3) float64 → (...,) float64 (edge k−1 → 0 included)."""
    return np.asarray(loop_edge_lengths(points).sum(axis=-1))


def orient2d(p: np.ndarray, q: np.ndarray, r: np.ndarray) -> np.ndarray:
    """Twice the signed area of (p, q, r) over the last axis (2-D points, broadcast)."""
    u, w = q - p, r - p
    return u[..., 0] * w[..., 1] - u[..., 1] * w[..., 0]


# ---------------------------------------------------------------- integer keys


def edge_keys(a: np.ndarray, b: np.ndarray, n: int | np.integer) -> np.ndarray:
    """Undirected edge keys ``min(a, b)·n + max(a, b)`` (int64, same shape as a and b); n > every id."""
    return np.minimum(a, b) * n + np.maximum(a, b)


def directed_edge_keys(a: np.ndarray, b: np.ndarray, n: int | np.integer) -> np.ndarray:
    """Directed edge keys ``a·n + b`` (int64, same shape as a and b); n > every id."""
    return a * n + b


def edge_key_ends(keys: np.ndarray, n: int | np.integer) -> np.ndarray:
    """(k, 2) int64 ends (key // n, key % n) of edge keys (k,): the inverse of the keys above."""
    ends = np.empty((len(keys), 2), dtype=np.int64)
    np.divmod(keys, n, out=(ends[:, 0], ends[:, 1]))  # straight into the columns: no stacked copy
    return ends


def ranges(starts: np.ndarray, stops: np.ndarray) -> np.ndarray:
    """Concatenation of arange(s, t) for each pair (vectorized): (Σ (t − s),) int64."""
    counts = stops - starts
    total = int(counts.sum())
    if total == 0:
        return np.empty(0, dtype=np.int64)
    offsets = np.repeat(starts - np.cumsum(counts) + counts, counts)
    return np.arange(total) + offsets


def ranges_from_zero(lengths: np.ndarray) -> np.ndarray:
    """[0 … l0−1, 0 … l1−1, …] for lengths (k,) int64: ``ranges(0, lengths)``."""
    return ranges(np.zeros_like(lengths), lengths)
