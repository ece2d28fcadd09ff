"""Stray flat pieces that pierce the solid beside them: split where they cross its surface.

A flat shell (a stray facet and its back face, kept beside a solid so that no input surface is
lost) takes no part in the union, so where it pokes through the solid's surface their faces
cross, and a slicer sees a wall through the part. Each such shell is split along the solid's
surface: each flat shell's front layer cut by the solid in one arrangement (Segal & Sequin's
bipartite boolean), each piece inside or outside by the solid's winding number alone (the layer
is an open sheet: its own winding number decides nothing). The pieces outside stay, each closed
by its back face as the union keeps removed input (finish/sheets.py). The pieces inside go where the whole of them lies
within BURIED_REACH of the result (buried no deeper, so the input surface stays that near the
output); deeper ones stay too, as flat shells floating inside the solid, drawn back from its
surface, so nothing crosses and no input surface is lost.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from worker.repair.finish.crossings import faces_cross
from worker.repair.finish.separate import push_distance
from worker.repair.finish.sheets import flat_shells_of
from worker.repair.finish.shells import face_shells, flat_for_area, shell_areas, shell_volumes
from worker.repair.finish.union import KEPT_NEAR
from worker.repair.geometry import corner_areas, corner_boxes
from worker.repair.intersections.budget import MAX_FACES
from worker.repair.report import FACE_KINDS
from worker.repair.topology.adjacency import edge_face_adjacency
from worker.repair.topology.cleanup import drop_unreferenced
from worker.repair.topology.components import connected_labels

_INTERSECTION = FACE_KINDS.index("intersection")
# How deep inside the solid a removed piece may lie, as a fraction of the bounding-box diagonal:
# half the faithful gate of the CAD and synthetic sets (1e-3, bench/README.md), as the removed
# pieces are tested at seven points each, not everywhere.
BURIED_REACH = 5e-4
# Two faces of a flat shell at an edge are of one side when their normals meet at this cosine or
# more (60 degrees): a slab's rim, at right angles to its faces, parts its two sides.
SIDE_COS = 0.5
# Faces of a mesh at most for flat shells to be cut (the engine's limit, intersections/budget.py).
BURY_MAX_FACES = MAX_FACES


@dataclass(frozen=True)
class BuriedCut:
    """The mesh with the flat shells that crossed the solid split along its surface (or as given)."""

    vertices: np.ndarray
    faces: np.ndarray
    face_kind: np.ndarray
    shells_cut: int = 0  # flat shells that crossed the solid and lost their parts inside it
    shells_split: int = 0  # flat shells reaching deeper inside: split, their parts inside kept floating
    faces_removed: int = 0  # faces of those flat shells replaced by their pieces
    area_removed: float = 0.0  # the area of the shallow shells' front layers that lay inside the solid
    kept_because: str | None = None  # why flat shells that cross the solid were left as they were


def cut_buried_flat_shells(vertices: np.ndarray, faces: np.ndarray, face_kind: np.ndarray) -> BuriedCut:
    """Split the flat shells that cross the closed shells of (vertices, faces) along their surface:
    the pieces outside kept, those inside removed, or kept floating where they reach deep.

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
    diag = float(np.linalg.norm(vertices.max(axis=0) - vertices.min(axis=0)))
    front = _one_side(vertices, faces, shell, _front_layer(faces, shell, crossing), KEPT_NEAR * diag)
    solid = ~flat[shell]
    from worker.repair.intersections import split_sheet  # the engine: only when a flat shell crosses

    # the front layers alone: a flat shell's two layers would cancel as coincident opposite faces (Table 1)
    try:
        pieces, piece_source, in_solid = split_sheet((vertices, faces[front]), (vertices, faces[solid]))
    except Exception as e:  # noqa: BLE001 - the flat shells stay as they were; the report says why
        return BuriedCut(vertices, faces, face_kind, kept_because=f"cutting them failed ({type(e).__name__}: {e})")
    outside, outside_source = pieces[~in_solid], front[piece_source[~in_solid]]
    inside, inside_source = pieces[in_solid], front[piece_source[in_solid]]
    solid_tri = vertices[faces[solid]]
    result = np.concatenate([solid_tri, outside])
    area, deep = _removed_beyond(vertices, faces, front, (outside, outside_source), result, BURIED_REACH * diag)
    # a piece outside that runs along the surface, as near as the union lets input go (a flap folded
    # onto it): the surface stands for it, and float32 rounding would make it cross
    outside = outside[~_all_within(outside, solid_tri, KEPT_NEAR * diag)]
    deep_shells = np.unique(shell[front[deep]])
    taken = np.isin(shell, crossing)
    floating = np.isin(shell[inside_source], deep_shells)
    # each piece its own flat shell, as the union keeps removed input (a sheet of several triangles
    # and its back faces would have four faces at each inner edge); the inset draws every piece back
    # from the cut line, so those inside float clear of the surface
    v_sheet, f_sheet = flat_shells_of(np.concatenate([outside, inside[floating]]), push_distance(vertices))
    v = np.concatenate([vertices, v_sheet])
    f = np.concatenate([faces[~taken], f_sheet + len(vertices)])
    kind = np.concatenate([face_kind[~taken], np.full(len(f_sheet), _INTERSECTION, np.int8)])
    v, f = drop_unreferenced(v, f)
    shallow = ~np.isin(shell[front], deep_shells)
    return BuriedCut(v, f, kind, shells_cut=len(crossing) - len(deep_shells), shells_split=len(deep_shells),
                     faces_removed=int(taken.sum()), area_removed=float(area[shallow].sum()))


def _front_layer(faces: np.ndarray, shell: np.ndarray, shells: np.ndarray) -> np.ndarray:
    """Face ids: one face of each face-and-back-face pair of the given flat shells (the first)."""
    ids = np.flatnonzero(np.isin(shell, shells))
    key = np.sort(faces[ids], axis=1)
    _, first = np.unique(key, axis=0, return_index=True)
    return ids[np.sort(first)]


def _one_side(vertices: np.ndarray, faces: np.ndarray, shell: np.ndarray, front: np.ndarray,
              reach: float) -> np.ndarray:
    """Face ids: of front (the first of each face-and-back-face pair), the sides that do not lie within
    reach of larger sides kept (of any of these shells): a back layer on vertices of its own or
    triangulated the other way, a second flat shell over the first, the two sides of a slab too thin to
    enclose anything (prusa_lnl3d_d5_bed: a wall 4e-4 mm thick on average). Their pieces, each kept as
    its own flat shell, would lie on their twins' and cross them once inset or rounded to float32
    (bench/README.md, pairs4); one layer stands for the others. Sides: the faces joined across edges
    where their normals differ by less than 60 degrees."""
    tri = vertices[faces[front]]
    normal = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    area = 0.5 * np.linalg.norm(normal, axis=1)
    normal /= np.maximum(2 * area, 1e-300)[:, None]
    a, b = edge_face_adjacency(faces[front]).face_pairs.T
    joined = np.einsum("ij,ij->i", normal[a], normal[b]) > SIDE_COS
    side = connected_labels(a[joined], b[joined], len(front))[1]
    side_area = np.bincount(side, weights=area)
    kept = np.zeros(len(side_area), bool)
    for k in np.argsort(-side_area, kind="stable"):  # the largest first: a side goes only for sides that stay
        mine = side == k
        kept[k] = not kept.any() or not _all_within(tri[mine], tri[kept[side]], reach).all()
    return front[kept[side]]


def _crossing_flat_shells(vertices: np.ndarray, faces: np.ndarray, shell: np.ndarray, flat: np.ndarray) -> np.ndarray:
    """The flat shells (ids) with a face that crosses a face of a shell that is not flat."""
    from worker.repair.finish.face_boxes import FaceBoxes  # scipy.spatial: only when there are flat shells

    sheet_faces = np.flatnonzero(flat[shell])
    solid_faces = np.flatnonzero(~flat[shell])
    query, face = FaceBoxes(vertices, faces[solid_faces]).near(*corner_boxes(vertices[faces[sheet_faces]]), 0.0)
    pairs = np.stack([sheet_faces[query], solid_faces[face]], axis=1)
    hit = faces_cross(vertices, faces, pairs, touching=True)  # touching too: rounding to float32 makes it cross
    return np.unique(shell[pairs[hit, 0]])


def _removed_beyond(vertices: np.ndarray, faces: np.ndarray, front: np.ndarray,
                    cut: tuple[np.ndarray, np.ndarray], result: np.ndarray,
                    reach: float) -> tuple[np.ndarray, np.ndarray]:
    """Per front face: the area the cut removed from it, and whether a removed point lies farther
    than reach from the result's triangles (r, 3, 3), tested at the corners, centroid and inner
    points of every face that lost area. cut = (pieces (p, 3, 3) kept, source face of each piece).
    Returns ((k,) float, (k,) bool) over front (k,)."""
    sheet = vertices[faces[front]]
    before = corner_areas(sheet)
    slot = np.searchsorted(front, cut[1])  # front is sorted
    after = np.bincount(slot, weights=corner_areas(cut[0]), minlength=len(front))
    removed = np.maximum(before - after, 0.0)
    lost = np.flatnonzero(removed > 1e-9 * np.maximum(before, 1e-300))
    deep = np.zeros(len(front), bool)
    if len(lost) == 0:
        return removed, deep
    deep[lost] = ~_all_within(sheet[lost], result, reach)
    return removed, deep


def _all_within(tri: np.ndarray, result: np.ndarray, reach: float) -> np.ndarray:
    """(k,) bool: each triangle of tri (k, 3, 3) lies within reach of the triangles result (r, 3, 3)
    at its corners, its centroid and three inner points."""
    from worker.repair.solidify.distance import points_within

    inner = [(4 * tri[:, k] + tri.sum(axis=1)) / 7 for k in range(3)]
    points = np.concatenate([tri.mean(axis=1), *inner, tri[:, 0], tri[:, 1], tri[:, 2]])
    return np.asarray(points_within(points, result, reach).reshape(7, -1).all(axis=0))
