"""Patches beyond the plain DP: the DP in a developed plane lifted onto a fitted surface, and the
refined, faired patch that follows the surrounding surface (Liepa 2003).
"""

from __future__ import annotations

import numpy as np

from worker.repair.geometry import loop_edge_lengths
from worker.repair.holes.context import FillContext
from worker.repair.holes.fairing import fair_vertices, refine_patch
from worker.repair.holes.loops import positions
from worker.repair.holes.polygon2d import chords_leaving, same_side
from worker.repair.holes.surfaces import Developed
from worker.repair.holes.triangulate import min_weight_batch
from worker.repair.tolerances import (
    OUTSIDE_CHORD,
)


def patch_developed(
    ctx: FillContext,
    developed: Developed,
    polygon: np.ndarray,
    uv: np.ndarray,
    existing: np.ndarray,
    *,
    first_new: int,
    allow_clashes: bool = True,
) -> tuple[np.ndarray, np.ndarray, str | None] | None:
    """Triangulate the developed polygon ``uv`` (m, 2) of the vertices ``polygon`` (m,) (a
    vertex may appear twice, at two places of the development: a tube cut open), refine it
    and lift the new vertices onto the surface. ``existing`` (e, 2): position pairs that are
    mesh edges. Returns (faces (t, 3) global, running against the polygon; new points (p, 3)
    numbered from first_new; note) or None if the polygon is not simple, the patch folds, or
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
        patch = patch_developed(
            ctx, developed, polygon[kept], uv[kept], reduced[existing[both]], first_new=first_new,
            allow_clashes=allow_clashes,
        )
        if patch is None:
            return None
        faces, points, note = patch
        with_repeats = put_back_repeats(faces, polygon, repeat)
        return None if with_repeats is None else (with_repeats, points, note)
    pts = ctx.vertices[polygon]
    outside = chords_leaving(uv, polygon)
    if outside is None:
        return None
    outside |= (polygon[:, None] == polygon[None, :]) & ~np.eye(nb, dtype=bool)  # a vertex to its copy
    bad = outside.astype(np.int64) * OUTSIDE_CHORD
    bad[existing[:, 0], existing[:, 1]] += 1
    bad[existing[:, 1], existing[:, 0]] += 1
    idx = np.arange(nb)
    bad[idx, (idx + 1) % nb] = bad[(idx + 1) % nb, idx] = 0
    flat = np.concatenate([uv, np.zeros((nb, 1))], axis=1)
    tris = min_weight_batch(flat[None], ctx.weights, bad[None])[0]  # runs with the polygon
    edges = np.sort(tris[:, [0, 1, 1, 2, 2, 0]].reshape(-1, 2), axis=1)
    if bad[edges[:, 0], edges[:, 1]].max(initial=0) >= OUTSIDE_CHORD:
        return None
    clashes = int(np.unique(edges[bad[edges[:, 0], edges[:, 1]] > 0], axis=0).shape[0])
    if clashes and not allow_clashes:
        return None

    seg = loop_edge_lengths(uv)
    sigma = 0.5 * (seg + np.roll(seg, 1))
    # no patch edge longer than one with the loop's largest chordal error (sag = L² / 8R)
    sag = float(developed.distance(0.5 * (pts + np.roll(pts, -1, axis=0))).max())
    radius = developed.curvature_radius(pts)
    if sag > 0 and np.isfinite(radius):
        sigma = np.minimum(sigma, np.sqrt(8.0 * radius * sag))
    r_pts, r_tris = refine_patch(flat, tris, sigma, existing, max_new_vertices=int(ctx.budget_per_vertex * nb))
    lifted = np.concatenate([pts, developed.from_plane(r_pts[nb:, :2])])
    if not same_side(developed, r_pts, lifted, r_tris):
        return None
    notes = []
    if len(r_pts) == nb:
        notes.append("refinement added no vertex")
    if clashes:
        notes.append(f"{clashes} fill chord(s) duplicate an existing edge (no triangulation avoids it)")
    glob = np.concatenate([polygon, first_new + np.arange(len(r_pts) - nb)])
    return glob[r_tris[:, ::-1]], lifted[nb:], "; ".join(notes) or None


def put_back_repeats(faces: np.ndarray, polygon: np.ndarray, repeat: np.ndarray) -> np.ndarray | None:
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


def refine_and_fair(
    ctx: FillContext, loop: np.ndarray, faces: np.ndarray, first_new: int
) -> tuple[np.ndarray, np.ndarray, str | None]:
    """Liepa-style patch: refine the DP triangles, then fair the new vertices (Δ²x = 0).

    Returns (faces (t, 3) global, new points (p, 3) numbered from first_new, note).
    """
    nb = len(loop)
    local_faces = positions(loop, faces)
    pts = ctx.vertices[loop]
    seg = loop_edge_lengths(pts)
    sigma = 0.5 * (seg + np.roll(seg, 1))  # mean of the two loop edges at each vertex
    existing = ctx.mesh.edges_among(loop)
    budget = int(ctx.budget_per_vertex * nb)
    r_pts, r_faces = refine_patch(pts, local_faces, sigma, existing, max_new_vertices=budget)
    n_new = len(r_pts) - nb
    if n_new == 0:
        return faces, np.empty((0, 3)), "refinement added no vertex"

    # Outer ring: input faces around the loop give the loop vertices their full neighbourhoods.
    ring_faces = ctx.mesh.faces_around(loop)
    ring_local = positions(loop, ring_faces)
    outer, outer_inv = np.unique(ring_faces[ring_local < 0], return_inverse=True)
    ring_local[ring_local < 0] = len(r_pts) + outer_inv
    all_pts = np.concatenate([r_pts, ctx.vertices[outer]])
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
    glob = np.concatenate([loop, first_new + np.arange(n_new)])
    return glob[r_faces], faired, note
