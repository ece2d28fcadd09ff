"""Edge and face adjacency shared by the topology stages (Barequet & Sharir §4).

The paper builds facet adjacency by sorting the edges by the ids of their endpoints and
pairing successive equal edges. Here the same sort is done once, vectorized, on the
directed edges ("half-edges") of a triangle mesh:

    half-edge k = 3·f + j  runs  faces[f, j] → faces[f, (j + 1) % 3]

so half-edge k belongs to face k // 3, and it starts at corner k (the corner of face
k // 3 at vertex faces.ravel()[k]).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from worker.repair.background import Background, core_to_spare
from worker.repair.geometry import edge_key_ends
from worker.repair.topology import kernels
from worker.repair.topology.components import connected_labels


def face_edges(faces: np.ndarray) -> np.ndarray:
    """Directed edges of every face, face-major.

    faces : (m, 3) int64
    returns : (3m, 2) int64 — row 3f + j is faces[f, j] → faces[f, (j + 1) % 3]
    """
    f = np.asarray(faces, dtype=np.int64)
    out = np.empty((len(f), 3, 2), dtype=np.int64)
    out[:, :, 0] = f
    out[:, :2, 1] = f[:, 1:]
    out[:, 2, 1] = f[:, 0]
    return out.reshape(-1, 2)


# From this many half-edges part of the edge sort's bookkeeping runs in a thread (below, ~10 ms: not worth one).
PARALLEL_MIN_HALFEDGES = 300_000

_NEXT_STEP = np.array([1, 1, -2], dtype=np.int64)


def next_halfedge(h: np.ndarray) -> np.ndarray:
    """The half-edge after ``h`` in its face (it starts where ``h`` ends): (k,) int64 → (k,) int64."""
    return h + _NEXT_STEP[h % 3]


def next_halfedge_table(m: int) -> np.ndarray:
    """next_halfedge(arange(3m)), without the costly ``% 3``: (3m,) int64."""
    return np.arange(3 * m, dtype=np.int64) + np.tile(_NEXT_STEP, m)


@dataclass(frozen=True)
class EdgeAdjacency:
    """Undirected edges of a triangle mesh and the faces on them.

    edges : (e, 2) int64 — unique undirected edges, edges[:, 0] < edges[:, 1], sorted
    edge_index : (3m,) int64 — undirected edge of each half-edge:
        edges[edge_index[k]] == sorted(face_edges(faces)[k])
    count : (e,) int64 — faces on each edge (1 border, 2 manifold interior, 3+ non-manifold)
    twin : (3m,) int64 — the other half-edge of a manifold edge (count == 2), else -1
    pairs : (k, 2) int64 — the two half-edges of each manifold edge, pairs[:, 0] < pairs[:, 1]
    consistent : (k,) bool — the two half-edges run in opposite directions
    """

    edges: np.ndarray
    edge_index: np.ndarray
    count: np.ndarray
    twin: np.ndarray
    pairs: np.ndarray
    consistent: np.ndarray

    @property
    def face_pairs(self) -> np.ndarray:
        """(k, 2) int64 — the two faces of each manifold edge."""
        return self.pairs // 3

    @property
    def halfedge_count(self) -> np.ndarray:
        """(3m,) int64 — faces on the undirected edge of each half-edge."""
        return self.count[self.edge_index]


def _sorted_keys(key: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Stable sort of int64 keys ≥ 0: (sorted keys, order). ``key`` is consumed: it may become the
    sorted keys (a mesh's key arrays are its largest; one fewer copy of them is a lower peak RSS)."""
    ib = max(int(len(key)).bit_length(), 1)
    kb = int(key.max()).bit_length() if len(key) else 0
    if kb + ib <= 63:
        # sorting values is far faster than argsort; the index in the low bits keeps it stable
        packed = np.left_shift(key, ib, out=key)
        packed |= np.arange(len(key), dtype=np.int64)
        packed.sort()
        order = packed & ((1 << ib) - 1)
        packed >>= ib
        return packed, order
    order = np.argsort(key, kind="stable")
    return key[order], order


def _undirected_keys(faces: np.ndarray, n: int) -> np.ndarray:
    """``edge_keys`` of every half-edge (3m,) int64, with one scratch array (``face_edges``' ends)."""
    dst = np.empty_like(faces)
    dst[:, :2] = faces[:, 1:]
    dst[:, 2] = faces[:, 0]
    src, dst = faces.reshape(-1), dst.reshape(-1)
    key = np.minimum(src, dst)
    key *= n
    key += np.maximum(src, dst, out=dst)
    return key


def edge_face_adjacency(faces: np.ndarray) -> EdgeAdjacency:
    """Sort the undirected edges by endpoint ids and group equal ones (§4).

    faces : (m, 3) int64, no face repeating a vertex
    """
    f = np.asarray(faces, dtype=np.int64)
    n = int(f.max()) + 1 if f.size else 1
    compiled = kernels.edge_adjacency(f, n)  # the same arrays from a counting sort, when the C kernel is built
    if compiled is not None:
        return EdgeAdjacency(*compiled)
    src = f.reshape(-1)
    # the two half-edges of a manifold edge come out in increasing order
    skey, order = _sorted_keys(_undirected_keys(f, n))
    is_start = np.empty(len(skey), dtype=bool)
    is_start[:1] = True
    np.not_equal(skey[1:], skey[:-1], out=is_start[1:])
    starts = np.flatnonzero(is_start)
    keys = skey[starts]
    del skey  # each (3m,) array let go once used: they set the repair's peak RSS (bench/README.md)
    count = np.diff(np.append(starts, len(order)))

    def index_and_ends() -> tuple[np.ndarray, np.ndarray]:
        return _rank_at(order, is_start), edge_key_ends(keys, n)

    # on a big mesh in a thread (numpy releases the GIL) beside the pairs' gathers and scatters
    ahead = Background(index_and_ends) if len(order) >= PARALLEL_MIN_HALFEDGES and core_to_spare() else None
    two = starts[count == 2]
    del starts
    pairs = np.empty((len(two), 2), dtype=np.int64)
    np.take(order, two, out=pairs[:, 0])
    two += 1
    np.take(order, two, out=pairs[:, 1])
    del two
    twin = np.full(len(order), -1, dtype=np.int64)
    twin[pairs[:, 0]] = pairs[:, 1]
    twin[pairs[:, 1]] = pairs[:, 0]
    consistent = src[pairs[:, 0]] != src[pairs[:, 1]]
    edge_index, edges = ahead.result() if ahead is not None else index_and_ends()
    return EdgeAdjacency(edges, edge_index, count, twin, pairs, consistent)


def _rank_at(order: np.ndarray, is_start: np.ndarray) -> np.ndarray:
    """The group of each original position: (3m,) int64, ``cumsum(is_start) - 1`` scattered to ``order``."""
    edge_index = np.empty(len(order), dtype=np.int64)
    rank = np.cumsum(is_start, dtype=np.int64)
    rank -= 1
    edge_index[order] = rank
    return edge_index


def sorted_contains(sorted_keys: np.ndarray, keys: np.ndarray) -> np.ndarray:
    """Membership of ``keys`` (any shape) in the sorted array ``sorted_keys`` (repeats allowed)."""
    if len(sorted_keys) == 0:
        return np.zeros(np.shape(keys), dtype=bool)
    k = np.minimum(np.searchsorted(sorted_keys, keys), len(sorted_keys) - 1)
    return np.asarray(sorted_keys[k] == keys)


def canonical_labels(n_labels: int, labels: np.ndarray) -> np.ndarray:
    """Relabel so that labels are numbered by their smallest member: (N,) → (N,) int64."""
    labels = labels.astype(np.int64, copy=False)
    if len(labels) == 0:
        return labels
    seen = np.maximum.accumulate(labels)
    if labels[0] == 0 and np.all(labels[1:] <= seen[:-1] + 1):
        return labels  # scipy's labels already come in this order
    first = np.full(n_labels, len(labels), dtype=np.int64)
    np.minimum.at(first, labels, np.arange(len(labels), dtype=np.int64))
    rank = np.empty(n_labels, dtype=np.int64)
    rank[np.argsort(first, kind="stable")] = np.arange(n_labels, dtype=np.int64)
    return rank[labels]


def face_components(faces: np.ndarray, adjacency: EdgeAdjacency) -> tuple[int, np.ndarray]:
    """Connected components of faces through manifold edges (count == 2).

    faces : (m, 3) int64; adjacency : edge_face_adjacency(faces)
    returns : (c, component (m,) int64), components numbered by their smallest face index
    """
    m = len(faces)
    if m == 0:
        return 0, np.zeros(0, dtype=np.int64)
    return connected_labels(adjacency.pairs[:, 0] // 3, adjacency.pairs[:, 1] // 3, m)
