"""Fast winding numbers: the tree's expansion against exact solid angles, to well within the 1/2
that rounding a closed mesh's winding number needs."""

from __future__ import annotations

import numpy as np
import pytest

from tests import meshes
from worker.repair.intersections.geometry import winding_numbers
from worker.repair.intersections.winding import fast_winding_numbers


def _points_near_and_far(vertices: np.ndarray, faces: np.ndarray, seed: int = 3) -> np.ndarray:
    """Points just off every face on both sides, and points spread over twice the box."""
    tri = vertices[faces]
    normal = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    normal /= np.linalg.norm(normal, axis=1)[:, None]
    step = 1e-6 * float(np.linalg.norm(np.ptp(vertices, axis=0)))
    spread = np.random.default_rng(seed).uniform(-2.0, 2.0, (500, 3)) * np.ptp(vertices, axis=0)
    return np.concatenate([tri.mean(axis=1) + step * normal, tri.mean(axis=1) - step * normal, spread])


@pytest.mark.parametrize("mesh", ["sphere", "cup", "two_spheres"])
def test_fast_winding_numbers_agree_with_solid_angles(mesh: str) -> None:
    if mesh == "sphere":
        v, f = meshes.uv_sphere(48, 24)
    elif mesh == "cup":  # open: winding numbers between 0 and 1 everywhere
        v, f = meshes.open_cylinder_cup()
    else:
        v, f = meshes.uv_sphere(32, 16)
        v, f = np.concatenate([v, v + (7.0, 0.0, 0.0)]), np.concatenate([f, f + len(v)])
    points = _points_near_and_far(v, f)
    exact = winding_numbers(points, v[f])
    fast = fast_winding_numbers(points, v[f])[:, 0]
    assert np.abs(fast - exact).max() < 0.05
    # closed: the rounded fast winding number is the exact one
    if mesh != "cup":
        assert np.array_equal(np.rint(fast), np.rint(exact))


def test_fast_winding_numbers_split_long_faces_and_groups() -> None:
    # a long thin box (faces far longer than the tree's cells) and a sphere, summed per group
    box, box_faces = meshes.cube(1.0)
    box = box * (100.0, 1.0, 1.0)
    sphere, sphere_faces = meshes.uv_sphere(32, 16, radius=2.0)
    v = np.concatenate([box, sphere + (50.0, 0.5, 0.5)])
    f = np.concatenate([box_faces, sphere_faces + len(box)])
    group = np.repeat([0, 1], [len(box_faces), len(sphere_faces)])
    points = _points_near_and_far(v, f)
    fast = fast_winding_numbers(points, v[f], group, 2)
    for g in (0, 1):
        exact = winding_numbers(points, v[f[group == g]])
        assert np.abs(fast[:, g] - exact).max() < 0.05


def test_closed_winding_numbers_are_the_exact_ones_rounded() -> None:
    # the union check's winding number of the closed repaired mesh (finish/enclosure.py), just off
    # the faces of two overlapping spheres and far from them
    from worker.repair.finish.enclosure import closed_winding_numbers

    v, f = meshes.uv_sphere(32, 16)
    v, f = np.concatenate([v, v + (7.0, 0.0, 0.0)]), np.concatenate([f, f + len(v)])  # overlapping: 2 inside both
    points = _points_near_and_far(v, f)
    exact = winding_numbers(points, v[f])
    assert np.array_equal(closed_winding_numbers(points, v[f]), np.rint(exact))
    assert set(np.rint(exact).astype(int)) == {0, 1, 2}
