"""A dropped groove face between two circles: the torus that meets the plane at its rim square.

A groove turned or cut into a planar face by a revolved round profile (a torus centred in the
face's plane) leaves, when its face is dropped, two coaxial circles: its rim on the plane and
the circle where it met the next curved face (another groove crossing it, a dimple). Two
circles are all a band's loops give; the cone through them (``band_fit.cone_through_circles``)
is right for a chamfer or a countersink, a blend of the two faces beside it: continued across
their loops, those faces would meet at the edge the blend replaced. A face whose neighbours
continued that way part is no blend of them. Of the surfaces of revolution through the two
circles, the one square to the plane at its rim is then taken: the torus whose profile circle
is centred in the plane (``groove_torus``). The band is developed by ``TorusBand``'s conformal
map (angle about the axis, and the profile's arc length over the distance from the axis),
which ``tubes.fill_tube`` fills as it fills a cone's development.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from worker.repair.geometry import cross_rows
from worker.repair.holes.band_fit import loop_circle
from worker.repair.holes.context import FillContext
from worker.repair.holes.surfaces import frame, unit

# The faces beside a rim lie on the plane of its circle when all their vertices are within this
# many fit tolerances of it (as ``rims``'s level test).
_LEVEL_TOLERANCES = 10.0
# Samples of the profile arc the development's arc-length table is integrated over.
_PROFILE_SAMPLES = 513
# The faces beside a loop continue a profile (a circle, or a line) when their vertices are within
# this share of their spread of it; a circle this many spreads wide is a line.
_PROFILE_FIT = 1e-3
_MAX_PROFILE_RADIUS = 1e3


@dataclass(frozen=True)
class TorusBand:
    """The band of a torus between two of its parallel circles, with a conformal map to the plane.

    origin : (3,) the torus centre (on the axis, in the plane of its centre circle); axis : (3,)
    unit; basis : (2, 3) completes the axis to a right-handed frame (the map's zero angle is
    basis[0]); major : radius of the centre circle; radius : of the profile circle; start,
    sweep : the profile angle (from the outward radial towards the axis) at the band's first
    circle, and the signed angle the band turns through to its second; scale : the map's
    length unit (a mean distance from the axis); residual : largest distance of the fitted points.
    """

    origin: np.ndarray
    axis: np.ndarray
    basis: np.ndarray
    major: float
    radius: float
    start: float
    sweep: float
    scale: float
    residual: float
    kind: str = "torus"
    angle: float = 0.0

    def _profile(self, points: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        d = np.asarray(points, dtype=np.float64) - self.origin
        h = d @ self.axis
        rho = np.linalg.norm(d - np.outer(h, self.axis), axis=1)
        return d, rho, h

    def distance(self, points: np.ndarray) -> np.ndarray:
        _, rho, h = self._profile(points)
        return np.abs(np.hypot(rho - self.major, h) - self.radius)

    def azimuth(self, points: np.ndarray) -> np.ndarray:
        d = np.asarray(points, dtype=np.float64) - self.origin
        return np.arctan2(d @ self.basis[1], d @ self.basis[0])

    def turned(self, angle: float) -> TorusBand:
        e0 = np.cos(angle) * self.basis[0] + np.sin(angle) * self.basis[1]
        return replace(self, basis=np.stack([e0, np.cross(self.axis, e0)]))

    def along(self, points: np.ndarray) -> np.ndarray:
        """Where each point lies along the band's profile: 0 at its first circle, 1 at its second."""
        _, rho, h = self._profile(points)
        turn = np.mod((np.arctan2(h, rho - self.major) - self.start) * np.sign(self.sweep), 2 * np.pi)
        turn = np.where(turn > 0.5 * (abs(self.sweep) + 2 * np.pi), turn - 2 * np.pi, turn)
        return turn / abs(self.sweep)

    def _table(self) -> tuple[np.ndarray, np.ndarray]:
        """(t, v): the profile parameter and the development's second coordinate along it."""
        t = np.linspace(0.0, 1.0, _PROFILE_SAMPLES)
        rho = self.major + self.radius * np.cos(self.start + t * self.sweep)
        speed = self.scale * self.radius * abs(self.sweep) / rho
        v = np.concatenate([[0.0], np.cumsum(0.5 * (speed[1:] + speed[:-1]) * np.diff(t))])
        return t, v

    def to_plane(self, points: np.ndarray, azimuth: np.ndarray | None = None) -> np.ndarray:
        turn = self.azimuth(points) if azimuth is None else np.asarray(azimuth, dtype=np.float64)
        t, v = self._table()
        return np.stack([self.scale * turn, np.interp(self.along(points), t, v)], axis=1)

    def from_plane(self, uv: np.ndarray) -> np.ndarray:
        uv = np.asarray(uv, dtype=np.float64)
        t, v = self._table()
        return self.at(np.interp(uv[:, 1], v, t), uv[:, 0] / self.scale)

    def at(self, along: np.ndarray, turn: np.ndarray) -> np.ndarray:
        """Points (k, 3) of the band at profile parameters ``along`` (k,) and angles ``turn`` (k,)."""
        phi = self.start + along * self.sweep
        radial = np.outer(np.cos(turn), self.basis[0]) + np.outer(np.sin(turn), self.basis[1])
        rho, h = self.major + self.radius * np.cos(phi), self.radius * np.sin(phi)
        return self.origin + rho[:, None] * radial + np.outer(h, self.axis)

    def seam(self, start: np.ndarray, stop: np.ndarray, turns: tuple[float, float], step: float) -> tuple[np.ndarray, np.ndarray]:
        """The points (k, 3) strictly between ``start`` and ``stop`` (one on each circle) along the
        band, no farther apart than ``step``, and their angles (k,) from ``turns`` (the ends')."""
        ends = self.along(np.stack([start, stop]))
        count = int(np.ceil(self.radius * abs(self.sweep) * abs(ends[1] - ends[0]) / step))
        f = np.arange(1, max(count, 1)) / max(count, 1)
        turn = turns[0] + f * (turns[1] - turns[0])
        return self.at(ends[0] + f * (ends[1] - ends[0]), turn), turn

    def normals(self, points: np.ndarray) -> np.ndarray:
        d, rho, h = self._profile(points)
        radial = unit(d - np.outer(h, self.axis))
        return unit(np.outer(rho - self.major, np.ones(3)) * radial + np.outer(h, self.axis))

    def curvature_radius(self, points: np.ndarray) -> float:
        """The profile's radius, or the least distance from the axis along the band if smaller."""
        t, _ = self._table()
        return float(min(self.radius, (self.major + self.radius * np.cos(self.start + t * self.sweep)).min()))


def groove_torus(ctx: FillContext, first: np.ndarray, second: np.ndarray, tol: float) -> TorusBand | None:
    """The groove's torus between the loops ``first`` and ``second`` (module doc), or None: both
    loops coaxial circles within ``tol``, the faces beside exactly one of them on its circle's
    plane, the other circle off that plane on the side of the faces' material, and the band no
    blend of the plane and the faces beside the other circle (``_blend``)."""
    maybe = [loop_circle(ctx.vertices[loop]) for loop in (first, second)]
    circles = [c for c in maybe if c is not None and c.residual <= tol]
    if len(circles) < 2:
        return None
    level = [_level(ctx, loop, c.centre, c.normal, tol) for loop, c in zip((first, second), circles, strict=True)]
    if level.count(True) != 1:
        return None
    k = level.index(True)
    rim, other = (first, second)[k], (first, second)[1 - k]
    c_rim, c_other = circles[k], circles[1 - k]
    axis = c_rim.normal
    offset = c_other.centre - c_rim.centre
    if np.linalg.norm(np.cross(offset, axis)) > tol:
        return None
    outward = _mean_normal(ctx, rim)
    axis = axis * np.sign(outward @ axis)  # out of the material beside the rim
    depth = float(offset @ axis)
    if not depth < -tol:
        return None  # a boss's foot or a rim standing up: not cut into the plane
    p_rim = np.array([c_rim.radius, 0.0])
    p_other = np.array([c_other.radius, depth])
    if _blend(ctx, rim, other, c_rim.centre, axis, p_rim, p_other):
        return None
    major = (p_other @ p_other - p_rim[0] ** 2) / (2 * (p_other[0] - p_rim[0])) if p_other[0] != p_rim[0] else None
    if major is None or not np.isfinite(major):
        return None
    radius = abs(p_rim[0] - major)
    start = 0.0 if p_rim[0] > major else np.pi
    end = float(np.arctan2(depth, p_other[0] - major))  # in (-π, 0): below the plane
    sweep = end if start == 0.0 else end + np.pi  # from the rim down through the material side
    phi = start + np.linspace(0, 1, _PROFILE_SAMPLES) * sweep
    if (major + radius * np.cos(phi)).min() <= 0 or (np.sin(phi) > 1e-9).any():
        return None  # the profile would pass the axis, or rise above the plane
    fit = TorusBand(c_rim.centre, axis, frame(axis), float(major), float(radius), start, sweep,
                    0.5 * (c_rim.radius + c_other.radius), 0.0)
    residual = float(fit.distance(ctx.vertices[np.concatenate([first, second])]).max())
    return replace(fit, residual=residual) if residual <= tol else None


def _level(ctx: FillContext, loop: np.ndarray, centre: np.ndarray, normal: np.ndarray, tol: float) -> bool:
    """Whether every vertex of the faces around ``loop`` lies on the plane of its circle."""
    around = np.unique(ctx.mesh.faces_around(loop))
    return len(around) > 0 and bool(np.abs((ctx.vertices[around] - centre) @ normal).max() <= _LEVEL_TOLERANCES * tol)


def _mean_normal(ctx: FillContext, loop: np.ndarray) -> np.ndarray:
    """The area-weighted mean normal (3,) of the faces around the loop (the way they face)."""
    tri = ctx.vertices[ctx.mesh.faces_around(loop)]
    return cross_rows(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]).sum(axis=0)


def _blend(ctx: FillContext, rim: np.ndarray, other: np.ndarray, centre: np.ndarray, axis: np.ndarray,
           p_rim: np.ndarray, p_other: np.ndarray) -> bool:
    """Whether the band may blend the rim's plane into the faces beside ``other``: continued
    across their loops (in the profile half-plane: distance from the axis, height, each along
    its tangent there) the two meet, at the edge a fillet or a chamfer would have replaced. True
    also when the faces beside ``other`` follow no profile (nothing says otherwise)."""
    into_rim = _into_band(_profile(ctx, rim, centre, axis), p_rim, np.array([1.0, 0.0]))
    beside = _profile(ctx, other, centre, axis)
    tangent = _profile_tangent(beside, p_other)
    if tangent is None:
        return True
    into_other = _into_band(beside, p_other, tangent)
    system = np.column_stack([into_rim, -into_other])
    if abs(np.linalg.det(system)) < 1e-9:
        return False  # parallel: they never meet
    s, u = np.linalg.solve(system, p_other - p_rim)  # p_rim + s·into_rim = p_other + u·into_other
    return bool(s > 0 and u > 0)


def _profile(ctx: FillContext, loop: np.ndarray, centre: np.ndarray, axis: np.ndarray) -> np.ndarray:
    """(k, 2) distance from the axis and height of the vertices two rings around the loop."""
    q = ctx.vertices[np.setdiff1d(np.unique(ctx.mesh.faces_near(loop)), loop)] - centre
    h = q @ axis
    return np.column_stack([np.linalg.norm(q - np.outer(h, axis), axis=1), h])


def _profile_tangent(beside: np.ndarray, at: np.ndarray) -> np.ndarray | None:
    """The tangent (2,) at ``at`` of the profile the points ``beside`` (k, 2) lie on with it: the
    circle through them (Kåsa's fit), or their line; None if neither passes near them all."""
    pts = np.concatenate([at[None], beside])
    spread = float(np.linalg.norm(np.ptp(pts, axis=0)))
    if not spread > 0:
        return None
    local = (pts - at) / spread
    design = np.column_stack([2 * local, np.ones(len(local))])
    (cx, cy, c0), *_ = np.linalg.lstsq(design, (local * local).sum(axis=1), rcond=None)
    r2 = c0 + cx * cx + cy * cy
    if r2 > 0 and np.sqrt(r2) < _MAX_PROFILE_RADIUS:
        off = np.abs(np.hypot(local[:, 0] - cx, local[:, 1] - cy) - np.sqrt(r2))
        if off.max() <= _PROFILE_FIT:
            return np.array([cy, -cx])  # square to the radius from the circle's centre to ``at``
    direction = np.linalg.svd(local - local.mean(axis=0), full_matrices=False)[2]
    if np.abs((local - local.mean(axis=0)) @ direction[1]).max() <= _PROFILE_FIT:
        return direction[0]
    return None


def _into_band(beside: np.ndarray, at: np.ndarray, direction: np.ndarray) -> np.ndarray:
    """``direction`` (a profile tangent at ``at`` of the points ``beside`` (k, 2)) turned to point
    away from them, across the loop into the band."""
    direction = direction / np.linalg.norm(direction)
    return -direction if direction @ (beside.mean(axis=0) - at) > 0 else direction
