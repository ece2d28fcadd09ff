"""Cutting: each face touched by a segment or by a split edge is re-triangulated over the planar
arrangement of its (split) edges and its segments.

Paper, "Cuts" / "Notches and slits" and Figs. 11-16: a face is partitioned along its cutting
intervals; where the paper relinks contours, we take the arrangement's regions (with slits and
holes) and triangulate each. Consistency with the neighbours comes from the shared registries:
edge points (one list per undirected input edge, Fig. 12) and segment points (one list per face
pair, so both faces split an intersection segment at the same vertices), filled beforehand
(triple_points.register_crossings, segments.share_edge_points). A face cut by one chord only is
cut in bulk (chords.py).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .chords import cut_single_chords, single_chord
from .flags import Flag
from .geometry import F64, I64
from .points import PointTable
from .segments import Segments
from .tolerances import Tolerances
from .triangulate import FaceRegions, face_regions, finish_faces


@dataclass
class CutFaces:
    triangles: I64  # (t,3) point ids
    source: I64  # (t,) input face
    faces_cut: I64  # input faces replaced by their triangles
    segment_edges: I64  # (c,2) point-id pairs on intersection segments (the patch borders)


def cut_faces(
    table: PointTable, faces: I64, face_edges: I64, edge_faces: dict[int, list[int]], seg: Segments,
    cons: dict[int, list[int]], tol: Tolerances, flags: list[Flag],
) -> CutFaces:
    """Re-triangulate every face with a constraint segment or a split edge."""
    remap = table.vertex_remap
    coords = table.all_coords()
    order = _faces_to_cut(table, edge_faces, cons)
    axes = _projection_axes(coords[remap[faces[order]]] if len(order) else np.zeros((0, 3, 3)))
    seg_edges: list[tuple[int, int]] = []
    pending: list[tuple[int, I64 | FaceRegions]] = []  # (face, its triangles or its regions to finish), in order
    simple: list[tuple[int, ...]] = []  # (face, c0, c1, c2, edge of p, p, edge of q, q): cut in bulk below
    corner_rows = remap[faces[order]].tolist()
    edge_rows = face_edges[order].tolist()
    for idx, f in enumerate(order.tolist()):
        corners = corner_rows[idx]
        if len(set(corners)) < 3:
            continue
        chord = single_chord(table, corners, edge_rows[idx], cons.get(f, ()), seg)
        if chord is not None:
            simple.append((f, *corners, *chord))
            continue
        cut, on_segments = _cut_face(coords, table, f, corners, edge_rows[idx], cons.get(f, ()), seg, tol,
                                     axes[idx])
        pending.append((f, cut))
        seg_edges.extend(on_segments)
    tris, src, done = _finished(pending, tol, flags)
    if simple:
        t, src_s, done_s, chords = cut_single_chords(coords, np.asarray(simple, np.int64))
        tris.append(t)
        src.append(src_s)
        done.extend(done_s.tolist())
        seg_edges.extend(map(tuple, chords.tolist()))  # type: ignore[arg-type]
    return CutFaces(
        triangles=np.concatenate(tris).astype(np.int64) if tris else np.zeros((0, 3), np.int64),
        source=np.concatenate(src) if src else np.zeros(0, np.int64),
        faces_cut=np.asarray(done, np.int64),
        segment_edges=np.asarray(sorted(set(seg_edges)), np.int64).reshape(-1, 2),
    )


def _faces_to_cut(table: PointTable, edge_faces: dict[int, list[int]], cons: dict[int, list[int]]) -> I64:
    """(k,) sorted: the faces with a segment inside and the faces of every split edge."""
    todo = set(cons)
    for e in table.edge_points:
        todo.update(edge_faces.get(e, ()))
    return np.asarray(sorted(todo), np.int64)


def _projection_axes(tri: F64) -> list[tuple[int, int]]:
    """Per face (k,3,3), the two axes kept by the projection dropping its normal's dominant axis, in the
    order that keeps the face's orientation (cyclic order when that axis is positive)."""
    normal = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    dom = np.argmax(np.abs(normal), axis=1)
    positive = normal[np.arange(len(tri)), dom] > 0
    ax1 = np.where(positive, (dom + 1) % 3, (dom + 2) % 3).tolist()
    ax2 = np.where(positive, (dom + 2) % 3, (dom + 1) % 3).tolist()
    return list(zip(ax1, ax2, strict=True))


def _cut_face(
    coords: F64, table: PointTable, f: int, corners: list[int], e_ids: list[int], segs: list[int] | tuple[()],
    seg: Segments, tol: Tolerances, axes: tuple[int, int],
) -> tuple[I64 | FaceRegions, list[tuple[int, int]]]:
    """One face's triangles (a needle's fans) or its regions still to triangulate, and the edges of its
    arrangement lying on intersection segments."""
    cxyz = [coords[c] for c in corners]
    chain, on_edge = _boundary_walk(coords, table, corners, e_ids, cxyz)
    edges: set[tuple[int, int]] = set()
    for i in range(len(chain)):
        a, b = chain[i], chain[(i + 1) % len(chain)]
        if a != b:
            edges.add((min(a, b), max(a, b)))
    n_boundary = len(edges)
    on_segments: list[tuple[int, int]] = []
    for s in segs:
        p, q = int(seg.p0[s]), int(seg.p1[s])
        if any(p in oe and q in oe for oe in on_edge):
            continue  # lies along an edge: splitting the edge is all it does here
        inner = seg.interior.get(s, set()) - {p, q}
        line = [p, *_order_along(coords, inner, coords[p], coords[q]), q]
        for a, b in zip(line[:-1], line[1:], strict=True):
            if a != b:
                edges.add((min(a, b), max(a, b)))
                on_segments.append((min(a, b), max(a, b)))
    if len(edges) == n_boundary and _needle(cxyz, tol):
        # a face of no width (within tolerance: collinear corners, a sliver left by stitching) split
        # only on its edges: fans over its boundary keep every edge shared; the loops of a
        # zero-area polygon have no inside to triangulate
        return _fan_boundary(chain), on_segments
    return face_regions(coords, f, corners, cxyz, edges, tol, axes), on_segments


def _boundary_walk(coords: F64, table: PointTable, corners: list[int], e_ids: list[int],
                   cxyz: list[F64]) -> tuple[list[int], list[set[int]]]:
    """The face's boundary as a closed walk over its corners and the points on its edges, in order; and
    per edge k, the points on it (its two corners included)."""
    on_edge: list[set[int]] = []
    chain: list[int] = []
    for k in range(3):
        pts = table.edge_points.get(e_ids[k], set()) - set(corners)
        on_edge.append(pts | {corners[k], corners[(k + 1) % 3]})
        chain.append(corners[k])
        chain.extend(_order_along(coords, pts, cxyz[k], cxyz[(k + 1) % 3]))
    return chain, on_edge


def _order_along(coords: F64, pts: set[int], a: F64, b: F64) -> list[int]:
    if len(pts) < 2:
        return list(pts)
    ids = np.fromiter(pts, np.int64, len(pts))
    return [int(i) for i in ids[np.argsort((coords[ids] - a) @ (b - a), kind="stable")]]


def _finished(pending: list[tuple[int, I64 | FaceRegions]], tol: Tolerances,
              flags: list[Flag]) -> tuple[list[I64], list[I64], list[int]]:
    """The pending faces' triangles (their regions triangulated at once, finish_faces), the input face of
    each triangle, and the faces cut, in order; a face whose regions gave nothing is left out."""
    tris: list[I64] = []
    src: list[I64] = []
    done: list[int] = []
    parts = [t for _, t in pending if isinstance(t, FaceRegions)]
    finished = iter(finish_faces(parts, tol, flags))
    for f, t in pending:
        tf = next(finished) if isinstance(t, FaceRegions) else t
        if tf is None:
            continue
        tris.append(tf)
        src.append(np.full(len(tf), f, np.int64))
        done.append(f)
    return tris, src, done


def _needle(cxyz: list[F64], tol: Tolerances) -> bool:
    """Is the triangle narrower than the vertex tolerance (its height over the longest side)?"""
    a, b, c = cxyz
    longest = max(float(np.linalg.norm(b - a)), float(np.linalg.norm(c - b)), float(np.linalg.norm(a - c)))
    return float(np.linalg.norm(np.cross(b - a, c - a))) <= tol.vertex * longest


def _fan_boundary(chain: list[int]) -> I64:
    """Triangles over a closed boundary walk: steps back along the edge just taken (a, b, a: a needle
    whose edge points merged with its other edges') cancel, the rest splits at repeated points into
    simple cycles, each fanned from its first point (orientation kept)."""
    cycles = _simple_cycles(_without_backtracks(chain))
    tris = [(cy[0], cy[i], cy[i + 1]) for cy in cycles if len(cy) >= 3 for i in range(1, len(cy) - 1)]
    return np.asarray(tris, np.int64).reshape(-1, 3)


def _without_backtracks(chain: list[int]) -> list[int]:
    """The closed walk without repeated points in a row and without steps a, b, a (cancelled in pairs)."""
    ring = [c for i, c in enumerate(chain) if c != chain[i - 1]]
    changed = True
    while changed and len(ring) >= 3:
        changed = False
        n = len(ring)
        for i in range(n):
            if ring[i - 1] == ring[(i + 1) % n]:
                drop = {i, (i + 1) % n}
                ring = [c for k, c in enumerate(ring) if k not in drop]
                changed = True
                break
    return ring


def _simple_cycles(ring: list[int]) -> list[list[int]]:
    """The closed walk split at its repeated points into simple cycles."""
    cycles: list[list[int]] = []
    stack: list[int] = []
    for c in ring:
        if c in stack:
            k = stack.index(c)
            cycles.append(stack[k:])
            stack = stack[:k + 1]
        else:
            stack.append(c)
    cycles.append(stack)
    return cycles
