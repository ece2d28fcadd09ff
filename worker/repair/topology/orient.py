"""Consistent orientation of each connected component (Barequet & Sharir §4).

The paper orients the facets in a depth-first search of the dual graph and detects the
components that are not orientable. Here the search is a breadth-first search (scipy)
from a virtual root joined to one seed face per component; the parity "flipped relative
to the parent" is then accumulated from every face up to the root by pointer jumping
(log₂ of the tree depth vectorized steps), not by a loop over faces.

Each component keeps the orientation of its seed face (its smallest face index); the
global in/out decision is taken later, per shell.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass

import numpy as np

from worker.repair.topology.adjacency import EdgeAdjacency, edge_face_adjacency, face_components

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class OrientResult:
    """faces : (m, 3) int64 — the input faces, those in ``flipped`` reversed (a, b, c) → (a, c, b)
    component : (m,) int64 — component through manifold edges, numbered by smallest face
    flipped : (m,) bool — faces reversed
    n_components : c
    non_orientable : (c,) bool — components with a manifold edge that no orientation makes
        consistent (Möbius-like); their faces keep the orientation the BFS tree gave them
    """

    faces: np.ndarray
    component: np.ndarray
    flipped: np.ndarray
    n_components: int
    non_orientable: np.ndarray


def _component_seeds(component: np.ndarray) -> np.ndarray:
    """Smallest face of each component, given labels numbered by smallest face: (c,) int64."""
    prev_max = np.maximum.accumulate(np.concatenate([[-1], component[:-1]]))
    return np.flatnonzero(component > prev_max)


def _relative_flips(faces: np.ndarray, adj: EdgeAdjacency, seeds: np.ndarray) -> np.ndarray:
    """Parity of every face relative to its component's seed along a BFS tree: (m,) bool."""
    from scipy.sparse import csr_matrix  # scipy only for a mesh with faces to flip
    from scipy.sparse.csgraph import breadth_first_order

    m = len(faces)
    twin = adj.twin.reshape(m, 3)
    nbr_face = np.where(twin >= 0, twin // 3, -1)
    # node m is a virtual root whose children are the seeds; the graph is symmetric
    # except for the root row, so a directed search needs no transpose
    it = np.int32 if 3 * m + len(seeds) < 2**31 - 1 else np.int64
    nbr = np.where(nbr_face >= 0, nbr_face, np.arange(m)[:, None]).astype(it)
    indptr = np.arange(0, 3 * m + 4, 3, dtype=it)
    indptr[-1] = 3 * m + len(seeds)
    indices = np.concatenate([nbr.reshape(-1), seeds.astype(it)])
    graph = csr_matrix((np.ones(len(indices)), indices, indptr), shape=(m + 1, m + 1))
    _, pred = breadth_first_order(graph, m, directed=True, return_predecessors=True)

    parent = pred[:m].astype(np.int64)
    # the half-edge of each face shared with its parent; its twin running the same way
    # means the face is flipped relative to the parent
    j = np.argmax(nbr_face == parent[:, None], axis=1)
    h = 3 * np.arange(m) + j
    src = faces.reshape(-1)
    step = (src[h] == src[np.maximum(adj.twin[h], 0)]) & (parent != m)

    parity = np.zeros(m + 1, dtype=np.bool_)
    parity[:m] = step
    up = np.append(parent, m)
    while np.any(up != m):
        parity ^= parity[up]
        up = up[up]
    return parity[:m]


def orient_faces(faces: np.ndarray, adjacency: EdgeAdjacency | None = None,
                 components: tuple[int, np.ndarray] | None = None) -> OrientResult:
    """Orient the faces of every component consistently (§4).

    faces : (m, 3) int64 — welded; faces joined only across edges with exactly two faces
    adjacency : ``edge_face_adjacency(faces)``, if the caller has it already
    components : ``face_components(faces, adjacency)``, likewise
    If every manifold edge is already used in opposite directions, nothing is searched and
    ``faces`` is returned as is.
    """
    f = np.asarray(faces, dtype=np.int64)
    m = len(f)
    if m == 0:
        return OrientResult(f, np.zeros(0, np.int64), np.zeros(0, bool), 0, np.zeros(0, bool))
    adj = adjacency or edge_face_adjacency(f)
    n_components, component = components if components is not None else face_components(f, adj)
    if adj.consistent.all():
        return OrientResult(f, component, np.zeros(m, bool), n_components, np.zeros(n_components, bool))

    flipped = _relative_flips(f, adj, _component_seeds(component))
    fp = adj.face_pairs
    still_bad = adj.consistent == (flipped[fp[:, 0]] ^ flipped[fp[:, 1]])
    non_orientable = np.zeros(n_components, dtype=bool)
    non_orientable[component[fp[still_bad, 0]]] = True
    out = f.copy()
    out[flipped] = f[flipped][:, [0, 2, 1]]
    log.debug(
        "flipped %d faces; %d non-orientable components",
        int(flipped.sum()),
        int(non_orientable.sum()),
    )
    return OrientResult(out, component, flipped, n_components, non_orientable)
