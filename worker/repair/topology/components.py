"""Connected components of an undirected graph given as an edge list, in numpy.

The stages that every input passes (fans of a vertex, face components, shells) used
``scipy.sparse.csgraph.connected_components``; importing scipy.sparse costs more than
the search on a clean million-triangle mesh (bench/README.md, "clean 1M inputs"). This is
the Shiloach–Vishkin scheme: each round hooks the label of one end of every edge to the
smaller label of the two, then jumps pointers until every label is a root. Labels only
decrease and always name a node of the same component, so at the fixed point each
component is labelled by its smallest node. Mesh graphs settle in 2–8 rounds; a graph
that takes more than ``MAX_ROUNDS`` is handed to scipy. Where the C kernels are built a union-find
gives the same labels in one pass (``kernels.connected_labels``).
"""

from __future__ import annotations

import numpy as np

from worker.repair.topology import kernels

MAX_ROUNDS = 64


def connected_labels(lo: np.ndarray, hi: np.ndarray, n: int) -> tuple[int, np.ndarray]:
    """Components of the graph on nodes ``0 .. n-1`` with edges ``(lo[i], hi[i])``.

    lo, hi : (e,) int64 node ids (self-loops and repeated edges are harmless)
    returns : (c, labels (n,) int64), components numbered by their smallest node, as
        scipy's ``connected_components`` numbers them
    """
    lo = np.ascontiguousarray(lo, dtype=np.int64).reshape(-1)
    hi = np.ascontiguousarray(hi, dtype=np.int64).reshape(-1)
    compiled = kernels.connected_labels(lo, hi, n)  # one union-find pass, when the C kernel is built
    if compiled is not None:
        return compiled
    label = np.arange(n, dtype=np.int64)
    for round_ in range(MAX_ROUNDS):
        if round_:
            a, b = label[lo], label[hi]
            apart = a != b
            if not apart.any():
                return _numbered(label)
            # edges whose ends share a root keep sharing one: only the others go on
            lo, hi, a, b = lo[apart], hi[apart], a[apart], b[apart]
        else:  # every node its own label: every edge hooks (a self-loop onto itself, a no-op), and
            # the first round needs no gather of the labels nor the copies of the edges apart
            a, b = lo, hi
        low = np.minimum(a, b)
        np.minimum.at(label, a, low)
        np.minimum.at(label, b, low)
        while True:
            jumped = label[label]
            if np.array_equal(jumped, label):
                break
            label = jumped
    return _scipy_labels(lo, hi, label)


def _numbered(root: np.ndarray) -> tuple[int, np.ndarray]:
    """Root of each node (its component's smallest node) -> (count, 0-based component ids)."""
    is_root = root == np.arange(len(root))
    rank = np.cumsum(is_root) - 1
    return int(is_root.sum()), rank[root]


def _scipy_labels(lo: np.ndarray, hi: np.ndarray, root: np.ndarray) -> tuple[int, np.ndarray]:
    """Finish with scipy on the graph of the roots so far and the edges still apart."""
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components

    n = len(root)
    graph = coo_matrix((np.ones(len(lo), np.int8), (root[lo], root[hi])), shape=(n, n))
    _, labels = connected_components(graph.tocsr(), directed=False)
    # number the components by their smallest node
    first = np.full(n, n, dtype=np.int64)
    np.minimum.at(first, labels[root], np.arange(n, dtype=np.int64))
    return _numbered(first[labels[root]])
