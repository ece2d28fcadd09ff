"""Small independent loops filled by one batched DP per loop size (most holes of a scan or a
cracked export are small and independent: one DP call per size instead of one per loop)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from worker.repair.geometry import (
    corner_areas,
    edge_keys,
    loop_perimeters,
)
from worker.repair.holes.context import FillContext
from worker.repair.holes.triangulate import min_weight_batch
from worker.repair.report import HoleReport


@dataclass(frozen=True)
class BatchedFills:
    """faces : (t, 3) int64 fill triangles; hole_face : (t,) int64 hole id of each;
    reports : hole id → report of the loops filled here; done : (h,) bool, filled here or skipped."""

    faces: np.ndarray
    hole_face: np.ndarray
    reports: dict[int, HoleReport]
    done: np.ndarray


def fill_small_batched(ctx: FillContext, loops: list[np.ndarray], skip: np.ndarray) -> BatchedFills:
    """Plain-DP fill of the small loops that are independent, one batched DP per loop size.

    A loop qualifies if it has 3 vertices and fewer than ``fair_min_vertices`` (at most
    ``max_dp_vertices``), none shared with any loop (itself included:
    no repeated vertex) and no chord that already is a mesh edge; the rest (those that need
    splitting, refinement, chord avoidance or a cut at a repeated vertex) go one by one.
    ``done`` includes the loops of ``skip`` (h,) bool (filled already).
    """
    verts, mesh, weights = ctx.vertices, ctx.mesh, ctx.weights
    max_n = min(ctx.fair_min_vertices - 1, ctx.max_dp_vertices)
    done = np.array(skip, dtype=bool)
    face_parts: list[np.ndarray] = []
    id_parts: list[np.ndarray] = []
    reports: dict[int, HoleReport] = {}
    if not loops:
        return BatchedFills(np.empty((0, 3), dtype=np.int64), np.empty(0, dtype=np.int64), reports, done)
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
            [min_weight_batch(verts[stack[s : s + chunk]], weights, None) for s in range(0, len(ids), chunk)]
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
    faces = np.concatenate(face_parts) if face_parts else np.empty((0, 3), dtype=np.int64)
    hole_face = np.concatenate(id_parts) if id_parts else np.empty(0, dtype=np.int64)
    return BatchedFills(faces, hole_face, reports, done)
