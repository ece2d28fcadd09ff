"""A bound that rules spheres out without fitting one: the sphere fit (Levenberg–Marquardt from
the linear fit) costs milliseconds per loop, and a part with hundreds of holes asks it of each
loop whose surroundings might be a sphere (``small_planar``, ``fit_surface``)."""

from __future__ import annotations

import numpy as np


def no_sphere_within(p: np.ndarray, tol: float, plane_residual: float) -> bool:
    """Whether no sphere passes within ``tol`` of every point p (k, 3) (units of their extent,
    about a point of their box: |p| ≤ 1), whose least-squares plane leaves ``plane_residual``
    — decided by a bound, where the sphere fit would fail at greater cost (``_no_sphere``)."""
    if len(p) < 4:
        return False
    design = np.concatenate([2 * p, np.ones((len(p), 1))], axis=1)
    rhs = (p * p).sum(axis=1)
    sol, *_ = np.linalg.lstsq(design, rhs, rcond=None)
    misfit = design @ sol - rhs
    return bool(_no_sphere(np.sqrt(misfit @ misfit / len(p)), plane_residual, len(p), tol))


def no_sphere_within_each(points: np.ndarray, label: np.ndarray, tol: np.ndarray) -> np.ndarray:
    """``no_sphere_within`` of each group of points (n, 3), group ``label`` (n,) in 0..h-1 (every
    group at least one point), tolerances ``tol`` (h,) in the points' own units → (h,) bool."""
    h = len(tol)
    count = np.bincount(label, minlength=h)
    order = np.argsort(label, kind="stable")
    first = np.cumsum(count) - count
    lo, hi = np.minimum.reduceat(points[order], first), np.maximum.reduceat(points[order], first)
    spread = np.linalg.norm(hi - lo, axis=1)
    spread = np.where(spread > 0, spread, 1.0)
    p = (points - 0.5 * (lo + hi)[label]) / spread[label, None]  # |p| ≤ 1 about the box's centre
    t = tol / spread
    mean = np.stack([np.bincount(label, weights=p[:, i], minlength=h) for i in range(3)], axis=1) / count[:, None]
    d = p - mean[label]
    scatter = _grouped_gram(d, label, h)
    normal = np.linalg.eigh(scatter)[1][:, :, 0]  # the least-squares plane's normal
    far = np.zeros(h)
    np.maximum.at(far, label, np.abs(np.einsum("ij,ij->i", d, normal[label])))
    design = np.concatenate([2 * p, np.ones((len(p), 1))], axis=1)
    rhs = (p * p).sum(axis=1)
    gram = _grouped_gram(design, label, h) + 1e-12 * np.eye(4)
    moment = np.stack([np.bincount(label, weights=design[:, i] * rhs, minlength=h) for i in range(4)], axis=1)
    sol = np.linalg.solve(gram, moment[..., None])[..., 0]
    misfit = np.einsum("ij,ij->i", design, sol[label]) - rhs
    rms = np.sqrt(np.bincount(label, weights=misfit * misfit, minlength=h) / count)
    return (count >= 4) & _no_sphere(rms, far, count, t)


def _grouped_gram(x: np.ndarray, label: np.ndarray, h: int) -> np.ndarray:
    """Σ xᵀx over the rows of each group: (h, c, c) for x (n, c)."""
    c = x.shape[1]
    outer = (x[:, :, None] * x[:, None, :]).reshape(len(x), -1)
    return np.stack([np.bincount(label, weights=outer[:, i], minlength=h) for i in range(c * c)], axis=1).reshape(h, c, c)


def _no_sphere(misfit_rms, plane_residual, k, tol):  # type: ignore[no-untyped-def]
    """The bound of ``no_sphere_within`` for k points (arrays or floats alike).

    A sphere (c, R) within t of every point has |p - c|² - R² = d(2R + d), |d| ≤ t: the linear
    fit |p|² ≈ 2c·p + k leaves an RMS ``misfit_rms`` of at most t(2R + t). The points lie in a
    slab of the sphere's cap over the ball |p| ≤ a = 1 + t, at most a²/R thick, so some plane is
    within a²/(2R) + t of all; the least-squares plane's largest distance ``plane_residual`` is
    at most √k times that: R ≤ a² / (2(plane_residual/√k - t)). An RMS above twice t(2R + t)
    for that R (twice: rounding) leaves no sphere.
    """
    excess = plane_residual / np.sqrt(k) - tol
    reach = 1.0 + tol
    with np.errstate(divide="ignore", invalid="ignore"):
        radius = np.maximum(reach, reach * reach / (2.0 * excess))
        return (excess > 0) & (misfit_rms > 2.0 * tol * (2.0 * radius + tol))
