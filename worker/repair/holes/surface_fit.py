"""Analytic surfaces through a hole's loop: plane, sphere, cylinder, cone (for CAD tessellations).

Helpers of ``holes.fill_holes``. A CAD part is tessellated face by face and every vertex lies
on its face's analytic surface (to float32 rounding), so when one face is dropped the loop of
the hole lies on that surface too. ``fit_surface`` finds the simplest such surface that passes
through all the points within a tolerance and is determined by them (a planar loop fits a
whole family of spheres; only the plane is accepted for it), and returns it with a developable
(or nearly isometric) map to the plane, so that the hole can be triangulated and refined in
two dimensions and lifted back onto the surface.

Fitting: planes and spheres by linear least squares refined geometrically; cylinders and cones
by trying axis directions on a hemisphere (a linear circle fit of the points projected along
each, Kåsa's), then a geometric ``scipy.optimize.least_squares`` from the best few. A fit is
accepted when its largest point distance is within ``tolerance`` and the Jacobian of the
geometric residuals is well conditioned (the points determine the surface).
"""

from __future__ import annotations

import numpy as np

from worker.repair.holes.sphere_bound import no_sphere_within
from worker.repair.holes.surface_solvers import (
    fit_cone,
    fit_cylinder,
    fit_plane,
    fit_sphere,
    quadric_distance,
)
from worker.repair.holes.surfaces import (
    SurfaceFit,
    SurfaceKind,
    frame,
    replace_frame,
    replace_residual,
    signed_distance,
    to_world,
    unit,
)

# Points used for the search and the refinement (evenly strided); the residual uses all of them.
_MAX_FIT_POINTS = 240
# Curved fits are tried only if the points are within this many tolerances of some quadric
# (the algebraic fit's distance estimate is not the geometric optimum, hence the slack).
_QUADRIC_SLACK = 3.0
# A curved surface must fit the points this many times better than their plane, and one with
# more parameters this many times better than a simpler one that fits too.
_MIN_GAIN = 10.0
# The loop must leave at least this angle about a cylinder's or cone's axis free (the cut of the
# developed map goes there; a loop all around the axis does not bound a disc on it).
MIN_AXIAL_GAP = np.pi / 6


def fit_surface(
    points: np.ndarray,
    tolerance: float,
    *,
    kinds: tuple[SurfaceKind, ...] = ("plane", "sphere", "cylinder", "cone"),
) -> SurfaceFit | None:
    """The simplest surface through ``points`` (k, 3) within ``tolerance``, or None.

    Tried in order of their number of parameters — plane, sphere, cylinder, cone — so a loop on
    a plane is never given a curved surface (it would not be determined by it) and a cylinder is
    preferred to the cone it is the limit of. A curved surface must fit ten times better than
    the plane, and a later kind replaces an earlier one that fits only if it fits ten times
    better (a few points of a cylinder also lie on a sphere, loosely). ``kinds`` limits the
    kinds tried (a planar point set still gets no curved surface).
    """
    frame = _unit_frame(points)
    if frame is None:
        return None
    local, centre, spread = frame
    tol = tolerance / spread
    plane = fit_plane(local)
    if plane.residual <= tol:
        return to_world(plane, centre, spread) if "plane" in kinds else None
    if set(kinds) <= {"plane"} or quadric_distance(local) > _QUADRIC_SLACK * min(tol, plane.residual / _MIN_GAIN):
        return None
    sample = local[:: -(-len(local) // _MAX_FIT_POINTS)]
    fitters = {"sphere": fit_sphere, "cylinder": fit_cylinder, "cone": fit_cone}
    best: SurfaceFit | None = None
    for fitter in (fitters[k] for k in fitters if k in kinds):
        if fitter is fit_sphere and no_sphere_within(local, tol, plane.residual):
            continue
        fit = fitter(sample)
        if fit is None or fit.residual > tol:
            continue
        fit = replace_residual(fit, float(np.abs(signed_distance(fit, local)).max()))
        bar = plane.residual if best is None else best.residual
        if fit.residual <= tol and fit.residual * _MIN_GAIN <= bar:
            best = fit
    return None if best is None else to_world(best, centre, spread)


def plane_within(points: np.ndarray, tolerance: float) -> bool:
    """``fit_surface(points, tolerance, kinds=("plane",)) is not None``, the same arithmetic without
    building the fit (a loop's planarity asked of hundreds of loops)."""
    frame = _unit_frame(points)
    if frame is None:
        return False
    local, _, spread = frame
    origin = local.mean(axis=0)
    _, _, vt = np.linalg.svd(local - origin, full_matrices=False)
    normal = unit(vt[2][None])[0]
    return float(np.abs((local - origin) @ normal).max()) <= tolerance / spread


def _unit_frame(points: np.ndarray) -> tuple[np.ndarray, np.ndarray, float] | None:
    """The distinct points (k, 3) in units of their extent about their mean, fits run in these:
    (local points, centre, extent); None for fewer than 4, non-finite or coincident points."""
    pts = _distinct_rows(np.asarray(points, dtype=np.float64).reshape(-1, 3))
    if len(pts) < 4 or not np.isfinite(pts).all():
        return None
    centre = pts.mean(axis=0)
    spread = float(np.linalg.norm(pts.max(axis=0) - pts.min(axis=0)))
    if spread == 0:
        return None
    return (pts - centre) / spread, centre, spread


def _distinct_rows(p: np.ndarray) -> np.ndarray:
    """``np.unique(p, axis=0)``: the distinct rows in lexicographic order, by a lexsort of the
    columns (a third of its time on a loop's few dozen points, asked of hundreds of loops)."""
    s = p[np.lexsort(p.T[::-1])]
    return s[np.r_[True, (s[1:] != s[:-1]).any(axis=1)]] if len(s) else s


def axial_cut(fit: SurfaceFit, points: np.ndarray) -> SurfaceFit | None:
    """Turn ``fit``'s frame about its axis so that the map's seam (angle ±π) falls in the widest
    angular gap of ``points``; None if that gap is narrower than ``MIN_AXIAL_GAP``.

    For a sphere the pole is moved to the points' mean direction instead (the map is best near
    its pole); planes are returned as they are.
    """
    if fit.kind == "plane":
        return fit
    d = np.asarray(points, dtype=np.float64) - fit.origin
    if fit.kind == "sphere":
        pole = d.mean(axis=0)
        if np.linalg.norm(pole) < 1e-9 * fit.radius:
            return None
        pole = unit(pole[None])[0]
        return replace_frame(fit, pole, frame(pole))
    theta = np.sort(np.arctan2(d @ fit.basis[1], d @ fit.basis[0]))
    gaps = np.diff(np.concatenate([theta, theta[:1] + 2 * np.pi]))
    widest = int(np.argmax(gaps))
    if gaps[widest] < MIN_AXIAL_GAP:
        return None
    seam = theta[widest] + 0.5 * gaps[widest]
    return fit.turned(seam + np.pi)  # the map's zero angle, opposite the seam
