"""One loop around two or three dropped faces: split where the surface changes, each face rebuilt
on its own fitted surface, the sharp edges between them where the surfaces meet.

When a CAD exporter drops adjacent faces (two planes at an edge, a cylinder beside its cap, a
fillet and the face it blends into, three faces of a box's corner) the hole's loop lies on
several surfaces, and no one surface fits it (``fill_on_surface``). Its vertices still lie on
their faces' surfaces, and the loop passes from one dropped face to the next at the ends of
the edges they shared: corners of the loop (``meeting.corners``: where its curvature jumps, a
corner or the end of an arc). So the loop is cut at every pair (then triple) of corners into
arcs, and a cut is taken when

- each arc is fitted by one plane, sphere, cylinder or cone (``fit_surface``; a straight arc
  fits a whole pencil of planes and determines none) that the faces beside the arc do not
  all lie on (a dropped face is not the continuation of its neighbours: that arc would be
  a neighbour's edge, not the dropped face's boundary),
- two surfaces meet along a curve between the cut's ends (``meeting.meeting_curve``); three
  meet at a point (``meeting.meeting_point``, the corner), each pair along a curve from it
  to the cut between their arcs, and
- each arc closed by those curves is a simple polygon in its surface's development that
  ``patch_developed`` fills without a fold or a duplicated edge.

The regions share the curves' new vertices, so the patch is watertight and its edges sharp.
Cuts whose arcs are all planar are tried first (cheap fits), then those with more curved arcs
(at most ``MAX_CURVED_FITS`` curved fits a loop); a loop with many corners (a scan's noisy
loop) is left to the fairing at once. Faces that meet the loop more than once (a chain of
three, the middle one touching it twice) are not rebuilt: their loop is faired as before.
"""

from __future__ import annotations

import dataclasses
import logging
from collections.abc import Sequence
from itertools import combinations

import numpy as np

from worker.repair.geometry import loop_edge_lengths
from worker.repair.holes.context import Fill, FillContext
from worker.repair.holes.edges import existing_pairs
from worker.repair.holes.inner_loops import inner_loops
from worker.repair.holes.loops import fit_tolerance, pinched
from worker.repair.holes.meeting import corners, meeting_curve, meeting_point
from worker.repair.holes.on_surface import faces_lie_on
from worker.repair.holes.patch import patch_developed
from worker.repair.holes.planar import seamed_polygon
from worker.repair.holes.surface_fit import axial_cut, fit_surface
from worker.repair.holes.surfaces import SurfaceFit

logger = logging.getLogger(__name__)

METHOD = "dp_refined_faces"
# A loop with more corners than this is no chain of a few CAD edges (the search is quadratic).
MAX_CORNERS = 16
# Curved fits (the costly ones) tried per loop before the search gives up.
MAX_CURVED_FITS = 6
# Cuts whose arcs all fit that are tried per loop (the fits are selective: a true cut comes first).
MAX_ATTEMPTS = 8
# An arc is straight (determines no plane) when it is within this many fit tolerances of a line.
_STRAIGHT_SLACK = 10.0


def fill_across_faces(
    ctx: FillContext, loop: np.ndarray, first_new: int, inner: Sequence[np.ndarray] = ()
) -> tuple[Fill, list[int]] | None:
    """The patch of the faces across the loop (module doc) and which of the loops ``inner`` it
    closes too (inner loops of its planar faces, joined to them by seams as in ``planar``), or
    None when no cut gives one: also when a fit or the meeting curve fails numerically (the
    loop is faired then, as before)."""
    try:
        with np.errstate(invalid="ignore", divide="ignore", over="ignore"):
            return _fill_across(ctx, loop, first_new, inner)
    except (np.linalg.LinAlgError, ValueError, FloatingPointError) as exc:
        logger.debug("two-face fill of a %d-vertex loop failed: %s", len(loop), exc)
        return None


def cut_corners(pts: np.ndarray) -> tuple[float, np.ndarray] | None:
    """(fit tolerance, corner positions) of a loop's points where it can be cut at its corners into
    arcs: a tolerance, six points or more, no position twice, 2 to MAX_CORNERS corners; else None."""
    tol = fit_tolerance(pts)
    if tol == 0 or len(pts) < 6 or pinched(pts):
        return None
    at = corners(pts)
    if at is None or not 2 <= len(at) <= MAX_CORNERS:
        return None
    return tol, at


def _fill_across(
    ctx: FillContext, loop: np.ndarray, first_new: int, inner: Sequence[np.ndarray]
) -> tuple[Fill, list[int]] | None:
    cuttable = cut_corners(ctx.vertices[loop])
    if cuttable is None:
        return None
    tol, at = cuttable
    arcs = _ArcFits(ctx, loop, tol)
    cuts = {faces: [tuple(int(at[k]) for k in c) for c in combinations(range(len(at)), faces)] for faces in (2, 3)}
    planes = {cut: tuple(arcs.plane(a, b) for a, b in arc_pairs(cut)) for faces in (2, 3) for cut in cuts[faces]}
    attempts = MAX_ATTEMPTS
    for curved in range(4):  # all arcs planar first (cheap fits), then with more and more curved ones
        for cut, fits in planes.items():
            if sum(p is None for p in fits) != curved:
                continue
            found = _curved_fits(arcs, cut, fits)
            if found is None:
                continue
            fill = fill_cut(ctx, loop, cut, found, tol, first_new, inner)
            attempts -= 1
            if fill is not None or attempts == 0:
                return fill
    return None


def arc_pairs(cut: tuple[int, ...]) -> list[tuple[int, int]]:
    """The arcs of a cut: from each cut position to the next (cyclic)."""
    return [(cut[m], cut[(m + 1) % len(cut)]) for m in range(len(cut))]


def _curved_fits(arcs: _ArcFits, cut: tuple[int, ...], planes: tuple) -> tuple[SurfaceFit, ...] | None:
    """Each arc's plane, or its curved surface where it has none; None as soon as one has neither."""
    fits = []
    for (a, b), plane in zip(arc_pairs(cut), planes, strict=True):
        fit = plane if plane is not None else arcs.curved(a, b)
        if fit is None:
            return None
        fits.append(fit)
    return tuple(fits)


class _ArcFits:
    """The surface of each arc of the loop (positions i → j, cyclic, both included), fitted once:
    planes for every arc, curved surfaces for at most ``MAX_CURVED_FITS`` arcs that are not planar."""

    def __init__(self, ctx: FillContext, loop: np.ndarray, tol: float) -> None:
        self.ctx, self.loop, self.tol = ctx, loop, tol
        self.known: dict[tuple[int, int], SurfaceFit | None] = {}
        self.planar: dict[tuple[int, int], bool] = {}
        self.planes: dict[tuple[int, int], SurfaceFit | None] = {}
        self.curved_left = MAX_CURVED_FITS

    def ids(self, i: int, j: int) -> np.ndarray:
        n = len(self.loop)
        return self.loop[(i + np.arange((j - i) % n + 1)) % n]

    def plane(self, i: int, j: int) -> SurfaceFit | None:
        """The arc's plane, if it is planar, not straight and apart from its neighbours."""
        if (i, j) in self.planes:
            return self.planes[(i, j)]
        ids = self.ids(i, j)
        pts = self.ctx.vertices[ids]
        plane = fit_surface(pts, self.tol, kinds=("plane",))
        self.planar[(i, j)] = plane is not None
        if plane is not None and (straight(pts, self.tol) or not self._apart(plane, ids)):
            plane = None
        self.planes[(i, j)] = plane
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


def straight(pts: np.ndarray, tol: float) -> bool:
    centred = pts - pts.mean(axis=0)
    direction = np.linalg.svd(centred, full_matrices=False)[2][0]
    off = centred - np.outer(centred @ direction, direction)
    return bool(np.linalg.norm(off, axis=1).max() <= _STRAIGHT_SLACK * tol)


def fill_cut(
    ctx: FillContext,
    loop: np.ndarray,
    cut: tuple[int, ...],
    fits: tuple[SurfaceFit, ...],
    tol: float,
    first_new: int,
    inner: Sequence[np.ndarray],
) -> tuple[Fill, list[int]] | None:
    """Every region of the cut loop on its surface, with the inner loops that lie in it (planes). Two regions share the curve where their
    surfaces meet; three meet at the point of all three surfaces (a box's corner), each pair
    along the curve from there to the cut position between their arcs."""
    n, nv = len(loop), len(ctx.vertices)
    arcs = [loop[(a + np.arange((b - a) % n + 1)) % n] for a, b in arc_pairs(cut)]  # arc m ends where m + 1 starts
    maybe = [axial_cut(fit, ctx.vertices[arc]) for fit, arc in zip(fits, arcs, strict=True)]
    developed = [d for d in maybe if d is not None]
    if len(developed) < len(maybe):
        return None
    for m in range(len(arcs)):  # neighbouring arcs each on the other's surface: one face, not two
        if max(fits[m - 1].distance(ctx.vertices[arcs[m]]).max(), fits[m].distance(ctx.vertices[arcs[m - 1]]).max()) <= tol:
            return None
    step = _step(ctx.vertices, tuple(arcs), tuple(developed), loop)
    ends = ctx.vertices[loop[list(cut)]]  # ends[m]: where arc m - 1 meets arc m
    k = len(cut)
    if k == 2:
        hub = np.empty((0, 3))
        found = [_meeting(developed[1], developed[0], ends[1], ends[0], step, tol)]  # loop[cut[1]] → loop[cut[0]]
    else:
        corner = meeting_point(developed, ends, tol)
        if corner is None:
            return None
        found = [_meeting(developed[m - 1], developed[m], corner, ends[m], step, tol) for m in range(k)]
        hub = corner[None]
    spokes = [s for s in found if s is not None]
    if len(spokes) < len(found):
        return None
    points = np.concatenate([hub, *spokes])
    ids, start = [], nv + len(hub)
    for s in spokes:
        ids.append(start + np.arange(len(s)))
        start += len(s)
    ext = dataclasses.replace(ctx, vertices=np.concatenate([ctx.vertices, points]))
    made: list[tuple[np.ndarray, np.ndarray, str | None]] = []
    used: list[int] = []
    start = nv + len(points)
    for m, (arc, fit) in enumerate(zip(arcs, developed, strict=True)):
        if k == 2:
            back = ids[0] if m == 0 else ids[0][::-1]
        else:  # from the end of arc m in to the hub, and out to its start
            back = np.concatenate([ids[(m + 1) % k][::-1], [nv], ids[m]])
        polygon = np.concatenate([arc, back])
        region = axial_cut(fit, ext.vertices[polygon])
        if region is None:
            return None
        taken = inner_loops(ext.vertices, region, polygon, inner, used, tol)
        if taken:
            seamed = seamed_polygon(ext.vertices, region, [polygon, *(inner[q] for q in taken)])
            if seamed is None:
                return None
            polygon = seamed
            used += taken
        kept = np.flatnonzero(polygon < nv)  # the input's vertices: their edges are not chords
        patch = patch_developed(
            ext, region, polygon, region.to_plane(ext.vertices[polygon]),
            kept[existing_pairs(ctx.mesh, polygon[kept])], first_new=start, allow_clashes=False,
        )
        if patch is None:
            return None
        made.append(patch)
        start += len(patch[1])
    faces = np.concatenate([m[0] for m in made])
    if not _manifold(faces):
        return None
    faces = np.where(faces >= nv, faces - nv + first_new, faces)
    points = np.concatenate([points, *(m[1] for m in made)])
    about = ", ".join(_describe(f) for f in fits)
    edges = " + ".join(str(len(s) + 1) for s in spokes)
    note = f"{k} faces across the loop: {about}; rebuilt edges of {edges} segment(s)"
    if used:
        note += f"; {len(used)} inner loop(s) of its planar faces filled with it"
    notes = [m[2] for m in made if m[2]]
    return Fill(loop, faces, points, METHOD, "; ".join([note, *notes])), used


def _manifold(faces: np.ndarray) -> bool:
    """Whether no edge of the regions' faces is used by more than two of them (two regions may
    each take the chord between their common ends) nor twice the same way."""
    half = faces[:, [0, 1, 1, 2, 2, 0]].reshape(-1, 2)
    directed = np.unique(half, axis=0, return_counts=True)[1]
    undirected = np.unique(np.sort(half, axis=1), axis=0, return_counts=True)[1]
    return bool(directed.max(initial=1) == 1 and undirected.max(initial=1) <= 2)


def _meeting(first: SurfaceFit, second: SurfaceFit, start: np.ndarray, stop: np.ndarray, step: float,
             tol: float) -> np.ndarray | None:
    """``meeting_curve`` guided by the curved one of the two surfaces (its development's straight
    line goes round the axis the way the face lies; a plane's would cut across)."""
    if first.kind == "plane" and second.kind != "plane":
        first, second = second, first
    return meeting_curve(first, second, start, stop, step, tol)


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


def _describe(fit: SurfaceFit) -> str:
    shape = f", radius {fit.radius:.4g}" if fit.radius else ""
    shape += f", half-angle {np.degrees(fit.angle):.3g}°" if fit.angle else ""
    return f"{fit.kind} (max distance {fit.residual:.2g}{shape})"
