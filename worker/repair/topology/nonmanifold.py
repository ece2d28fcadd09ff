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

from worker.repair.topology import kernels
from worker.repair.topology.adjacency import EdgeAdjacency, edge_face_adjacency, next_halfedge_table
from worker.repair.topology.components import connected_labels

log = logging.getLogger(__name__)

# Beyond this many corners around one vertex the walk in ``_one_fan_each`` gives way to the search.
_MAX_WALK = 4096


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


def _corner_neighbors(faces: np.ndarray, adj: EdgeAdjacency) -> tuple[np.ndarray, int]:
    """The corners joined to each corner through the manifold edges of its face at its vertex.

    returns : ((3m, d) int64, number of edges with 3+ faces) — corner c = 3f + j is face f
    at vertex faces[f, j]; a corner with no neighbour across an edge lists itself. d = 1
    when every manifold edge is consistent (joins across the edge leaving each corner
    cover those across the edge entering it), else 2.
    """
    src = faces.reshape(-1)
    corners = np.arange(len(src), dtype=np.int64)
    nxt = next_halfedge_table(len(faces))  # gathering from a table beats h % 3 on big arrays

    def across(h: np.ndarray) -> np.ndarray:
        # the corner at src[c] of the face on the other side of half-edge h of corner c;
        # a twin running the same way starts there, one running the other way ends there
        t = np.where(adj.twin[h] >= 0, adj.twin[h], h)
        return np.where(src[t] == src, t, nxt[t])

    nonmanifold_edges = int(np.count_nonzero(adj.count >= 3))
    if adj.consistent.all():
        if np.all(adj.count == 2):  # closed: every half-edge has a twin running the other way, and
            # the corner across it at src[c] is where that twin ends (``across`` without its two tests)
            return nxt[adj.twin][:, None], nonmanifold_edges
        return across(corners)[:, None], nonmanifold_edges
    out = np.stack([across(corners), across(nxt[nxt])], axis=1)
    return out, nonmanifold_edges


def _one_fan_each(around: np.ndarray, corner_vertex: np.ndarray, n: int) -> bool:
    """True when ``around`` (3m,), a permutation of the corners that keeps each corner's
    vertex (a closed, consistently oriented mesh), has one cycle per vertex: the cycle
    through any corner of a vertex is as long as the vertex has corners. False when some
    vertex has two fans, or has more than ``_MAX_WALK`` corners (not walked)."""
    valence = np.bincount(corner_vertex, minlength=n)
    start = np.zeros(n, dtype=np.int64)
    start[corner_vertex] = np.arange(len(corner_vertex), dtype=np.int64)  # any corner of each vertex
    live = np.flatnonzero(valence > 1)
    if len(live) and int(valence[live].max()) > _MAX_WALK:
        return False
    # the walks still going: where each started, how many corners its vertex has, where it is now
    origin, corners = start[live], valence[live]
    at, steps = around[origin], 1
    while len(origin):
        if np.any(at == origin):  # back after fewer steps than the vertex has corners
            return False
        steps += 1
        more = corners > steps
        if not more.all():
            origin, corners, at = origin[more], corners[more], at[more]
        at = around[at]
    return True


def split_nonmanifold(
    vertices: np.ndarray, faces: np.ndarray, adjacency: EdgeAdjacency | None = None
) -> SplitResult:
    """Give every fan of every vertex its own vertex; faces keep their order and orientation.

    vertices : (n, 3) float64
    faces : (m, 3) int64 — welded, no degenerate or duplicate faces
    adjacency : ``edge_face_adjacency(faces)``, if the caller has it already
    A mesh where every vertex has a single fan is returned as is (the same arrays).
    """
    v = np.asarray(vertices, dtype=np.float64)
    f = np.asarray(faces, dtype=np.int64)
    n = len(v)
    if len(f) == 0:
        return SplitResult(v, f, np.arange(n, dtype=np.int64), 0, 0)
    adj = adjacency or edge_face_adjacency(f)
    closed = bool(np.all(adj.count == 2) and adj.consistent.all())
    # the walk in compiled code, when built: no (3m,) table of the corners around each vertex
    single = kernels.one_fan_each(f.reshape(-1), adj.twin, n, _MAX_WALK) if closed else None
    if single:
        return SplitResult(v, f, np.arange(n, dtype=np.int64), 0, 0)
    nbr, nonmanifold_edges = _corner_neighbors(f, adj)
    if closed and single is None and _one_fan_each(nbr[:, 0], f.reshape(-1), n):
        return SplitResult(v, f, np.arange(n, dtype=np.int64), 0, 0)
    corners = np.repeat(np.arange(len(nbr), dtype=np.int64), nbr.shape[1])
    n_fans, fan = connected_labels(corners, nbr.reshape(-1), len(nbr))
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
