"""Where a loop may pass from one dropped face to the next (``corners``), and the sharp edge two
fitted surfaces meet in (``meeting_curve``): helpers of ``multiface.fill_across_faces``.
"""

from __future__ import annotations

import numpy as np

from worker.repair.geometry import cross_rows
from worker.repair.holes.surfaces import SurfaceFit, signed_distance

# Two discrete curvatures differ when they are this share of the larger apart (a tessellated arc
# sampled unevenly keeps its curvature vector within a few per cent).
_CURVATURE_CHANGE = 0.3
# A vertex that turns the loop by more than this is a corner, however its neighbours turn (a
# polygon's vertices turn alike, as an arc's do; a CAD tessellation's arcs turn by 30° or less).
_MAX_ARC_TURN = np.radians(50.0)
# Curvatures below this many inverse loop sizes are straight (rounding of a straight edge).
_STRAIGHT = 1e-3
# Gauss–Newton steps that put a point on both surfaces; a transversal meeting needs a few.
_MEETING_STEPS = 30


def corners(pts: np.ndarray) -> np.ndarray | None:
    """Positions (c,) of the loop vertices pts (n, 3) whose discrete curvature (its size, and the
    turn about the arc's axis) differs from both neighbours' (``_CURVATURE_CHANGE``): the corners
    of the loop and the ends of its arcs, not the vertices along an arc, however coarse,
    e.g. where a straight edge runs on into a fillet's tangent arc. A CAD face's boundary is a
    chain of such curves (lines, arcs), so the vertex where the loop passes from one dropped
    face to the next is among them. Where consecutive vertices coincide (a stitch that moved a
    crack's end onto the other side's) the curvature is taken over the distinct positions and a
    corner there is the first copy. None if the loop has fewer than three distinct positions."""
    step = np.roll(pts, -1, axis=0) - pts  # step[i]: p_i → p_{i+1}
    length = np.linalg.norm(step, axis=1)
    size = float(np.linalg.norm(np.ptp(pts, axis=0)))
    if size == 0:
        return None
    repeated = length <= 1e-12 * size
    if repeated.any():
        distinct = np.flatnonzero(~np.roll(repeated, 1))  # p_i unlike p_{i-1}
        found = corners(pts[distinct]) if len(distinct) >= 3 else None
        return None if found is None else distinct[found]
    tangent = step / length[:, None]
    before = np.roll(tangent, 1, axis=0)
    mean_length = 0.5 * (length + np.roll(length, 1))
    bend = np.linalg.norm(tangent - before, axis=1) / mean_length  # |curvature| at each vertex
    # The turn about the arc's axis, (n, 3): the same at every vertex of an arc however coarse
    # its segments, where the curvature vector turns with the tangent (30° a vertex at 12 a turn).
    turn = cross_rows(before, tangent) / mean_length[:, None]

    def differ(shift: int) -> np.ndarray:
        gap = np.maximum(np.abs(bend - np.roll(bend, shift)), np.linalg.norm(turn - np.roll(turn, shift, axis=0), axis=1))
        scale = np.maximum(bend, np.roll(bend, shift))
        return (gap > _CURVATURE_CHANGE * scale) & (gap > _STRAIGHT / size)

    sharp = np.einsum("ij,ij->i", before, tangent) < np.cos(_MAX_ARC_TURN)  # no arc's segment turns so far
    return np.flatnonzero((differ(1) & differ(-1)) | sharp)


def meeting_curve(
    first: SurfaceFit, second: SurfaceFit, start: np.ndarray, stop: np.ndarray, step: float, tol: float
) -> np.ndarray | None:
    """Interior points (k, 3) of the curve in which ``first`` and ``second`` meet, from ``start``
    to ``stop`` (both on both surfaces), about ``step`` apart; None where a point cannot be put
    on both within ``tol`` (the surfaces part) or the curve is longer than a detour.

    The path starts as the straight line between the ends in the development of ``first`` (a
    geodesic of a cylinder or cone: it goes the way the face lies, not through the axis), lifted
    onto it; each point then moves to the nearest point of both surfaces by Gauss–Newton on their
    signed distances (the least-norm step: along the meeting curve nothing pulls it)."""
    ends = np.stack([start, stop])
    uv = first.to_plane(ends)
    length = float(np.linalg.norm(uv[1] - uv[0]))
    if not length > 0 or not step > 0:
        return None
    count = int(np.ceil(length / step))
    if count > 4096:
        return None
    t = (np.arange(1, count) / count)[:, None]
    path = first.from_plane(uv[0] + t * (uv[1] - uv[0]))
    for _ in range(_MEETING_STEPS):
        residual = np.stack([signed_distance(first, path), signed_distance(second, path)], axis=1)  # (k, 2)
        if np.abs(residual).max(initial=0.0) <= 1e-3 * tol:
            break
        jac = np.stack([first.normals(path), second.normals(path)], axis=1)  # the distances' gradients
        path = path - _least_norm(jac, residual)
    if len(path) and not np.isfinite(path).all():
        return None
    residual = np.maximum(first.distance(path), second.distance(path)) if len(path) else np.zeros(0)
    if (residual > tol).any():
        return None
    full = np.concatenate([start[None], path, stop[None]])
    if np.linalg.norm(np.diff(full, axis=0), axis=1).sum() > 4.0 * max(float(length), float(np.linalg.norm(stop - start))):
        return None
    return path


def meeting_point(fits: list[SurfaceFit], ends: np.ndarray, tol: float) -> np.ndarray | None:
    """The point (3,) on all three surfaces ``fits`` nearest the centroid of ``ends`` (k, 3) — the
    corner where three dropped faces met — by Newton on their signed distances; None when there
    is none within ``tol`` near the ends (within their spread of their centroid)."""
    point = ends.mean(axis=0)
    reach = float(np.linalg.norm(np.ptp(ends, axis=0)))
    for _ in range(_MEETING_STEPS):
        residual = np.array([signed_distance(f, point[None])[0] for f in fits])
        if np.abs(residual).max() <= 1e-3 * tol:
            break
        jac = np.stack([f.normals(point[None])[0] for f in fits])
        point = point - np.linalg.lstsq(jac, residual, rcond=1e-9)[0]
    if not np.isfinite(point).all() or max(float(f.distance(point[None])[0]) for f in fits) > tol:
        return None
    return point if np.linalg.norm(point - ends.mean(axis=0)) <= reach else None


def _least_norm(jac: np.ndarray, residual: np.ndarray) -> np.ndarray:
    """The least-norm solutions x (k, 3) of jac[i] x = residual[i] (jac (k, 2, 3)), damped where
    the two normals are (nearly) parallel: surfaces that touch, as a fillet does its face."""
    gram = np.einsum("kij,klj->kil", jac, jac) + 1e-9 * np.eye(2)
    y = np.linalg.solve(gram, residual[..., None])  # (k, 2, 1)
    return np.einsum("kij,kil->kj", jac, y)
