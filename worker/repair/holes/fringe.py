"""A loop mostly on one plane whose rest runs off it, on a face no surface fits: filled on the
plane, the loop's vertices off it staying where they are.

When a CAD exporter drops a planar face together with a small free-form face beside it (a
B-spline round, a blend of no analytic kind), the loop runs on the plane along most of its
length and dips off it along the free-form face's other edges. No one surface fits it
(``fill_on_surface``), and the free-form arc fits none of its own (``fill_across_faces``).
Fairing takes its slope from the faces around the loop, which at the plane's sharp edges bulges
the patch out of the part. The plane through the longest planar arc between two corners of the
loop is the dropped plane: the loop is developed onto it, triangulated, refined and lifted onto
it as ``on_surface.patch_on`` does. The triangles along the off-plane arc slope from the plane
to it and stand for the free-form face, off its true shape by no more than its bulge over them.

So is a planar outer loop with an inner loop that touches its plane and dips off it on one side
(``fringe_groups``): the plane dropped with a free-form face around a feature inside it (a
round down into a pocket), filled as one flat patch with the inner loop as its hole
(``fill_fringed_group``); a disc over the outer loop would cover the feature.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from worker.repair.geometry import loop_edge_lengths
from worker.repair.holes.context import Fill, FillContext
from worker.repair.holes.inner_loops import signed_area
from worker.repair.holes.loops import LoopPoints, fit_tolerance
from worker.repair.holes.multiface import METHOD, cut_corners, straight
from worker.repair.holes.patch import patch_developed
from worker.repair.holes.planar import flat_loops, seamed_patch
from worker.repair.holes.polygon2d import inside
from worker.repair.holes.surface_fit import fit_surface
from worker.repair.holes.surfaces import SurfaceFit

# The planar arc carries at least this share of the loop's length (the dropped face is the plane).
MIN_PLANAR_SHARE = 0.5
# The loop dips off the plane by at most this share of its extent (a blend beside the plane, not
# a wall: the slope of the triangles standing for it stays moderate).
MAX_DIP = 0.1


def fill_fringed_plane(ctx: FillContext, loop: np.ndarray, first_new: int) -> Fill | None:
    """The patch on the plane of the loop's longest planar arc (module doc), or None when that arc
    is short, the loop leaves the plane on both sides or too far, or the development folds."""
    pts = ctx.vertices[loop]
    cuttable = cut_corners(pts)
    if cuttable is None:
        return None
    tol, at = cuttable
    found = _longest_planar_arc(pts, at, tol)
    if found is None:
        return None
    plane, share = found
    off = (pts - plane.origin) @ plane.axis
    dip = float(np.abs(off).max())
    extent = float(np.linalg.norm(np.ptp(pts, axis=0)))
    if dip <= tol or dip > MAX_DIP * extent or (off.max() > tol and off.min() < -tol):
        return None
    patch = patch_developed(ctx, plane, loop, plane.to_plane(pts), ctx.mesh.edges_among(loop), first_new=first_new)
    if patch is None:
        return None
    faces, points, note = patch
    about = (
        f"plane through {share:.0%} of the loop (max distance {plane.residual:.2g}), the rest up to {dip:.3g}"
        " off it on a face no surface fits, joined to it by the plane's triangles"
    )
    return Fill(loop, faces, points, METHOD, about + (f"; {note}" if note else ""))


def _longest_planar_arc(pts: np.ndarray, at: np.ndarray, tol: float) -> tuple[SurfaceFit, float] | None:
    """The plane of the longest arc between two corners (positions ``at``) that is planar and not
    straight, and that arc's share of the loop's length, if at least ``MIN_PLANAR_SHARE``."""
    n = len(pts)
    cumulative = np.concatenate([[0.0], np.cumsum(loop_edge_lengths(pts))])
    total = cumulative[-1]
    arcs = [(float((cumulative[b] - cumulative[a]) % total), int(a), int(b)) for a in at for b in at if a != b]
    for length, a, b in sorted(arcs, reverse=True):
        share = length / total
        if share < MIN_PLANAR_SHARE:
            return None
        arc = pts[(a + np.arange((b - a) % n + 1)) % n]
        plane = fit_surface(arc, tol, kinds=("plane",))
        if plane is not None and not straight(arc, tol):
            return plane, share
    return None


def fringe_groups(verts: np.ndarray, loops: Sequence[np.ndarray], skip: np.ndarray, min_vertices: int) -> list[tuple[int, int]]:
    """Pairs (outer, inner) of loops not in ``skip`` (filled already), of ``min_vertices`` or more:
    the outer planar, the inner not, with a vertex on the outer's plane and the others off it on
    one side by at most ``MAX_DIP`` of the outer's extent, inside the outer seen along its normal
    and running the other way; and no other loop inside the outer near its plane (another face
    dropped there, whose loops the planar fills take)."""
    ring = LoopPoints.of(loops)
    try_ = ~np.asarray(skip, dtype=bool) & (ring.length >= min_vertices) & ~ring.repeated()
    planar = flat_loops(verts, loops, try_)
    flat = {q[0] for q in planar}
    others = [k for k in np.flatnonzero(try_).tolist() if k not in flat]
    pairs = []
    for k, p, normal, _, size, tol in planar:
        e = np.linalg.svd(np.eye(3) - np.outer(normal, normal))[0][:, :2]  # the plane's axes
        outer_2d = p @ e
        near = []
        for i in others:
            off = (verts[loops[i]] - p[0]) @ normal
            if not (off.max() <= tol or off.min() >= -tol) or np.abs(off).max() > MAX_DIP * size:
                continue
            inner_2d = verts[loops[i]] @ e
            if inside(outer_2d, inner_2d).all():
                near.append(i)
                if np.abs(off).min() <= tol and signed_area(inner_2d) * signed_area(outer_2d) < 0:
                    pairs.append((k, i))
        if len(near) > 1:  # more than one loop there: not one free-form face beside the plane
            pairs = [pair for pair in pairs if pair[0] != k]
    return pairs


def fill_fringed_group(ctx: FillContext, outer: np.ndarray, inner: np.ndarray, first_new: int) -> tuple[Fill, list[Fill]] | None:
    """The flat patch on the plane of ``outer`` with ``inner`` as its hole, joined by a seam, the
    inner loop's vertices off the plane where they are (a pair of ``fringe_groups``): the fill of
    ``outer`` and a face-less one of ``inner``; None if the seam or the development fails."""
    tol = fit_tolerance(ctx.vertices[outer])
    plane = fit_surface(ctx.vertices[outer], tol, kinds=("plane",)) if tol > 0 else None
    if plane is None:
        return None
    patch = seamed_patch(ctx, plane, [outer, inner], first_new)
    if patch is None:
        return None
    faces, points, note = patch
    dip = float(plane.distance(ctx.vertices[inner]).max())
    about = f"plane with an inner loop up to {dip:.3g} off it on a face no surface fits, joined to it by the plane's triangles"
    partner = Fill(inner, np.empty((0, 3), np.int64), np.empty((0, 3)), METHOD, f"{about}: filled with its outer loop")
    return Fill(outer, faces, points, METHOD, about + (f"; {note}" if note else "")), [partner]
