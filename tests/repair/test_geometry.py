"""The shared geometry helpers against direct formulas."""

from __future__ import annotations

import numpy as np
import pytest

from tests.meshes import cube, uv_sphere
from worker.repair.geometry import (
    corner_areas,
    corner_boxes,
    corner_normals,
    cross_columns,
    cross_rows,
    directed_edge_keys,
    edge_key_ends,
    edge_keys,
    loop_edge_lengths,
    loop_perimeters,
    norm3,
    orient2d,
    pair_distances,
    ranges,
    ranges_from_zero,
    row_max3,
    signed_volume_and_area,
    six_volumes_rowwise,
    triangle_areas,
    triangle_volumes_areas,
)


def test_triangle_measures_cube():
    v, f = cube(2.0)
    assert triangle_areas(v, f) == pytest.approx(np.full(12, 2.0))
    six, area = triangle_volumes_areas(v, f)
    assert six.sum() / 6 == pytest.approx(8.0) and np.array_equal(area, triangle_areas(v, f))
    assert six_volumes_rowwise(v, f).sum() / 6 == pytest.approx(8.0)
    assert signed_volume_and_area(v, f) == pytest.approx((8.0, 24.0))
    assert signed_volume_and_area(v, f[:, ::-1])[0] == pytest.approx(-8.0)


def test_corner_helpers_match_triangle_helpers():
    v, f = uv_sphere(12, 8)
    t = v[f]
    assert np.array_equal(corner_areas(t), triangle_areas(v, f))
    assert np.array_equal(corner_normals(t), np.cross(t[:, 1] - t[:, 0], t[:, 2] - t[:, 0]))
    assert corner_areas(t.reshape(-1, 4, 3, 3)).shape == (len(f) // 4, 4)


def test_cross_helpers_equal_np_cross():
    rng = np.random.default_rng(0)
    u, w = rng.normal(size=(50, 3)), rng.normal(size=(50, 3))
    np.testing.assert_allclose(cross_rows(u, w), np.cross(u, w), rtol=1e-15)
    np.testing.assert_allclose(np.stack(cross_columns(list(u.T), list(w.T)), 1), np.cross(u, w), rtol=1e-15)


def test_loop_perimeters_and_orient2d():
    square = np.array([[0.0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0]])
    assert loop_edge_lengths(square).tolist() == [1.0, 1.0, 1.0, 1.0]
    assert loop_perimeters(square) == pytest.approx(4.0)
    assert loop_perimeters(np.stack([square, 2 * square])) == pytest.approx([4.0, 8.0])
    assert orient2d(square[0, :2], square[1, :2], square[2, :2]) == pytest.approx(1.0)
    assert orient2d(square[0, :2], square[2, :2], square[1, :2]) == pytest.approx(-1.0)


def test_edge_keys_roundtrip():
    a, b = np.array([3, 1, 7]), np.array([1, 5, 7])
    keys = edge_keys(a, b, 10)
    assert keys.tolist() == [13, 15, 77]
    assert np.array_equal(edge_keys(b, a, 10), keys)
    assert directed_edge_keys(a, b, 10).tolist() == [31, 15, 77]
    assert edge_key_ends(keys, 10).tolist() == [[1, 3], [1, 5], [7, 7]]


def test_ranges():
    assert ranges(np.array([2, 7, 4]), np.array([5, 7, 6])).tolist() == [2, 3, 4, 4, 5]
    assert ranges(np.array([1]), np.array([1])).dtype == np.int64
    assert ranges_from_zero(np.array([2, 0, 3])).tolist() == [0, 1, 0, 1, 2]


@pytest.mark.parametrize("dtype", [np.float64, np.float32])
def test_per_face_measures_by_blocks_equal_the_whole_array_formulas(dtype, monkeypatch: pytest.MonkeyPatch) -> None:
    """Volumes, areas and STL normals computed a block of faces at a time (several blocks, a partial
    last one) are bit for bit the whole-array numbers: against the row-wise formulas written out here."""
    import worker.repair.geometry as geometry
    from worker.repair.io import stl

    monkeypatch.setattr(geometry, "FACE_BLOCK", 7)
    monkeypatch.setattr(stl, "FACE_BLOCK", 7)
    v, f = uv_sphere(12, 7)
    rng = np.random.default_rng(5)
    v = (v + rng.normal(scale=0.3, size=v.shape)).astype(dtype)
    f = f[rng.permutation(len(f))]
    assert len(f) % 7 and len(f) > 3 * 7
    a, b, c = (v[f[:, k]].astype(np.float64) for k in range(3))
    six = a[:, 0] * (b[:, 1] * c[:, 2] - b[:, 2] * c[:, 1]) + a[:, 1] * (b[:, 2] * c[:, 0] - b[:, 0] * c[:, 2]) \
        + a[:, 2] * (b[:, 0] * c[:, 1] - b[:, 1] * c[:, 0])
    n = np.cross(b - a, c - a)
    area = 0.5 * np.sqrt(n[:, 0] * n[:, 0] + n[:, 1] * n[:, 1] + n[:, 2] * n[:, 2])
    got_six, got_area = geometry.triangle_volumes_areas(v, f)
    assert np.array_equal(got_six, six) and np.array_equal(got_area, area)

    by_blocks = geometry.signed_volume_and_area(v, f)
    monkeypatch.setattr(geometry, "FACE_BLOCK", 1 << 30)
    whole = geometry.signed_volume_and_area(v, f)
    assert by_blocks == whole
    assert whole[0] == pytest.approx(six.sum() / 6.0, rel=1e-6) and whole[0] > 0  # float32 in float32
    assert whole[1] == pytest.approx(area.sum(), rel=1e-6)

    corners = v.astype(np.float32)[f]  # what the STL writer holds: float32 corners
    p, q, r = (corners[:, k].astype(np.float64) for k in range(3))
    unit = np.cross(q - p, r - p)
    unit /= np.linalg.norm(unit, axis=1)[:, None]
    blocks = np.concatenate([stl._unit_normals(corners[s:s + 7]) for s in range(0, len(f), 7)])
    assert np.allclose(blocks, unit, atol=1e-12)
    assert np.array_equal(blocks, stl._unit_normals(corners))


def test_corner_boxes_and_row_max3_equal_the_axis_reductions_nan_included() -> None:
    rng = np.random.default_rng(3)
    corners = rng.normal(size=(500, 3, 3)) * 10.0 ** rng.integers(-8, 8, size=(500, 1, 1))
    corners[7, 1, 2] = np.nan
    corners[9, :, 0] = -0.0
    lo, hi = corner_boxes(corners)
    assert np.array_equal(lo, corners.min(axis=1), equal_nan=True)
    assert np.array_equal(hi, corners.max(axis=1), equal_nan=True)
    assert np.array_equal(row_max3(corners[:, 0]), corners[:, 0].max(axis=1), equal_nan=True)


def test_pair_distances_equal_the_norm_of_the_differences_bit_for_bit() -> None:
    rng = np.random.default_rng(5)
    points = rng.normal(size=(400, 3)) * 10.0 ** rng.integers(-6, 6, size=(400, 1))
    a, b = rng.integers(0, 400, size=(2, 5000))
    assert np.array_equal(pair_distances(points, a, b), np.linalg.norm(points[a] - points[b], axis=1))


def test_norm3_equals_the_norm_over_the_last_axis_bit_for_bit() -> None:
    rng = np.random.default_rng(6)
    x = rng.normal(size=(40, 300, 3)) * 10.0 ** rng.integers(-150, 150, size=(40, 300, 1))
    x[3, :, 1] = -0.0
    assert np.array_equal(norm3(x), np.linalg.norm(x, axis=2))
    assert np.array_equal(norm3(x[:, 7]), np.linalg.norm(x[:, 7], axis=1))
