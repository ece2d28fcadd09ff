"""The edge index of hole filling: edges and faces of the mesh around the loops, and the fills made
so far, so each fill can avoid chords that already are mesh edges.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

from worker.repair.geometry import (
    directed_edge_keys,
    edge_key_ends,
    ranges,
)
from worker.repair.topology.adjacency import sorted_contains


class MeshEdges:
    """Edges and faces of the mesh around the loops (input plus the fills made so far).

    Only faces with a corner on some loop are kept: they hold every edge between two loop
    vertices and every face around a loop vertex, which is all the fill needs.
    """

    def __init__(self, faces: np.ndarray, nv: int, loops: Sequence[np.ndarray]) -> None:
        self.nv = nv
        on_loop = np.zeros(nv, dtype=bool)
        for loop in loops:
            on_loop[loop] = True
        self.faces = faces[on_loop[faces].any(axis=1)]  # (f, 3)
        self._all_faces = faces
        self._near: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None  # see faces_near
        self._used: np.ndarray | None = None  # see used_vertices
        self._used_tree: tuple[np.ndarray, Any] | None = None  # see used_in_box
        e = np.sort(self.faces[:, [0, 1, 1, 2, 2, 0]].reshape(-1, 2), axis=1)
        key = np.sort(directed_edge_keys(e[:, 0], e[:, 1], nv))
        key = key[np.r_[True, key[1:] != key[:-1]]] if len(key) else key
        self.edge_keys = key  # sorted undirected keys a·nv + b, a < b
        e = edge_key_ends(key, nv)
        both = np.concatenate([e, e[:, ::-1]])
        order = np.argsort(both[:, 0], kind="stable")
        self.nbr = both[order, 1]
        self.nbr_ptr = np.searchsorted(both[order, 0], np.arange(nv + 1))
        self.vface, self.vface_ptr = vertex_faces(self.faces, nv)
        self._extra: list[np.ndarray] = []  # fill edges between input vertices, (e, 2)
        self._extra_cat = np.empty((0, 2), dtype=np.int64)
        self._filled = np.zeros(nv, dtype=bool)  # vertex is on an earlier fill
        self._pos = np.full(nv, -1, dtype=np.int64)  # scratch: vertex → loop position, reset after use

    def used_vertices(self) -> np.ndarray:
        """(u,) int64 the vertices that some input face uses (computed once)."""
        if self._used is None:
            used = np.zeros(self.nv, dtype=bool)
            used[self._all_faces.ravel()] = True
            self._used = np.flatnonzero(used)
        return self._used

    def used_in_box(self, vertices: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
        """Ids of the used vertices within the box [lo, hi] (3,), in no particular order;
        ``vertices`` (n, 3) are the mesh's coordinates (the same at every call: the first
        builds a k-d tree of the used ones)."""
        if self._used_tree is None:
            from scipy.spatial import cKDTree  # as in matching: only meshes with tube candidates need it

            used = self.used_vertices()
            self._used_tree = (used, cKDTree(vertices[used]))
        used, tree = self._used_tree
        reach = 0.5 * float(np.linalg.norm(hi - lo))
        near = np.asarray(tree.query_ball_point(0.5 * (lo + hi), reach * (1 + 1e-9)), dtype=np.int64)
        ids = used[near]
        p = vertices[ids]
        return ids[((p >= lo) & (p <= hi)).all(axis=1)]

    def has_edge(self, keys: np.ndarray) -> np.ndarray:
        """Whether each undirected key a·nv + b (a < b) is an input edge around the loops."""
        return sorted_contains(self.edge_keys, keys)

    def add(self, fill_faces: np.ndarray) -> None:
        e = fill_faces[:, [0, 1, 1, 2, 2, 0]].reshape(-1, 2)
        e = e[(e < self.nv).all(axis=1)]
        if len(e):
            self._extra.append(e)
            self._filled[e.ravel()] = True

    def edges_among(self, loop: np.ndarray) -> np.ndarray:
        """Existing edges (e, 2) between vertices of ``loop``, as positions in ``loop``."""
        pos = self._pos
        pos[loop] = np.arange(len(loop))
        starts, stops = self.nbr_ptr[loop], self.nbr_ptr[loop + 1]
        src = np.repeat(np.arange(len(loop)), stops - starts)
        dst = pos[self.nbr[ranges(starts, stops)]]
        pairs = np.stack([src, dst], axis=1)[dst >= 0]
        if self._filled[loop].any():  # loops sharing vertices: earlier fills count too
            if self._extra:
                self._extra_cat = np.concatenate([self._extra_cat, *self._extra])
                self._extra = []
            pe = pos[self._extra_cat]
            pairs = np.concatenate([pairs, pe[(pe >= 0).all(axis=1)]])
        pos[loop] = -1
        return pairs

    def faces_around(self, loop: np.ndarray) -> np.ndarray:
        """Input faces (f, 3) with a corner on ``loop``."""
        starts, stops = self.vface_ptr[loop], self.vface_ptr[loop + 1]
        return self.faces[np.unique(self.vface[ranges(starts, stops)])]

    def faces_near(self, loop: np.ndarray) -> np.ndarray:
        """Input faces (f, 3) with a corner on ``loop`` or on its outer ring (two rings deep)."""
        near, vface, ptr = self._near_index()
        ring_v = np.unique(self.faces_around(loop))
        return near[np.unique(vface[ranges(ptr[ring_v], ptr[ring_v + 1])])]

    def faces_near_each(self, loops: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``faces_near`` of each row of ``loops`` (h, n) at once: label (f,) int64, the row, and
        faces (f, 3), each row's faces in the order ``faces_near`` gives them."""
        near, vface, ptr = self._near_index()
        label = np.repeat(np.arange(len(loops)), loops.shape[1])
        flat = loops.ravel()
        label, around = _label_ranges(label, self.vface, self.vface_ptr[flat], self.vface_ptr[flat + 1])
        label, ring_v = _unique_pairs(np.repeat(label, 3), self.faces[around].ravel(), self.nv)
        label, faces = _label_ranges(label, vface, ptr[ring_v], ptr[ring_v + 1])
        return label, near[faces]

    def _near_index(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The input faces with a corner on a vertex of ``faces`` and their vertex → face index."""
        if self._near is None:
            ring = np.zeros(self.nv, dtype=bool)
            ring[self.faces.ravel()] = True
            near = self._all_faces[ring[self._all_faces].any(axis=1)]
            self._near = (near, *vertex_faces(near, self.nv))
        return self._near


def _label_ranges(
    label: np.ndarray, values: np.ndarray, starts: np.ndarray, stops: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """The distinct (label, value) pairs of ``values[starts[k]:stops[k]]`` labelled ``label[k]``,
    sorted by label, then value."""
    return _unique_pairs(np.repeat(label, stops - starts), values[ranges(starts, stops)], max(len(values), 1))


def _unique_pairs(label: np.ndarray, values: np.ndarray, bound: int) -> tuple[np.ndarray, np.ndarray]:
    """Distinct (label, value) pairs sorted by label, then value; every value < ``bound``."""
    key = np.unique(label * bound + values)
    return key // bound, key % bound


def vertex_faces(faces: np.ndarray, nv: int) -> tuple[np.ndarray, np.ndarray]:
    """The faces around each vertex: ``faces[vface[ptr[v]:ptr[v + 1]]]`` have a corner at v."""
    corner_v = faces.ravel()
    order = np.argsort(corner_v, kind="stable")
    return order // 3, np.searchsorted(corner_v[order], np.arange(nv + 1))


def existing_pairs(mesh: MeshEdges, polygon: np.ndarray) -> np.ndarray:
    """(e, 2) position pairs of ``polygon`` (vertices may repeat) joined by a mesh edge."""
    unique = np.unique(polygon)
    pairs = mesh.edges_among(unique)
    g0, g1 = unique[pairs[:, 0]], unique[pairs[:, 1]]
    e = len(g0)
    at = polygon[:, None] == np.concatenate([g0, g1])[None, :]  # (m, 2e)
    pos0, k0 = np.nonzero(at[:, :e])
    pos1, k1 = np.nonzero(at[:, e:])
    match = k0[:, None] == k1[None, :]
    return np.stack([np.repeat(pos0, match.sum(axis=1)), pos1[np.nonzero(match)[1]]], axis=1)
