"""Repeated geometry of the intersection engine: planes, areas, edge keys, shells, winding numbers."""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray
from scipy.sparse import csr_matrix
from scipy.sparse.csgraph import connected_components

from worker.repair.geometry import norm3

F64 = NDArray[np.float64]
I64 = NDArray[np.int64]
B = NDArray[np.bool_]


def face_planes(vertices: F64, faces: I64) -> tuple[F64, F64, F64]:
    """Unit normals (m,3), plane offsets (m,) with n·x = d, and doubled areas (m,) of the faces."""
    tri = vertices[faces]
    cross = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    norm = norm3(cross)
    normals = cross / np.where(norm > 0, norm, 1.0)[:, None]
    # offset from the centroid: the mean of the three vertex distances (Newell's choice for a triangle);
    # the centroid summed as tri.mean(axis=1) sums it, ((a + b) + c) / 3, column by column
    offsets = np.einsum("ij,ij->i", normals, (tri[:, 0] + tri[:, 1] + tri[:, 2]) / 3)
    return normals, offsets, norm


def edge_table(faces: I64) -> tuple[I64, I64]:
    """Undirected edges (e,2) sorted per row, and face_edges (m,3): edge k of a face runs corner k -> k+1."""
    a = faces.ravel()
    b = faces[:, [1, 2, 0]].ravel()
    lo, hi = np.minimum(a, b), np.maximum(a, b)
    base = int(hi.max()) + 1 if len(hi) else 1
    keys, inverse = np.unique(lo * base + hi, return_inverse=True)  # 1-D keys: far faster than axis=0
    edges = np.column_stack([keys // base, keys % base])
    return edges.astype(np.int64), inverse.reshape(-1, 3).astype(np.int64)


def face_components(faces: I64, n_vertices: int) -> tuple[int, I64]:
    """Connected components of faces through shared vertices: (count, label per face)."""
    m = len(faces)
    if m == 0:
        return 0, np.zeros(0, np.int64)
    # faces x vertices bipartite graph: label the faces by the components of the combined graph, its
    # edges from each face to its corners only (undirected components need no reverse edges), in CSR
    n = m + n_vertices
    indptr = np.concatenate([np.arange(0, 3 * m + 1, 3), np.full(n_vertices, 3 * m)])
    graph = csr_matrix((np.ones(3 * m, np.int8), faces.ravel() + m, indptr), shape=(n, n))
    _, labels = connected_components(graph, directed=False)
    return compact_labels(labels[:m])


def compact_labels(labels: I64) -> tuple[int, I64]:
    """(count, labels renumbered 0..count-1 in the order of their values): as they are when every
    value up to the largest occurs (components numbered by their first node), else np.unique's."""
    present = np.bincount(labels)
    if present.all():
        return len(present), labels.astype(np.int64)
    _, compact = np.unique(labels, return_inverse=True)
    return int(compact.max()) + 1, compact.astype(np.int64)


def solid_angles(points: F64, tri: F64) -> F64:
    """Solid angle (p,t) of each triangle tri (t,3,3) seen from each point (p,3), Van Oosterom & Strackee."""
    a = tri[None, :, 0, :] - points[:, None, :]
    b = tri[None, :, 1, :] - points[:, None, :]
    c = tri[None, :, 2, :] - points[:, None, :]
    la, lb, lc = norm3(a), norm3(b), norm3(c)
    det = np.einsum("ptk,ptk->pt", a, np.cross(b, c))
    den = (la * lb * lc + np.einsum("ptk,ptk->pt", a, b) * lc + np.einsum("ptk,ptk->pt", a, c) * lb
           + np.einsum("ptk,ptk->pt", b, c) * la)
    return 2.0 * np.arctan2(det, den)


def winding_numbers(points: F64, tri: F64) -> F64:
    """Generalized winding number (p,) of the triangles tri (t,3,3) at each point, by exact solid
    angles, the points in blocks of at most ~1M point-triangle pairs (bounds memory)."""
    out = np.zeros(len(points))
    block = max(1, 1_000_000 // max(len(tri), 1))
    for i in range(0, len(points), block):
        out[i:i + block] = solid_angles(points[i:i + block], tri).sum(axis=1) / (4 * np.pi)
    return out


def signed_volume(vertices: F64, faces: I64) -> float:
    tri = vertices[faces]
    return float(np.einsum("ij,ij->i", tri[:, 0], np.cross(tri[:, 1], tri[:, 2])).sum() / 6.0)


def expand_ranges(starts: I64, counts: I64) -> tuple[I64, I64]:
    """For ranges [starts[i], starts[i]+counts[i]): (owner index per element, element value)."""
    total = int(counts.sum())
    owner = np.repeat(np.arange(len(counts)), counts)
    offsets = np.arange(total) - np.repeat(np.cumsum(counts) - counts, counts)
    return owner, starts[owner] + offsets
