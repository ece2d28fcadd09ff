"""A planar outer loop and the inner loops in it, filled as one flat patch.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from worker.repair.geometry import (
    cross_rows,
    orient2d,
)
from worker.repair.holes.context import Fill, FillContext
from worker.repair.holes.edges import existing_pairs
from worker.repair.holes.loops import LoopPoints, fit_tolerance, fit_tolerances
from worker.repair.holes.patch import patch_developed
from worker.repair.holes.polygon2d import inside
from worker.repair.holes.surface_fit import fit_surface
from worker.repair.holes.surfaces import SurfaceFit
from worker.repair.tolerances import (
    SEAM_TRIES,
    TUBE_MAX_LOOPS,
)


def planar_groups(
    verts: np.ndarray, loops: Sequence[np.ndarray], skip: np.ndarray, max_dp: int
) -> list[list[int]]:
    """Loops bounding one planar region with holes (a CAD part's planar face with inner loops,
    dropped): [outer, inner…] per group. Each loop is planar (``fit_tolerance``), the inner
    ones lie in the outer's plane, inside it, apart from each other, and run the other way."""
    planar = _planar_loops(verts, loops, skip)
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
            if k_i in taken or planar[i][3] >= area_o or not inside(outer_2d, p_i @ e).all():
                continue
            if any(inside(verts[loops[m]] @ e, p_i[:1] @ e)[0] for m in members[1:]):
                continue  # nested in another inner loop: an island, not handled
            if size_sum + len(p_i) + 2 > max_dp:
                break
            members.append(k_i)
            size_sum += len(p_i) + 2
        if len(members) > 1:
            taken.update(members)
            groups.append(members)
    return groups


def _planar_loops(
    verts: np.ndarray, loops: Sequence[np.ndarray], skip: np.ndarray
) -> list[tuple[int, np.ndarray, np.ndarray, float, float, float]]:
    """``flat_loops`` of the loops not in ``skip`` that pass no vertex or position twice; by k."""
    ring = LoopPoints.of(loops)
    try_ = ~np.asarray(skip, dtype=bool) & (ring.length >= 3)
    try_ &= ~ring.repeated() & ~ring.pinched(verts)
    return sorted(flat_loops(verts, loops, try_), key=lambda q: q[0])


def flat_loops(
    verts: np.ndarray, loops: Sequence[np.ndarray], try_: np.ndarray
) -> list[tuple[int, np.ndarray, np.ndarray, float, float, float]]:
    """(k, points, unit normal, area, size, tol) of each loop k where ``try_`` that has an area
    and lies within ``fit_tolerance`` of the plane square to its vector area; one loop length
    at a time, shortest first."""
    ring = LoopPoints.of(loops)
    planar = []
    for n in np.unique(ring.length[try_]).tolist():
        ks = np.flatnonzero(try_ & (ring.length == n))
        p = verts[np.stack([loops[k] for k in ks.tolist()])]  # (h, n, 3)
        size = np.linalg.norm(np.ptp(p, axis=1), axis=1)
        area = 0.5 * cross_rows(p.reshape(-1, 3), np.roll(p, -1, axis=1).reshape(-1, 3)).reshape(p.shape).sum(axis=1)
        norm = np.linalg.norm(area, axis=1)  # vector area: normal × area
        normal = area / np.where(norm > 0, norm, 1.0)[:, None]
        tol = fit_tolerances(p)
        flat = np.abs(np.einsum("hnj,hj->hn", p - p.mean(axis=1, keepdims=True), normal)).max(axis=1) <= tol
        for r in np.flatnonzero((norm > 0) & flat).tolist():
            planar.append((int(ks[r]), p[r], normal[r], float(norm[r]), float(size[r]), float(tol[r])))
    return planar


def seamed_polygon(vertices: np.ndarray, fit: SurfaceFit, group: list[np.ndarray]) -> np.ndarray | None:
    """The outer loop group[0] with each inner loop of group[1:] joined to it by a seam (its
    shortest segment to the polygon, in ``fit``'s plane, that crosses no loop), walked both
    ways: one polygon (vertices repeat) → (m,) ids; None if some inner loop has no free seam."""
    edges_2d = [fit.to_plane(vertices[lp]) for lp in group]
    seg_a = np.concatenate(edges_2d)
    seg_b = np.concatenate([np.roll(q, -1, axis=0) for q in edges_2d])
    polygon = group[0].copy()
    for inner in group[1:]:
        a_pts, b_pts = fit.to_plane(vertices[polygon]), fit.to_plane(vertices[inner])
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
    return polygon


def seamed_patch(
    ctx: FillContext, fit: SurfaceFit, group: list[np.ndarray], first_new: int
) -> tuple[np.ndarray, np.ndarray, str | None] | None:
    """(faces, points, note) of ``patch_developed`` on the plane ``fit`` over the outer loop
    group[0] with the inner loops group[1:] joined to it by seams (``seamed_polygon``); None if
    a seam or the development fails."""
    polygon = seamed_polygon(ctx.vertices, fit, group)
    if polygon is None:
        return None
    return patch_developed(
        ctx, fit, polygon, fit.to_plane(ctx.vertices[polygon]), existing_pairs(ctx.mesh, polygon),
        first_new=first_new, allow_clashes=False,
    )


def fill_planar_group(ctx: FillContext, group: list[np.ndarray], first_new: int) -> tuple[Fill, list[Fill]] | None:
    """One flat patch for a planar outer loop and the inner loops in it: each inner loop is
    joined to the polygon by a seam (its shortest segment to the polygon that crosses no loop),
    walked both ways, and the one polygon is filled as ``patch_developed``. Returns the fill for
    the outer loop and face-less ones for the inner loops; None if any step fails."""
    pts = ctx.vertices[np.concatenate(group)]
    tol = fit_tolerance(pts)
    fit = fit_surface(pts, tol, kinds=("plane",)) if tol > 0 else None
    if fit is None:
        return None
    patch = seamed_patch(ctx, fit, group, first_new)
    if patch is None:
        return None
    faces, points, note = patch
    about = (
        f"planar face with {len(group) - 1} inner loop(s), filled as one (max distance {fit.residual:.2g})"
    )
    partners = [
        Fill(
            lp,
            np.empty((0, 3), np.int64),
            np.empty((0, 3)),
            "dp_refined_plane",
            f"{about}: filled with its outer loop",
        )
        for lp in group[1:]
    ]
    return Fill(group[0], faces, points, "dp_refined_plane", about + (f"; {note}" if note else "")), partners
