"""The entry: arrange the input faces (broad, narrow, cut), then select the faces of each result.

Reads as the paper's recipe: removeIntersect over all faces (broad phase on boxes, faceIntersect
on the candidate pairs), cutting, then membership classification and Table 1, several results
from one arrangement ("The results of several distinct Boolean operations can thus be produced
simultaneously").
"""

from __future__ import annotations

import dataclasses
import time
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Literal

import manifold3d
import numpy as np
from numpy.typing import ArrayLike
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components

from worker.repair.geometry import corner_boxes
from worker.repair.report import IntersectionReport

from .agreement import changed_faces, disagreements
from .broad import TooManyPairs, find_box_pairs
from .budget import WorkBudget, WorkBudgetExceeded, unresolved_report
from .classify import (
    RESOLVE_INSIDE,
    Patches,
    classify_patches,
    find_patches,
    select_faces,
    touching_contact,
    touching_itself,
)
from .coincidence import SlabPairs, one_of_identical
from .coplanar import coplanar_segments, onedge_checked, with_coplanar
from .cut import CutFaces, cut_faces
from .cut_probe import probe_cut_work
from .face_tolerances import face_tolerances
from .geometry import F64, I64, B, edge_table, face_components, face_planes, signed_volume
from .narrow import Flag, intersect_pairs, pt
from .points import PointTable, build_points, merge_close_points
from .segments import Segments, constraints_by_face, share_edge_points
from .slivers import SLIVER_VOLUME, drop_open_slivers, drop_slivers, genus
from .tips import needle_tips
from .tolerances import MAX_FLAGS, MAX_MERGE_SPAN_FACTOR, Tolerances
from .touching import split_touching
from .triple_points import register_crossings

Op = Literal["union", "intersection", "difference"]

# Candidate pairs the broad phase may hand on, per face (plus a floor): beyond it the data is a
# pathological arrangement of huge overlapping slender faces and resolve gives up (input returned).
PAIRS_PER_FACE_LIMIT = 200
PAIRS_LIMIT_FLOOR = 200_000


@dataclass(frozen=True)
class IntersectionResult:
    """vertices (n,3) float64; faces (m,3) int64 outward; source_face (m,) into the concatenated inputs;
    contact (m,) bool: faces where two bodies touch face to face, kept by resolve, each body's copy
    on its own vertices (the two copies coincide)."""

    vertices: F64
    faces: I64
    source_face: I64
    report: IntersectionReport
    contact: B | None = None
    removed: F64 | None = None  # (k,3,3) the pieces removed as interior (of resolve)
    removed_source: I64 | None = None  # (k,) their input faces
    fused_contact: bool = False  # a shell's self-contact was fused because keeping it did not close


@dataclass
class _Arrangement:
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


def _as_mesh(vertices: ArrayLike, faces: ArrayLike) -> tuple[F64, I64]:
    v = np.ascontiguousarray(vertices, dtype=np.float64).reshape(-1, 3)
    f = np.ascontiguousarray(faces, dtype=np.int64).reshape(-1, 3)
    if not np.isfinite(v).all():
        raise ValueError("vertices must be finite")
    if len(f) and (f.min() < 0 or f.max() >= len(v)):
        raise ValueError("face index out of range")
    return v, f


def _arrange(meshes: Sequence[tuple[ArrayLike, ArrayLike]], tolerance: float | None, bipartite: bool,
             budget: WorkBudget | None = None, resolution: float | None = None) -> _Arrangement:
    timings: dict[str, float] = {}
    flags: list[Flag] = []
    vs, fs, solid = [], [], []
    offset = 0
    for k, (v_in, f_in) in enumerate(meshes):
        v, f = _as_mesh(v_in, f_in)
        vs.append(v)
        fs.append(f + offset)
        solid.append(np.full(len(f), k, np.int64))
        offset += len(v)
    vertices = np.concatenate(vs) if vs else np.zeros((0, 3))
    faces = np.concatenate(fs) if fs else np.zeros((0, 3), np.int64)
    face_solid = np.concatenate(solid) if solid else np.zeros(0, np.int64)
    n_solids = len(meshes)
    t0 = time.perf_counter()
    shells_in, face_shell = face_components(faces, len(vertices))
    normals, offsets, area2 = face_planes(vertices, faces)
    edges, face_edges = edge_table(faces)
    tri = vertices[faces]
    tol, valid = face_tolerances(vertices, faces, tri, area2, tolerance, resolution)
    # broad phase (paper: bounding boxes around groups of faces)
    lo, hi = _grown_boxes(tri, tol)
    ids = np.flatnonzero(valid)
    if budget is not None and not bipartite:  # a few crowded faces over the cut's budget: give up early
        probe_cut_work(vertices, faces, face_edges, normals, offsets, face_shell, tol, (lo[ids], hi[ids]), ids,
                       budget)
    pairs = _box_pairs(lo, hi, ids, face_solid, normals, offsets, tri, faces, tol, bipartite, budget)
    tip, to = needle_tips(vertices, faces, face_edges, normals, offsets, pairs, tol)
    if len(tip):  # the arrangement is of the mesh with its needle tips moved onto the faces they poked
        vertices = vertices.copy()
        vertices[tip] = to
        normals, offsets, area2 = face_planes(vertices, faces)
        tri = vertices[faces]
        lo, hi = _grown_boxes(tri, tol)
        pairs = _box_pairs(lo, hi, ids, face_solid, normals, offsets, tri, faces, tol, bipartite, budget)
    if budget is not None:
        budget.used["pairs"] = len(pairs)
    m = len(faces)
    if bipartite:
        sizes = np.bincount(face_solid, minlength=n_solids).astype(float)
        considered = int((sizes.sum() ** 2 - (sizes ** 2).sum()) // 2)
    else:
        considered = m * (m - 1) // 2
    timings["broad"] = time.perf_counter() - t0
    t0 = time.perf_counter()
    nr = intersect_pairs(vertices, faces, face_edges, normals, offsets, pairs, face_shell, tol)
    flags.extend(nr.flags)
    n_transversal = len(nr.seg_f)
    if budget is not None:
        budget.coplanar(len(nr.coplanar))
    nr = onedge_checked(nr, vertices, edges, tol)
    nr = with_coplanar(nr, coplanar_segments(vertices, faces, face_edges, normals, nr.coplanar, tol), face_edges, tol)
    table, p0, p1 = build_points(vertices, edges, nr, tol, flags)
    keep = p0 != p1
    seg = Segments(f=nr.seg_f[keep], g=nr.seg_g[keep], p0=p0[keep], p1=p1[keep],
                   onedge_f=nr.onedge_f[keep], onedge_g=nr.onedge_g[keep])
    # the segment of a transversal pair, for triple points (a coplanar pair has several, along edges)
    seg.coplanar = np.flatnonzero(keep) >= n_transversal
    seg.by_pair = {(min(int(a), int(b)), max(int(a), int(b))): s
                   for s, (a, b) in enumerate(zip(seg.f, seg.g, strict=True)) if not seg.coplanar[s]}
    timings["narrow"] = time.perf_counter() - t0
    t0 = time.perf_counter()
    cons = constraints_by_face(seg)
    if budget is not None:
        budget.segments(len(seg.f))
        budget.cut([len(c) for c in cons.values()])
    register_crossings(table, faces, face_edges, seg, cons, tol, flags)
    seg.p0, seg.p1, seg.interior = merge_close_points(table, seg.p0, seg.p1, seg.interior, tol)
    share_edge_points(table, edges, seg, tol)
    flat = face_edges.ravel()
    edge_faces: dict[int, list[int]] = {}
    if table.edge_points:
        wanted = np.fromiter(table.edge_points.keys(), np.int64)
        hit = np.flatnonzero(np.isin(flat, wanted))
        for h in hit:
            edge_faces.setdefault(int(flat[h]), []).append(int(h // 3))
    cut = cut_faces(table, faces, face_edges, edge_faces, seg, cons, tol, flags)
    rest = np.ones(m, bool)
    rest[cut.faces_cut] = False
    rest_faces = table.vertex_remap[faces[rest]]
    triangles = np.concatenate([rest_faces, cut.triangles])
    source = np.concatenate([np.flatnonzero(rest), cut.source])
    # faces collapsed by merged vertices leave the arrangement
    nondeg = (triangles[:, 0] != triangles[:, 1]) & (triangles[:, 1] != triangles[:, 2]) & (
        triangles[:, 2] != triangles[:, 0])
    triangles, source = triangles[nondeg], source[nondeg]
    coords = table.all_coords()
    timings["cut"] = time.perf_counter() - t0
    t0 = time.perf_counter()
    cop = nr.coplanar
    crossed = _crossed_groups(face_shell, shells_in, seg)
    meets_itself = np.bincount(face_shell[seg.f][face_shell[seg.f] == face_shell[seg.g]], minlength=shells_in) > 0
    duplicates = int((faces[cop[:, 0]][:, :, None] == faces[cop[:, 1]][:, None, :]).any(axis=2).all(axis=1).sum())
    untouched = (len(seg.f) == 0 and duplicates == 0 and table.merged == 0 and len(cut.faces_cut) == 0
                 and bool(nondeg.all()))
    if untouched and not bipartite and shells_in == 1 and signed_volume(vertices, faces) > 0:
        # one outward shell that nothing crosses, touches or doubles: nothing to classify
        label, n_patches = np.zeros(len(triangles), np.int64), 1
        patches = Patches(label=label, count=1, w_front=np.zeros((1, 1)), w_back=np.ones((1, 1)),
                          coincident_shell_min=np.full(1, np.iinfo(np.int64).max, np.int64),
                          shell=np.zeros(1, np.int64))
    else:
        label, n_patches = find_patches(triangles, source, cut.segment_edges, face_shell)
        patches = classify_patches(coords, triangles, source, label, n_patches, vertices, faces, face_solid,
                                   face_shell, n_solids if bipartite else 1, tol, flags, budget, nr.coplanar,
                                   crossed, SlabPairs.of(nr.coplanar, valid, face_solid if bipartite else None))
    patches.crossed = crossed
    timings["classify"] = time.perf_counter() - t0
    counts = dict(
        pairs_considered=considered, pairs_rejected_by_boxes=considered - len(pairs), pairs_tested=nr.pairs_tested,
        pairs_adjacent=nr.pairs_adjacent, pairs_coplanar=len(nr.coplanar), pairs_intersecting=len(seg.f),
        cuts=len(cut.segment_edges), new_vertices=len(table.extra), faces_cut=len(cut.faces_cut),
        vertices_merged_within_tolerance=table.merged, patches=n_patches,
    )
    return _Arrangement(
        vertices=vertices, faces=faces, face_solid=face_solid, face_shell=face_shell, n_solids=n_solids,
        shells_in=shells_in, tol=tol, tol_derived=tolerance is None, coords=coords, triangles=triangles,
        source=source, patches=patches, flags=flags, counts=counts, timings=timings, cut=cut, table=table,
        untouched=untouched, meets_itself=meets_itself,
    )


def _grown_boxes(tri: F64, tol: Tolerances) -> tuple[F64, F64]:
    """(lo, hi) (m, 3): each face's bounding box grown by the tolerance's box margin."""
    lo, hi = corner_boxes(tri)
    return lo - tol.box_grow, hi + tol.box_grow


def _box_pairs(lo: F64, hi: F64, ids: I64, face_solid: I64, normals: F64, offsets: F64, tri: F64, faces: I64,
               tol: Tolerances, bipartite: bool, budget: WorkBudget | None) -> I64:
    """(p, 2) candidate pairs of the faces ids whose grown boxes [lo, hi] overlap (``find_box_pairs``),
    within the budget's pair limit (None: PAIRS_PER_FACE_LIMIT per face)."""
    local = find_box_pairs(lo[ids], hi[ids], face_solid[ids], bipartite=bipartite,
                           planes=(normals[ids], offsets[ids], tol.face), shapes=(tri[ids], faces[ids]),
                           limit=budget.pairs_limit() if budget is not None
                           else PAIRS_PER_FACE_LIMIT * len(ids) + PAIRS_LIMIT_FLOOR)
    return ids[local]


def _shell_volumes(vertices: F64, faces: I64, face_shell: I64, n_shells: int) -> F64:
    """(shells,) |signed volume| of each input shell."""
    tri = vertices[faces]
    six_vol = np.einsum("ij,ij->i", tri[:, 0], np.cross(tri[:, 1], tri[:, 2]))
    return np.abs(np.bincount(face_shell, weights=six_vol, minlength=n_shells)) / 6


def _pinched(arr: _Arrangement, out_shell: I64, source: I64) -> bool:
    """Some input shell that neither crosses nor touches itself is in more than one output shell."""
    split = np.unique(np.stack([arr.face_shell[source], out_shell], axis=1), axis=0)[:, 0]
    pieces = np.bincount(split, minlength=arr.shells_in)
    return bool(((pieces > 1) & ~arr.meets_itself).any())


def _crossed_groups(face_shell: I64, n_shells: int, seg: Segments) -> I64:
    """(shells,) component of each input shell in the graph of shells joined by a crossing: a
    transversal segment through both faces (one along an edge of either is a touch)."""
    trans = ~seg.coplanar if len(seg.coplanar) == len(seg.f) else np.ones(len(seg.f), bool)
    trans &= (seg.onedge_f < 0) & (seg.onedge_g < 0)
    a, b = face_shell[seg.f[trans]], face_shell[seg.g[trans]]
    graph = coo_matrix((np.ones(len(a), np.int8), (a, b)), shape=(n_shells, n_shells))
    return connected_components(graph, directed=False)[1].astype(np.int64)


def _closed(faces: I64) -> bool:
    if len(faces) == 0:
        return True
    edges, fe = edge_table(faces)
    cnt = np.bincount(fe.ravel(), minlength=len(edges))
    if (cnt != 2).any():
        return False
    forward = (faces.ravel() < faces[:, [1, 2, 0]].ravel()).astype(np.int64)
    fw = np.bincount(fe.ravel(), weights=forward, minlength=len(edges))
    return bool((fw == 1).all())


def _split(vertices: F64, faces: I64, face_shell: I64, source: I64, contact: B, cut_faces: I64, layer: B,
           origin: F64) -> tuple[F64, I64, int]:
    """split_touching, an X of one shell paired across its solid wedges where that, once the sliver
    pockets it cuts off are dropped, leaves the shells and the Euler characteristic pairing across
    the empty wedges gives (the pockets of a fold go; no tunnel opens along the edge), else across
    the empty wedges."""
    split = {across: split_touching(vertices, faces, face_shell, across) for across in ("empty", "solid")}
    if np.array_equal(split["empty"][1], split["solid"][1]):
        return split["empty"]
    shape: dict[str, tuple[int, int] | None] = {}
    for across, (v, f, _) in split.items():
        if not _closed(f):
            shape[across] = None
            continue
        n, shell = face_components(f, len(v))
        v2, f2, *_, n2, _, _ = drop_slivers(v, f, source, contact, n, shell, cut_faces, layer, origin)
        edges, _ = edge_table(f2)
        shape[across] = (n2, len(np.unique(f2)) - len(edges) + len(f2))
    return split["solid"] if shape["solid"] is not None and shape["solid"] == shape["empty"] else split["empty"]


def _manifold_ok(vertices: F64, faces: I64) -> bool:
    """manifold3d accepts the result (the pipeline's and the scorer's validity test)."""
    if len(faces) == 0:
        return True
    mesh = manifold3d.Mesh(vert_properties=np.ascontiguousarray(vertices, np.float32),
                           tri_verts=np.ascontiguousarray(faces, np.uint32))
    try:
        return bool(manifold3d.Manifold(mesh).status() == manifold3d.Error.NoError)
    except Exception:  # noqa: BLE001 - manifold3d raises ManifoldError on some non-manifold input
        return False


def _unresolved(vertices: ArrayLike, faces: ArrayLike, why: str, tolerance: float | None,
                budget: WorkBudget | None = None) -> IntersectionResult:
    """The input unchanged, with a report saying why it was not resolved (closed=False: keep the input)."""
    v = np.asarray(vertices, np.float64).reshape(-1, 3)
    f = np.asarray(faces, np.int64).reshape(-1, 3)
    report = unresolved_report(v, why, tolerance, budget.used if budget is not None else None)
    return IntersectionResult(v, f, np.arange(len(f), dtype=np.int64), report)


def _select(arr: _Arrangement, op: str, itself: B | None = None) -> IntersectionResult:
    """The result of op from the arrangement; itself (patches,): where a shell touching itself is
    kept as contact (classify.touching_itself), None nowhere."""
    t0 = time.perf_counter()
    flags = list(arr.flags)
    keep_p, flip_p, dup_p = select_faces(arr.patches, op, itself)
    label = arr.patches.label
    keep, flip = keep_p[label], flip_p[label]
    layered = _layers(arr.patches)[label]
    if op == "resolve":
        keep, flip = one_of_identical(arr.coords, arr.triangles, arr.source, keep, flip, arr.vertices[arr.faces],
                                      arr.tol.face, layered)
    report = IntersectionReport(status="done", operation=op, tolerance=arr.tol.vertex, tolerance_derived=arr.tol_derived,
                                shells_in=arr.shells_in, **arr.counts)
    if op == "resolve" and arr.untouched and keep.all() and not flip.any():
        report.shells_out = arr.shells_in
        report.timings = {**arr.timings, "output": time.perf_counter() - t0}
        _finish_flags(report, flags)
        return IntersectionResult(arr.vertices, arr.faces, np.arange(len(arr.faces), dtype=np.int64), report)
    tris = arr.triangles[keep].copy()
    tris[flip[keep]] = tris[flip[keep]][:, ::-1]
    source = arr.source[keep]
    contact = touching_contact(arr.patches, itself)[label][keep] if op == "resolve" else np.zeros(len(tris), bool)
    layer = layered[keep]
    dropped = ~keep
    if dropped.any():
        t = arr.coords[arr.triangles[dropped]]
        report.area_removed_interior = float(
            0.5 * np.linalg.norm(np.cross(t[:, 1] - t[:, 0], t[:, 2] - t[:, 0]), axis=1).sum())
    report.faces_removed_interior = int(dropped.sum())
    report.coplanar_patches_dropped = int(dup_p.sum())
    used, inverse = np.unique(tris.ravel(), return_inverse=True)
    vertices = arr.coords[used]
    faces = inverse.reshape(-1, 3).astype(np.int64)
    # the |volume| of the input shell each kept face comes from: a sliver is small beside its own shells
    # (resolve's: a boolean drops no slivers)
    shell_volume = _shell_volumes(arr.vertices, arr.faces, arr.face_shell, arr.shells_in) if op == "resolve" else None
    if shell_volume is not None:
        vertices, faces, n_split = _split(vertices, faces, arr.face_shell[source], source, contact, arr.cut.faces_cut,
                                          layer, shell_volume[arr.face_shell[source]])
        if n_split:
            report.note = (f"{n_split} vertices on edges or points where solids touch were split, one copy per "
                           "solid (coincident copies: push them apart before writing float32)")
        before_slivers = vertices[faces]
        vertices, faces, source, contact, n_open = drop_open_slivers(
            vertices, faces, source, contact, arr.cut.faces_cut, genus(arr.faces, len(arr.vertices)))
        if n_open:
            flags.append(Flag("sliver_shells_dropped", [], pt(vertices.mean(axis=0)), f"{n_open} pockets of no "
                              "volume, closed where coincident copies of their points are one, dropped"))
    report.closed = _closed(faces) and _manifold_ok(vertices, faces)
    n_out, out_shell = face_components(faces, len(vertices))
    if shell_volume is not None and report.closed and n_out > arr.shells_in:
        vertices, faces, source, contact, n_out, out_shell, n_slivers = drop_slivers(
            vertices, faces, source, contact, n_out, out_shell, arr.cut.faces_cut, layer,
            shell_volume[arr.face_shell[source]])
        if n_slivers:
            flags.append(Flag("sliver_shells_dropped", [], pt(vertices.mean(axis=0)), f"{n_slivers} closed pockets "
                              f"of no volume (under {SLIVER_VOLUME:g} of the largest shell's and of their own input shells'; of cut pieces, or flat) cut "
                              "off and dropped"))
    report.shells_out = n_out
    if len(faces):
        # input shells that now share an output shell with another input shell
        nsh = int(arr.face_shell.max()) + 1
        pairs = np.unique(out_shell * nsh + arr.face_shell[source])
        per_out = np.bincount(pairs // nsh, minlength=n_out)
        report.shells_merged = int(per_out[per_out > 1].sum())
    if not report.closed:
        report.note = "some edge of the result does not have exactly two faces, or manifold3d rejects it"
        flags.append(Flag("not_closed", [], pt(vertices.mean(axis=0)) if len(vertices) else
                          (0.0, 0.0, 0.0), "some edge of the result does not have exactly two faces, or "
                          "manifold3d rejects it"))
    elif op == "resolve" and n_out > arr.shells_in and _pinched(arr, out_shell, source):
        # a union joins shells or drops them; more shells than came in means vertices merged within
        # tolerance pinched a shell apart (a fold of a stitched crack), not a union, unless the shells
        # that came apart meet themselves (the lobes of a shell crossing or folding onto itself may meet
        # at points only: split there, they are shells of their own)
        report.closed = False
        report.note = f"{arr.shells_in} shells in, {n_out} out: vertices merged within tolerance pinched a shell apart"
        flags.append(Flag("shell_split", [], pt(vertices.mean(axis=0)), f"{arr.shells_in} shells in, {n_out} "
                          "out: result not trusted"))
    elif op == "resolve" and len(faces):
        pockets = _dropped_triangles(before_slivers, vertices, faces) if len(before_slivers) > len(faces) else None
        wrong = disagreements(arr.vertices, arr.faces, vertices, faces,
                              merge_span=MAX_MERGE_SPAN_FACTOR * arr.tol.vertex, dropped=pockets)
        if not len(wrong) and pockets is not None and genus(faces, len(vertices)) > genus(arr.faces, len(arr.vertices)):
            # cavities of no volume filled cannot make a handle, but a result with handles its input has
            # not has them through folds of the shell (a turned-over needle over a crack's stitch,
            # bench/README.md fillet5): the filled cavities do not excuse it
            wrong = disagreements(arr.vertices, arr.faces, vertices, faces,
                                  merge_span=MAX_MERGE_SPAN_FACTOR * arr.tol.vertex, dropped=pockets,
                                  cavities_filled=False)
        if len(wrong):
            # a patch kept or dropped by a wrong decision: the result is closed but not the union
            report.closed = False
            report.note = f"{len(wrong)} check points inside the result but not the input, or the other way"
            flags.append(Flag("not_the_union", [], pt(wrong[0]), f"{len(wrong)} of the check points are "
                              "inside the result but not the input, or the other way: result not trusted"))
    report.timings = {**arr.timings, "output": time.perf_counter() - t0}
    _finish_flags(report, flags)
    removed = arr.coords[arr.triangles[dropped]] if op == "resolve" else None
    return IntersectionResult(vertices, faces, source.astype(np.int64), report, contact, removed,
                              arr.source[dropped] if op == "resolve" else None)


def _layers(patches: Patches) -> B:
    """(patches,) bool: a patch lying on a face of its own shell, or on a coincident face of another."""
    on_face = patches.on_own_face if patches.on_own_face is not None else np.zeros(patches.count, bool)
    return on_face | (patches.coincident_shell_min != np.iinfo(np.int64).max)


def _dropped_triangles(before: F64, vertices: F64, faces: I64) -> F64:
    """(d, 3, 3) the triangles of before (t, 3, 3) that the sliver drops took out of the result."""
    v_before = before.reshape(-1, 3)
    gone, _ = changed_faces(v_before, np.arange(len(v_before)).reshape(-1, 3), vertices, faces)
    return before[gone]


def _finish_flags(report: IntersectionReport, flags: list[Flag]) -> None:
    report.flags_total = len(flags)
    report.flags = [IntersectionReport.Flag(kind=f.kind, faces=f.faces, point=f.point, note=f.note)
                    for f in flags[:MAX_FLAGS]]
    if flags:
        report.status = "flagged"


def resolve_intersections(vertices: ArrayLike, faces: ArrayLike, *, tolerance: float | None = None,
                          resolution: float | None = None, made: ArrayLike | None = None) -> IntersectionResult:
    """One mesh, possibly several overlapping or self-intersecting closed shells: the boundary of
    {|winding number| >= 1} (internal faces removed, cavities kept, overlapping shells merged; a pocket
    where a shell folds over itself, wound -1, counts as solid, as a slicer's nonzero rule fills it).
    Shells that only touch face to face stay two bodies, and so do two layers of one shell's input
    surface lying back to back (classify.touching_itself). ``resolution``: how far apart the input's
    coordinates are known to lie (a float32 file: ``tolerances.float32_step``): the derived tolerance
    is raised to it when every face is wide enough (``tolerances.resolution_tolerance``), and where
    that gives no closed result the derived one is tried; where the derived one was kept for faces
    too thin and gives no closed result, the resolution held down only by thin faces that meet
    another face is tried. ``made`` (m,) bool: faces the repair made (fills, stitches), not the input's
    surface: where they lie on their own shell the layers fuse (None: every face is the input's).

    A mesh with no intersecting, touching or coplanar pair and no interior shell comes back unchanged
    (the same arrays, in the same order). A shell lying wholly inside another is removed even without
    intersections: it bounds no part of the union.
    """
    v, f = _as_mesh(vertices, faces)  # bad input (non-finite, out of range) is the caller's error
    by_repair = np.zeros(len(f), bool) if made is None else np.asarray(made, bool).reshape(len(f))
    budget = WorkBudget(len(f))
    result = _resolve(v, f, tolerance, budget, resolution, by_repair)
    if result.report.closed and result.fused_contact and resolution and tolerance is None:
        tri, area2 = v[f], face_planes(v, f)[2]
        round_off = face_tolerances(v, f, tri, area2, None, None)[0].vertex
        kept = _at_meeting_resolution(v, f, resolution, round_off, result, by_repair)
        if kept is not result and not kept.fused_contact:
            return kept
    if result.report.closed or not resolution or tolerance is not None or budget.gave_up:
        return result
    tri, area2 = v[f], face_planes(v, f)[2]
    round_off = face_tolerances(v, f, tri, area2, None, None)[0].vertex
    raised = face_tolerances(v, f, tri, area2, None, resolution)[0].vertex
    if raised <= round_off:
        return _at_meeting_resolution(v, f, resolution, round_off, result, by_repair)
    # where the file's resolution gives no closed result, round-off may (a filleted box's crack
    # stitches a few float32 steps apart, bench/README.md): the data is finer than it claims there
    at_round_off = _resolve(v, f, None, WorkBudget(len(f)), made=by_repair)
    if not at_round_off.report.closed:
        return result
    at_round_off.report.note = "; ".join(filter(None, [
        at_round_off.report.note, f"closed at the round-off tolerance {round_off:.3g}; at the file's coordinate "
        f"resolution ({raised:.3g}) it did not: {result.report.note}"]))
    return at_round_off


def _at_meeting_resolution(v: F64, f: I64, resolution: float, round_off: float, result: IntersectionResult,
                           made: B) -> IntersectionResult:
    """Round-off was kept for faces narrower than the resolution asks and gave ``result``, not closed:
    the resolution held down only by thin faces that meet another face (face_tolerances' meeting_only;
    nebulacloud's bed: a leg's cut curve open by one float32 step at round-off), if that closes."""
    tri, area2 = v[f], face_planes(v, f)[2]
    meeting = face_tolerances(v, f, tri, area2, None, resolution, meeting_only=True)[0].vertex
    if meeting <= round_off:
        return result
    raised = _resolve(v, f, meeting, WorkBudget(len(f)), made=made)
    if not raised.report.closed:
        return result
    raised.report.tolerance_derived = True
    raised.report.note = "; ".join(filter(None, [
        raised.report.note, f"closed at the file's coordinate resolution ({meeting:.3g}), which only faces meeting "
        f"nothing but their neighbours were too thin for; at round-off ({round_off:.3g}) it did not: "
        f"{result.report.note}"]))
    return raised


def _resolve(vertices: ArrayLike, faces: ArrayLike, tolerance: float | None, budget: WorkBudget | None,
             resolution: float | None = None, made: B | None = None) -> IntersectionResult:
    """resolve_intersections under a work budget (None: unlimited but for the pair limit)."""
    try:
        if budget is not None:
            budget.faces()
        arr = _arrange([(vertices, faces)], tolerance, bipartite=False, budget=budget, resolution=resolution)
        return _select_resolve(arr, made)
    except (TooManyPairs, WorkBudgetExceeded) as e:
        if budget is not None:
            budget.gave_up = str(e)
        return _unresolved(vertices, faces, str(e), tolerance, budget)
    except Exception as e:  # noqa: BLE001 - the pipeline keeps the input; the report says why
        return _unresolved(vertices, faces, f"{type(e).__name__}: {e}", tolerance, budget)


def _select_resolve(arr: _Arrangement, made: B | None) -> IntersectionResult:
    """The resolve with a shell's input surface touching itself face to face kept as contact
    (classify.touching_itself); where that does not close (a stitched fold whose layers touch, kept,
    pinches the shell), fused as before. made: (input faces,) the repair's, not the input's."""
    by_repair = np.zeros(arr.patches.count, bool)
    if made is not None and made.any():
        by_repair = np.bincount(arr.patches.label, weights=made[arr.source], minlength=arr.patches.count) > 0
    itself = touching_itself(arr.patches, ~by_repair)
    if itself.any():
        kept = _select(arr, "resolve", itself)
        if kept.report.closed:
            return kept
    fused = _select(arr, "resolve")
    if itself.any() and fused.report.closed:
        fused = dataclasses.replace(fused, fused_contact=True)
        fused.report.note = "; ".join(filter(None, [fused.report.note, "where a shell touches itself face to face "
                                                    "its layers are fused: kept apart, the result did not close"]))
    return fused


def boolean_meshes(
    meshes: Sequence[tuple[ArrayLike, ArrayLike]], op: Op, *, tolerance: float | None = None,
) -> IntersectionResult:
    """union, intersection (common to all) or difference (the first minus the union of the rest).

    Each input is taken to be a closed solid without self-intersections: only pairs of faces from
    different inputs are intersected (run resolve_intersections on an input first otherwise).
    """
    if op not in ("union", "intersection", "difference"):
        raise ValueError(f"unknown operation {op!r}")
    if len(meshes) < 1:
        raise ValueError("need at least one mesh")
    return _select(_arrange(meshes, tolerance, bipartite=True), op)


def split_sheet(sheet: tuple[ArrayLike, ArrayLike], solid: tuple[ArrayLike, ArrayLike], *,
                tolerance: float | None = None) -> tuple[F64, I64, B]:
    """The open sheet cut along the surface of the closed solid: its pieces (k,3,3), the sheet face each
    came from (k,), and whether each lies inside the solid (k,) bool. Decided by the solid's winding
    number alone, averaged over the piece's two sides (a piece on the solid's surface counts 1/2:
    outside): a sheet is no solid, and its own winding number, ±1/2 off a flat one, drifts with
    the sheet's curvature, so a difference and an intersection (each asking the sheet's inside to
    change across the piece) both drop pieces of a curved one."""
    arr = _arrange([sheet, solid], tolerance, bipartite=True)
    mine = np.flatnonzero(arr.source < len(_as_mesh(*sheet)[1]))
    w_solid = 0.5 * (arr.patches.w_front[:, 1] + arr.patches.w_back[:, 1])
    inside = np.abs(w_solid[arr.patches.label[mine]]) >= RESOLVE_INSIDE
    return arr.coords[arr.triangles[mine]], arr.source[mine], inside


def boolean_all(
    meshes: Sequence[tuple[ArrayLike, ArrayLike]], *, tolerance: float | None = None,
) -> dict[str, IntersectionResult]:
    """union, intersection and difference from one arrangement."""
    if len(meshes) < 1:
        raise ValueError("need at least one mesh")
    arr = _arrange(meshes, tolerance, bipartite=True)
    return {op: _select(arr, op) for op in ("union", "intersection", "difference")}
