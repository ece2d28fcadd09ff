"""Stray flat pieces that pierce the solid beside them: the parts inside it cut away.

A flat shell (a stray facet and its back face, kept beside a solid so that no input surface is
lost) takes no part in the union, so where it pokes through the solid's surface their faces
cross, and a slicer sees a wall through the part. Its pieces inside the solid go: the difference
of the flat shells and the solid (Segal & Sequin's bipartite boolean: each flat shell is a solid of
no volume, its two layers never compared with each other), the pieces outside stay, each
closed by its back face as the union keeps removed input (finish/sheets.py). A flat shell is cut only when every piece it loses lies within BURIED_REACH
of the result (buried no deeper, so the input surface stays that near the output); the others
stay as they were, crossing, and the report says so.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from worker.repair.finish.crossings import faces_cross
from worker.repair.finish.separate import push_distance
from worker.repair.finish.sheets import flat_shells_of
from worker.repair.finish.shells import face_shells, flat_for_area, shell_areas, shell_volumes
from worker.repair.geometry import corner_areas
from worker.repair.intersections.budget import MAX_FACES
from worker.repair.report import FACE_KINDS
from worker.repair.topology.cleanup import drop_unreferenced

_INTERSECTION = FACE_KINDS.index("intersection")
# How deep inside the solid a removed piece may lie, as a fraction of the bounding-box diagonal:
# half the faithful gate of the CAD and synthetic sets (1e-3, bench/README.md), as the removed
# pieces are tested at seven points each, not everywhere.
BURIED_REACH = 5e-4
# Faces of a mesh at most for flat shells to be cut (the engine's limit, intersections/budget.py).
BURY_MAX_FACES = MAX_FACES


@dataclass(frozen=True)
class BuriedCut:
    """The mesh with the flat shells' pieces inside the solid removed (or as given), and what went."""

    vertices: np.ndarray
    faces: np.ndarray
    face_kind: np.ndarray
    shells_cut: int = 0  # flat shells that crossed the solid and were cut
    faces_removed: int = 0  # faces of those flat shells replaced by their pieces outside
    area_removed: float = 0.0  # the area of the flat shells' front layers that lay inside the solid
    kept_because: str | None = None  # why flat shells that cross the solid were left as they were


def cut_buried_flat_shells(vertices: np.ndarray, faces: np.ndarray, face_kind: np.ndarray) -> BuriedCut:
    """Remove the pieces of flat shells that lie inside the closed shells of (vertices, faces).

    vertices : (n, 3) float64; faces : (m, 3) int64, closed outward shells; face_kind : (m,) int8.
    """
    same = BuriedCut(vertices, faces, face_kind)
    n, shell = face_shells(faces, len(vertices))
    if n <= 1:
        return same
    flat = flat_for_area(shell_volumes(vertices, faces, shell, n), shell_areas(vertices, faces, shell, n))
    if not flat.any() or flat.all():
        return same
    if len(faces) > BURY_MAX_FACES:  # not even looked for: the boxes of every face would be needed
        return same
    crossing = _crossing_flat_shells(vertices, faces, shell, flat)
    if len(crossing) == 0:
        return same
    front = _front_layer(faces, shell, crossing)
    solid = ~flat[shell]
    from worker.repair.intersections import boolean_meshes  # the engine: only when a flat shell crosses

    # the front layers alone: a flat shell's two layers would cancel as coincident opposite faces (Table 1)
    try:
        cut = boolean_meshes([(vertices, faces[front]), (vertices, faces[solid])], "difference")
    except Exception as e:  # noqa: BLE001 - the flat shells stay as they were; the report says why
        return BuriedCut(vertices, faces, face_kind, kept_because=f"cutting them failed ({type(e).__name__}: {e})")
    mine = cut.source_face < len(front)  # the solid's own pieces in the difference mean nothing here
    pieces, piece_source = cut.faces[mine], front[cut.source_face[mine]]
    diag = float(np.linalg.norm(vertices.max(axis=0) - vertices.min(axis=0)))
    result = np.concatenate([vertices[faces[solid]], cut.vertices[pieces]])
    area, deep = _removed_beyond(vertices, faces, front, (cut.vertices, pieces, piece_source), result,
                                 BURIED_REACH * diag)
    deep_shells = np.unique(shell[front[deep]])
    taken = np.isin(shell, crossing) & ~np.isin(shell, deep_shells)
    if not taken.any():
        return BuriedCut(vertices, faces, face_kind, kept_because=_deep(len(deep_shells)))
    # each piece its own flat shell, as the union keeps removed input (a sheet of several triangles
    # and its back faces would have four faces at each inner edge)
    v_sheet, f_sheet = flat_shells_of(cut.vertices[pieces[taken[piece_source]]], push_distance(vertices))
    v = np.concatenate([vertices, v_sheet])
    f = np.concatenate([faces[~taken], f_sheet + len(vertices)])
    kind = np.concatenate([face_kind[~taken], np.full(len(f_sheet), _INTERSECTION, np.int8)])
    v, f = drop_unreferenced(v, f)
    return BuriedCut(v, f, kind, shells_cut=len(crossing) - len(deep_shells), faces_removed=int(taken.sum()),
                     area_removed=float(area[taken[front]].sum()),
                     kept_because=_deep(len(deep_shells)) if len(deep_shells) else None)


def _front_layer(faces: np.ndarray, shell: np.ndarray, shells: np.ndarray) -> np.ndarray:
    """Face ids: one face of each face-and-back-face pair of the given flat shells (the first)."""
    ids = np.flatnonzero(np.isin(shell, shells))
    key = np.sort(faces[ids], axis=1)
    _, first = np.unique(key, axis=0, return_index=True)
    return ids[np.sort(first)]


def _deep(n: int) -> str:
    return (f"{n} flat shells cross the solid and reach more than {BURIED_REACH:g} of the diagonal "
            "inside it: left as they were, so no input surface is lost")


def _crossing_flat_shells(vertices: np.ndarray, faces: np.ndarray, shell: np.ndarray, flat: np.ndarray) -> np.ndarray:
    """The flat shells (ids) with a face that crosses a face of a shell that is not flat."""
    from worker.repair.finish.face_boxes import FaceBoxes  # scipy.spatial: only when there are flat shells

    sheet_faces = np.flatnonzero(flat[shell])
    solid_faces = np.flatnonzero(~flat[shell])
    t = vertices[faces[sheet_faces]]
    query, face = FaceBoxes(vertices, faces[solid_faces]).near(t.min(axis=1), t.max(axis=1), 0.0)
    pairs = np.stack([sheet_faces[query], solid_faces[face]], axis=1)
    hit = faces_cross(vertices, faces, pairs, touching=True)  # touching too: rounding to float32 makes it cross
    return np.unique(shell[pairs[hit, 0]])


def _removed_beyond(vertices: np.ndarray, faces: np.ndarray, front: np.ndarray,
                    cut: tuple[np.ndarray, np.ndarray, np.ndarray], result: np.ndarray,
                    reach: float) -> tuple[np.ndarray, np.ndarray]:
    """Per front face: the area the cut removed from it, and whether a removed point lies farther
    than reach from the result's triangles (r, 3, 3), tested at the corners, centroid and inner
    points of every face that lost area. cut = (vertices, pieces, source face of each piece).
    Returns ((k,) float, (k,) bool) over front (k,)."""
    from worker.repair.solidify.distance import points_within

    sheet = vertices[faces[front]]
    before = corner_areas(sheet)
    slot = np.searchsorted(front, cut[2])  # front is sorted
    after = np.bincount(slot, weights=corner_areas(cut[0][cut[1]]), minlength=len(front))
    removed = np.maximum(before - after, 0.0)
    lost = np.flatnonzero(removed > 1e-9 * np.maximum(before, 1e-300))
    deep = np.zeros(len(front), bool)
    if len(lost) == 0:
        return removed, deep
    tri = sheet[lost]
    inner = [(4 * tri[:, k] + tri.sum(axis=1)) / 7 for k in range(3)]
    points = np.concatenate([tri.mean(axis=1), *inner, tri[:, 0], tri[:, 1], tri[:, 2]])
    deep[lost] = ~points_within(points, result, reach).reshape(7, -1).all(axis=0)
    return removed, deep
