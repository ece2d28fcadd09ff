"""Split non-manifold edges and pinch vertices (preprocessing for Barequet & Sharir §4).

Faces are joined across an edge only when the edge has exactly two faces; an edge with
one face or with three or more is a border of every face on it. Every vertex is then
split into one copy per fan: the corners (face, vertex) around it that are joined through
manifold edges. The quad-edge structure of §4 needs exactly this: a 2-manifold with
boundary, where each vertex has a single fan.

An edge of 3+ faces whose faces pair up around both its endpoints (two cubes sharing an
edge) comes out as ordinary manifold edges again, one per pair.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass

import numpy as np
from scipy.sparse.csgraph import connected_components

from .topology import edge_face_adjacency, fixed_degree_graph, next_halfedge

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class SplitResult:
    """vertices : (n', 3) float64 — the input vertices, then one copy per extra fan
    faces : (m, 3) int64 — same faces, same order, same geometry:
        vertices[faces] == vertices_in[faces_in]
    vertex_origin : (n',) int64 — input vertex of each output vertex:
        vertices[i] == vertices_in[vertex_origin[i]]; vertex_origin[:n] == arange(n)
    nonmanifold_edges : edges of the input with 3+ faces
    nonmanifold_vertices : input vertices with more than one fan (split into one copy per fan)
    """

    vertices: np.ndarray
    faces: np.ndarray
    vertex_origin: np.ndarray
    nonmanifold_edges: int
    nonmanifold_vertices: int


def _corner_neighbors(faces: np.ndarray) -> tuple[np.ndarray, int]:
    """The corners joined to each corner through the manifold edges of its face at its vertex.

    returns : ((3m, 2) int64, number of edges with 3+ faces) — corner c = 3f + j is face f
    at vertex faces[f, j]; a corner with no neighbour across an edge lists itself
    """
    adj = edge_face_adjacency(faces)
    src = faces.reshape(-1)
    twin = adj.twin
    corners = np.arange(len(src), dtype=np.int64)
    has = twin >= 0
    t = np.where(has, twin, 0)
    # half-edge c leaves the corner c; its twin t either enters that vertex (consistent,
    # corner next(t)) or leaves it too (inconsistent, corner t)
    across_out = np.where(src[t] == src, t, next_halfedge(t))
    # half-edge p = prev(c) enters corner c; its twin leaves (consistent) or enters it
    p = next_halfedge(next_halfedge(corners))
    tp = np.where(twin[p] >= 0, twin[p], 0)
    across_in = np.where(src[tp] == src, tp, next_halfedge(tp))
    out = np.empty((len(src), 2), dtype=np.int64)
    out[:, 0] = np.where(has, across_out, corners)
    out[:, 1] = np.where(twin[p] >= 0, across_in, corners)
    return out, int(np.count_nonzero(adj.count >= 3))


def split_nonmanifold(vertices: np.ndarray, faces: np.ndarray) -> SplitResult:
    """Give every fan of every vertex its own vertex; faces keep their order and orientation.

    vertices : (n, 3) float64
    faces : (m, 3) int64 — welded, no degenerate or duplicate faces
    A mesh where every vertex has a single fan is returned as is (the same arrays).
    """
    v = np.asarray(vertices, dtype=np.float64)
    f = np.asarray(faces, dtype=np.int64)
    n = len(v)
    if len(f) == 0:
        return SplitResult(v, f, np.arange(n, dtype=np.int64), 0, 0)
    nbr, nonmanifold_edges = _corner_neighbors(f)
    n_fans, fan = connected_components(fixed_degree_graph(nbr), directed=False)
    corner_vertex = f.reshape(-1)
    fan_vertex = np.empty(n_fans, dtype=np.int64)
    fan_vertex[fan] = corner_vertex
    fans_per_vertex = np.bincount(fan_vertex, minlength=n)
    pinched = int(np.count_nonzero(fans_per_vertex > 1))
    if pinched == 0:
        return SplitResult(v, f, np.arange(n, dtype=np.int64), nonmanifold_edges, 0)

    # the fan holding a vertex's smallest corner keeps the vertex id; the others are appended
    fan_first = np.full(n_fans, len(corner_vertex), dtype=np.int64)
    np.minimum.at(fan_first, fan, np.arange(len(corner_vertex), dtype=np.int64))
    order = np.lexsort((fan_first, fan_vertex))
    sv = fan_vertex[order]
    keeps = np.empty(n_fans, dtype=bool)
    keeps[:1] = True
    np.not_equal(sv[1:], sv[:-1], out=keeps[1:])
    new_id = np.empty(n_fans, dtype=np.int64)
    new_id[order[keeps]] = sv[keeps]
    extra = order[~keeps]
    new_id[extra] = n + np.arange(len(extra), dtype=np.int64)
    vertex_origin = np.concatenate([np.arange(n, dtype=np.int64), fan_vertex[extra]])
    faces_out = new_id[fan].reshape(-1, 3)
    log.debug("split %d pinch vertices into %d extra copies", pinched, len(extra))
    return SplitResult(v[vertex_origin], faces_out, vertex_origin, nonmanifold_edges, pinched)
