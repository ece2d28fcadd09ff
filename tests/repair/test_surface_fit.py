"""Analytic surfaces through a hole's loop (surface_fit): recovery of planes, spheres, cylinders
and cones from points on a patch of them, rejection of what they do not fit, the developed map."""

from __future__ import annotations

import numpy as np
import pytest

from worker.repair.holes.surface_fit import axial_cut, fit_surface


def _rotation(seed: int) -> np.ndarray:
    q, _ = np.linalg.qr(np.random.default_rng(seed).normal(size=(3, 3)))
    return q * np.sign(np.linalg.det(q))


def _patch(kind: str, n: int = 40, seed: int = 0) -> np.ndarray:
    """n points on a patch (not a whole ring) of a unit-sized surface, rotated and moved."""
    rng = np.random.default_rng(seed)
    t, h = rng.uniform(0.0, 2.0, n), rng.uniform(0.0, 1.0, n)
    if kind == "plane":
        p = np.stack([t, h, np.zeros(n)], 1)
    elif kind == "sphere":
        p = np.stack([np.cos(t) * np.sin(h + 0.3), np.sin(t) * np.sin(h + 0.3), np.cos(h + 0.3)], 1)
    elif kind == "cylinder":
        p = np.stack([np.cos(t), np.sin(t), h], 1)
    else:  # cone: radius 1 - 0.4 h, apex at h = 2.5, half-angle atan(0.4)
        r = 1.0 - 0.4 * h
        p = np.stack([r * np.cos(t), r * np.sin(t), h], 1)
    return p @ _rotation(seed).T * 7.5 + np.array([-11.0, 3.0, 40.0])


@pytest.mark.parametrize("kind", ["plane", "sphere", "cylinder", "cone"])
@pytest.mark.parametrize("seed", [0, 1])
def test_fit_surface_recovers_the_surface(kind, seed):
    p = _patch(kind, seed=seed)
    fit = fit_surface(p, 1e-6)
    assert fit is not None and fit.kind == kind
    assert fit.residual < 1e-8 and fit.distance(p).max() < 1e-8
    axis = _rotation(seed)[:, 2]
    if kind in ("sphere", "cylinder"):
        assert fit.radius == pytest.approx(7.5, rel=1e-9)
    if kind in ("cylinder", "cone"):
        assert abs(fit.axis @ axis) == pytest.approx(1.0, abs=1e-9)
    if kind == "cone":
        assert fit.angle == pytest.approx(np.arctan(0.4), abs=1e-9)
        apex = 7.5 * 2.5 * axis + np.array([-11.0, 3.0, 40.0])
        assert np.linalg.norm(fit.origin - apex) < 1e-7


def test_fit_surface_planar_points_get_only_a_plane():
    # a circle is on many spheres, cylinders and cones; only the plane is determined by it
    t = np.linspace(0, 2 * np.pi, 30, endpoint=False)
    circle = np.stack([np.cos(t), np.sin(t), np.zeros_like(t)], 1)
    fit = fit_surface(circle, 1e-6)
    assert fit is not None and fit.kind == "plane"
    assert fit_surface(circle, 1e-6, kinds=("sphere", "cylinder", "cone")) is None


def test_fit_surface_rejects_noise_and_shapes_it_does_not_know():
    rng = np.random.default_rng(3)
    assert fit_surface(rng.normal(size=(40, 3)), 1e-3) is None
    t, h = rng.uniform(0, 1.5, 60), rng.uniform(0, 1.5, 60)  # a torus patch
    torus = np.stack([(3 + np.cos(h)) * np.cos(t), (3 + np.cos(h)) * np.sin(t), np.sin(h)], 1)
    assert fit_surface(torus, 1e-4) is None
    assert fit_surface(_patch("cylinder") + rng.normal(scale=0.05, size=(40, 3)), 1e-3) is None


@pytest.mark.parametrize("kind", ["plane", "sphere", "cylinder", "cone"])
def test_developed_map_round_trip_and_lengths(kind):
    p = _patch(kind, seed=2)
    fit = axial_cut(fit_surface(p, 1e-6), p)
    assert fit is not None
    uv = fit.to_plane(p)
    assert np.abs(fit.from_plane(uv) - p).max() < 1e-9
    if kind != "sphere":  # developable: distances along the surface are kept; check a short step
        q = fit.from_plane(uv + np.array([1e-4, 0.0]))
        assert np.linalg.norm(q - p, axis=1) == pytest.approx(np.full(len(p), 1e-4), rel=1e-3)


def test_axial_cut_needs_an_angular_gap():
    t = np.linspace(0, 2 * np.pi, 24, endpoint=False)
    ring = np.concatenate(
        [np.stack([np.cos(t), np.sin(t), np.zeros(24)], 1), np.stack([np.cos(t), np.sin(t), np.ones(24)], 1)]
    )
    fit = fit_surface(ring, 1e-6, kinds=("cylinder",))
    assert fit is not None and fit.kind == "cylinder"
    assert axial_cut(fit, ring) is None  # all around the axis: no disc on the cylinder
    assert axial_cut(fit, ring[np.r_[0:12, 24:36]]) is not None  # half of it


def test_no_sphere_within_never_rules_out_a_sphere_and_rules_out_a_tube():
    from worker.repair.holes.sphere_bound import no_sphere_within, no_sphere_within_each
    from worker.repair.holes.surface_solvers import fit_plane

    rng = np.random.default_rng(7)
    groups, tols = [], []
    for k in range(60):  # caps of spheres from small to nearly flat, points up to tol off them
        radius, cap, tol = 10.0 ** rng.uniform(-1, 3), rng.uniform(0.05, np.pi), 10.0 ** rng.uniform(-6, -2)
        t, h = rng.uniform(0, 2 * np.pi, 50), np.arccos(rng.uniform(np.cos(min(cap, np.pi)), 1.0, 50))
        on = radius * np.stack([np.cos(t) * np.sin(h), np.sin(t) * np.sin(h), np.cos(h)], 1)
        off = on * (1 + rng.uniform(-1, 1, (50, 1)) * tol / radius)
        groups.append(off @ _rotation(k).T + rng.normal(size=3) * 100)
        tols.append(tol)
    label = np.repeat(np.arange(60), 50)
    assert not no_sphere_within_each(np.concatenate(groups), label, np.array(tols)).any()

    phi = np.arange(16) * np.pi / 8  # three equal rows of a prism's vertices: on no sphere
    rows = np.concatenate([np.stack([np.cos(phi), np.sin(phi), np.full(16, z)], 1) for z in (0.0, 0.5, 1.0)])
    assert no_sphere_within_each(rows, np.zeros(48, np.int64), np.array([1e-5]))[0]
    local = (rows - rows.mean(axis=0)) / np.linalg.norm(np.ptp(rows, axis=0))
    assert no_sphere_within(local, 1e-5 / np.linalg.norm(np.ptp(rows, axis=0)), fit_plane(local).residual)
    assert fit_surface(rows, 1e-5, kinds=("sphere",)) is None
