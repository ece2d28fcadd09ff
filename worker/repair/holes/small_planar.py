"""Small planar loops filled in bulk: one batched DP per loop size in each loop's plane, unrefined.

A part with hundreds of open pieces (the supports of a 3MF build, each an open-bottomed box or
prism) has as many small planar holes. Filled one by one on their fitted plane, refined and
checked for a curved surface the hole might cut across, each costs tens of milliseconds; here
they cost well under one (bench/README.md, "Many small holes"). A planar patch lies on the
plane whatever its triangles, so the refinement that ``fill_on_surface`` would add changes
only their shapes, not the surface; these loops get the DP's triangles as they are.
"""

from __future__ import annotations

import numpy as np

from worker.repair.geometry import corner_areas, cross_rows, edge_keys, loop_perimeters
from worker.repair.holes.batched import BatchedFills
from worker.repair.holes.context import FillContext
from worker.repair.holes.loops import fit_tolerances
from worker.repair.holes.on_surface import creased_each
from worker.repair.holes.polygon2d import chords_leaving_many
from worker.repair.holes.sphere_bound import no_sphere_within_each
from worker.repair.holes.surface_fit import MIN_AXIAL_GAP, fit_surface
from worker.repair.holes.triangulate import min_weight_batch
from worker.repair.report import HoleReport
from worker.repair.tolerances import OUTSIDE_CHORD, SMALL_PLANAR_MAX_VERTICES

# Angles about the loop's normal shrink by cos(tilt) at most about a surface's axis tilted from
# it: below this gap the loop leaves no MIN_AXIAL_GAP about an axis within 30° of its normal.
WINDING_GAP = MIN_AXIAL_GAP * 0.85

METHOD = "dp_plane"


def fill_small_planar(ctx: FillContext, loops: list[np.ndarray], skip: np.ndarray) -> BatchedFills:
    """DP fill, in its plane and without refinement, of every loop that is small, planar and alone.

    A loop qualifies when it has from ``fair_min_vertices`` to ``SMALL_PLANAR_MAX_VERTICES``
    vertices (at most ``max_dp_vertices``), shares none with any loop (itself included), has
    as many distinct points as vertices and no chord that already is a mesh edge, lies within
    ``fit_tolerance`` of its best plane, and is not a cut across a curved surface that the
    mesh around it continues: the faces there have a crease (``on_surface.creased``), or
    they lie on its plane, or beyond the loop they reach one parallel row only (a circle and
    one more row determine no curved surface), or the loop winds around its normal leaving
    no gap (``_winds_around``) and no sphere fits there (a cylinder or cone patch would need
    a gap to develop the loop). Its polygon in the plane must be simple and its
    DP use no chord that leaves it; every other loop is left to ``fill_one``.
    ``done`` includes the loops of ``skip`` (h,) bool.
    """
    verts, mesh = ctx.vertices, ctx.mesh
    done = np.array(skip, dtype=bool)
    reports: dict[int, HoleReport] = {}
    face_parts: list[np.ndarray] = []
    id_parts: list[np.ndarray] = []
    high = min(SMALL_PLANAR_MAX_VERTICES, ctx.max_dp_vertices)
    if not loops or ctx.fair_min_vertices > high:
        return BatchedFills(np.empty((0, 3), np.int64), np.empty(0, np.int64), reports, done)
    sizes = np.array([len(lp) for lp in loops])
    sizes[done] = 0
    owners = np.bincount(np.concatenate(loops), minlength=mesh.nv)
    for n in np.unique(sizes[(sizes >= ctx.fair_min_vertices) & (sizes <= high)]).tolist():
        ids = np.nonzero(sizes == n)[0]
        stack = np.stack([loops[i] for i in ids])  # (h, n)
        ok = (owners[stack] == 1).all(axis=1)
        p, q = np.triu_indices(n, 2)
        chord = ~((p == 0) & (q == n - 1))
        ok &= ~mesh.has_edge(edge_keys(stack[:, p[chord]], stack[:, q[chord]], mesh.nv)).any(axis=1)
        pts = verts[stack]  # (h, n, 3)
        centre = pts.mean(axis=1)
        _, _, vt = np.linalg.svd(pts - centre[:, None], full_matrices=False)
        normal = vt[:, 2]
        height = np.einsum("hnj,hj->hn", pts - centre[:, None], normal)
        tol = fit_tolerances(pts)
        residual = np.abs(height).max(axis=1)
        repeated = (pts[:, :, None] == pts[:, None]).all(axis=3).sum(axis=(1, 2)) > n  # a point twice
        ok &= (tol > 0) & (residual <= tol) & ~repeated
        rows = np.flatnonzero(ok)
        rows = rows[_flat_or_creased(ctx, stack[rows], centre[rows], normal[rows], tol[rows])]
        if len(rows) == 0:
            continue
        uv = np.stack([(pts[r] - centre[r]) @ vt[r, :2].T for r in rows.tolist()])
        simple, outside = chords_leaving_many(uv)
        chosen, uv = rows[simple], uv[simple]
        if len(chosen) == 0:
            continue
        bad_all = outside[simple].astype(np.int64) * OUTSIDE_CHORD
        k = np.arange(n)
        bad_all[:, k, (k + 1) % n] = bad_all[:, (k + 1) % n, k] = 0
        notes = [f"plane through the loop (max distance {float(residual[r]):.2g}); a small planar hole: "
                 "the DP in its plane, not refined" for r in chosen.tolist()]
        flat = np.concatenate([uv, np.zeros((len(chosen), n, 1))], axis=2)
        local = min_weight_batch(flat, ctx.weights, bad_all)  # (c, n-2, 3), runs with the loop
        e = np.sort(local[:, :, [0, 1, 1, 2, 2, 0]].reshape(len(chosen), -1, 2), axis=2)
        used = np.take_along_axis(bad_all.reshape(len(chosen), -1), e[:, :, 0] * n + e[:, :, 1], axis=1)
        fine = (used < OUTSIDE_CHORD).all(axis=1)
        rows = np.asarray(chosen)[fine]
        hole_ids = ids[rows]
        glob = np.take_along_axis(stack[rows][:, None, :], local[fine][:, :, ::-1].reshape(len(rows), 1, -1),
                                  axis=2).reshape(len(rows), n - 2, 3)
        loop_pts = pts[rows]
        perimeter = loop_perimeters(loop_pts)
        area = corner_areas(verts[glob]).sum(axis=1)
        face_parts.append(glob.reshape(-1, 3))
        id_parts.append(np.repeat(hole_ids, n - 2))
        kept_notes = [notes[i] for i in np.flatnonzero(fine).tolist()]
        for j, hole_id in enumerate(hole_ids.tolist()):
            reports[hole_id] = HoleReport(
                id=hole_id, vertices=n, perimeter=float(perimeter[j]), fill_area=float(area[j]),
                triangles_added=n - 2, method=METHOD, centroid=tuple(loop_pts[j].mean(axis=0).tolist()),
                bbox_min=tuple(loop_pts[j].min(axis=0).tolist()), bbox_max=tuple(loop_pts[j].max(axis=0).tolist()),
                note=kept_notes[j],
            )
        done[hole_ids] = True
    faces = np.concatenate(face_parts) if face_parts else np.empty((0, 3), dtype=np.int64)
    hole_face = np.concatenate(id_parts) if id_parts else np.empty(0, dtype=np.int64)
    return BatchedFills(faces, hole_face, reports, done)


def _flat_or_creased(
    ctx: FillContext, loops: np.ndarray, centre: np.ndarray, normal: np.ndarray, tol: np.ndarray
) -> np.ndarray:
    """(h,) bool: the mesh around each planar loop of ``loops`` (h, n) (centroid ``centre``,
    unit ``normal`` (h, 3), ``tol`` (h,)) is no curved surface that the hole cuts across."""
    verts, nv = ctx.vertices, ctx.mesh.nv
    if len(loops) == 0:
        return np.zeros(0, dtype=bool)
    label, near = ctx.mesh.faces_near_each(loops)
    key = np.unique(np.repeat(label, 3) * nv + near.ravel())  # (loop, vertex) of the faces near each
    key = key[~np.isin(key, (np.arange(len(loops))[:, None] * nv + loops).ravel())]
    around, at = key // nv, key % nv  # the loop, and a vertex around it
    height = np.einsum("ij,ij->i", verts[at] - centre[around], normal[around])
    count = np.bincount(around, minlength=len(loops))
    top, low, far = (np.zeros(len(loops)) for _ in range(3))
    has = np.flatnonzero(count)
    first = np.cumsum(count) - count
    top[has] = np.maximum.reduceat(height, first[has])
    low[has] = np.minimum.reduceat(height, first[has])
    far[has] = np.maximum.reduceat(np.abs(height), first[has])
    fine = (count == 0) | (far <= tol) | (top - low <= 2 * tol)  # on the loop's plane, or one parallel row beyond it
    fine |= creased_each(verts, label, near, len(loops))
    # a planar closed loop on a cylinder or cone winds around its axis, and its development
    # needs a gap: with none, only a sphere could carry a patch (most are ruled out by a bound)
    rest = np.flatnonzero(~fine)
    rest = rest[_winds_around(verts[loops[rest]], centre[rest], normal[rest])]
    if len(rest) == 0:
        return fine
    mine = np.isin(around, rest)
    group = np.searchsorted(rest, np.concatenate([np.repeat(rest, loops.shape[1]), around[mine]]))
    points = np.concatenate([verts[loops[rest]].reshape(-1, 3), verts[at[mine]]])
    ruled_out = no_sphere_within_each(points, group, tol[rest])
    fine[rest[ruled_out]] = True
    for r in rest[~ruled_out].tolist():
        fine[r] = fit_surface(np.concatenate([verts[loops[r]], verts[at[around == r]]]), tol[r],
                              kinds=("sphere",)) is None
    return fine


def _winds_around(pts: np.ndarray, centre: np.ndarray, normal: np.ndarray) -> np.ndarray:
    """(h,) bool: each loop (h, n, 3) winds around the axis through its centre (h, 3) along its
    normal (h, 3) with no angular gap of ``WINDING_GAP`` (a little less than the development's
    ``MIN_AXIAL_GAP``: the axis of a surface through the loop need not be its normal)."""
    u = pts[:, 0] - centre
    u -= np.einsum("ij,ij->i", u, normal)[:, None] * normal
    length = np.linalg.norm(u, axis=1)
    turns = length > 0
    u = u / np.where(turns, length, 1.0)[:, None]
    v = cross_rows(normal, u)
    d = pts - centre[:, None]
    theta = np.sort(np.arctan2(np.einsum("hnj,hj->hn", d, v), np.einsum("hnj,hj->hn", d, u)), axis=1)
    gaps = np.diff(np.concatenate([theta, theta[:, :1] + 2 * np.pi], axis=1), axis=1)
    return turns & (gaps.max(axis=1, initial=0.0) < WINDING_GAP)
