"""One loop filled on the analytic surface through it (a CAD face the exporter dropped).
"""

from __future__ import annotations

import numpy as np

from worker.repair.geometry import (
    corner_normals,
)
from worker.repair.holes.context import Fill, FillContext
from worker.repair.holes.loops import cut_spikes, fit_tolerance, pinched
from worker.repair.holes.patch import patch_developed
from worker.repair.holes.surface_fit import axial_cut, fit_surface
from worker.repair.holes.surfaces import SurfaceFit
from worker.repair.tolerances import (
    MAX_FACET_ANGLE,
)

# Radians added to twice MAX_FACET_ANGLE before two corner normals count as a crease (rounding).
_CREASE_MARGIN = 1e-6


def fill_on_surface(ctx: FillContext, loop: np.ndarray, first_new: int) -> Fill | None:
    """Patch on the analytic surface through the loop, or None when none fits (CAD holes).

    The surface through the loop alone is the dropped face of a CAD part, whose neighbours meet
    it at sharp edges. A planar loop, though, may also be a cut across a curved surface that the
    hole continues (a planar loop on a sphere): then the surface through the loop and the two
    rings of vertices around it is tried first (one ring would not do: a circle and one more
    row fit a sphere as well as a cylinder), if the faces there tessellate it. The loop is mapped to
    the plane by the surface's development, triangulated there by the DP with every chord that
    leaves the polygon ruled out, refined as in ``refine_and_fair`` and lifted back onto the
    surface; the loop vertices stay where they are. Spikes of the loop (out along a crack
    and back to the same place) are closed first by triangles of zero area.
    """
    given = loop
    loop, spikes = cut_spikes(ctx.vertices, loop)
    pts = ctx.vertices[loop]
    tol = fit_tolerance(pts)
    if tol == 0 or len(loop) < 3 or pinched(pts):
        return None
    plane = fit_surface(pts, tol, kinds=("plane",))
    candidates = [("loop", plane if plane is not None else fit_surface(pts, tol))]
    if plane is not None:  # a plane, or a curved surface that the loop's neighbours continue?
        around = curved_surroundings(ctx, loop, tol)
        if around is not None:
            candidates.insert(0, ("loop and two rings around it", around))
    for source, fit in candidates:
        if fit is None:
            continue
        fill = patch_on(ctx, fit, loop, first_new)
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
            return Fill(given, np.concatenate([spikes, fill.faces]), fill.points, fill.method, note)
    return None


def curved_surroundings(ctx: FillContext, loop: np.ndarray, tol: float) -> SurfaceFit | None:
    """The curved surface through the loop and the two rings of vertices around it, if the faces
    there tessellate it (the hole is a cut across that surface), else None."""
    near_faces = ctx.mesh.faces_near(loop)
    if creased(ctx.vertices, near_faces):
        return None
    points = np.concatenate([ctx.vertices[loop], ctx.vertices[np.setdiff1d(np.unique(near_faces), loop)]])
    around = fit_surface(points, tol)
    if around is None or around.kind == "plane" or not faces_lie_on(around, ctx.vertices, near_faces):
        return None
    others = tuple(k for k in ("sphere", "cylinder", "cone") if k != around.kind)
    if fit_surface(points, tol, kinds=others) is not None:  # e.g. only two rows: the rings reach no farther
        return None
    return around


def creased(verts: np.ndarray, faces: np.ndarray) -> bool:
    """Whether two of the faces with a corner in common have normals more than twice
    ``MAX_FACET_ANGLE`` apart: then no surface passes ``faces_lie_on`` for them (both normals
    would be within that angle of the surface normal at the common corner), so the curved fits,
    the costly part of a hole next to a sharp edge (a box's open bottom), need not be tried."""
    return bool(creased_each(verts, np.zeros(len(faces), dtype=np.int64), faces, 1)[0])


def creased_each(verts: np.ndarray, label: np.ndarray, faces: np.ndarray, count: int) -> np.ndarray:
    """``creased`` of each of ``count`` groups of faces at once: faces (f, 3) in group label (f,)
    → (count,) bool."""
    n = corner_normals(verts[faces]) if len(faces) else np.empty((0, 3))
    length = np.linalg.norm(n, axis=1)
    keep = length > 0
    n = n[keep] / length[keep, None]
    corner_key = (label[keep, None] * len(verts) + faces[keep]).ravel()  # (group, vertex) of each corner
    if len(corner_key) == 0:
        return np.zeros(count, dtype=bool)
    corner_n = np.repeat(n, 3, axis=0)
    order = np.argsort(corner_key, kind="stable")
    corner_key, corner_n = corner_key[order], corner_n[order]
    new_key = np.r_[True, corner_key[1:] != corner_key[:-1]]
    first = np.flatnonzero(new_key)
    group = np.cumsum(new_key) - 1
    cos = np.einsum("ij,ij->i", corner_n, corner_n[first][group])
    # a margin for rounding: only a clear crease skips the fits
    bent = cos < np.cos(2 * MAX_FACET_ANGLE + _CREASE_MARGIN)
    return np.bincount(corner_key[bent] // max(len(verts), 1), minlength=count) > 0


def faces_lie_on(fit: SurfaceFit, verts: np.ndarray, faces: np.ndarray) -> bool:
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


def patch_on(ctx: FillContext, fit: SurfaceFit, loop: np.ndarray, first_new: int) -> Fill | None:
    """DP + refinement in ``fit``'s developed plane, lifted onto the surface; None if invalid."""
    pts = ctx.vertices[loop]
    developed = axial_cut(fit, pts)
    if developed is None:
        return None
    patch = patch_developed(
        ctx, developed, loop, developed.to_plane(pts), ctx.mesh.edges_among(loop), first_new=first_new
    )
    if patch is None:
        return None
    faces, points, note = patch
    return Fill(loop, faces, points, f"dp_refined_{fit.kind}", note)
