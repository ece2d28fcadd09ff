"""The fits behind ``fit_surface``, in units of the points' extent: planes and spheres by linear
least squares refined geometrically; cylinders and cones from axis directions on a hemisphere
(Kåsa's circle fit along each), then ``scipy.optimize.least_squares`` from the best few."""

from __future__ import annotations

import numpy as np

from worker.repair.holes.surfaces import SurfaceFit, frame, frames, make_surface, unit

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
# Residual evaluations (each with a Jacobian) allowed to one refinement; a true fit needs a few.
_MAX_EVALUATIONS = 25
# A fit is determined by the points when its Jacobian's singular values (parameters in units of
# the point spread) have smallest/largest above this.
_MIN_CONDITION = 1e-5
# Parameters of each geometric refinement: Levenberg–Marquardt needs at least as many points
# (residuals) as parameters, and fewer points do not determine the surface anyway.
_PARAMETERS = {"sphere": 4, "cylinder": 5, "cone": 6}


def quadric_distance(p: np.ndarray) -> float:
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


def fit_plane(p: np.ndarray) -> SurfaceFit:
    _, _, vt = np.linalg.svd(p - p.mean(axis=0), full_matrices=False)
    normal = vt[2]
    origin = p.mean(axis=0)
    return make_surface("plane", origin, normal, 0.0, 0.0, p)


def fit_sphere(p: np.ndarray) -> SurfaceFit | None:
    if len(p) < _PARAMETERS["sphere"]:
        return None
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
    return make_surface("sphere", c, np.array([0.0, 0.0, 1.0]), r, 0.0, p)


def _axial(p: np.ndarray, axis: np.ndarray, e: np.ndarray, tilt: np.ndarray, origin: np.ndarray) -> tuple:
    """Points ``p`` against the axis ``axis`` tilted by ``tilt`` in the frame ``e``, through
    ``origin``: (axis a, ∂a/∂tilt, p - origin, height along a, unit radial direction, radius)."""
    a, da = _tilted(axis, e, tilt)
    d = p - origin
    h = d @ a
    radial = d - np.outer(h, a)
    rho = np.linalg.norm(radial, axis=1)
    return a, da, d, h, radial / np.maximum(rho, 1e-300)[:, None], rho


def fit_cylinder(p: np.ndarray) -> SurfaceFit | None:
    best: SurfaceFit | None = None
    if len(p) < _PARAMETERS["cylinder"]:
        return None
    for axis, centre, radius in _circle_starts(p):
        e = frame(axis)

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
        fit = make_surface("cylinder", x[2] * e[0] + x[3] * e[1], _tilted(axis, e, x[:2])[0], abs(x[4]), 0.0, p)
        if best is None or fit.residual < best.residual:
            best = fit
    return best


def fit_cone(p: np.ndarray) -> SurfaceFit | None:
    best: SurfaceFit | None = None
    if len(p) < _PARAMETERS["cone"]:
        return None
    for axis, apex, half_angle in _cone_starts(p):
        e = frame(axis)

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
        fit = make_surface("cone", x[2:5], a, 0.0, angle, p)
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
            e = frame(axis)
            radius = np.sqrt(max(sol[2] + sol[0] ** 2 + sol[1] ** 2, 0.0))
            starts.append((axis, sol[0] * e[0] + sol[1] * e[1], float(radius)))
    return starts


def _cone_starts(p: np.ndarray) -> list[tuple[np.ndarray, np.ndarray, float]]:
    """Best axis directions for a cone (``_revolution`` fits); their apex and half-angle."""
    starts = []
    for axis, err, sol in _best_axes(p, _revolution):
        if not err < _MAX_START_ERROR:
            continue
        e = frame(axis)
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
            e = frame(axis)
            local = unit(axis + step * (offsets[:, :1] * e[0] + offsets[:, 1:] * e[1]))
            local_err, _ = fit(p, local)
            axis = local[int(np.argmin(local_err))]
        e_best, sol = fit(p, axis[None])
        best.append((axis, float(e_best[0]), sol[0]))
    best.sort(key=lambda b: b[1])
    return best


def _kasa(p: np.ndarray, axes: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Circle fit |q|² = 2c·q + k of the points projected along each axis: largest distance to
    the circle (d,), and (c₀, c₁, k) per axis (d, 3)."""
    q = np.einsum("nk,djk->dnj", p, frames(axes))  # (d, n, 2)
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
    q = np.einsum("nk,djk->dnj", p, frames(axes))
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


def _determined(jac: np.ndarray) -> bool:
    s = np.linalg.svd(jac, compute_uv=False)
    return bool(s[0] > 0 and s[-1] / s[0] > _MIN_CONDITION)


def _least_squares(*args, **kwargs):  # type: ignore[no-untyped-def]
    """scipy.optimize.least_squares, imported on first use: scipy.optimize costs ~0.1–0.2 s of
    start-up for every repair, and only inputs with large holes fit surfaces."""
    from scipy.optimize import least_squares

    return least_squares(*args, **kwargs)
