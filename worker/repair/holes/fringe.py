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
"""

from __future__ import annotations

import numpy as np

from worker.repair.geometry import loop_edge_lengths
from worker.repair.holes.context import Fill, FillContext
from worker.repair.holes.loops import fit_tolerance, pinched
from worker.repair.holes.meeting import corners
from worker.repair.holes.multiface import MAX_CORNERS, METHOD, straight
from worker.repair.holes.patch import patch_developed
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
    tol = fit_tolerance(pts)
    if tol == 0 or len(loop) < 6 or pinched(pts):
        return None
    at = corners(pts)
    if at is None or not 2 <= len(at) <= MAX_CORNERS:
        return None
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
