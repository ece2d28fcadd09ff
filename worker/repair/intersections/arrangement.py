"""The arrangement of the input faces: every face cut along its intersection segments, and the pieces
grouped into patches classified inside or outside each solid.

Reads as the paper's removeIntersect over all faces: the broad phase on bounding boxes ("Overview of
the algorithm": boxes around groups of faces, candidates.py), faceIntersect on the candidate pairs
("Intersecting transversal face pairs", narrow.py), the cuts, notches and slits (cut.py), then membership
classification ("Propagation of membership information", classify.py). One arrangement serves
several results ("The results of several distinct Boolean operations can thus be produced
simultaneously"): selection.py picks each.
"""

from __future__ import annotations

import time
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components

from .budget import WorkBudget
from .candidates import FaceSet, candidate_pairs, pairs_considered
from .classify import Patches, classify_patches, find_patches
from .coincidence import SlabPairs
from .coplanar import coplanar_segments, onedge_checked, with_coplanar
from .cut import CutFaces, cut_faces
from .flags import Flag
from .geometry import F64, I64, B, signed_volume
from .narrow import NarrowResult, intersect_pairs
from .points import PointTable, build_points, merge_close_points
from .segments import Segments, constraints_by_face, share_edge_points
from .tolerances import Tolerances
from .triple_points import register_crossings


@dataclass
class Arrangement:
    vertices: F64
    faces: I64
    face_solid: I64
    face_shell: I64
    n_solids: int
    shells_in: int
    tol: Tolerances
    tol_derived: bool
    coords: F64
    triangles: I64
    source: I64
    patches: Patches
    flags: list[Flag]
    counts: dict[str, int]
    timings: dict[str, float]
    cut: CutFaces
    table: PointTable
    untouched: bool
    meets_itself: B  # (shells,) the input shell crosses or touches itself (a segment of two of its faces)


@dataclass(frozen=True)
class _Pieces:
    """The faces cut and the uncut rest as one list of triangles over the point table's ids."""

    cut: CutFaces
    triangles: I64  # (t,3) point ids
    source: I64  # (t,) input face
    none_collapsed: bool  # no face collapsed by merged vertices (all left the arrangement whole)


def as_mesh(vertices: ArrayLike, faces: ArrayLike) -> tuple[F64, I64]:
    v = np.ascontiguousarray(vertices, dtype=np.float64).reshape(-1, 3)
    f = np.ascontiguousarray(faces, dtype=np.int64).reshape(-1, 3)
    if not np.isfinite(v).all():
        raise ValueError("vertices must be finite")
    if len(f) and (f.min() < 0 or f.max() >= len(v)):
        raise ValueError("face index out of range")
    return v, f


def arrange(meshes: Sequence[tuple[ArrayLike, ArrayLike]], tolerance: float | None, bipartite: bool,
            budget: WorkBudget | None = None, resolution: float | None = None) -> Arrangement:
    """The arrangement of the meshes' faces; bipartite: only pairs of faces of different meshes meet
    (CSG of solids), else every pair (one mesh resolved)."""
    timings: dict[str, float] = {}
    flags: list[Flag] = []
    vertices, faces, face_solid = _concatenated(meshes)
    n_solids = len(meshes)
    t0 = time.perf_counter()
    fc, pairs = candidate_pairs(vertices, faces, face_solid, tolerance, resolution, bipartite, budget)
    considered = pairs_considered(face_solid, n_solids, bipartite)
    timings["broad"] = time.perf_counter() - t0
    t0 = time.perf_counter()
    nr, table, seg = _narrow_phase(fc, pairs, flags, budget)
    timings["narrow"] = time.perf_counter() - t0
    t0 = time.perf_counter()
    pieces = _cut_phase(fc, table, seg, flags, budget)
    coords = table.all_coords()
    timings["cut"] = time.perf_counter() - t0
    t0 = time.perf_counter()
    crossed = _crossed_groups(fc.face_shell, fc.shells_in, seg)
    untouched = _untouched(fc, nr, table, seg, pieces)
    if untouched and not bipartite and fc.shells_in == 1 and signed_volume(fc.vertices, fc.faces) > 0:
        # one outward shell that nothing crosses, touches or doubles: nothing to classify
        n_patches, patches = 1, _one_outside_patch(len(pieces.triangles))
    else:
        label, n_patches = find_patches(pieces.triangles, pieces.source, pieces.cut.segment_edges, fc.face_shell)
        patches = classify_patches(coords, pieces.triangles, pieces.source, label, n_patches, fc.vertices, fc.faces,
                                   fc.face_solid, fc.face_shell, n_solids if bipartite else 1, fc.tol, flags, budget,
                                   nr.coplanar, crossed,
                                   SlabPairs.of(nr.coplanar, fc.valid, fc.face_solid if bipartite else None))
    patches.crossed = crossed
    timings["classify"] = time.perf_counter() - t0
    counts = dict(
        pairs_considered=considered, pairs_rejected_by_boxes=considered - len(pairs), pairs_tested=nr.pairs_tested,
        pairs_adjacent=nr.pairs_adjacent, pairs_coplanar=len(nr.coplanar), pairs_intersecting=len(seg.f),
        cuts=len(pieces.cut.segment_edges), new_vertices=len(table.extra), faces_cut=len(pieces.cut.faces_cut),
        vertices_merged_within_tolerance=table.merged, patches=n_patches,
    )
    return Arrangement(
        vertices=fc.vertices, faces=fc.faces, face_solid=fc.face_solid, face_shell=fc.face_shell, n_solids=n_solids,
        shells_in=fc.shells_in, tol=fc.tol, tol_derived=tolerance is None, coords=coords, triangles=pieces.triangles,
        source=pieces.source, patches=patches, flags=flags, counts=counts, timings=timings, cut=pieces.cut,
        table=table, untouched=untouched, meets_itself=_meets_itself(fc, seg),
    )


def _concatenated(meshes: Sequence[tuple[ArrayLike, ArrayLike]]) -> tuple[F64, I64, I64]:
    """The meshes as one: vertices (n,3), faces (m,3) renumbered onto them, and the mesh of each face (m,)."""
    vs, fs, solid = [], [], []
    offset = 0
    for k, (v_in, f_in) in enumerate(meshes):
        v, f = as_mesh(v_in, f_in)
        vs.append(v)
        fs.append(f + offset)
        solid.append(np.full(len(f), k, np.int64))
        offset += len(v)
    vertices = np.concatenate(vs) if vs else np.zeros((0, 3))
    faces = np.concatenate(fs) if fs else np.zeros((0, 3), np.int64)
    face_solid = np.concatenate(solid) if solid else np.zeros(0, np.int64)
    return vertices, faces, face_solid


def _narrow_phase(fc: FaceSet, pairs: I64, flags: list[Flag],
                  budget: WorkBudget | None) -> tuple[NarrowResult, PointTable, Segments]:
    """The intersection segment of each candidate pair (transversal, then along the edges of coplanar
    pairs), its ends entered in the point table (merged within tolerance)."""
    nr = intersect_pairs(fc.vertices, fc.faces, fc.face_edges, fc.normals, fc.offsets, pairs, fc.face_shell, fc.tol)
    flags.extend(nr.flags)
    n_transversal = len(nr.seg_f)
    if budget is not None:
        budget.coplanar(len(nr.coplanar))
    nr = onedge_checked(nr, fc.vertices, fc.edges, fc.tol)
    nr = with_coplanar(nr, coplanar_segments(fc.vertices, fc.faces, fc.face_edges, fc.normals, nr.coplanar, fc.tol),
                       fc.face_edges, fc.tol)
    table, p0, p1 = build_points(fc.vertices, fc.edges, nr, fc.tol, flags)
    return nr, table, _segments(nr, p0, p1, n_transversal)


def _segments(nr: NarrowResult, p0: I64, p1: I64, n_transversal: int) -> Segments:
    """The segments whose ends stayed apart, over point ids; the first n_transversal of nr's are the
    transversal pairs' (a coplanar pair has several, along edges)."""
    keep = p0 != p1
    seg = Segments(f=nr.seg_f[keep], g=nr.seg_g[keep], p0=p0[keep], p1=p1[keep],
                   onedge_f=nr.onedge_f[keep], onedge_g=nr.onedge_g[keep])
    # the segment of a transversal pair, for triple points
    seg.coplanar = np.flatnonzero(keep) >= n_transversal
    seg.by_pair = {(min(int(a), int(b)), max(int(a), int(b))): s
                   for s, (a, b) in enumerate(zip(seg.f, seg.g, strict=True)) if not seg.coplanar[s]}
    return seg


def _cut_phase(fc: FaceSet, table: PointTable, seg: Segments, flags: list[Flag],
               budget: WorkBudget | None) -> _Pieces:
    """Every face cut along its segments (paper, "Cuts", "Notches and slits"), after the points where
    segments meet one another and the edges are registered, and the rest kept whole."""
    cons = constraints_by_face(seg)
    if budget is not None:
        budget.segments(len(seg.f))
        budget.cut([len(c) for c in cons.values()])
    register_crossings(table, fc.faces, fc.face_edges, seg, cons, fc.tol, flags)
    seg.p0, seg.p1, seg.interior = merge_close_points(table, seg.p0, seg.p1, seg.interior, fc.tol)
    share_edge_points(table, fc.edges, seg, fc.tol)
    cut = cut_faces(table, fc.faces, fc.face_edges, _faces_of_split_edges(table, fc.face_edges), seg, cons, fc.tol,
                    flags)
    rest = np.ones(len(fc.faces), bool)
    rest[cut.faces_cut] = False
    rest_faces = table.vertex_remap[fc.faces[rest]]
    triangles = np.concatenate([rest_faces, cut.triangles])
    source = np.concatenate([np.flatnonzero(rest), cut.source])
    # faces collapsed by merged vertices leave the arrangement
    nondeg = (triangles[:, 0] != triangles[:, 1]) & (triangles[:, 1] != triangles[:, 2]) & (
        triangles[:, 2] != triangles[:, 0])
    return _Pieces(cut=cut, triangles=triangles[nondeg], source=source[nondeg], none_collapsed=bool(nondeg.all()))


def _faces_of_split_edges(table: PointTable, face_edges: I64) -> dict[int, list[int]]:
    """The faces of each input edge that has points on it, in face order."""
    flat = face_edges.ravel()
    edge_faces: dict[int, list[int]] = {}
    if table.edge_points:
        wanted = np.fromiter(table.edge_points.keys(), np.int64)
        hit = np.flatnonzero(np.isin(flat, wanted))
        for h in hit:
            edge_faces.setdefault(int(flat[h]), []).append(int(h // 3))
    return edge_faces


def _untouched(fc: FaceSet, nr: NarrowResult, table: PointTable, seg: Segments, pieces: _Pieces) -> bool:
    """No face crosses, touches or doubles another: no segment, no duplicate face, no merged vertex, no
    face cut or collapsed."""
    cop = nr.coplanar
    duplicates = int((fc.faces[cop[:, 0]][:, :, None] == fc.faces[cop[:, 1]][:, None, :]).any(axis=2).all(axis=1).sum())
    return (len(seg.f) == 0 and duplicates == 0 and table.merged == 0 and len(pieces.cut.faces_cut) == 0
            and pieces.none_collapsed)


def _one_outside_patch(n_triangles: int) -> Patches:
    """All triangles one patch, outside every other solid (winding number 0 in front, 1 behind)."""
    return Patches(label=np.zeros(n_triangles, np.int64), count=1, w_front=np.zeros((1, 1)), w_back=np.ones((1, 1)),
                   coincident_shell_min=np.full(1, np.iinfo(np.int64).max, np.int64), shell=np.zeros(1, np.int64))


def _meets_itself(fc: FaceSet, seg: Segments) -> B:
    """(shells,) the input shell crosses or touches itself: a segment between two of its faces."""
    shell_f = fc.face_shell[seg.f]
    return np.bincount(shell_f[shell_f == fc.face_shell[seg.g]], minlength=fc.shells_in) > 0


def _crossed_groups(face_shell: I64, n_shells: int, seg: Segments) -> I64:
    """(shells,) component of each input shell in the graph of shells joined by a crossing: a
    transversal segment through both faces (one along an edge of either is a touch)."""
    trans = ~seg.coplanar if len(seg.coplanar) == len(seg.f) else np.ones(len(seg.f), bool)
    trans &= (seg.onedge_f < 0) & (seg.onedge_g < 0)
    a, b = face_shell[seg.f[trans]], face_shell[seg.g[trans]]
    graph = coo_matrix((np.ones(len(a), np.int8), (a, b)), shape=(n_shells, n_shells))
    return connected_components(graph, directed=False)[1].astype(np.int64)
