"""The fitted surface (``SurfaceFit``): a plane, sphere, cylinder or cone and its map to the plane,
and the frame helpers the fits build it with."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol

import numpy as np

from worker.repair.geometry import cross_rows

SurfaceKind = str  # "plane" | "sphere" | "cylinder" | "cone"


class Developed(Protocol):
    """What the patches developed onto the plane ask of a surface: a ``SurfaceFit``, or a band of
    another surface with a map of its own (``grooves.TorusBand``)."""

    @property
    def kind(self) -> str: ...

    @property
    def origin(self) -> np.ndarray: ...

    @property
    def axis(self) -> np.ndarray: ...

    def distance(self, points: np.ndarray) -> np.ndarray: ...

    def normals(self, points: np.ndarray) -> np.ndarray: ...

    def curvature_radius(self, points: np.ndarray) -> float: ...

    def from_plane(self, uv: np.ndarray) -> np.ndarray: ...


@dataclass(frozen=True)
class SurfaceFit:
    """A surface and a map of (part of) it to the plane.

    kind : "plane", "sphere", "cylinder" or "cone"
    origin : (3,) — plane point, sphere centre, a point on the cylinder axis, cone apex
    axis : (3,) unit — plane normal, sphere pole of the map, cylinder / cone axis
    basis : (2, 3) unit — completes ``axis`` to a right-handed frame (the map's 0 angle is basis[0])
    radius : sphere / cylinder radius; 0 otherwise
    angle : cone half-angle (radians); 0 otherwise
    residual : largest distance of the fitted points to the surface
    """

    kind: SurfaceKind
    origin: np.ndarray
    axis: np.ndarray
    basis: np.ndarray
    radius: float
    angle: float
    residual: float

    def distance(self, points: np.ndarray) -> np.ndarray:
        """Unsigned distance of each point (k, 3) to the surface → (k,)."""
        return np.abs(signed_distance(self, points))

    def azimuth(self, points: np.ndarray) -> np.ndarray:
        """Angle (k,) in (-π, π] of each point about the axis, from basis[0] towards basis[1]."""
        d = np.asarray(points, dtype=np.float64) - self.origin
        return np.arctan2(d @ self.basis[1], d @ self.basis[0])

    def turned(self, angle: float) -> SurfaceFit:
        """The same surface with its frame turned by ``angle`` about the axis (the map's zero)."""
        e0 = np.cos(angle) * self.basis[0] + np.sin(angle) * self.basis[1]
        return replace_frame(self, self.axis, np.stack([e0, np.cross(self.axis, e0)]))

    def to_plane(self, points: np.ndarray, azimuth: np.ndarray | None = None) -> np.ndarray:
        """Map points (k, 3) on or near the surface to (k, 2); length-preserving but for a sphere.

        azimuth : (k,) — for a cylinder or cone, the points' angles about the axis unwrapped by
            the caller (default: ``self.azimuth(points)``), to develop a band all around it
        """
        d = np.asarray(points, dtype=np.float64) - self.origin
        x, y, h = d @ self.basis[0], d @ self.basis[1], d @ self.axis
        turn = np.arctan2(y, x) if azimuth is None else np.asarray(azimuth, dtype=np.float64)
        if self.kind == "plane":
            return np.stack([x, y], axis=1)
        if self.kind == "cylinder":
            return np.stack([self.radius * turn, h], axis=1)
        if self.kind == "cone":
            slant = np.linalg.norm(d, axis=1)
            phi = turn * np.sin(self.angle)
            return slant[:, None] * np.stack([np.cos(phi), np.sin(phi)], axis=1)
        # sphere: azimuthal equidistant about the pole
        polar = np.arctan2(np.hypot(x, y), h)
        azimuth = np.arctan2(y, x)
        return self.radius * polar[:, None] * np.stack([np.cos(azimuth), np.sin(azimuth)], axis=1)

    def from_plane(self, uv: np.ndarray) -> np.ndarray:
        """Inverse of ``to_plane``: (k, 2) → points (k, 3) on the surface."""
        uv = np.asarray(uv, dtype=np.float64)
        e0, e1, a = self.basis[0], self.basis[1], self.axis
        if self.kind == "plane":
            return self.origin + uv[:, :1] * e0 + uv[:, 1:] * e1
        if self.kind == "cylinder":
            t = uv[:, :1] / self.radius
            return self.origin + self.radius * (np.cos(t) * e0 + np.sin(t) * e1) + uv[:, 1:] * a
        if self.kind == "cone":
            slant = np.linalg.norm(uv, axis=1)[:, None]
            t = np.arctan2(uv[:, 1], uv[:, 0])[:, None] / np.sin(self.angle)
            around = np.cos(t) * e0 + np.sin(t) * e1
            return self.origin + slant * (np.cos(self.angle) * a + np.sin(self.angle) * around)
        polar = np.linalg.norm(uv, axis=1)[:, None] / self.radius
        azimuth = np.arctan2(uv[:, 1], uv[:, 0])[:, None]
        around = np.cos(azimuth) * e0 + np.sin(azimuth) * e1
        return self.origin + self.radius * (np.cos(polar) * a + np.sin(polar) * around)

    def curvature_radius(self, points: np.ndarray) -> float:
        """Smallest radius of curvature of the surface at the points (inf for a plane)."""
        if self.kind == "plane":
            return float("inf")
        if self.kind != "cone":
            return self.radius
        d = np.asarray(points, dtype=np.float64) - self.origin
        rho = np.linalg.norm(d - np.outer(d @ self.axis, self.axis), axis=1)
        return float(rho.min() / np.cos(self.angle))

    def normals(self, points: np.ndarray) -> np.ndarray:
        """Unit normals (k, 3) at the points' closest surface points (away from axis / centre)."""
        d = np.asarray(points, dtype=np.float64) - self.origin
        if self.kind == "plane":
            return np.tile(self.axis, (len(d), 1))
        if self.kind == "sphere":
            return unit(d)
        radial = unit(d - np.outer(d @ self.axis, self.axis))
        if self.kind == "cylinder":
            return radial
        return np.cos(self.angle) * radial - np.sin(self.angle) * self.axis


def unit(v: np.ndarray) -> np.ndarray:
    n = np.linalg.norm(v, axis=1, keepdims=True)
    return v / np.where(n > 0, n, 1.0)


def frame(axis: np.ndarray) -> np.ndarray:
    """(2, 3) unit vectors e0, e1 with (e0, e1, axis) right-handed and orthonormal."""
    return frames(axis[None])[0]


def frames(axes: np.ndarray) -> np.ndarray:
    """``frame`` of each unit axis (d, 3) → (d, 2, 3)."""
    helper = np.eye(3)[np.argmin(np.abs(axes), axis=1)]
    e0 = unit(cross_rows(helper, axes))
    return np.stack([e0, cross_rows(axes, e0)], axis=1)


def make_surface(kind: SurfaceKind, origin, axis, radius: float, angle: float, p: np.ndarray) -> SurfaceFit:
    axis = unit(np.asarray(axis, dtype=np.float64)[None])[0]
    fit = SurfaceFit(
        kind, np.asarray(origin, dtype=np.float64), axis, frame(axis), float(radius), angle, 0.0
    )
    return replace_residual(fit, float(np.abs(signed_distance(fit, p)).max()))


def signed_distance(fit: SurfaceFit, points: np.ndarray) -> np.ndarray:
    d = np.asarray(points, dtype=np.float64) - fit.origin
    if fit.kind == "plane":
        return d @ fit.axis
    if fit.kind == "sphere":
        return np.linalg.norm(d, axis=1) - fit.radius
    h = d @ fit.axis
    rho = np.linalg.norm(d - np.outer(h, fit.axis), axis=1)
    if fit.kind == "cylinder":
        return rho - fit.radius
    return rho * np.cos(fit.angle) - h * np.sin(fit.angle)


def replace_residual(fit: SurfaceFit, residual: float) -> SurfaceFit:
    return SurfaceFit(fit.kind, fit.origin, fit.axis, fit.basis, fit.radius, fit.angle, residual)


def replace_frame(fit: SurfaceFit, axis: np.ndarray, basis: np.ndarray) -> SurfaceFit:
    return SurfaceFit(fit.kind, fit.origin, axis, basis, fit.radius, fit.angle, fit.residual)


def to_world(fit: SurfaceFit, centre: np.ndarray, spread: float) -> SurfaceFit:
    return SurfaceFit(
        fit.kind,
        centre + spread * fit.origin,
        fit.axis,
        fit.basis,
        spread * fit.radius,
        fit.angle,
        spread * fit.residual,
    )
