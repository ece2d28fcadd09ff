"""Near-duplicate border vertices: merged where the merge joins a slit's two sides."""

from __future__ import annotations

import numpy as np

from tests import meshes
from worker.repair.finish.verify import verify_solid
from worker.repair.params import RepairParams
from worker.repair.pipeline import repair_arrays
from worker.repair.report import InputReport
from worker.repair.topology.borders import find_border_loops
from worker.repair.topology.nearby import merge_nearby_border_vertices
from worker.repair.topology.orient import orient_faces

COPY = 0.002  # mm: how far each copied corner lies from its original


def _loose_faces(v: np.ndarray, f: np.ndarray, faces: list[int], seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """Give the listed faces their own copies of their corners, each moved by COPY."""
    rng = np.random.default_rng(seed)
    v, f = v.copy(), f.copy()
    for k in faces:
        direction = rng.normal(size=(3, 3))
        direction *= COPY / np.linalg.norm(direction, axis=1, keepdims=True)
        corners = f[k].copy()
        f[k] = len(v) + np.arange(3)
        v = np.vstack([v, v[corners] + direction])
    return v, f


def _border_loops(f: np.ndarray) -> tuple:
    o = orient_faces(f)
    return o.faces, find_border_loops(o.faces, o.component).loops


def test_loose_triangles_merge_back_into_their_holes():
    v0, f0 = meshes.uv_sphere()
    v, f = _loose_faces(v0, f0, [100, 200, 201, 350])  # two of them share an edge
    faces, loops = _border_loops(f)
    assert len(loops) > 0
    merged = merge_nearby_border_vertices(v, faces, loops, radius=5 * COPY)
    assert merged.merged == 12 and merged.max_distance <= 2 * COPY
    np.testing.assert_array_equal(np.sort(np.sort(merged.faces, axis=1), axis=0), np.sort(np.sort(f0, axis=1), axis=0))


def test_a_crack_wider_than_the_radius_is_left_to_matching():
    v0, f0 = meshes.uv_sphere()
    v, f = _loose_faces(v0, f0, [100])
    faces, loops = _border_loops(f)
    assert merge_nearby_border_vertices(v, faces, loops, radius=COPY / 4).merged == 0


def test_copies_that_would_only_pinch_are_not_merged():
    # two separate boxes touching at one corner: merging it would pinch, not join an edge
    a = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1]], dtype=float)
    b = -a + np.array([COPY, 0, 0])
    tet = np.array([[0, 2, 1], [0, 1, 3], [0, 3, 2], [1, 2, 3]])
    v, f = np.vstack([a, b]), np.vstack([tet[1:], tet[1:] + 4])  # each open at one face
    faces, loops = _border_loops(f)
    assert merge_nearby_border_vertices(v, faces, loops, radius=5 * COPY).merged == 0


def test_repair_of_a_sphere_with_loose_faces_is_one_shell_with_no_holes():
    v0, f0 = meshes.uv_sphere()
    v, f = _loose_faces(v0, f0, list(range(60, 300, 7)))
    report = InputReport(format="test", bytes=0, triangles_read=len(f), vertices_read=len(v))
    out = repair_arrays(v, f, report, params=RepairParams())
    check = verify_solid(out.vertices, out.faces)
    # the sphere as it was: no triangle added, no hole, the volume to float32 precision
    assert out.report.ok and check.shells == 1 and not out.report.holes and len(out.faces) == len(f0)
    assert abs(check.volume / verify_solid(v0, f0).volume - 1) < 1e-5
    assert any(r.kind == "nearby_vertices_merged" for r in out.report.removed)
    off = repair_arrays(v, f, report, params=RepairParams(nearby_radius=0.0))
    assert len(off.faces) > len(f0)  # without the merge every slit is sewn with new triangles
