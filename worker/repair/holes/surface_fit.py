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

from dataclasses import dataclass

import numpy as np

SurfaceKind = str  # "plane" | "sphere" | "cylinder" | "cone"

# Axis directions tried for cylinders and cones (Fibonacci points on a hemisphere, ~9° apart).
_N_DIRECTIONS = 300
# Geometric refinements started from the best directions of the linear search.
_N_STARTS = 2
# A linear start is refined only if its largest distance is below this (in units of the points'
# extent; its axis, from a grid ~1° apart, costs up to ~0.01 on a patch as high as it is wide).
_MAX_START_ERROR = 0.03
# The coarse grid's best axes are refined only if their error is below this (a true axis is at
# most ~5° from one of them, which costs well under it).
_MAX_COARSE_ERROR = 0.25
# Points used for the search and the refinement (evenly strided); the residual uses all of them.
_MAX_FIT_POINTS = 240
# Residual evaluations (each with a Jacobian) allowed to one refinement; a true fit needs a few.
_MAX_EVALUATIONS = 25
# Curved fits are tried only if the points are within this many tolerances of some quadric
# (the algebraic fit's distance estimate is not the geometric optimum, hence the slack).
_QUADRIC_SLACK = 3.0
# A curved surface must fit the points this many times better than their plane, and one with
# more parameters this many times better than a simpler one that fits too.
_MIN_GAIN = 10.0
# A fit is determined by the points when its Jacobian's singular values (parameters in units of
# the point spread) have smallest/largest above this.
_MIN_CONDITION = 1e-5
# The loop must leave at least this angle about a cylinder's or cone's axis free (the cut of the
# developed map goes there; a loop all around the axis does not bound a disc on it).
_MIN_AXIAL_GAP = np.pi / 6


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
        return np.abs(_signed_distance(self, points))

    def azimuth(self, points: np.ndarray) -> np.ndarray:
        """Angle (k,) in (-π, π] of each point about the axis, from basis[0] towards basis[1]."""
        d = np.asarray(points, dtype=np.float64) - self.origin
        return np.arctan2(d @ self.basis[1], d @ self.basis[0])

    def turned(self, angle: float) -> SurfaceFit:
        """The same surface with its frame turned by ``angle`` about the axis (the map's zero)."""
        e0 = np.cos(angle) * self.basis[0] + np.sin(angle) * self.basis[1]
        return _replace_frame(self, self.axis, np.stack([e0, np.cross(self.axis, e0)]))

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
            return _unit(d)
        radial = _unit(d - np.outer(d @ self.axis, self.axis))
        if self.kind == "cylinder":
            return radial
        return np.cos(self.angle) * radial - np.sin(self.angle) * self.axis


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
    pts = np.asarray(points, dtype=np.float64)
    pts = np.unique(pts, axis=0)
    if len(pts) < 4 or not np.isfinite(pts).all():
        return None
    centre = pts.mean(axis=0)
    spread = float(np.linalg.norm(pts.max(axis=0) - pts.min(axis=0)))
    if spread == 0:
        return None
    local = (pts - centre) / spread  # fits run in units of the points' extent
    tol = tolerance / spread
    plane = _fit_plane(local)
    if plane.residual <= tol:
        return _to_world(plane, centre, spread) if "plane" in kinds else None
    if set(kinds) <= {"plane"} or _quadric_distance(local) > _QUADRIC_SLACK * min(tol, plane.residual / _MIN_GAIN):
        return None
    sample = local[:: -(-len(local) // _MAX_FIT_POINTS)]
    fitters = {"sphere": _fit_sphere, "cylinder": _fit_cylinder, "cone": _fit_cone}
    best: SurfaceFit | None = None
    for fitter in (fitters[k] for k in fitters if k in kinds):
        fit = fitter(sample)
        if fit is None or fit.residual > tol:
            continue
        fit = _replace_residual(fit, float(np.abs(_signed_distance(fit, local)).max()))
        bar = plane.residual if best is None else best.residual
        if fit.residual <= tol and fit.residual * _MIN_GAIN <= bar:
            best = fit
    return None if best is None else _to_world(best, centre, spread)


def axial_cut(fit: SurfaceFit, points: np.ndarray) -> SurfaceFit | None:
    """Turn ``fit``'s frame about its axis so that the map's seam (angle ±π) falls in the widest
    angular gap of ``points``; None if that gap is narrower than ``_MIN_AXIAL_GAP``.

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
        pole = _unit(pole[None])[0]
        return _replace_frame(fit, pole, _frame(pole))
    theta = np.sort(np.arctan2(d @ fit.basis[1], d @ fit.basis[0]))
    gaps = np.diff(np.concatenate([theta, theta[:1] + 2 * np.pi]))
    widest = int(np.argmax(gaps))
    if gaps[widest] < _MIN_AXIAL_GAP:
        return None
    seam = theta[widest] + 0.5 * gaps[widest]
    return fit.turned(seam + np.pi)  # the map's zero angle, opposite the seam


# ---------------------------------------------------------------- fits (in local units)


def _quadric_distance(p: np.ndarray) -> float:
    """Largest first-order distance (|Q| / |∇Q|) of the points to the quadric Q that fits them
    best algebraically (smallest singular vector; Taubin's distance estimate). Spheres, cylinders
    and cones are quadrics, so points far from every quadric need not be fitted with them."""
    x, y, z = p.T
    design = np.stack([x * x, y * y, z * z, x * y, y * z, z * x, x, y, z, np.ones(len(p))], axis=1)
    if len(p) < design.shape[1]:
        return 0.0
    a = np.linalg.svd(design, full_matrices=False)[2][-1]
    grad = np.stack(
        [
            2 * a[0] * x + a[3] * y + a[5] * z + a[6],
            2 * a[1] * y + a[3] * x + a[4] * z + a[7],
            2 * a[2] * z + a[4] * y + a[5] * x + a[8],
        ],
        axis=1,
    )
    return float((np.abs(design @ a) / np.maximum(np.linalg.norm(grad, axis=1), 1e-300)).max())


def _fit_plane(p: np.ndarray) -> SurfaceFit:
    _, _, vt = np.linalg.svd(p - p.mean(axis=0), full_matrices=False)
    normal = vt[2]
    origin = p.mean(axis=0)
    return _surface("plane", origin, normal, 0.0, 0.0, p)


def _fit_sphere(p: np.ndarray) -> SurfaceFit | None:
    # |p|² = 2c·p + k, linear in (c, k); then the geometric distance |p - c| - r
    design = np.concatenate([2 * p, np.ones((len(p), 1))], axis=1)
    sol, *_ = np.linalg.lstsq(design, (p * p).sum(axis=1), rcond=None)
    c = sol[:3]
    r2 = sol[3] + c @ c
    if r2 <= 0:
        return None

    def res(x):
        return np.linalg.norm(p - x[:3], axis=1) - x[3]

    out = _least_squares(res, np.concatenate([c, [np.sqrt(r2)]]), method="lm", max_nfev=_MAX_EVALUATIONS)
    if not out.success or not _determined(out.jac):
        return None
    c, r = out.x[:3], abs(out.x[3])
    return _surface("sphere", c, np.array([0.0, 0.0, 1.0]), r, 0.0, p)


def _axial(p: np.ndarray, axis: np.ndarray, e: np.ndarray, tilt: np.ndarray, origin: np.ndarray) -> tuple:
    """Points ``p`` against the axis ``axis`` tilted by ``tilt`` in the frame ``e``, through
    ``origin``: (axis a, ∂a/∂tilt, p - origin, height along a, unit radial direction, radius)."""
    a, da = _tilted(axis, e, tilt)
    d = p - origin
    h = d @ a
    radial = d - np.outer(h, a)
    rho = np.linalg.norm(radial, axis=1)
    return a, da, d, h, radial / np.maximum(rho, 1e-300)[:, None], rho


def _fit_cylinder(p: np.ndarray) -> SurfaceFit | None:
    best: SurfaceFit | None = None
    for axis, centre, radius in _circle_starts(p):
        e = _frame(axis)

        def parts(x, axis=axis, e=e):
            return _axial(p, axis, e, x[:2], x[2] * e[0] + x[3] * e[1])

        def res(x):
            return parts(x)[5] - x[4]

        def jac(x, e=e):
            a, da, d, h, u, rho = parts(x)
            dr_da = -h[:, None] * d / np.maximum(rho, 1e-300)[:, None]  # ∂ρ/∂a for ρ² = |d|² - (d·a)²
            return np.column_stack([dr_da @ da[0], dr_da @ da[1], -u @ e[0], -u @ e[1], -np.ones(len(p))])

        c0 = centre - (centre @ axis) * axis
        x0 = np.array([0.0, 0.0, c0 @ e[0], c0 @ e[1], radius])
        out = _least_squares(res, x0, jac=jac, method="lm", max_nfev=_MAX_EVALUATIONS)
        if not out.success or not _determined(out.jac):
            continue
        x = out.x
        fit = _surface("cylinder", x[2] * e[0] + x[3] * e[1], _tilted(axis, e, x[:2])[0], abs(x[4]), 0.0, p)
        if best is None or fit.residual < best.residual:
            best = fit
    return best


def _fit_cone(p: np.ndarray) -> SurfaceFit | None:
    best: SurfaceFit | None = None
    for axis, apex, half_angle in _cone_starts(p):
        e = _frame(axis)

        def parts(x, axis=axis, e=e):
            return _axial(p, axis, e, x[:2], x[2:5])

        def res(x):
            _, _, _, h, _, rho = parts(x)
            return rho * np.cos(x[5]) - h * np.sin(x[5])

        def jac(x):
            a, da, d, h, u, rho = parts(x)
            cos, sin = np.cos(x[5]), np.sin(x[5])
            dr_da = -d * (h * cos / np.maximum(rho, 1e-300) + sin)[:, None]
            dr_do = -(cos * u - sin * a)
            return np.column_stack([dr_da @ da[0], dr_da @ da[1], dr_do, -rho * sin - h * cos])

        x0 = np.concatenate([[0.0, 0.0], apex, [half_angle]])
        out = _least_squares(res, x0, jac=jac, method="lm", max_nfev=_MAX_EVALUATIONS)
        if not out.success or not _determined(out.jac):
            continue
        x = out.x
        a = _tilted(axis, e, x[:2])[0]
        angle = float(x[5])
        if angle < 0:
            a, angle = -a, -angle
        angle = angle % np.pi
        if angle > np.pi / 2:  # the other nappe's description of the same cone
            a, angle = -a, np.pi - angle
        if not 1e-3 < angle < np.pi / 2 - 1e-3:
            continue
        fit = _surface("cone", x[2:5], a, 0.0, angle, p)
        if best is None or fit.residual < best.residual:
            best = fit
    return best


def _tilted(axis: np.ndarray, e: np.ndarray, t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Unit axis a = (axis + t₀e₀ + t₁e₁) / |…| and its derivatives ∂a/∂t (2, 3)."""
    w = axis + t[0] * e[0] + t[1] * e[1]
    n = float(np.linalg.norm(w))
    a = w / n
    return a, (e - np.outer(e @ a, a)) / n


def _directions() -> np.ndarray:
    """(_N_DIRECTIONS, 3) unit vectors spread over the upper hemisphere (Fibonacci lattice)."""
    i = np.arange(_N_DIRECTIONS) + 0.5
    z = 1.0 - i / _N_DIRECTIONS
    phi = i * np.pi * (3.0 - np.sqrt(5.0))
    s = np.sqrt(1.0 - z * z)
    return np.stack([s * np.cos(phi), s * np.sin(phi), z], axis=1)


def _candidate_axes(p: np.ndarray) -> np.ndarray:
    _, _, vt = np.linalg.svd(p - p.mean(axis=0), full_matrices=False)
    return np.concatenate([_directions(), vt])


def _circle_starts(p: np.ndarray) -> list[tuple[np.ndarray, np.ndarray, float]]:
    """Best axis directions for a cylinder: a Kåsa circle fit of the points projected along each."""
    starts = []
    for axis, err, sol in _best_axes(p, _kasa):
        if err < _MAX_START_ERROR:
            e = _frame(axis)
            radius = np.sqrt(max(sol[2] + sol[0] ** 2 + sol[1] ** 2, 0.0))
            starts.append((axis, sol[0] * e[0] + sol[1] * e[1], float(radius)))
    return starts


def _cone_starts(p: np.ndarray) -> list[tuple[np.ndarray, np.ndarray, float]]:
    """Best axis directions for a cone (``_revolution`` fits); their apex and half-angle."""
    starts = []
    for axis, err, sol in _best_axes(p, _revolution):
        if not err < _MAX_START_ERROR:
            continue
        e = _frame(axis)
        apex_h = -sol[3] / (2 * sol[2])
        apex = sol[0] * e[0] + sol[1] * e[1] + apex_h * axis
        if (p @ axis - apex_h).mean() < 0:  # point the axis into the nappe holding the points
            axis = -axis
        starts.append((axis, apex, float(np.arctan(np.sqrt(sol[2])))))
    return starts


def _best_axes(p: np.ndarray, fit) -> list[tuple[np.ndarray, float, np.ndarray]]:
    """The ``_N_STARTS`` best axes by ``fit(p, axes) → (err (d,), sol (d, k))``: over the
    hemisphere and the points' principal axes, then twice on finer local grids around each."""
    axes = _candidate_axes(p)
    err, _ = fit(p, axes)
    best = []
    offsets = np.stack(np.meshgrid(np.linspace(-1, 1, 5), np.linspace(-1, 1, 5)), -1).reshape(-1, 2)
    for k in np.argsort(err, kind="stable")[:_N_STARTS]:
        if not err[k] < _MAX_COARSE_ERROR:
            break
        axis = axes[k]
        for step in (0.08, 0.02):  # radians: the coarse grid is ~0.15 apart
            e = _frame(axis)
            local = _unit(axis + step * (offsets[:, :1] * e[0] + offsets[:, 1:] * e[1]))
            local_err, _ = fit(p, local)
            axis = local[int(np.argmin(local_err))]
        e_best, sol = fit(p, axis[None])
        best.append((axis, float(e_best[0]), sol[0]))
    best.sort(key=lambda b: b[1])
    return best


def _kasa(p: np.ndarray, axes: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Circle fit |q|² = 2c·q + k of the points projected along each axis: largest distance to
    the circle (d,), and (c₀, c₁, k) per axis (d, 3)."""
    q = np.einsum("nk,djk->dnj", p, _frames(axes))  # (d, n, 2)
    design = np.concatenate([2 * q, np.ones(q.shape[:2] + (1,))], axis=2)
    sol = _batched_lstsq(design, (q * q).sum(axis=2))
    r2 = sol[:, 2] + (sol[:, :2] ** 2).sum(axis=1)
    radius = np.sqrt(np.maximum(r2, 0.0))
    err = np.abs(np.linalg.norm(q - sol[:, None, :2], axis=2) - radius[:, None]).max(axis=1)
    err[r2 <= 0] = np.inf
    return err, sol


def _revolution(p: np.ndarray, axes: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Surface of revolution ρ² = K₁h² + K₂h + K₃' about each axis (a cone when it is a square),
    fitted linearly as |q|² = 2c·q + K₁h² + K₂h + K₃: largest |ρ - ρ_fit| (d,) and (c₀, c₁, K₁,
    K₂, K₃) per axis (d, 5); axes with K₁ ≤ 0 (no cone) get an infinite error."""
    q = np.einsum("nk,djk->dnj", p, _frames(axes))
    h = (p @ axes.T).T[:, :, None]  # (d, n, 1)
    design = np.concatenate([2 * q, h * h, h, np.ones_like(h)], axis=2)
    rhs = (q * q).sum(axis=2)
    sol = _batched_lstsq(design, rhs)
    rho = np.linalg.norm(q - sol[:, None, :2], axis=2)
    fitted = (design * sol[:, None, :]).sum(axis=2) - rhs + rho**2  # ρ² of the fit at each point
    err = np.abs(rho - np.sqrt(np.maximum(fitted, 0.0))).max(axis=1)
    err[sol[:, 2] <= 1e-8] = np.inf
    return err, sol


def _batched_lstsq(design: np.ndarray, rhs: np.ndarray) -> np.ndarray:
    """Least squares for a stack of systems: design (d, n, k), rhs (d, n) → (d, k)."""
    ata = np.einsum("dni,dnj->dij", design, design)
    atb = np.einsum("dni,dn->di", design, rhs)
    ata += 1e-12 * np.eye(ata.shape[1])
    return np.linalg.solve(ata, atb[..., None])[..., 0]


# ---------------------------------------------------------------- helpers


def _determined(jac: np.ndarray) -> bool:
    s = np.linalg.svd(jac, compute_uv=False)
    return bool(s[0] > 0 and s[-1] / s[0] > _MIN_CONDITION)


def _unit(v: np.ndarray) -> np.ndarray:
    n = np.linalg.norm(v, axis=1, keepdims=True)
    return v / np.where(n > 0, n, 1.0)


def _frame(axis: np.ndarray) -> np.ndarray:
    """(2, 3) unit vectors e0, e1 with (e0, e1, axis) right-handed and orthonormal."""
    return _frames(axis[None])[0]


def _frames(axes: np.ndarray) -> np.ndarray:
    """``_frame`` of each unit axis (d, 3) → (d, 2, 3)."""
    helper = np.eye(3)[np.argmin(np.abs(axes), axis=1)]
    e0 = _unit(np.cross(helper, axes))
    return np.stack([e0, np.cross(axes, e0)], axis=1)


def _surface(kind: SurfaceKind, origin, axis, radius: float, angle: float, p: np.ndarray) -> SurfaceFit:
    axis = _unit(np.asarray(axis, dtype=np.float64)[None])[0]
    fit = SurfaceFit(
        kind, np.asarray(origin, dtype=np.float64), axis, _frame(axis), float(radius), angle, 0.0
    )
    return _replace_residual(fit, float(np.abs(_signed_distance(fit, p)).max()))


def _signed_distance(fit: SurfaceFit, points: np.ndarray) -> np.ndarray:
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


def _replace_residual(fit: SurfaceFit, residual: float) -> SurfaceFit:
    return SurfaceFit(fit.kind, fit.origin, fit.axis, fit.basis, fit.radius, fit.angle, residual)


def _replace_frame(fit: SurfaceFit, axis: np.ndarray, basis: np.ndarray) -> SurfaceFit:
    return SurfaceFit(fit.kind, fit.origin, axis, basis, fit.radius, fit.angle, fit.residual)


def _to_world(fit: SurfaceFit, centre: np.ndarray, spread: float) -> SurfaceFit:
    return SurfaceFit(
        fit.kind,
        centre + spread * fit.origin,
        fit.axis,
        fit.basis,
        spread * fit.radius,
        fit.angle,
        spread * fit.residual,
    )


def _least_squares(*args, **kwargs):  # type: ignore[no-untyped-def]
    """scipy.optimize.least_squares, imported on first use: scipy.optimize costs ~0.1–0.2 s of
    start-up for every repair, and only inputs with large holes fit surfaces."""
    from scipy.optimize import least_squares

    return least_squares(*args, **kwargs)
