"""worker/render/raster.py: coverage of pixel centres and the nearest face per pixel."""

from __future__ import annotations

import numpy as np

from worker.render.raster import rasterize


def test_rasterize_square_covers_its_pixels_exactly():
    xy = np.array([[2.0, 2.0], [6.0, 2.0], [6.0, 5.0], [2.0, 5.0]])
    faces = np.array([[0, 1, 2], [0, 2, 3]])
    r = rasterize(xy, np.zeros(4), faces, (8, 10))
    expected = np.zeros((8, 10), bool)
    expected[2:5, 2:6] = True  # centres (x+0.5, y+0.5) inside [2, 6] × [2, 5]
    np.testing.assert_array_equal(r.face >= 0, expected)
    assert set(np.unique(r.face[expected])) == {0, 1}
    assert np.all(np.isinf(r.depth[~expected]))


def test_rasterize_keeps_the_nearest_face():
    xy = np.array([[0.0, 0.0], [8.0, 0.0], [0.0, 8.0]] * 2)
    depth = np.array([5.0, 5.0, 5.0, 1.0, 1.0, 1.0])
    faces = np.array([[0, 1, 2], [3, 4, 5]])
    for order in (faces, faces[::-1]):
        r = rasterize(xy, depth, order, (8, 8))
        covered = r.face >= 0
        assert covered.sum() > 20
        assert np.all(order[r.face[covered]][:, 0] == 3)  # the face at depth 1 wherever drawn
        np.testing.assert_allclose(r.depth[covered], 1.0)


def test_rasterize_interpolates_depth_across_a_face():
    xy = np.array([[0.0, 0.0], [10.0, 0.0], [0.0, 10.0]])
    r = rasterize(xy, np.array([0.0, 10.0, 0.0]), np.array([[0, 1, 2]]), (10, 10))
    np.testing.assert_allclose(r.depth[0, :3], [0.5, 1.5, 2.5])


def test_rasterize_draws_nothing_for_edge_on_or_offscreen_faces():
    xy = np.array([[1.0, 1.0], [5.0, 5.0], [3.0, 3.0], [-9.0, -9.0], [-5.0, -9.0], [-7.0, -4.0]])
    r = rasterize(xy, np.zeros(6), np.array([[0, 1, 2], [3, 4, 5]]), (8, 8))
    assert np.all(r.face == -1)


def test_rasterize_long_sliver_batches_like_one_call():
    rng = np.random.default_rng(3)
    xy = rng.uniform(0, 300, (600, 2))
    faces = rng.integers(0, 600, (200, 3))
    faces = faces[(faces[:, 0] != faces[:, 1]) & (faces[:, 1] != faces[:, 2]) & (faces[:, 0] != faces[:, 2])]
    depth = rng.uniform(0, 1, 600)
    whole = rasterize(xy, depth, faces, (300, 300))
    assert (whole.face >= 0).mean() > 0.5
    import worker.render.raster as raster

    budget = raster._BATCH_PIXELS
    raster._BATCH_PIXELS = 512  # forces one face per batch
    try:
        batched = rasterize(xy, depth, faces, (300, 300))
    finally:
        raster._BATCH_PIXELS = budget
    np.testing.assert_array_equal(batched.depth, whole.depth)
