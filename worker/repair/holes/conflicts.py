"""Added faces that would make an edge non-manifold: stitch triangles dropped (their gap is then
filled as a hole), and fills that reuse an edge re-closed by a fan around a new centre vertex."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from worker.repair.geometry import triangle_areas
from worker.repair.holes.context import SURFACE_METHODS
from worker.repair.holes.fills import HoleFillResult
from worker.repair.report import HoleReport
from worker.repair.topology.adjacency import edge_face_adjacency


@dataclass(frozen=True)
class Refill:
    """vertices (n', 3) float64, faces (m', 3) int64, one report per loop, and on_surface (m',)
    bool: the faces of fills that lie on a surface fitted through their loop (``SURFACE_METHODS``)."""

    vertices: np.ndarray
    faces: np.ndarray
    reports: list[HoleReport]
    on_surface: np.ndarray


def bad_edge_faces(faces: np.ndarray) -> np.ndarray:
    """(m,) bool: faces on an edge with 3+ faces or sharing a directed edge with another face.

    On the project's one edge sort: a directed edge repeats only on an undirected edge with 2+
    faces, and on one with exactly 2 that is its pair running the same way (inconsistent).
    """
    m = len(faces)
    adjacency = edge_face_adjacency(faces)
    bad = adjacency.halfedge_count > 2
    bad[adjacency.pairs[~adjacency.consistent].ravel()] = True
    return np.asarray(bad.reshape(m, 3).any(axis=1))


def bad_added_faces(faces: np.ndarray, n_fixed: int) -> np.ndarray:
    """(m - n_fixed,) bool: ``bad_edge_faces`` of the added faces (index >= n_fixed).

    Every face on an edge of an added face touches that face's vertices, so the edges are
    counted among those faces only, not over the whole mesh.
    """
    added = faces[n_fixed:]
    if len(added) == 0:
        return np.zeros(0, dtype=bool)
    touched = np.zeros(int(faces.max()) + 1, dtype=bool)
    touched[added.ravel()] = True
    near = np.flatnonzero(touched[faces[:n_fixed]].any(axis=1))
    return bad_edge_faces(np.concatenate([faces[near], added]))[len(near):]


def refill_conflicting_holes(
    v: np.ndarray, filled: HoleFillResult, n_before: int, loops: tuple[np.ndarray, ...]
) -> Refill:
    """Re-close, by a fan around a new centre vertex, every hole whose fill reuses an edge.

    A hole loop that winds around an existing edge (two of its vertices already joined
    outside the hole) has no triangulation free of that chord; a fan adds only spokes to a
    new vertex, so each loop edge gets exactly one new face and no edge is reused. A fill
    that closed several loops at once (a band, a planar face with holes) is re-fanned loop
    by loop.

    filled : ``fill_holes`` of ``loops`` on a mesh of ``n_before`` faces
    """
    faces, vertices = filled.faces, filled.vertices
    hole_on_surface = np.array([r.method in SURFACE_METHODS for r in filled.reports] + [False])
    on_surface = np.zeros(len(faces), dtype=bool)
    on_surface[n_before:] = hole_on_surface[filled.hole_face]
    bad = bad_added_faces(faces, n_before)
    reports = {r.id: r for r in filled.reports}
    redo = np.unique(filled.hole_face[bad])
    if len(redo) == 0:
        return Refill(vertices, faces, list(filled.reports), on_surface)
    keep = np.ones(len(faces), dtype=bool)
    keep[n_before:] = ~np.isin(filled.hole_face, redo)
    new_vertices, new_faces = [vertices], [faces[keep]]
    n = len(vertices)
    for hole in np.flatnonzero(np.isin(filled.filled_with, redo)):
        loop = loops[hole]
        centre = vertices[loop].mean(axis=0)
        fan = np.column_stack([np.roll(loop, -1), loop, np.full(len(loop), n)])
        new_vertices.append(centre[None, :])
        new_faces.append(fan)
        n += 1
        old = reports[int(hole)]
        reports[int(hole)] = old.model_copy(update={
            "method": "centre_fan", "triangles_added": len(fan), "vertices_added": 1,
            "fill_area": float(triangle_areas(np.vstack(new_vertices), fan).sum()),
            "note": "every triangulation of this loop reuses an existing edge; closed by a fan "
                    "around a new centre vertex instead",
        })
    faces_out = np.vstack(new_faces)
    on_surface = np.concatenate([on_surface[keep], np.zeros(len(faces_out) - int(keep.sum()), dtype=bool)])
    return Refill(np.vstack(new_vertices), faces_out, [reports[k] for k in sorted(reports)], on_surface)


def drop_conflicting_faces(faces: np.ndarray, n_fixed: int) -> tuple[np.ndarray, int]:
    """Remove added faces (index >= n_fixed) that share a directed edge or sit on a 3+-face edge:
    (faces (m', 3) int64, faces[:n_fixed] unchanged; number dropped)."""
    dropped_total = 0
    while True:
        bad_added = bad_added_faces(faces, n_fixed)
        if not np.any(bad_added):
            return faces, dropped_total
        dropped_total += int(np.count_nonzero(bad_added))
        faces = np.concatenate([faces[:n_fixed], faces[n_fixed:][~bad_added]])
