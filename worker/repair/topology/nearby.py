"""Merge near-duplicate border vertices: copies of one vertex micrometres apart.

An exporter that writes each face's corners separately and rounds them differently, or
one that splits a vertex per face group, leaves copies of one vertex a few micrometres
apart: a slit along every edge to that vertex, and a face whose corners were all copied
comes loose as a component of its own. Matching (§5) needs a border portion of more than
ten votes; a loose triangle or a slit one edge long has far too few, so each would be
filled as a hole of its own and the loose faces closed into flat debris shells.

Such copies are merged here, before matching, at a radius far below ε and s: a border
vertex moves onto a copy within ``radius`` only when that makes two border edges, run in
opposite directions (the two sides of a slit), one interior edge. Copies that would only
pinch two surfaces together at a vertex, or collapse an edge of a face, are left alone:
those are cracks for the matching stage, not duplicates.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from worker.repair.geometry import directed_edge_keys, edge_keys
from worker.repair.report import ParameterValue
from worker.repair.tolerances import RADIUS_DIAGONAL_FRACTION, RADIUS_MAX_STEPS
from worker.repair.topology.adjacency import sorted_contains
from worker.repair.topology.components import connected_labels


@dataclass(frozen=True)
class NearbyMerge:
    """faces : (m, 3) int64, merged copies replaced by the vertex they merged into (the
    merged-away vertices are left unreferenced; ``vertices`` is unchanged)
    merged : vertices merged into another
    max_distance : the longest move
    """

    faces: np.ndarray
    merged: int
    max_distance: float


def default_radius(diagonal: float, discretization: float) -> float:
    return min(RADIUS_DIAGONAL_FRACTION * diagonal, RADIUS_MAX_STEPS * discretization)


def resolve_radius(given: float | None, vertices: np.ndarray, discretization: float) -> tuple[float, ParameterValue]:
    """The merge radius: the caller's, or ``default_radius`` of the bounding-box diagonal; and
    how it was chosen, for the report."""
    if given is not None:
        return given, ParameterValue(value=given, source="user", note=None)
    diagonal = float(np.linalg.norm(vertices.max(axis=0) - vertices.min(axis=0)))
    radius = default_radius(diagonal, discretization)
    return radius, ParameterValue(value=radius, source="default", note="1e-4 × bounding-box diagonal, at most s/4")


def merge_nearby_border_vertices(
    vertices: np.ndarray, faces: np.ndarray, loops: tuple[np.ndarray, ...] | list[np.ndarray], radius: float
) -> NearbyMerge:
    """Merge border vertices within ``radius`` whose merge joins border edges (see above).

    vertices : (n, 3) float64; faces : (m, 3) int64; loops : the border loops of ``faces``
    (directed cycles along the border edge direction of their faces).
    """
    faces = np.asarray(faces, dtype=np.int64)
    none = NearbyMerge(faces, 0, 0.0)
    if radius <= 0 or not loops:
        return none
    tail = np.concatenate([np.asarray(lp, dtype=np.int64) for lp in loops])
    head = np.concatenate([np.roll(np.asarray(lp, dtype=np.int64), -1) for lp in loops])
    candidates = np.unique(tail)
    from scipy.spatial import cKDTree  # as in matching: only inputs with borders need it

    pairs = cKDTree(vertices[candidates]).query_pairs(radius, output_type="ndarray")
    if len(pairs) == 0:
        return none
    pairs = candidates[pairs.astype(np.int64)]
    pairs = pairs[~_joined_by_an_edge(faces, pairs, len(vertices))]

    n = len(vertices)
    for _ in range(2):  # the second pass drops what the first pass's faces refused
        rep = _representatives(pairs, n)
        joining = _joins_border_edges(rep, tail, head)
        pairs = pairs[joining[pairs[:, 0]] & joining[pairs[:, 1]]]
        rep = _representatives(pairs, n)
        collapsed = _collapsed_faces(rep[faces])
        if not collapsed.any():
            break
        bad = np.zeros(n, dtype=bool)
        bad[rep[faces[collapsed]].ravel()] = True
        pairs = pairs[~bad[rep[pairs[:, 0]]]]
    else:  # the pairs changed after the last grouping
        rep = _representatives(pairs, n)
    moved = np.flatnonzero(rep != np.arange(n))
    if len(moved) == 0:
        return none
    distance = float(np.linalg.norm(vertices[moved] - vertices[rep[moved]], axis=1).max())
    return NearbyMerge(rep[faces], len(moved), distance)


def _representatives(pairs: np.ndarray, n: int) -> np.ndarray:
    """(n,) int64: the smallest vertex id of each vertex's group under ``pairs``.

    The groups are found among the vertices the pairs name only (every other vertex is its
    own group); those ids are sorted, so a group's smallest local index is its smallest id.
    """
    rep = np.arange(n, dtype=np.int64)
    if len(pairs) == 0:
        return rep
    ids, local = np.unique(pairs, return_inverse=True)
    local = local.reshape(pairs.shape)
    k = len(ids)
    _, label = connected_labels(local[:, 0], local[:, 1], k)
    smallest = np.full(label.max() + 1, k, dtype=np.int64)
    np.minimum.at(smallest, label, np.arange(k, dtype=np.int64))
    rep[ids] = ids[smallest[label]]
    return rep


def _joins_border_edges(rep: np.ndarray, tail: np.ndarray, head: np.ndarray) -> np.ndarray:
    """(n,) bool: vertices on a border edge whose merged image is also the image of a
    border edge running the other way (the two sides of a slit become one edge)."""
    n = len(rep)
    a, b = rep[tail], rep[head]
    forward = directed_edge_keys(a, b, n)
    backward = directed_edge_keys(b, a, n)
    # before any merge a border edge has no reverse twin among the border edges (the edge
    # would have two faces), so every twin found here was made by the merge
    closed = sorted_contains(np.sort(forward), backward) & (a != b)
    out = np.zeros(n, dtype=bool)
    out[tail[closed]] = True
    out[head[closed]] = True
    return out


def _joined_by_an_edge(faces: np.ndarray, pairs: np.ndarray, n: int) -> np.ndarray:
    """(k,) bool: the two vertices of each pair are the ends of an edge of ``faces``."""
    touched = np.zeros(n, dtype=bool)
    touched[pairs.ravel()] = True
    near = faces[touched[faces].any(axis=1)]  # an edge between two pair vertices is in one of these
    a, b = near.ravel(), np.roll(near, -1, axis=1).ravel()
    edges = np.sort(edge_keys(a, b, n))
    return sorted_contains(edges, edge_keys(pairs[:, 0], pairs[:, 1], n))


def _collapsed_faces(f: np.ndarray) -> np.ndarray:
    return np.asarray((f[:, 0] == f[:, 1]) | (f[:, 1] == f[:, 2]) | (f[:, 2] == f[:, 0]))
