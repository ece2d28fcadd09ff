"""The surface of a band between two loops (``tubes.fill_tube``): the cylinder or cone through
both, fitted to all their points, or, from two circles, the cone through them; or the same
through all but a few vertices of a loop that a small face dropped with the band left on it
(the sliver a boss overhangs a block's side by), kept when they lie near the band.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from worker.repair.holes.surface_fit import fit_surface
from worker.repair.holes.surfaces import SurfaceFit, make_surface

# A loop may leave out at most this share of its vertices from the band's fit (at least one),
MAX_OFF_BAND_SHARE = 0.1
# each clearly off its circle, this many fit tolerances or more (a stray corner, not a loop that
# is a circle only loosely, all its points a little off), and within this share of the band's
# radius of curvature of the band.
MIN_OFF_CIRCLE = 100.0
MAX_OFF_BAND_DISTANCE = 0.05


def band_surface(first: np.ndarray, second: np.ndarray, tol: float) -> tuple[SurfaceFit, np.ndarray] | None:
    """The cylinder or cone through the points of two loops (k, 3) and (l, 3) within ``tol``,
    and the distances (k + l,) of the points to it; None if no band fits them. Points that no
    fit through all of them passes are left out (``off_band``) when a loop's circle passes
    within ``tol`` of all of its other points."""
    pts = np.concatenate([first, second])
    fit = fit_surface(pts, tol, kinds=("cylinder", "cone")) or cone_through_circles(first, second, tol)
    if fit is None:
        keep = [on_circle(p, tol) for p in (first, second)]
        if any(k is None for k in keep) or all(k.all() for k in keep if k is not None):
            return None
        a, b = first[keep[0]], second[keep[1]]
        fit = fit_surface(np.concatenate([a, b]), tol, kinds=("cylinder", "cone")) or cone_through_circles(a, b, tol)
        if fit is None:
            return None
    distance = fit.distance(pts)
    off = distance > tol
    if off.any() and not (distance[off] <= MAX_OFF_BAND_DISTANCE * fit.curvature_radius(pts[off])).all():
        return None
    return fit, distance


def on_circle(p: np.ndarray, tol: float) -> np.ndarray | None:
    """(k,) bool: the points (k, 3) of a loop that are left on its circle, within ``tol``, once
    at most ``MAX_OFF_BAND_SHARE`` of them (the farthest, one at a time) are left out, each
    ``MIN_OFF_CIRCLE`` tolerances or more off it; None if there is no such circle."""
    keep = np.ones(len(p), dtype=bool)
    for _ in range(max(1, int(MAX_OFF_BAND_SHARE * len(p))) + 1):
        c = loop_circle(p[keep])
        if c is None:
            return None
        d = np.abs(np.linalg.norm(p - c.centre - np.outer((p - c.centre) @ c.normal, c.normal), axis=1) - c.radius)
        d = np.maximum(d, np.abs((p - c.centre) @ c.normal))
        if d[keep].max() <= tol:
            return keep if (d[~keep] >= MIN_OFF_CIRCLE * tol).all() else None
        keep[np.flatnonzero(keep)[int(np.argmax(d[keep]))]] = False
    return None


class Circle(NamedTuple):
    """A loop's circle (``loop_circle``): centre (3,), unit normal (3,), the largest distance of the
    loop's points to it (in its plane or off it), radius, and the widest angle about the centre
    between two consecutive points."""

    centre: np.ndarray
    normal: np.ndarray
    residual: float
    radius: float
    widest_gap: float



def loop_circle(p: np.ndarray) -> Circle | None:
    """The circle through planar points (k, 3) (Kåsa's fit in their best plane); None if they are
    not planar within 1e-9 of their size."""
    centre = p.mean(axis=0)
    _, sv, vt = np.linalg.svd(p - centre, full_matrices=False)
    if sv[0] == 0:
        return None
    uv = (p - centre) @ vt[:2].T
    design = np.column_stack([2 * uv, np.ones(len(uv))])
    sol, *_ = np.linalg.lstsq(design, (uv * uv).sum(axis=1), rcond=None)
    r2 = sol[2] + sol[:2] @ sol[:2]
    if r2 <= 0:
        return None
    radius = float(np.sqrt(r2))
    off_plane = np.abs((p - centre) @ vt[2])
    residual = float(np.maximum(np.abs(np.linalg.norm(uv - sol[:2], axis=1) - radius), off_plane).max())
    angle = np.sort(np.arctan2(uv[:, 1] - sol[1], uv[:, 0] - sol[0]))
    widest = float(np.diff(np.append(angle, angle[0] + 2 * np.pi)).max())
    return Circle(centre + sol[:2] @ vt[:2], vt[2], residual, radius, widest)


def cone_through_circles(first: np.ndarray, second: np.ndarray, tol: float) -> SurfaceFit | None:
    """The cone through two coaxial circles of different radii (k, 3) each, if both points sets
    are such circles within ``tol``; else None. Two circles are all the rims of a conical band
    give (a countersink's), and the fits of ``fit_surface`` start from surfaces of revolution
    fitted to many heights: two leave their profile undetermined."""
    c_first, c_second = (loop_circle(p) for p in (first, second))
    if c_first is None or c_second is None or max(c_first.residual, c_second.residual) > tol:
        return None
    c0, n0, c1 = c_first.centre, c_first.normal, c_second.centre
    r0, r1 = (float(np.linalg.norm(p - c, axis=1).mean()) for p, c in ((first, c0), (second, c1)))
    rise = float((c1 - c0) @ n0)
    if abs(r1 - r0) <= tol or abs(rise) <= tol:
        return None  # a cylinder, or a planar annulus: not a cone
    axis = n0 * np.sign(rise) * np.sign(r0 - r1)  # from the apex into the nappe
    apex = c0 + axis * (r0 * abs(rise) / abs(r1 - r0))
    fit = make_surface("cone", apex, -axis, 0.0, float(np.arctan(abs(r1 - r0) / abs(rise))), np.concatenate([first, second]))
    return fit if fit.residual <= tol else None
