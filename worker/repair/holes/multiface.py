"""One loop around two dropped faces: split where the surface changes, each face rebuilt on its own
fitted surface, the sharp edge between them where the two surfaces meet.

When a CAD exporter drops two adjacent faces (two planes at an edge, a cylinder beside its cap, a
fillet and the face it blends into) the hole's loop lies on two surfaces, and no one surface
fits it (``fill_on_surface``). Its vertices still lie on their faces' surfaces, and the loop
passes from one dropped face to the other at the two ends of the edge they shared. Both ends
are corners of the loop (``meeting.corners``: where its curvature jumps, a corner or the end of
an arc); so the loop is cut at every pair of corners into two arcs, and a cut is taken when

- each arc is fitted by one plane, sphere, cylinder or cone (``fit_surface``; a straight arc
  fits a whole pencil of planes and determines none) that the faces beside the arc do not
  all lie on (a dropped face is not the continuation of its neighbours: that arc would be
  a neighbour's edge, not the dropped face's boundary),
- the two surfaces meet along a curve between the cut's ends (``meeting.meeting_curve``), and
- each arc closed by that curve is a simple polygon in its surface's development that
  ``patch_developed`` fills without a fold or a duplicated edge.

Both regions share the curve's new vertices, so the patch is watertight and its edge is sharp.
Planar cuts are tried first (cheap), then those with one curved arc, then two; a loop whose
corners are many (a scan's noisy loop) is left to the fairing at once.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from worker.repair.geometry import loop_edge_lengths
from worker.repair.holes.context import Fill, FillContext
from worker.repair.holes.edges import existing_pairs
from worker.repair.holes.loops import fit_tolerance, pinched
from worker.repair.holes.meeting import corners, meeting_curve
from worker.repair.holes.on_surface import faces_lie_on
from worker.repair.holes.patch import patch_developed
from worker.repair.holes.surface_fit import axial_cut, fit_surface
from worker.repair.holes.surfaces import SurfaceFit

METHOD = "dp_refined_faces"
# A loop with more corners than this is no chain of a few CAD edges (the search is quadratic).
MAX_CORNERS = 16
# Curved fits (the costly ones) tried per loop before the search gives up.
MAX_CURVED_FITS = 6
# An arc is straight (determines no plane) when it is within this many fit tolerances of a line.
_STRAIGHT_SLACK = 10.0


def fill_across_faces(ctx: FillContext, loop: np.ndarray, first_new: int) -> Fill | None:
    """The patch of two faces across the loop (module doc), or None when no cut gives one."""
    pts = ctx.vertices[loop]
    tol = fit_tolerance(pts)
    if tol == 0 or len(loop) < 6 or pinched(pts):
        return None
    at = corners(pts)
    if at is None or not 2 <= len(at) <= MAX_CORNERS:
        return None
    arcs = _ArcFits(ctx, loop, tol)
    cuts = [(int(at[a]), int(at[b])) for a in range(len(at)) for b in range(a + 1, len(at))]
    planes = {cut: (arcs.plane(*cut), arcs.plane(*cut[::-1])) for cut in cuts}
    # both arcs planar; then one, the other's curved fit tried; then neither
    for curved in (0, 1, 2):
        for (i, j), pair in planes.items():
            if sum(p is None for p in pair) != curved:
                continue
            first = pair[0] if pair[0] is not None else arcs.curved(i, j)
            second = pair[1] if pair[1] is not None else arcs.curved(j, i) if first is not None else None
            if first is None or second is None:
                continue
            fill = _fill_cut(ctx, loop, (i, j), (first, second), tol, first_new)
            if fill is not None:
                return fill
    return None


class _ArcFits:
    """The surface of each arc of the loop (positions i → j, cyclic, both included), fitted once:
    planes for every arc, curved surfaces for at most ``MAX_CURVED_FITS`` arcs that are not planar."""

    def __init__(self, ctx: FillContext, loop: np.ndarray, tol: float) -> None:
        self.ctx, self.loop, self.tol = ctx, loop, tol
        self.known: dict[tuple[int, int], SurfaceFit | None] = {}
        self.planar: dict[tuple[int, int], bool] = {}
        self.curved_left = MAX_CURVED_FITS

    def ids(self, i: int, j: int) -> np.ndarray:
        n = len(self.loop)
        return self.loop[(i + np.arange((j - i) % n + 1)) % n]

    def plane(self, i: int, j: int) -> SurfaceFit | None:
        """The arc's plane, if it is planar, not straight and apart from its neighbours."""
        ids = self.ids(i, j)
        pts = self.ctx.vertices[ids]
        plane = fit_surface(pts, self.tol, kinds=("plane",))
        self.planar[(i, j)] = plane is not None
        if plane is None or _straight(pts, self.tol) or not self._apart(plane, ids):
            return None
        return plane

    def curved(self, i: int, j: int) -> SurfaceFit | None:
        """The arc's sphere, cylinder or cone (``plane`` asked first), within the fits left."""
        key = (i, j)
        if key in self.known:
            return self.known[key]
        if self.planar.get(key, True) or self.curved_left == 0:
            return None
        self.curved_left -= 1
        ids = self.ids(i, j)
        fit = fit_surface(self.ctx.vertices[ids], self.tol, kinds=("sphere", "cylinder", "cone"))
        self.known[key] = fit if fit is not None and self._apart(fit, ids) else None
        return self.known[key]

    def _apart(self, fit: SurfaceFit, ids: np.ndarray) -> bool:
        """Whether the faces at the arc's inner vertices do not all lie on ``fit``."""
        around = self.ctx.mesh.faces_around(ids[1:-1] if len(ids) > 2 else ids)
        return len(around) > 0 and not faces_lie_on(fit, self.ctx.vertices, around)


def _straight(pts: np.ndarray, tol: float) -> bool:
    centred = pts - pts.mean(axis=0)
    direction = np.linalg.svd(centred, full_matrices=False)[2][0]
    off = centred - np.outer(centred @ direction, direction)
    return bool(np.linalg.norm(off, axis=1).max() <= _STRAIGHT_SLACK * tol)


def _fill_cut(
    ctx: FillContext,
    loop: np.ndarray,
    cut: tuple[int, int],
    fits: tuple[SurfaceFit, SurfaceFit],
    tol: float,
    first_new: int,
) -> Fill | None:
    """Both regions of the cut loop, each on its surface, sharing the curve where they meet."""
    i, j = cut
    n, nv = len(loop), len(ctx.vertices)
    arc_a = loop[(i + np.arange((j - i) % n + 1)) % n]  # from loop[i] to loop[j]
    arc_b = loop[(j + np.arange((i - j) % n + 1)) % n]  # from loop[j] back to loop[i]
    first = _developed(fits[0], ctx.vertices[arc_a])
    second = _developed(fits[1], ctx.vertices[arc_b])
    if first is None or second is None:
        return None
    guide, other = (second, first) if first.kind == "plane" and second.kind != "plane" else (first, second)
    step = _step(ctx.vertices, (arc_a, arc_b), (first, second), loop)
    curve = meeting_curve(guide, other, ctx.vertices[loop[j]], ctx.vertices[loop[i]], step, tol)
    if curve is None:
        return None
    inner = nv + np.arange(len(curve))  # loop[j] → loop[i]
    ext = dataclasses.replace(ctx, vertices=np.concatenate([ctx.vertices, curve]))
    made = []
    start = nv + len(curve)
    for arc, fit, back in ((arc_a, first, inner), (arc_b, second, inner[::-1])):
        polygon = np.concatenate([arc, back])
        developed = axial_cut(fit, ext.vertices[polygon])
        if developed is None:
            return None
        patch = patch_developed(
            ext, developed, polygon, developed.to_plane(ext.vertices[polygon]), existing_pairs(ctx.mesh, arc),
            first_new=start, allow_clashes=False,
        )
        if patch is None:
            return None
        made.append(patch)
        start += len(patch[1])
    faces = np.concatenate([m[0] for m in made])
    faces = np.where(faces >= nv, faces - nv + first_new, faces)
    points = np.concatenate([curve, *(m[1] for m in made)])
    about = " and ".join(_describe(f) for f in fits)
    note = f"two faces across the loop: {about}, meeting in an edge of {len(curve) + 1} segment(s)"
    notes = [m[2] for m in made if m[2]]
    return Fill(loop, faces, points, METHOD, "; ".join([note, *notes]))


def _step(verts: np.ndarray, arcs: tuple[np.ndarray, ...], fits: tuple[SurfaceFit, ...], loop: np.ndarray) -> float:
    """Segment length of the meeting curve: the loop's mean edge, and no longer than a chord with
    the loop's largest chordal error on its surfaces (sag = L² / 8R, as ``patch_developed``)."""
    step = float(loop_edge_lengths(verts[loop]).mean())
    for arc, fit in zip(arcs, fits, strict=True):
        p = verts[arc]
        sag = float(fit.distance(0.5 * (p[1:] + p[:-1])).max(initial=0.0))
        radius = fit.curvature_radius(p)
        if sag > 0 and np.isfinite(radius):
            step = min(step, float(np.sqrt(8.0 * radius * sag)))
    return step


def _developed(fit: SurfaceFit, pts: np.ndarray) -> SurfaceFit | None:
    return axial_cut(fit, pts)


def _describe(fit: SurfaceFit) -> str:
    shape = f", radius {fit.radius:.4g}" if fit.radius else ""
    shape += f", half-angle {np.degrees(fit.angle):.3g}°" if fit.angle else ""
    return f"{fit.kind} (max distance {fit.residual:.2g}{shape})"
