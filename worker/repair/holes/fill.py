"""Hole filling: minimum-weight triangulation of each remaining border loop (Barequet & Sharir §6.2).

``fill_holes`` closes every loop handed to it:

1. Each loop is triangulated by Klincsek's dynamic programme (§6.2) with the paper's weight
   F = 0.85·Area + 0.05·Perimeter + 0.10·R, R the largest/smallest edge ratio (§8), traced
   back without recursion. Chords that already are mesh edges are avoided (lexicographically:
   fewest such chords first, then least weight) so the fill makes no edge with three faces;
   when no triangulation avoids one, the note says so.
2. A loop with more than ``max_dp_vertices`` vertices is first cut by chords between roughly
   opposite loop vertices until every piece is small enough (§7: the DP is O(n³) time,
   O(n²) memory); each piece is triangulated on its own (method ``"dp_split"``).
3. A loop with at least ``fair_min_vertices`` vertices gets a patch that follows the
   surrounding surface (Liepa 2003, see ``fairing.py``): the DP triangles are refined to the
   loop's edge length (at most ``max_patch_vertices_per_loop_vertex``·l new vertices; beyond
   that the target length grows) and the new vertices solve Δ²x = 0 with the loop and its
   outer ring of neighbours fixed. Loop edges are never split, so the patch boundary is
   exactly the loop and the mesh stays watertight (method ``"dp_refined_faired"``; the note
   tells whether the loop was also split). A faired patch that leaves the loop's box by more
   than half its diagonal, or a singular system, falls back to the refined unfaired patch.
4. Before fairing, such a loop (of at most ``max_dp_vertices``) is tried on an analytic
   surface (``surface_fit.py``): a CAD tessellation's vertices lie on their faces' surfaces,
   so the loop of a dropped face lies on that face's plane, sphere, cylinder or cone. The loop
   is developed onto the plane, triangulated there by the DP with the chords that leave the
   polygon ruled out, refined and lifted onto the surface (methods ``"dp_refined_plane"``,
   ``"_sphere"``, ``"_cylinder"``, ``"_cone"``; the note names the surface). Fairing would take
   its slope from the faces around the loop, which at a CAD part's sharp edges is the wrong one.
   Two more shapes of dropped face span several loops and are filled first, as one patch: a
   whole cylinder or cone face (two loops once around one axis: a band) and a planar face with
   inner loops (cut open by seams to the outer loop); the other loops' reports say so.

Small loops that share no vertex with another loop and have no existing chord are
independent; they are triangulated together, one batched DP per loop size.

Degenerate loops: consecutive repeated indices (a zero-length border edge) are dropped, with
a note. A loop of fewer than three distinct vertices (a doubled edge a→b→a, whose two border
edges already pair up) gets no triangle; a loop that passes a vertex twice is cut at the
repeated vertex into simple cycles, each triangulated by the plain DP (no refinement). Both are
reported with method ``"degenerate"`` and a note.
"""

from __future__ import annotations

import logging
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from worker.repair.errors import InvalidMeshError
from worker.repair.geometry import (
    corner_areas,
    corner_normals,
    directed_edge_keys,
    edge_key_ends,
    edge_keys,
    loop_perimeters,
    orient2d,
    ranges,
)
from worker.repair.holes.fairing import fair_vertices, refine_patch
from worker.repair.holes.surface_fit import SurfaceFit, axial_cut, fit_surface
from worker.repair.report import HoleReport
from worker.repair.tolerances import (
    COORDINATE_PRECISION,
    FIT_TOLERANCE,
    MAX_EDGE_RATIO,
    MAX_FACET_ANGLE,
    OUTSIDE_CHORD,
    SEAM_TRIES,
    TUBE_MAX_LENGTH,
    TUBE_MAX_LOOPS,
    TUBE_MAX_SIZE_RATIO,
    TUBE_MAX_TILT,
    TUBE_MIN_VERTICES,
)
from worker.repair.topology.adjacency import sorted_contains

logger = logging.getLogger(__name__)

# Methods of the patches that lie on a surface fitted through the loop itself: determined by
# the input, not made up (the refusal of invented shells does not count them as added area).
SURFACE_METHODS = ("dp_refined_plane", "dp_refined_sphere", "dp_refined_cylinder", "dp_refined_cone")


@dataclass(frozen=True)
class HoleFillResult:
    """Filled mesh: ``vertices[:n] == vertices_in``, ``faces[:m] == faces_in``.

    vertices : (n', 3) float64 — input vertices, then the patch vertices added by refinement
    faces : (m', 3) int64 — input faces, then the fill triangles
    hole_face : (m' - m,) int64 — hole id (index into ``loops``) of each added face
    reports : one HoleReport per loop, in the order of ``loops``
    filled_with : (h,) int64 — for each loop, the hole id whose faces close it: itself, or the
        first loop of the band or planar face it was filled together with
    """

    vertices: np.ndarray
    faces: np.ndarray
    hole_face: np.ndarray
    reports: tuple[HoleReport, ...]
    filled_with: np.ndarray


def triangulate_polygon_min_weight(
    points: np.ndarray,
    weights: tuple[float, float, float] = (0.85, 0.05, 0.10),
    *,
    forbidden: np.ndarray | None = None,
) -> np.ndarray:
    """Minimum-weight triangulation of a closed 3-D polygon (Klincsek DP, §6.2).

    points : (n, 3) float64 — the polygon v_0 … v_{n-1} (closing edge v_{n-1} v_0)
    weights : (w_A, w_P, w_R) of F = w_A·Area + w_P·Perimeter + w_R·(longest / shortest edge)
    forbidden : (e, 2) int64 — optional chords (local index pairs) to avoid: the result has the
        fewest forbidden chords possible and, among those, the least total weight
    returns : (n - 2, 3) int64 — triangles (i, m, k) with i < m < k, i.e. oriented like the
        polygon; empty for n < 3
    """
    pts = np.asarray(points, dtype=np.float64)
    n = len(pts)
    if n < 3:
        return np.empty((0, 3), dtype=np.int64)
    bad = None
    if forbidden is not None and len(forbidden):
        f = np.asarray(forbidden, dtype=np.int64).reshape(-1, 2)
        bad = np.zeros((1, n, n), dtype=np.int64)
        bad[0, f[:, 0], f[:, 1]] = 1
        bad[0, f[:, 1], f[:, 0]] = 1
        idx = np.arange(n)
        bad[0, idx, (idx + 1) % n] = 0  # loop edges are not chords
        bad[0, (idx + 1) % n, idx] = 0
        if not bad.any():
            bad = None
    return _min_weight_batch(pts[None], weights, bad)[0]


def _min_weight_batch(
    pts: np.ndarray, weights: tuple[float, float, float], bad: np.ndarray | None
) -> np.ndarray:
    """Klincsek's DP for h polygons of n vertices at once: pts (h, n, 3) → (h, n-2, 3) int64.

    W[i,k] = min_{i<m<k} W[i,m] + W[m,k] + F(v_i, v_m, v_k) (§6.2, steps 1-3). The min over m is
    taken for all polygons and all i of one span d = k - i at once, on (h, d-1, n-d) arrays,
    so the Python loop runs n times. bad (h, n, n) marks chords to avoid (counted first).
    """
    h, n, _ = pts.shape
    if n == 3:
        return np.tile(np.array([[0, 1, 2]], dtype=np.int64), (h, 1, 1))
    w_area, w_perimeter, w_ratio = weights
    # Span-major layout so that every per-span slice below is contiguous: for a pair quantity
    # X, X_start[:, s, i] = X(i, i+s) and X_end[:, s, k] = X(k-s, k).
    span = np.arange(n)[:, None]
    start = np.arange(n)[None, :]
    other = (start + span) % n  # wraps for i + s >= n; those entries are never read
    back = (start - span) % n
    delta = pts[:, other] - pts[:, start]  # (h, s, i, 3): v_{i+s} - v_i
    len_start = np.sqrt(np.einsum("...j,...j->...", delta, delta))
    len_end = len_start[:, span, back]
    # (v_m - v_i) × (v_k - v_i) = c(i,m) + c(m,k) - c(i,k) with c(p,q) = v_p × v_q, taken about
    # the centroid and pre-scaled so that the norm of the sum is w_A·Area.
    centred = (pts - pts.mean(axis=1, keepdims=True)) * np.sqrt(0.5 * w_area)
    cross = np.cross(centred[:, start], centred[:, other])  # (h, s, i, 3)
    comps = [np.ascontiguousarray(cross[..., a]) for a in range(3)]
    comps_end = [c[:, span, back] for c in comps]
    ratio_start = w_ratio * len_start
    ratio_end = w_ratio * len_end
    # The perimeter term is a sum over edges, so it is carried with the sub-polygon weights:
    # acc_*[:, s, ·] = W(i, i+s) + w_P·|v_i v_{i+s}|.
    acc_start = w_perimeter * len_start
    acc_end = w_perimeter * len_end
    arg = np.zeros((h, n, n), dtype=np.int64)  # arg[:, s, i]: m - i of the best apex for (i, i+s)
    if bad is not None:
        bad_start = bad[:, start, other]
        c_start = np.zeros((h, n, n), dtype=np.int64)
        c_end = np.zeros((h, n, n), dtype=np.int64)
    buf = np.empty(h * n * n)
    tmp = np.empty(h * n * n)
    rows_h, cols_n = np.arange(h)[:, None], np.arange(n)[None, :]
    # 0/0 edge ratios (coincident points) become the cap through fmin
    with np.errstate(divide="ignore", invalid="ignore"):
        for d in range(2, n):
            cols = n - d
            rows, rev = slice(1, d), slice(d - 1, 0, -1)
            shape = (h, d - 1, cols)
            area = buf[: h * (d - 1) * cols].reshape(shape)
            t = tmp[: h * (d - 1) * cols].reshape(shape)
            for a, (comp, comp_end) in enumerate(zip(comps, comps_end, strict=True)):
                out = area if a == 0 else t
                np.add(comp[:, rows, :cols], comp_end[:, rev, d:], out=out)
                out -= comp[:, d, None, :cols]
                np.square(out, out=out)
                if a:
                    area += t
            np.sqrt(area, out=area)
            longest = np.maximum(ratio_start[:, rows, :cols], ratio_end[:, rev, d:], out=t)
            np.maximum(longest, ratio_start[:, d, None, :cols], out=longest)
            shortest = np.minimum(len_start[:, rows, :cols], len_end[:, rev, d:])
            np.minimum(shortest, len_start[:, d, None, :cols], out=shortest)
            np.divide(longest, shortest, out=longest)
            cand = np.fmin(longest, w_ratio * MAX_EDGE_RATIO, out=longest)
            cand += area
            cand += acc_start[:, rows, :cols]
            cand += acc_end[:, rev, d:]
            if bad is not None:
                count = c_start[:, rows, :cols] + c_end[:, rev, d:]
                cmin = count.min(axis=1)
                cand[count != cmin[:, None, :]] = np.inf
                c_start[:, d, :cols] = c_end[:, d, d:] = cmin + bad_start[:, d, :cols]
            j = np.argmin(cand, axis=1)  # (h, cols)
            best = cand[rows_h, j, cols_n[:, :cols]]
            best += w_perimeter * len_start[:, d, :cols]
            acc_start[:, d, :cols] += best
            acc_end[:, d, d:] += best
            arg[:, d, :cols] = j + 1

    # Trace(0, n-1) (§6.2, step 4), level by level for all polygons instead of recursively.
    b = np.arange(h)
    lo = np.zeros(h, dtype=np.int64)
    hi = np.full(h, n - 1, dtype=np.int64)
    found = []
    while len(lo):
        o = lo + arg[b, hi - lo, lo]
        found.append(np.stack([b, lo, o, hi], axis=1))
        b, lo, hi = np.concatenate([b, b]), np.concatenate([lo, o]), np.concatenate([o, hi])
        keep = hi - lo >= 2
        b, lo, hi = b[keep], lo[keep], hi[keep]
    tris = np.concatenate(found)
    tris = tris[np.argsort(tris[:, 0], kind="stable")]
    return tris[:, 1:].reshape(h, n - 2, 3)


def fill_holes(
    vertices: np.ndarray,
    faces: np.ndarray,
    loops: Sequence[np.ndarray],
    *,
    weights: tuple[float, float, float] = (0.85, 0.05, 0.10),
    max_dp_vertices: int = 400,
    fair_min_vertices: int = 24,
    max_patch_vertices_per_loop_vertex: float = 4.0,
) -> HoleFillResult:
    """Close every border loop with a triangulated patch (§6.2).

    vertices : (n, 3) float64
    faces : (m, 3) int64
    loops : sequence of (l_i,) int64 — directed simple border cycles, running the way their
        border edges run in their faces (face (a, b, c) with border edge a→b ⇒ loop a→b)
    max_patch_vertices_per_loop_vertex : the refined patch of a loop of l vertices gets at most
        this many·l new vertices (its target edge length grows when the loop is large)

    Fill triangles use each border edge a→b as b→a, so a consistently oriented input stays
    consistently oriented and each closed loop becomes watertight. Hole ids are loop indices.
    """
    verts = np.asarray(vertices, dtype=np.float64)
    tris = np.asarray(faces, dtype=np.int64)
    if verts.ndim != 2 or verts.shape[1] != 3 or tris.ndim != 2 or tris.shape[1] != 3:
        raise InvalidMeshError("vertices must be (n, 3) and faces (m, 3)")
    nv = len(verts)
    if max_dp_vertices < 3:
        raise ValueError("max_dp_vertices must be at least 3")
    clean = [np.asarray(loop, dtype=np.int64).ravel() for loop in loops]
    every = np.concatenate(clean) if clean else np.empty(0, dtype=np.int64)
    if len(every) and (every.min() < 0 or every.max() >= nv):
        raise InvalidMeshError("a hole loop refers to a vertex that does not exist")

    mesh = _MeshEdges(tris, nv, clean)
    reports: list[HoleReport | None] = [None] * len(clean)
    face_parts: list[np.ndarray] = []
    id_parts: list[np.ndarray] = []

    added_points: list[np.ndarray] = []
    n_points = nv
    in_tube = np.zeros(len(clean), dtype=bool)
    filled_with = np.arange(len(clean), dtype=np.int64)
    def take(hole_id: int, fill: _Fill) -> None:
        """Add a fill's points and faces (numbered from ``n_points``) and report it."""
        nonlocal n_points
        if len(fill.points):
            added_points.append(fill.points)
            n_points += len(fill.points)
        face_parts.append(fill.faces)
        id_parts.append(np.full(len(fill.faces), hole_id, dtype=np.int64))
        mesh.add(fill.faces)
        reports[hole_id] = _report(hole_id, verts, fill, _area(verts, fill, n_points - len(fill.points)))

    for i, j in _tube_candidates(verts, clean, max_dp_vertices):
        if in_tube[i] or in_tube[j]:
            continue
        tube = _fill_tube(
            verts, mesh, clean[i], clean[j], n_points, weights, max_patch_vertices_per_loop_vertex
        )
        if tube is None:
            continue
        in_tube[[i, j]] = True
        filled_with[j] = i
        fill, partner = tube
        take(i, fill)
        reports[j] = _report(j, verts, partner, 0.0)

    for group in _planar_groups(verts, clean, in_tube, max_dp_vertices):
        made = _fill_planar_group(
            verts, mesh, [clean[k] for k in group], n_points, weights, max_patch_vertices_per_loop_vertex
        )
        if made is None:
            continue
        in_tube[group] = True
        filled_with[group] = group[0]
        fill, partners = made
        take(group[0], fill)
        for k, partner in zip(group[1:], partners, strict=True):
            reports[k] = _report(k, verts, partner, 0.0)

    batched = _fill_small_batched(
        verts,
        mesh,
        clean,
        weights,
        min(fair_min_vertices - 1, max_dp_vertices),
        face_parts,
        id_parts,
        reports,
        skip=in_tube,
    )

    for hole_id, loop in enumerate(clean):
        if batched[hole_id]:
            continue
        fill = _fill_one(
            verts,
            mesh,
            loop,
            n_points,
            weights,
            max_dp_vertices,
            fair_min_vertices,
            max_patch_vertices_per_loop_vertex,
        )
        take(hole_id, fill)

    new_faces = np.concatenate(face_parts) if face_parts else np.empty((0, 3), dtype=np.int64)
    hole_face = np.concatenate(id_parts) if id_parts else np.empty(0, dtype=np.int64)
    order = np.argsort(hole_face, kind="stable")
    out_v = np.concatenate([verts, *added_points])
    out_f = np.concatenate([tris, new_faces[order]]).astype(np.int64)
    return HoleFillResult(
        out_v, out_f, hole_face[order], tuple(r for r in reports if r is not None), filled_with
    )


def _fill_small_batched(
    verts, mesh, loops, weights, max_n, face_parts, id_parts, reports, *, skip
) -> np.ndarray:
    """Plain-DP fill of the small loops that are independent, one batched DP per loop size.

    A loop qualifies if it has 3…max_n vertices, none shared with any loop (itself included:
    no repeated vertex) and no chord that already is a mesh edge; the rest (those that need
    splitting, refinement, chord avoidance or a cut at a repeated vertex) go one by one.
    Appends to face_parts / id_parts, fills reports; returns the (h,) bool "done" mask, which
    includes the loops of ``skip`` (h,) bool (filled already).
    """
    done = np.array(skip, dtype=bool)
    if not loops:
        return done
    sizes = np.array([len(lp) for lp in loops])
    sizes[done] = 0
    owners = np.bincount(np.concatenate(loops), minlength=mesh.nv)  # loops on each vertex
    for n in np.unique(sizes[(sizes >= 3) & (sizes <= max_n)]).tolist():
        ids = np.nonzero(sizes == n)[0]
        stack = np.stack([loops[i] for i in ids])  # (h, n)
        ok = (owners[stack] == 1).all(axis=1)
        if n >= 4:
            p, q = np.triu_indices(n, 2)
            chord = ~((p == 0) & (q == n - 1))
            a, b = stack[:, p[chord]], stack[:, q[chord]]
            ok &= ~mesh.has_edge(edge_keys(a, b, mesh.nv)).any(axis=1)
        ids, stack = ids[ok], stack[ok]
        if len(ids) == 0:
            continue
        chunk = max(1, 2_000_000 // (n * n))
        local = np.concatenate(
            [_min_weight_batch(verts[stack[s : s + chunk]], weights, None) for s in range(0, len(ids), chunk)]
        )
        # (i, m, k) runs with the loop; the fill runs against it
        glob = np.take_along_axis(stack[:, None, :], local[:, :, ::-1].reshape(len(ids), 1, -1), axis=2)
        glob = glob.reshape(len(ids), n - 2, 3)
        pts = verts[stack]
        perimeter = loop_perimeters(pts)
        area = corner_areas(verts[glob]).sum(axis=1)
        centroid, lo, hi = pts.mean(axis=1), pts.min(axis=1), pts.max(axis=1)
        face_parts.append(glob.reshape(-1, 3))
        id_parts.append(np.repeat(ids, n - 2))
        for r, hole_id in enumerate(ids.tolist()):
            reports[hole_id] = HoleReport(
                id=hole_id,
                vertices=n,
                perimeter=float(perimeter[r]),
                fill_area=float(area[r]),
                triangles_added=n - 2,
                method="dp",
                centroid=tuple(centroid[r].tolist()),
                bbox_min=tuple(lo[r].tolist()),
                bbox_max=tuple(hi[r].tolist()),
            )
        done[ids] = True
    return done


@dataclass(frozen=True)
class _Fill:
    loop: np.ndarray  # the loop as filled (repeated consecutive indices dropped)
    faces: np.ndarray  # (t, 3) global indices
    points: np.ndarray  # (p, 3) new vertices, numbered from the n_points given to _fill_one
    method: str
    note: str | None


class _MeshEdges:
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
        e = np.sort(self.faces[:, [0, 1, 1, 2, 2, 0]].reshape(-1, 2), axis=1)
        key = np.sort(directed_edge_keys(e[:, 0], e[:, 1], nv))
        key = key[np.r_[True, key[1:] != key[:-1]]] if len(key) else key
        self.edge_keys = key  # sorted undirected keys a·nv + b, a < b
        e = edge_key_ends(key, nv)
        both = np.concatenate([e, e[:, ::-1]])
        order = np.argsort(both[:, 0], kind="stable")
        self.nbr = both[order, 1]
        self.nbr_ptr = np.searchsorted(both[order, 0], np.arange(nv + 1))
        self.vface, self.vface_ptr = _vertex_faces(self.faces, nv)
        self._extra: list[np.ndarray] = []  # fill edges between input vertices, (e, 2)
        self._extra_cat = np.empty((0, 2), dtype=np.int64)
        self._filled = np.zeros(nv, dtype=bool)  # vertex is on an earlier fill
        self._pos = np.full(nv, -1, dtype=np.int64)  # scratch: vertex → loop position, reset after use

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
        if self._near is None:
            ring = np.zeros(self.nv, dtype=bool)
            ring[self.faces.ravel()] = True
            near = self._all_faces[ring[self._all_faces].any(axis=1)]
            self._near = (near, *_vertex_faces(near, self.nv))
        near, vface, ptr = self._near
        ring_v = np.unique(self.faces_around(loop))
        return near[np.unique(vface[ranges(ptr[ring_v], ptr[ring_v + 1])])]


def _vertex_faces(faces: np.ndarray, nv: int) -> tuple[np.ndarray, np.ndarray]:
    """The faces around each vertex: ``faces[vface[ptr[v]:ptr[v + 1]]]`` have a corner at v."""
    corner_v = faces.ravel()
    order = np.argsort(corner_v, kind="stable")
    return order // 3, np.searchsorted(corner_v[order], np.arange(nv + 1))


def _tube_candidates(verts: np.ndarray, loops: Sequence[np.ndarray], max_dp: int) -> list[tuple[int, int]]:
    """Pairs (i, j) of loops that may bound one band all around a cylinder or cone (a CAD
    part's hole or boss whose whole curved face was dropped), nearest first: each loop's best
    plane is roughly perpendicular to the line between their centroids, their sizes compare.
    """
    ids = [k for k, lp in enumerate(loops) if TUBE_MIN_VERTICES <= len(lp) and 2 * len(lp) + 2 <= max_dp]
    if len(ids) < 2 or len(ids) > TUBE_MAX_LOOPS:
        return []
    centre = np.stack([verts[loops[k]].mean(axis=0) for k in ids])
    size = np.array([np.linalg.norm(np.ptp(verts[loops[k]], axis=0)) for k in ids])
    normal = np.stack(
        [
            np.linalg.svd(verts[loops[k]] - c, full_matrices=False)[2][2]
            for k, c in zip(ids, centre, strict=True)
        ]
    )
    gap = centre[None, :, :] - centre[:, None, :]
    dist = np.linalg.norm(gap, axis=2)
    with np.errstate(invalid="ignore", divide="ignore"):
        along = np.abs(np.einsum("ijk,ik->ij", gap, normal)) / dist
    limit = np.cos(TUBE_MAX_TILT)
    ok = (
        (np.abs(normal @ normal.T) > limit)
        & (along > limit)
        & (along.T > limit)
        & (
            np.maximum(size[:, None], size[None])
            < TUBE_MAX_SIZE_RATIO * np.minimum(size[:, None], size[None])
        )
        & (dist < TUBE_MAX_LENGTH * np.maximum(size[:, None], size[None]))
    )
    a, b = np.nonzero(np.triu(ok, 1))
    order = np.argsort(dist[a, b], kind="stable")
    return [(ids[x], ids[y]) for x, y in zip(a[order].tolist(), b[order].tolist(), strict=True)]


def _wind_apart(first: np.ndarray, second: np.ndarray) -> bool:
    """Whether two loops (k, 3) each go once around the line through their centroids, the
    opposite ways (what the two rims of a band do; checked before any fit, as it is cheap)."""
    centre = first.mean(axis=0)
    axis = second.mean(axis=0) - centre
    if not np.linalg.norm(axis) > 0:
        return False
    axis /= np.linalg.norm(axis)
    e0 = np.cross(axis, np.eye(3)[int(np.argmin(np.abs(axis)))])
    e0 /= np.linalg.norm(e0)
    e1 = np.cross(axis, e0)
    turns = []
    for p in (first, second):
        d = np.concatenate([p, p[:1]]) - centre
        turns.append(np.diff(np.unwrap(np.arctan2(d @ e1, d @ e0))).sum() / (2 * np.pi))
    return bool(abs(abs(turns[0]) - 1) < 0.01 and abs(turns[0] + turns[1]) < 0.01)


def _fill_tube(
    verts, mesh, first, second, n_points, weights, budget_per_vertex
) -> tuple[_Fill, _Fill] | None:
    """One patch on the cylinder or cone through both loops, when each goes once around its axis
    the opposite way (the two boundaries of a band) and neither is a cut across a curved surface
    that its surroundings continue; None otherwise. The band is cut open along
    a seam from a vertex of one loop to the vertex of the other nearest in angle, developed
    (a strip for a cylinder, an annulus sector for a cone) and filled as ``_patch_developed``.
    Returns the fill (faces of both loops) for ``first`` and a face-less one for ``second``.
    """
    if (
        len(np.unique(first)) < len(first)
        or len(np.unique(second)) < len(second)
        or np.isin(first, second).any()
    ):
        return None
    both = np.concatenate([first, second])
    pts = verts[both]
    if _pinched(verts[first]) or _pinched(verts[second]) or not _wind_apart(verts[first], verts[second]):
        return None
    tol = _fit_tolerance(pts)
    fit = fit_surface(pts, tol, kinds=("cylinder", "cone")) if tol > 0 else None
    if fit is None:
        return None
    turns = []
    for loop in (first, second):
        step = np.diff(np.unwrap(fit.azimuth(verts[np.append(loop, loop[0])])))
        turns.append(step.sum() / (2 * np.pi))
    if not (abs(abs(turns[0]) - 1) < 1e-6 and abs(turns[0] + turns[1]) < 1e-6):
        return None
    a_loop, b_loop = (first, second) if turns[0] > 0 else (second, first)  # a_loop turns +2π
    theta_a = np.unwrap(fit.azimuth(verts[np.append(a_loop, a_loop[0])]))
    theta_b = fit.azimuth(verts[b_loop])
    j0 = int(np.argmin(np.abs(np.angle(np.exp(1j * (theta_b - theta_a[0]))))))
    b_loop = np.roll(b_loop, -j0)
    theta_b = np.unwrap(fit.azimuth(verts[np.append(b_loop, b_loop[0])]))
    theta_b += theta_a[-1] - theta_b[0] + np.angle(np.exp(1j * (theta_b[0] - theta_a[-1])))
    polygon = np.concatenate([a_loop, a_loop[:1], b_loop, b_loop[:1]])
    angle = np.concatenate([theta_a, theta_b])
    mid = 0.5 * (angle.min() + angle.max())
    developed = fit.turned(mid)
    uv = developed.to_plane(verts[polygon], angle - mid)
    existing = _existing_pairs(mesh, polygon)
    patch = _patch_developed(
        developed, verts, polygon, uv, existing, n_points, weights, budget_per_vertex, allow_clashes=False
    )
    if patch is None:
        return None
    for loop in (first, second):  # a hole in a curved surface (a sphere's two opposite holes)
        if _curved_surroundings(verts, mesh, loop, _fit_tolerance(verts[loop])) is not None:
            return None
    faces, points, note = patch
    method = f"dp_refined_{fit.kind}"
    shape = (
        f"radius {fit.radius:.4g}" if fit.kind == "cylinder" else f"half-angle {np.degrees(fit.angle):.3g}°"
    )
    about = f"band of a {fit.kind} between two loops ({shape}, max distance {fit.residual:.2g})"
    note = about + (f"; {note}" if note else "")
    partner = _Fill(
        second, np.empty((0, 3), np.int64), np.empty((0, 3)), method, f"{about}: filled with its partner"
    )
    return _Fill(first, faces, points, method, note), partner


def _planar_groups(
    verts: np.ndarray, loops: Sequence[np.ndarray], skip: np.ndarray, max_dp: int
) -> list[list[int]]:
    """Loops bounding one planar region with holes (a CAD part's planar face with inner loops,
    dropped): [outer, inner…] per group. Each loop is planar (``_fit_tolerance``), the inner
    ones lie in the outer's plane, inside it, apart from each other, and run the other way."""
    planar = []
    for k, loop in enumerate(loops):
        if skip[k] or len(loop) < 3 or len(np.unique(loop)) < len(loop):
            continue
        p = verts[loop]
        size = float(np.linalg.norm(np.ptp(p, axis=0)))
        area = 0.5 * np.cross(p, np.roll(p, -1, axis=0)).sum(axis=0)  # vector area: normal × area
        norm = float(np.linalg.norm(area))
        if size == 0 or norm == 0 or _pinched(p):
            continue
        normal = area / norm
        tol = _fit_tolerance(p)
        if np.abs((p - p.mean(axis=0)) @ normal).max() > tol:
            continue
        planar.append((k, p, normal, norm, size, tol))
    if len(planar) < 2 or len(planar) > TUBE_MAX_LOOPS:
        return []
    lo = np.stack([q[1].min(axis=0) for q in planar])
    hi = np.stack([q[1].max(axis=0) for q in planar])
    normal = np.stack([q[2] for q in planar])
    first = np.stack([q[1][0] for q in planar])
    groups = []
    taken: set[int] = set()
    for o in np.argsort([-q[3] for q in planar], kind="stable").tolist():  # largest outer first
        k, p, n_o, area_o, size_o, tol = planar[o]
        if k in taken:
            continue
        inner = np.nonzero(
            (normal @ n_o < -1 + 1e-6)
            & (np.abs((first - p[0]) @ n_o) <= tol)
            & (lo >= lo[o] - tol).all(axis=1)
            & (hi <= hi[o] + tol).all(axis=1)
        )[0]
        if len(inner) == 0:
            continue
        e = np.linalg.svd(np.eye(3) - np.outer(n_o, n_o))[0][:, :2]  # the plane's axes
        outer_2d = p @ e
        members = [k]
        size_sum = len(p)
        for i in inner.tolist():
            k_i, p_i = planar[i][0], planar[i][1]
            if k_i in taken or planar[i][3] >= area_o or not _inside(outer_2d, p_i @ e).all():
                continue
            if any(_inside(verts[loops[m]] @ e, p_i[:1] @ e)[0] for m in members[1:]):
                continue  # nested in another inner loop: an island, not handled
            if size_sum + len(p_i) + 2 > max_dp:
                break
            members.append(k_i)
            size_sum += len(p_i) + 2
        if len(members) > 1:
            taken.update(members)
            groups.append(members)
    return groups


def _fill_planar_group(
    verts, mesh, group, n_points, weights, budget_per_vertex
) -> tuple[_Fill, list[_Fill]] | None:
    """One flat patch for a planar outer loop and the inner loops in it: each inner loop is
    joined to the polygon by a seam (its shortest segment to the polygon that crosses no loop),
    walked both ways, and the one polygon is filled as ``_patch_developed``. Returns the fill for
    the outer loop and face-less ones for the inner loops; None if any step fails."""
    pts = verts[np.concatenate(group)]
    tol = _fit_tolerance(pts)
    fit = fit_surface(pts, tol, kinds=("plane",)) if tol > 0 else None
    if fit is None:
        return None
    edges_2d = [fit.to_plane(verts[lp]) for lp in group]
    seg_a = np.concatenate(edges_2d)
    seg_b = np.concatenate([np.roll(q, -1, axis=0) for q in edges_2d])
    polygon = group[0].copy()
    for inner in group[1:]:
        a_pts, b_pts = fit.to_plane(verts[polygon]), fit.to_plane(verts[inner])
        dist = np.linalg.norm(a_pts[:, None] - b_pts[None], axis=2)
        order = np.argsort(dist, axis=None, kind="stable")[:SEAM_TRIES]
        ia, ib = np.unravel_index(order, dist.shape)
        pa, pb = a_pts[ia][:, None], b_pts[ib][:, None]
        o1, o2 = orient2d(pa, pb, seg_a[None]), orient2d(pa, pb, seg_b[None])
        o3, o4 = orient2d(seg_a[None], seg_b[None], pa), orient2d(seg_a[None], seg_b[None], pb)
        blocked = ((o1 * o2 < 0) & (o3 * o4 < 0)).any(axis=1)
        free = np.nonzero(~blocked)[0]
        if len(free) == 0:
            return None
        i, j = int(ia[free[0]]), int(ib[free[0]])
        seg_a, seg_b = np.concatenate([seg_a, a_pts[i : i + 1]]), np.concatenate([seg_b, b_pts[j : j + 1]])
        ring = np.roll(inner, -j)
        polygon = np.concatenate([polygon[: i + 1], ring, ring[:1], polygon[i:]])
    patch = _patch_developed(
        fit,
        verts,
        polygon,
        fit.to_plane(verts[polygon]),
        _existing_pairs(mesh, polygon),
        n_points,
        weights,
        budget_per_vertex,
        allow_clashes=False,
    )
    if patch is None:
        return None
    faces, points, note = patch
    about = (
        f"planar face with {len(group) - 1} inner loop(s), filled as one (max distance {fit.residual:.2g})"
    )
    partners = [
        _Fill(
            lp,
            np.empty((0, 3), np.int64),
            np.empty((0, 3)),
            "dp_refined_plane",
            f"{about}: filled with its outer loop",
        )
        for lp in group[1:]
    ]
    return _Fill(group[0], faces, points, "dp_refined_plane", about + (f"; {note}" if note else "")), partners


def _existing_pairs(mesh: _MeshEdges, polygon: np.ndarray) -> np.ndarray:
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


def _fill_one(verts, mesh, loop, n_points, weights, max_dp, fair_min, budget_per_vertex):
    given = len(loop)
    loop = _drop_repeats(loop)
    notes = []
    if len(loop) < given:
        notes.append(f"dropped {given - len(loop)} repeated consecutive index(es)")
    if len(loop) < 3:
        notes.append(f"{len(loop)} distinct vertices: the border edges pair up already; no triangle added")
        return _Fill(loop, np.empty((0, 3), np.int64), np.empty((0, 3)), "degenerate", "; ".join(notes))
    if len(np.unique(loop)) < len(loop):
        cycles = _simple_cycles(loop)
        faces = []
        for cyc in cycles:
            if len(cyc) >= 3:
                faces.append(_dp_loop(verts, mesh, cyc, weights, max_dp)[0])
        faces_arr = np.concatenate(faces) if faces else np.empty((0, 3), np.int64)
        notes.append(
            f"loop passes a vertex twice: cut into {len(cycles)} simple cycles "
            f"({sum(len(c) >= 3 for c in cycles)} triangulated)"
        )
        return _Fill(loop, faces_arr, np.empty((0, 3)), "degenerate", "; ".join(notes))

    if fair_min <= len(loop) <= max_dp:
        on_surface = _fill_on_surface(verts, mesh, loop, n_points, weights, budget_per_vertex)
        if on_surface is not None:
            return on_surface
    faces, pieces, clashes = _dp_loop(verts, mesh, loop, weights, max_dp)
    method = "dp"
    if pieces > 1:
        method = "dp_split"
        notes.append(f"split into {pieces} pieces of at most {max_dp} vertices before the DP")
    if clashes:
        notes.append(f"{clashes} fill chord(s) duplicate an existing edge (no triangulation avoids it)")
    points = np.empty((0, 3))
    if len(loop) >= fair_min:
        faces_r, points, fair_note = _refine_and_fair(verts, mesh, loop, faces, n_points, budget_per_vertex)
        if len(points):
            faces = faces_r
            method = "dp_refined_faired"
        if fair_note:
            notes.append(fair_note)
    return _Fill(loop, faces, points, method, "; ".join(notes) or None)


def _fill_on_surface(verts, mesh, loop, n_points, weights, budget_per_vertex) -> _Fill | None:
    """Patch on the analytic surface through the loop, or None when none fits (CAD holes).

    The surface through the loop alone is the dropped face of a CAD part, whose neighbours meet
    it at sharp edges. A planar loop, though, may also be a cut across a curved surface that the
    hole continues (a planar loop on a sphere): then the surface through the loop and the two
    rings of vertices around it is tried first (one ring would not do: a circle and one more
    row fit a sphere as well as a cylinder), if the faces there tessellate it. The loop is mapped to
    the plane by the surface's development, triangulated there by the DP with every chord that
    leaves the polygon ruled out, refined as in ``_refine_and_fair`` and lifted back onto the
    surface; the loop vertices stay where they are. Spikes of the loop (out along a crack
    and back to the same place) are closed first by triangles of zero area.
    """
    given = loop
    loop, spikes = _cut_spikes(verts, loop)
    pts = verts[loop]
    tol = _fit_tolerance(pts)
    if tol == 0 or len(loop) < 3 or _pinched(pts):
        return None
    plane = fit_surface(pts, tol, kinds=("plane",))
    candidates = [("loop", plane if plane is not None else fit_surface(pts, tol))]
    if plane is not None:  # a plane, or a curved surface that the loop's neighbours continue?
        around = _curved_surroundings(verts, mesh, loop, tol)
        if around is not None:
            candidates.insert(0, ("loop and two rings around it", around))
    for source, fit in candidates:
        if fit is None:
            continue
        fill = _patch_on(fit, verts, mesh, loop, n_points, weights, budget_per_vertex)
        if fill is not None:
            note = (
                f"{fit.kind} through the {source} (max distance {fit.residual:.2g}"
                + (f", radius {fit.radius:.4g}" if fit.radius else "")
                + (f", half-angle {np.degrees(fit.angle):.3g}°" if fit.angle else "")
                + ")"
            )
            if fill.note:
                note += "; " + fill.note
            if len(spikes):
                note += f"; {len(spikes)} zero-area triangle(s) close spikes of the loop"
            return _Fill(given, np.concatenate([spikes, fill.faces]), fill.points, fill.method, note)
    return None


def _cut_spikes(verts: np.ndarray, loop: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The loop without its spikes, and the fill faces (s, 3) that close them.

    A spike runs from a place out and back to the same place (a → b… → c with a, c at one
    position: an unstitched crack ending in the hole); it is closed by the fan from c over
    a, b…, of zero area, and a, c become neighbours (a zero-length edge)."""
    _, place = np.unique(verts[loop], axis=0, return_inverse=True)
    seq, where = loop.tolist(), place.ravel().tolist()
    faces: list[list[int]] = []
    changed = True
    while changed and len(seq) > 3:
        changed = False
        runs = [0] + [k for k in range(1, len(seq)) if where[k] != where[k - 1]]  # starts of equal-place runs
        if len(runs) > 1 and where[0] == where[-1]:
            runs = runs[1:]  # the run wrapping around the end starts later
        for r in range(len(runs)):
            start, stop = runs[r], runs[(r + 1) % len(runs)]
            before, after = (start - 1) % len(seq), stop % len(seq)
            if len(runs) > 2 and where[before] == where[after]:
                tip = [(start + t) % len(seq) for t in range((stop - start) % len(seq))]
                chain = [before, *tip]
                faces += [[seq[after], seq[chain[t + 1]], seq[chain[t]]] for t in range(len(tip))]
                keep = [k for k in range(len(seq)) if k not in set(tip)]
                seq, where = [seq[k] for k in keep], [where[k] for k in keep]
                changed = True
                break
    return np.array(seq, dtype=np.int64), np.array(faces, dtype=np.int64).reshape(-1, 3)


def _fit_tolerance(pts: np.ndarray) -> float:
    """Largest distance of a loop's vertices (k, 3) to a surface that fits them; 0 for a point."""
    size = float(np.linalg.norm(np.ptp(pts, axis=0)))
    if size == 0:
        return 0.0
    return max(FIT_TOLERANCE * size, COORDINATE_PRECISION * float(np.abs(pts).max()))


def _curved_surroundings(verts, mesh, loop, tol: float) -> SurfaceFit | None:
    """The curved surface through the loop and the two rings of vertices around it, if the faces
    there tessellate it (the hole is a cut across that surface), else None."""
    near_faces = mesh.faces_near(loop)
    points = np.concatenate([verts[loop], verts[np.setdiff1d(np.unique(near_faces), loop)]])
    around = fit_surface(points, tol)
    if around is None or around.kind == "plane" or not _faces_lie_on(around, verts, near_faces):
        return None
    others = tuple(k for k in ("sphere", "cylinder", "cone") if k != around.kind)
    if fit_surface(points, tol, kinds=others) is not None:  # e.g. only two rows: the rings reach no farther
        return None
    return around


def _pinched(pts: np.ndarray) -> bool:
    """Whether the loop passes one position twice, other than at consecutive vertices (it is
    no disc's boundary then: no development of it is a simple polygon)."""
    _, first, inverse = np.unique(pts, axis=0, return_index=True, return_inverse=True)
    inverse = inverse.ravel()
    step = np.diff(np.concatenate([inverse, inverse[:1]]))
    return int((step != 0).sum()) > len(first)


def _faces_lie_on(fit: SurfaceFit, verts: np.ndarray, faces: np.ndarray) -> bool:
    """Whether the faces tessellate ``fit``: each face's normal within ``MAX_FACET_ANGLE`` of
    the surface normal at its corners, all on the same side. Two rows of vertices lie on many
    surfaces (two equal circles on a sphere as well as on their cylinder); the faces between
    them tell which one they were cut from."""
    if len(faces) == 0:
        return False
    t = verts[faces]
    n = corner_normals(t)
    length = np.linalg.norm(n, axis=1)
    keep = length > 0
    n = n[keep] / length[keep, None]
    if len(n) == 0:
        return False
    cos = np.einsum("fj,fkj->fk", n, fit.normals(t[keep].reshape(-1, 3)).reshape(-1, 3, 3))
    limit = np.cos(MAX_FACET_ANGLE)
    return bool((cos >= limit).all() or (cos <= -limit).all())


def _patch_on(fit: SurfaceFit, verts, mesh, loop, n_points, weights, budget_per_vertex) -> _Fill | None:
    """DP + refinement in ``fit``'s developed plane, lifted onto the surface; None if invalid."""
    pts = verts[loop]
    developed = axial_cut(fit, pts)
    if developed is None:
        return None
    patch = _patch_developed(
        developed,
        verts,
        loop,
        developed.to_plane(pts),
        mesh.edges_among(loop),
        n_points,
        weights,
        budget_per_vertex,
    )
    if patch is None:
        return None
    faces, points, note = patch
    return _Fill(loop, faces, points, f"dp_refined_{fit.kind}", note)


def _patch_developed(
    developed: SurfaceFit, verts, polygon, uv, existing, n_points, weights, budget_per_vertex, *, allow_clashes=True
):
    """Triangulate the developed polygon ``uv`` (m, 2) of the vertices ``polygon`` (m,) (a
    vertex may appear twice, at two places of the development: a tube cut open), refine it
    and lift the new vertices onto the surface. ``existing`` (e, 2): position pairs that are
    mesh edges. Returns (faces (t, 3) global, running against the polygon; new points (p, 3)
    numbered from n_points; note) or None if the polygon is not simple, the patch folds, or
    (not ``allow_clashes``) a fill chord would duplicate an existing edge.

    A vertex at the place of the one before it (a zero-length loop edge) is left out of the
    triangulation and put back at the end: the triangle on the edge that spans it is split in
    two, one of them of zero area."""
    nb = len(polygon)
    scale = float(np.abs(uv - uv.mean(axis=0)).max())
    repeat = np.linalg.norm(uv - np.roll(uv, 1, axis=0), axis=1) <= 1e-9 * scale
    if repeat.all():
        return None
    if repeat.any():
        shift = int(np.argmin(repeat))  # start at a vertex that is kept
        polygon, uv, repeat = np.roll(polygon, -shift), np.roll(uv, -shift, axis=0), np.roll(repeat, -shift)
        existing = (existing - shift) % nb
        kept = np.nonzero(~repeat)[0]
        reduced = np.cumsum(~repeat) - 1  # position among the kept vertices
        both = ~repeat[existing].any(axis=1)
        patch = _patch_developed(
            developed,
            verts,
            polygon[kept],
            uv[kept],
            reduced[existing[both]],
            n_points,
            weights,
            budget_per_vertex,
            allow_clashes=allow_clashes,
        )
        if patch is None:
            return None
        faces, points, note = patch
        faces = _put_back_repeats(faces, polygon, repeat)
        return None if faces is None else (faces, points, note)
    pts = verts[polygon]
    outside = _chords_leaving(uv, polygon)
    if outside is None:
        return None
    outside |= (polygon[:, None] == polygon[None, :]) & ~np.eye(nb, dtype=bool)  # a vertex to its copy
    bad = outside.astype(np.int64) * OUTSIDE_CHORD
    bad[existing[:, 0], existing[:, 1]] += 1
    bad[existing[:, 1], existing[:, 0]] += 1
    idx = np.arange(nb)
    bad[idx, (idx + 1) % nb] = bad[(idx + 1) % nb, idx] = 0
    flat = np.concatenate([uv, np.zeros((nb, 1))], axis=1)
    tris = _min_weight_batch(flat[None], weights, bad[None])[0]  # runs with the polygon
    edges = np.sort(tris[:, [0, 1, 1, 2, 2, 0]].reshape(-1, 2), axis=1)
    if bad[edges[:, 0], edges[:, 1]].max(initial=0) >= OUTSIDE_CHORD:
        return None
    clashes = int(np.unique(edges[bad[edges[:, 0], edges[:, 1]] > 0], axis=0).shape[0])
    if clashes and not allow_clashes:
        return None

    seg = np.linalg.norm(np.roll(uv, -1, axis=0) - uv, axis=1)
    sigma = 0.5 * (seg + np.roll(seg, 1))
    # no patch edge longer than one with the loop's largest chordal error (sag = L² / 8R)
    sag = float(developed.distance(0.5 * (pts + np.roll(pts, -1, axis=0))).max())
    radius = developed.curvature_radius(pts)
    if sag > 0 and np.isfinite(radius):
        sigma = np.minimum(sigma, np.sqrt(8.0 * radius * sag))
    r_pts, r_tris = refine_patch(flat, tris, sigma, existing, max_new_vertices=int(budget_per_vertex * nb))
    lifted = np.concatenate([pts, developed.from_plane(r_pts[nb:, :2])])
    if not _same_side(developed, r_pts, lifted, r_tris):
        return None
    notes = []
    if len(r_pts) == nb:
        notes.append("refinement added no vertex")
    if clashes:
        notes.append(f"{clashes} fill chord(s) duplicate an existing edge (no triangulation avoids it)")
    glob = np.concatenate([polygon, n_points + np.arange(len(r_pts) - nb)])
    return glob[r_tris[:, ::-1]], lifted[nb:], "; ".join(notes) or None


def _put_back_repeats(faces: np.ndarray, polygon: np.ndarray, repeat: np.ndarray) -> np.ndarray | None:
    """Insert each repeated vertex polygon[j] (repeat[j]; repeat[0] is False) into the fill
    ``faces`` (global, running against the polygon) made without it: the face on the edge
    from the next kept vertex back to polygon[j - 1] is split at polygon[j]; None if there is
    no such face."""
    nb = len(polygon)
    parts = [faces]
    for j in np.nonzero(repeat)[0].tolist():
        before = polygon[j - 1]
        after = polygon[next(k % nb for k in range(j + 1, j + nb) if not repeat[k % nb])]
        every = np.concatenate(parts)
        for r in range(3):  # the face (after, before, y) in some rotation
            f = np.roll(every, -r, axis=1)
            hit = np.nonzero((f[:, 0] == after) & (f[:, 1] == before))[0]
            if len(hit):
                y = f[hit[0], 2]
                every[hit[0]] = (after, polygon[j], y)
                parts = [every, np.array([[polygon[j], before, y]])]
                break
        else:
            return None
    return np.concatenate(parts)


def _chords_leaving(uv: np.ndarray, ids: np.ndarray | None = None) -> np.ndarray | None:
    """(n, n) bool: chord (i, k) of the closed polygon uv (n, 2) leaves it or runs along its
    boundary (leaves the interior angle at an end, crosses an edge, passes through a vertex, or
    its midpoint is outside); None if the polygon is not simple (an edge crosses another, or a
    vertex lies on a non-adjacent edge).

    Coincident vertices are allowed when adjacent (a zero-length loop edge) or, with ``ids``
    (n,), when they are one vertex twice (a seam cut to an inner loop, walked both ways).
    """
    n = len(uv)
    scale = float(np.abs(uv - uv.mean(axis=0)).max())
    if scale == 0:
        return None
    eps = 1e-9 * scale
    a_idx, b_idx = np.triu_indices(n, 1)
    same = np.linalg.norm(uv[a_idx] - uv[b_idx], axis=1) <= eps
    is_edge = (b_idx - a_idx == 1) | ((a_idx == 0) & (b_idx == n - 1))
    copies = np.zeros(len(a_idx), dtype=bool) if ids is None else ids[a_idx] == ids[b_idx]
    if (same & ~is_edge & ~copies).any():  # the polygon touches itself
        return None
    if orient2d(uv[:1], uv[1:-1], uv[2:]).sum() < 0:  # the cone test below wants it anticlockwise
        uv = uv * np.array([-1.0, 1.0])
    c, d = uv, np.roll(uv, -1, axis=0)  # edge j runs c[j] → d[j]
    leaving = np.zeros(len(a_idx), dtype=bool)
    step = max(1, 2_000_000 // max(n, 1))
    for s in range(0, len(a_idx), step):
        ia, ib = a_idx[s : s + step], b_idx[s : s + step]
        pa, pb = uv[ia][:, None, :], uv[ib][:, None, :]
        o1, o2 = orient2d(pa, pb, c[None]), orient2d(pa, pb, d[None])
        o3, o4 = orient2d(c[None], d[None], pa), orient2d(c[None], d[None], pb)
        length = np.linalg.norm(pb - pa, axis=2)
        area_eps = eps * np.maximum(length, eps)
        cross = (o1 * o2 < 0) & (o3 * o4 < 0) & (np.abs(o1) > area_eps) & (np.abs(o2) > area_eps)
        j = np.arange(n)[None, :]
        nxt = (j + 1) % n
        cross &= ~((j == ia[:, None]) | (j == ib[:, None]) | (nxt == ia[:, None]) | (nxt == ib[:, None]))
        # a vertex on the chord (other than the chord's own ends)
        t = np.einsum("kjx,kjx->kj", c[None] - pa, pb - pa) / np.maximum(length**2, eps**2)
        on = (np.abs(o1) <= area_eps) & (t > 1e-9) & (t < 1 - 1e-9)
        on &= (j != ia[:, None]) & (j != ib[:, None])
        leaving[s : s + step] = (cross | on).any(axis=1)
    mid = 0.5 * (uv[a_idx] + uv[b_idx])
    leaving |= ~_inside(uv, mid)
    leaving |= ~_in_cone(uv, a_idx, b_idx, eps) | ~_in_cone(uv, b_idx, a_idx, eps) | same
    leaving &= ~is_edge
    # the polygon itself: no edge crosses another
    edge_a, edge_b = np.arange(n), (np.arange(n) + 1) % n
    ea, eb = uv[edge_a][:, None, :], uv[edge_b][:, None, :]
    o1, o2 = orient2d(ea, eb, c[None]), orient2d(ea, eb, d[None])
    o3, o4 = orient2d(c[None], d[None], ea), orient2d(c[None], d[None], eb)
    crossing = (o1 * o2 < 0) & (o3 * o4 < 0)
    if crossing.any():
        return None
    out = np.zeros((n, n), dtype=bool)
    out[a_idx, b_idx] = out[b_idx, a_idx] = leaving
    return out


def _in_cone(uv: np.ndarray, at: np.ndarray, to: np.ndarray, eps: float) -> np.ndarray:
    """Whether the chord at → to starts into the interior angle of the anticlockwise polygon at
    ``at`` (O'Rourke, Computational Geometry in C, §1.6); neighbours at the same place as
    ``at`` are skipped."""
    n = len(uv)
    idx = np.arange(n)
    prev, nxt = (idx - 1) % n, (idx + 1) % n
    for _ in range(n):
        stuck = np.linalg.norm(uv[prev] - uv, axis=1) <= eps
        if not stuck.any():
            break
        prev = np.where(stuck, (prev - 1) % n, prev)
    for _ in range(n):
        stuck = np.linalg.norm(uv[nxt] - uv, axis=1) <= eps
        if not stuck.any():
            break
        nxt = np.where(stuck, (nxt + 1) % n, nxt)
    a, b, p, q = uv[at], uv[to], uv[prev[at]], uv[nxt[at]]
    size = np.linalg.norm(b - a, axis=1) * eps
    convex = orient2d(a, q, p) >= 0
    inside_convex = (orient2d(a, b, p) > size) & (orient2d(b, a, q) > size)
    inside_reflex = ~((orient2d(a, b, q) >= -size) & (orient2d(b, a, p) >= -size))
    return np.where(convex, inside_convex, inside_reflex)


def _inside(poly: np.ndarray, points: np.ndarray) -> np.ndarray:
    """Even-odd test of points (k, 2) against the closed polygon (n, 2)."""
    (ax, ay), (bx, by) = poly.T[:, None, :], np.roll(poly, -1, axis=0).T[:, None, :]
    x, y = points[:, None, 0], points[:, None, 1]
    straddle = (ay > y) != (by > y)
    with np.errstate(divide="ignore", invalid="ignore"):
        x_cross = ax + (y - ay) * (bx - ax) / (by - ay)
    return (straddle & (x < x_cross)).sum(axis=1) % 2 == 1


def _same_side(fit: SurfaceFit, flat: np.ndarray, lifted: np.ndarray, tris: np.ndarray) -> bool:
    """Whether the lifted patch has no fold: every triangle that has area in the developed plane
    faces the same way as there, relative to the surface normal (flat : (N, 3) with z = 0)."""
    t2 = flat[tris][:, :, :2]
    area2 = orient2d(t2[:, 0], t2[:, 1], t2[:, 2])
    t3 = lifted[tris]
    n3 = corner_normals(t3)
    facing = np.einsum("ij,ij->i", n3, fit.normals(t3.mean(axis=1)))
    real = np.abs(area2) > 1e-9 * max(float(np.abs(area2).max(initial=0.0)), 1e-300)
    if not real.any():
        return False
    s2, s3 = np.sign(area2[real]), np.sign(facing[real])
    return bool((s2 == s2[0]).all() and (s3 == s3[0]).all())


def _drop_repeats(loop: np.ndarray) -> np.ndarray:
    if len(loop) < 2:
        return loop
    keep = loop != np.roll(loop, 1)
    if not keep.any():
        return loop[:1]
    return loop[keep]


def _simple_cycles(loop: np.ndarray) -> list[np.ndarray]:
    """Cut a closed walk that repeats vertices into simple cycles (each keeps the walk's direction)."""
    stack: list[int] = []
    where: dict[int, int] = {}
    cycles = []
    for v in loop.tolist():
        if v in where:
            p = where[v]
            cycles.append(np.array(stack[p:], dtype=np.int64))
            for u in stack[p + 1 :]:
                del where[u]
            del stack[p + 1 :]
        else:
            where[v] = len(stack)
            stack.append(v)
    if stack:
        cycles.append(np.array(stack, dtype=np.int64))
    return cycles


def _dp_loop(verts, mesh, loop, weights, max_dp):
    """Triangulate one simple loop → (faces (l-2, 3) global, oriented against the loop; pieces; clashes)."""
    pts = verts[loop]
    existing = mesh.edges_among(loop)
    pieces = _split_loop(pts, existing, max_dp)
    local = []
    for piece in pieces:
        pos = np.full(len(loop), -1, dtype=np.int64)
        pos[piece] = np.arange(len(piece))
        fp = pos[existing]
        fp = fp[(fp >= 0).all(axis=1)]
        t = triangulate_polygon_min_weight(pts[piece], weights, forbidden=fp)
        local.append(piece[t])
    tri_local = np.concatenate(local)
    # count chords that still duplicate an existing edge
    clashes = 0
    if len(existing):
        n = len(loop)
        key = np.sort(existing, axis=1)
        key = np.unique(directed_edge_keys(key[:, 0], key[:, 1], n))
        e = np.sort(tri_local[:, [0, 1, 1, 2, 2, 0]].reshape(-1, 2), axis=1)
        e = np.unique(directed_edge_keys(e[:, 0], e[:, 1], n))
        d = np.abs(e // n - e % n)
        chord = (d != 1) & (d != n - 1)
        clashes = int(np.isin(e[chord], key).sum())
    # (i, m, k) runs with the loop; the fill must run against it
    return loop[tri_local[:, ::-1]], len(pieces), clashes


def _split_loop(pts: np.ndarray, existing: np.ndarray, max_dp: int) -> list[np.ndarray]:
    """Cut a polygon (positions 0..l-1) by chords until every piece has ≤ max_dp vertices (§7).

    Each cut joins two vertices about half the piece apart; among all starts and the offsets
    p/2, p/2 ± p/8 it takes the chord shortest relative to the shorter arc it cuts off, skipping
    chords that are already mesh edges.
    """
    n = len(pts)
    existing_keys = np.unique(np.sort(existing, axis=1) @ np.array([n, 1])) if len(existing) else None
    done = []
    todo = [np.arange(n)]
    while todo:
        piece = todo.pop()
        p = len(piece)
        if p <= max_dp:
            done.append(piece)
            continue
        q = pts[piece]
        seg = np.linalg.norm(np.roll(q, -1, axis=0) - q, axis=1)
        cum = np.concatenate([[0.0], np.cumsum(seg)])
        total = cum[-1]
        starts = np.arange(p)
        best = (np.inf, 0, p // 2)
        for h in sorted({p // 2, p // 2 - p // 8, p // 2 + p // 8}):
            ends = (starts + h) % p
            chord = np.linalg.norm(q[ends] - q, axis=1)
            arc = (cum[ends] - cum[starts]) % total if total > 0 else np.zeros(p)
            score = chord / np.maximum(np.minimum(arc, total - arc), 1e-300)
            if existing_keys is not None:
                a, b = piece[starts], piece[ends]
                key = edge_keys(a, b, n)
                score = np.where(np.isin(key, existing_keys), np.inf, score)
            j = int(np.argmin(score))
            if score[j] < best[0]:
                best = (float(score[j]), j, (j + h) % p)
        _, i, k = best
        i, k = min(i, k), max(i, k)
        todo.append(piece[i : k + 1])
        todo.append(np.concatenate([piece[k:], piece[: i + 1]]))
    # keep the pieces in loop order for reproducible output
    done.sort(key=lambda a: int(a.min()))
    return done


def _refine_and_fair(verts, mesh, loop, faces, n_points, budget_per_vertex):
    """Liepa-style patch: refine the DP triangles, then fair the new vertices (Δ²x = 0).

    Returns (faces (t, 3) global, new points (p, 3) numbered from n_points, note).
    """
    nb = len(loop)
    local_faces = _positions(loop, faces)
    pts = verts[loop]
    seg = np.linalg.norm(np.roll(pts, -1, axis=0) - pts, axis=1)
    sigma = 0.5 * (seg + np.roll(seg, 1))  # mean of the two loop edges at each vertex
    existing = mesh.edges_among(loop)
    budget = int(budget_per_vertex * nb)
    r_pts, r_faces = refine_patch(pts, local_faces, sigma, existing, max_new_vertices=budget)
    n_new = len(r_pts) - nb
    if n_new == 0:
        return faces, np.empty((0, 3)), "refinement added no vertex"

    # Outer ring: input faces around the loop give the loop vertices their full neighbourhoods.
    ring_faces = mesh.faces_around(loop)
    ring_local = _positions(loop, ring_faces)
    outer, outer_inv = np.unique(ring_faces[ring_local < 0], return_inverse=True)
    ring_local[ring_local < 0] = len(r_pts) + outer_inv
    all_pts = np.concatenate([r_pts, verts[outer]])
    free = np.zeros(len(all_pts), dtype=bool)
    free[nb : len(r_pts)] = True
    faired = fair_vertices(all_pts, np.concatenate([r_faces, ring_local]), free)[nb : len(r_pts)]

    note = None
    lo, hi = pts.min(axis=0), pts.max(axis=0)
    reach = 0.5 * np.linalg.norm(hi - lo)
    outside = np.maximum(np.maximum(lo - faired, faired - hi), 0.0)
    if not np.isfinite(faired).all() or (np.linalg.norm(outside, axis=1) > reach).any():
        faired = r_pts[nb:]
        note = "fairing failed or left the hole's neighbourhood; kept the refined unfaired patch"
    glob = np.concatenate([loop, n_points + np.arange(n_new)])
    return glob[r_faces], faired, note


def _positions(loop: np.ndarray, values: np.ndarray) -> np.ndarray:
    """Position in ``loop`` of each entry of ``values`` (same shape), -1 where absent."""
    order = np.argsort(loop)
    sorted_loop = loop[order]
    j = np.minimum(np.searchsorted(sorted_loop, values), len(loop) - 1)
    return np.where(sorted_loop[j] == values, order[j], -1)


def _area(verts: np.ndarray, fill: _Fill, first_new: int) -> float:
    """Total area of a fill's triangles; indices >= first_new are the fill's own new points."""
    if len(fill.faces) == 0:
        return 0.0
    old = fill.faces < first_new
    t = np.empty(fill.faces.shape + (3,))
    t[old] = verts[fill.faces[old]]
    t[~old] = fill.points[fill.faces[~old] - first_new]
    return float(corner_areas(t).sum())


def _report(hole_id: int, verts: np.ndarray, fill: _Fill, area: float) -> HoleReport:
    loop = fill.loop
    pts = verts[loop] if len(loop) else np.zeros((1, 3))
    perimeter = float(loop_perimeters(pts)) if len(loop) > 1 else 0.0
    return HoleReport(
        id=hole_id,
        vertices=len(loop),
        perimeter=perimeter,
        fill_area=area,
        triangles_added=len(fill.faces),
        vertices_added=len(fill.points),
        method=fill.method,
        centroid=tuple(float(x) for x in pts.mean(axis=0)),
        bbox_min=tuple(float(x) for x in pts.min(axis=0)),
        bbox_max=tuple(float(x) for x in pts.max(axis=0)),
        note=fill.note,
    )
