"""Overlapping shells and self-intersections resolved after gap filling (Segal & Sequin): the
repaired mesh becomes the boundary of the union of what it encloses.

Flat shells (no volume; kept beside a solid so no input surface is lost) take no part: a
union would drop them, as they enclose nothing. When the engine cannot give a closed result
the mesh is kept as it was and the report says why.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from worker.repair.finish.enclosure import enclosed, enclosure_work, stepped_points
from worker.repair.finish.separate import push_contacts_apart, push_distance
from worker.repair.finish.sheets import EXACT_SHEET_WORK, SHEET_WORK, flat_shells_of
from worker.repair.intersections.budget import over_face_limit, unresolved_report
from worker.repair.report import FACE_KINDS, IntersectionReport
from worker.repair.topology.cleanup import drop_unreferenced

_INTERSECTION = FACE_KINDS.index("intersection")
_FLIPPED = FACE_KINDS.index("flipped")
_INPUT_KINDS = (FACE_KINDS.index("original"), _FLIPPED)
# Removed pieces of input faces checked (the largest first, four points each), at most, and fewer
# on big meshes: points x input faces <= CHECK_WORK (exact solid angles).
CHECK_FACES = 256
CHECK_WORK = 2_000_000
# When every removed piece of the input lies this close to the result (its corners and centroid; a
# fraction of the diagonal, the merge radius of nearby vertices), the union moved no input surface
# farther than that, enclosed or not (the folds of a crack's stitch): nothing is counted.
KEPT_NEAR = 1e-4
# A removed piece the input does not enclose is not lost surface where it lies within this fraction
# of the bounding-box diagonal of both the input's open border and the result: a fold of the gap
# filling over the rim of a crack or a hole (a stitch or a fill doubling back onto an input face)
# cancels the piece under it, the input's winding number means nothing that close to its border,
# and the surface that replaces the piece runs within it. The faithful gate of the corpus's CAD
# and synthetic sets (bench/README.md): within it the input surface is still where the result is.
LOST_DIAGONAL_FRACTION = 1e-3
# Of the removed input's area, the share at most that may be lost pieces of double-sided faces (their
# opposite copy dropped by the cleanup) inside the repaired solid: beyond it the input there is a
# soup of double-sided sheets that only the gap filling made into bodies, and the union would bury
# its walls rather than remove interior (chair_soup 0.90, bunny_ply 0.15, idler_quads 0:
# bench/README.md, branch idler2).
BURIED_DOUBLE_SHARE = 0.5
# Points just off a removed piece, on either side, at this fraction of the diagonal (the scorer's).
_SIDE_STEP = 1e-6
# A unit direction parallel to no axis-aligned face (bench/README.md's scorer uses the same kind).
_OBLIQUE = np.array([0.8017, 0.5345, 0.2673]) / np.linalg.norm([0.8017, 0.5345, 0.2673])


@dataclass(frozen=True)
class UnionResult:
    """vertices (n, 3) float64, faces (m, 3) int64, face_kind (m,) int8 (cut pieces are
    ``intersection``), the engine's report, and whether the mesh changed."""

    vertices: np.ndarray
    faces: np.ndarray
    face_kind: np.ndarray
    report: IntersectionReport
    changed: bool
    kept_because: str | None = None  # why a closed result was not used (the mesh kept as it was)
    sheets_kept: int = 0  # removed pieces of the input it does not enclose, kept as flat shells


def union_shells(
    vertices: np.ndarray, faces: np.ndarray, face_kind: np.ndarray, *, takes_part: np.ndarray,
    resolution: float | None = None, double_sided: np.ndarray | None = None,
) -> UnionResult:
    """Resolve the intersections among the faces in ``takes_part`` (m,) bool; the others are kept as they are.

    vertices : (n, 3) float64; faces : (m, 3) int64 closed, outward shells; face_kind : (m,) int8;
    resolution : how far apart the input's coordinates are known to lie (None: float64 round-off);
    double_sided : (j, 3, 3) corners of input faces whose opposite copy the cleanup dropped.
    """
    part = np.flatnonzero(takes_part)
    too_many = over_face_limit(len(part))
    if too_many:  # what resolve_intersections returns there, without importing the engine (~0.5 s)
        return UnionResult(vertices, faces, face_kind, unresolved_report(vertices, too_many, None), False)
    from worker.repair.intersections import resolve_intersections

    by_repair = ~np.isin(face_kind[part], _INPUT_KINDS)  # fills, stitches: not the input's surface
    resolved = resolve_intersections(vertices, faces[part], resolution=resolution, made=by_repair)
    report = resolved.report
    unchanged = resolved.faces.shape == (len(part), 3) and np.array_equal(resolved.faces, faces[part]) \
        and resolved.vertices.shape == vertices.shape
    if unchanged or not report.closed:
        return UnionResult(vertices, faces, face_kind, report, False)
    removed, removed_source = resolved.removed, part[resolved.removed_source]
    lost = _lost_pieces(vertices, faces, face_kind, removed, removed_source, (resolved.vertices, resolved.faces),
                        double_sided=_faces_on(vertices, faces, double_sided))
    if lost is None:
        return UnionResult(vertices, faces, face_kind, report, False, kept_because=(
            "the union would remove faces of the input that the input itself does not enclose "
            "(it is open there: the enclosure is the gap filling's)"))
    # the input's surface the union would drop though the input does not enclose it (a wall of no
    # thickness, a sheet's end inside a body): kept in place as flat shells, the union used
    sheets = removed[lost] if removed is not None else np.zeros((0, 3, 3))
    source = part[resolved.source_face]
    kind = face_kind[source].copy()
    kind[_cut_pieces(resolved.vertices, resolved.faces, vertices, faces[source])] = _INTERSECTION
    rest = np.flatnonzero(~takes_part)
    v_resolved = resolved.vertices
    if resolved.contact is not None and resolved.contact.any():
        v_resolved = push_contacts_apart(v_resolved, resolved.faces, resolved.contact)
    v_sheet, f_sheet = flat_shells_of(sheets, push_distance(vertices))
    v = np.concatenate([v_resolved, vertices, v_sheet])
    f = np.concatenate([resolved.faces, faces[rest] + len(resolved.vertices),
                        f_sheet + len(resolved.vertices) + len(vertices)])
    v, f = drop_unreferenced(v, f)
    kind_sheet = np.full(len(f_sheet), _INTERSECTION, np.int8)
    return UnionResult(v, f, np.concatenate([kind, face_kind[rest], kind_sheet]), report, True,
                       sheets_kept=len(f_sheet) // 2)


def _diagonal(vertices: np.ndarray) -> float:
    return float(np.linalg.norm(vertices.max(axis=0) - vertices.min(axis=0)))


def _cut_pieces(v_out: np.ndarray, f_out: np.ndarray, v_in: np.ndarray, f_source: np.ndarray) -> np.ndarray:
    """(k,) bool: output faces that are not their source face whole (the cut split it)."""
    a = np.sort(v_out[f_out].reshape(len(f_out), -1), axis=1)
    b = np.sort(v_in[f_source].reshape(len(f_source), -1), axis=1)
    return ~np.all(a == b, axis=1)


def _faces_on(vertices: np.ndarray, faces: np.ndarray, corners: np.ndarray | None) -> np.ndarray | None:
    """(m,) bool: the faces whose three corners are those of one of the triangles corners (j, 3, 3)
    (None when there are none)."""
    if corners is None or len(corners) == 0:
        return None

    def key(tri: np.ndarray) -> np.ndarray:  # each triangle's corners in lexicographic order, one row
        order = np.lexsort((tri[:, :, 2], tri[:, :, 1], tri[:, :, 0]), axis=1)
        rows = np.take_along_axis(tri, order[:, :, None], axis=1).reshape(len(tri), 9)
        return np.ascontiguousarray(rows).view(np.dtype((np.void, 72))).ravel()

    return np.isin(key(vertices[faces]), key(np.asarray(corners, np.float64)))


def _lost_pieces(vertices: np.ndarray, faces: np.ndarray, face_kind: np.ndarray, removed: np.ndarray | None,
                 removed_source: np.ndarray, result: tuple[np.ndarray, np.ndarray],
                 double_sided: np.ndarray | None = None) -> np.ndarray | None:
    """(k,) bool: the removed pieces (k, 3, 3) of input faces (from the faces removed_source (k,)) that
    the union may not drop, as the input does not enclose them (_enclosed) at one of their points
    (centroid, inner points, corners) not excused (_excused: farther than KEPT_NEAR from the result
    (vertices, faces), and not within LOST_DIAGONAL_FRACTION of both it and the input's open border).
    None when the pieces are too many to test them all (SHEET_WORK) and one of the CHECK_FACES
    largest, tested at their centroids and inner points, is lost, or when lost pieces of double-sided
    faces inside the repaired solid are over BURIED_DOUBLE_SHARE of the removed input's area: the
    union is then refused. double_sided (m,) bool: input faces whose opposite copy the cleanup
    dropped, which enclose nothing (the scorer's winding number). Nothing
    is lost when every removed input piece lies within KEPT_NEAR of the result (the union moved no
    input surface farther than the merge radius)."""
    lost = np.zeros(0 if removed is None else len(removed), bool)
    if removed is None or len(lost) == 0:
        return lost
    is_input = np.isin(face_kind[removed_source], _INPUT_KINDS)
    tri = removed[is_input]
    diag = _diagonal(vertices)
    if len(tri) == 0 or _all_within(tri, result[0][result[1]], KEPT_NEAR * diag):
        return lost
    normal = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    if 28 * len(tri) * len(faces) > EXACT_SHEET_WORK:  # main's test of the largest pieces first
        count = max(16, min(CHECK_FACES, CHECK_WORK // (4 * len(faces) + 1)))
        pick = np.argsort(-np.linalg.norm(normal, axis=1), kind="stable")[:count]
        sampled, _ = _pieces_lost(tri[pick], normal[pick], vertices, faces, face_kind, result, None, None, whole=False)
        if not sampled.any():
            return lost
        points, directions = _test_points(tri, normal, whole=True)
        made = int((~np.isin(face_kind, _INPUT_KINDS)).sum())
        if enclosure_work(len(stepped_points(points, directions, _SIDE_STEP * diag)[0]), len(faces), made) > SHEET_WORK:
            return None
    piece_lost, buried = _pieces_lost(tri, normal, vertices, faces, face_kind, result, double_sided,
                                      None if double_sided is None else double_sided[removed_source[is_input]],
                                      whole=True)
    area = np.linalg.norm(normal, axis=1)
    if area[buried].sum() > BURIED_DOUBLE_SHARE * area.sum():  # double-sided walls the gap filling would bury
        return None
    lost[is_input] = piece_lost
    return lost


def _pieces_lost(tri: np.ndarray, normal: np.ndarray, vertices: np.ndarray, faces: np.ndarray,
                 face_kind: np.ndarray, result: tuple[np.ndarray, np.ndarray], double_sided: np.ndarray | None,
                 of_double: np.ndarray | None, *, whole: bool) -> tuple[np.ndarray, np.ndarray]:
    """(k,) bool: the pieces tri (k, 3, 3) with a point neither enclosed nor excused (whole: every
    test point, else centroids and inner points along the normal; double_sided (m,) bool faces of the
    mesh); and (k,) bool: those lost at a point inside the repaired solid that are pieces of
    double-sided faces (of_double (k,) bool)."""
    from worker.repair.solidify.distance import points_within

    diag = _diagonal(vertices)
    points, directions = _test_points(tri, normal, whole=whole)
    per_piece = len(points) // len(tri)
    inside, in_solid = np.ones(len(points), bool), np.zeros(len(points), bool)
    far = np.flatnonzero(~points_within(points, result[0][result[1]], KEPT_NEAR * diag))  # the rest is excused
    mask = None if of_double is None else np.tile(of_double, per_piece)
    inside[far], in_solid[far] = enclosed(points[far], [d[far] for d in directions], vertices, faces, face_kind,
                                          _SIDE_STEP * diag, double_sided)
    low = ~inside
    low[low] = ~_excused(points[low], vertices, faces, face_kind, result, diag)
    buried = np.zeros(len(tri), bool) if mask is None else (low & in_solid & mask).reshape(per_piece, -1).any(axis=0)
    return np.asarray(low.reshape(per_piece, -1).any(axis=0)), np.asarray(buried)


def _test_points(tri: np.ndarray, normal: np.ndarray, *, whole: bool) -> tuple[np.ndarray, list[np.ndarray]]:
    """Points (per_piece * k, 3) of the pieces tri (k, 3, 3), point by point (centroids, inner points,
    and corners if whole), and the directions to step along from them: the pieces' normals (k, 3)
    and, if whole, a fixed oblique one."""
    unit = normal / np.maximum(np.linalg.norm(normal, axis=1), 1e-300)[:, None]
    points = np.concatenate([tri.mean(axis=1), *[(4 * tri[:, k] + tri.sum(axis=1)) / 7 for k in range(3)],
                             *([tri[:, 0], tri[:, 1], tri[:, 2]] if whole else [])])
    per_piece = len(points) // len(tri)
    # at a corner on the input's border "both sides" depends on the direction: enclosed only when
    # enclosed along the piece's normal and along a fixed oblique direction
    return points, [np.tile(unit, (per_piece, 1))] + ([np.broadcast_to(_OBLIQUE, points.shape)] if whole else [])


def _excused(points: np.ndarray, vertices: np.ndarray, faces: np.ndarray, face_kind: np.ndarray,
             result: tuple[np.ndarray, np.ndarray], diag: float) -> np.ndarray:
    """(p,) bool: points within KEPT_NEAR of the result, or within LOST_DIAGONAL_FRACTION of both the
    result and the input's open border (a fold of the gap filling over a crack's or hole's rim: kept
    as flat shells, a stitched crack's folds came back as a hundred stray pieces inside the part)."""
    from worker.repair.solidify.distance import points_within

    result_tri = result[0][result[1]]
    excused = points_within(points, result_tri, KEPT_NEAR * diag)
    reach = LOST_DIAGONAL_FRACTION * diag
    rest = np.flatnonzero(~excused)
    near = ~_farther_than_border(points[rest], vertices, faces[np.isin(face_kind, _INPUT_KINDS)], reach)
    near[near] = points_within(points[rest][near], result_tri, reach)
    excused[rest[near]] = True
    return excused


def _farther_than_border(points: np.ndarray, vertices: np.ndarray, faces: np.ndarray, reach: float) -> np.ndarray:
    """(k,) bool: no edge with one face of (vertices, faces) within reach of the point."""
    edges = np.sort(np.stack([faces, np.roll(faces, -1, axis=1)], axis=2).reshape(-1, 2), axis=1)
    uniq, count = np.unique(edges, axis=0, return_counts=True)
    border = uniq[count == 1]
    far = np.ones(len(points), bool)
    if len(border) == 0 or len(points) == 0:
        return far
    from worker.repair.finish.face_boxes import FaceBoxes

    segments = np.stack([border[:, 0], border[:, 1], border[:, 1]], axis=1)  # as degenerate triangles
    point, edge = FaceBoxes(vertices, segments).near(points - reach, points + reach, 0.0)
    a, b = vertices[border[edge, 0]], vertices[border[edge, 1]]
    d, p = b - a, points[point]
    t = np.clip(np.einsum("ij,ij->i", p - a, d) / np.maximum(np.einsum("ij,ij->i", d, d), 1e-300), 0.0, 1.0)
    near = np.linalg.norm(a + t[:, None] * d - p, axis=1) <= reach
    far[point[near]] = False
    return far


def _all_within(tri: np.ndarray, result: np.ndarray, reach: float) -> bool:
    """Every piece tri (k, 3, 3) has its corners and centroid within reach of the result (r, 3, 3)."""
    points = np.concatenate([tri.mean(axis=1), tri.reshape(-1, 3)])
    from worker.repair.solidify.distance import points_within

    return bool(points_within(points, result, reach).all())
