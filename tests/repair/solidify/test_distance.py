"""solidify/distance.py: exact point–triangle distance, and the sampled surface distance that
uses it, against brute force."""

from __future__ import annotations

import numpy as np
import pytest

from tests import meshes
from worker.repair.solidify.distance import point_triangle_distance, points_within, surface_distance


def _brute(p: np.ndarray, tri: np.ndarray, n: int = 120) -> np.ndarray:
    """Distance to a dense barycentric grid of the triangle: an upper bound within its step."""
    i, j = np.nonzero(np.add.outer(np.arange(n + 1), np.arange(n + 1)) <= n)
    w = np.stack([n - i - j, i, j], axis=1) / n
    pts = w @ tri
    return np.linalg.norm(p[:, None, :] - pts[None], axis=2).min(axis=1)


@pytest.mark.parametrize("seed", range(3))
def test_point_triangle_distance_matches_a_dense_sampling(seed):
    rng = np.random.default_rng(seed)
    tri = rng.normal(size=(3, 3))
    p = rng.normal(size=(400, 3)) * 2
    d = point_triangle_distance(p, *(np.broadcast_to(c, p.shape) for c in tri))
    step = max(np.linalg.norm(tri[k] - tri[(k + 1) % 3]) for k in range(3)) / 120
    brute = _brute(p, tri)
    assert np.all(d <= brute + 1e-12) and np.all(brute - d <= step)


def test_point_triangle_distance_regions_are_exact():
    a, b, c = np.array([0.0, 0, 0]), np.array([2.0, 0, 0]), np.array([0.0, 2, 0])
    p = np.array([[0.5, 0.5, 3.0], [-1, -1, 0], [3, 0, 0], [1, -2, 0], [2, 2, 0], [-3, 1, 4]])
    want = [3.0, np.sqrt(2), 1.0, 2.0, np.sqrt(2), 5.0]
    d = point_triangle_distance(p, *(np.broadcast_to(q, p.shape) for q in (a, b, c)))
    np.testing.assert_allclose(d, want, rtol=1e-12)


def test_point_triangle_distance_of_a_degenerate_triangle_is_its_nearest_corner():
    a = np.array([[0.0, 0, 0]])
    d = point_triangle_distance(np.array([[0.0, 3, 4]]), a, a, a)
    assert d[0] == pytest.approx(5.0)


def test_surface_distance_is_never_below_the_truth_and_at_most_delta_above():
    v, f = meshes.uv_sphere(24, 12, radius=10.0)
    rng = np.random.default_rng(4)
    p = rng.uniform(-14, 14, size=(300, 3))
    corners = v[f]
    exact = np.min([point_triangle_distance(p, *(np.broadcast_to(c, p.shape) for c in tri)) for tri in corners],
                   axis=0)
    delta = 0.5
    d = surface_distance(v, f, delta)(p)
    assert np.all(d >= exact - 1e-12) and np.all(d <= exact + delta)
    assert np.mean(d == exact) > 0.9  # the nearest triangle is nearly always a candidate


def test_surface_distance_beyond_reach_is_infinite():
    v, f = meshes.flat_sheet(2, 10.0)
    d = surface_distance(v, f, 0.5)(np.array([[5.0, 5.0, 1.0], [5.0, 5.0, 30.0]]), reach=2.0)
    assert d[0] == pytest.approx(1.0) and np.isinf(d[1])


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_points_within_agrees_with_the_distance_to_every_triangle(seed):
    rng = np.random.default_rng(seed)
    tri = rng.uniform(0, 10, (300, 1, 3)) + rng.normal(0, 10 ** rng.uniform(-3, 0.5, (300, 1, 1)), (300, 3, 3))
    points = rng.uniform(-1, 11, (400, 3))
    reach = 0.6
    every = np.stack([point_triangle_distance(points, *(np.broadcast_to(t[k], points.shape) for k in range(3)))
                      for t in tri], axis=1)
    assert np.array_equal(points_within(points, tri, reach), (every <= reach).any(axis=1))
    assert 0 < points_within(points, tri, reach).sum() < len(points)
    assert not points_within(points, tri[:0], reach).any()
