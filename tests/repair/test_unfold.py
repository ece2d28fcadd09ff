"""Gap filling folded flat over a plane at curved CAD edges (match/unfold.py, issue 11).

A plane meeting a curved face along a circle, each meshed on its own: both borders lie on the
circle in the plane, the curved face's on fewer chords. Each stitch triangle on such a chord has
its apex on the plane's border beyond it, so it lies on the plane's own faces, facing the other
way. On a convex edge (a cylinder's cap) the union kept every fold and the faces under it as a
flat shell (hundreds of them); on a concave one (a pocket's floor) the curved face's chords
enclose the floor's rim, and the union cut it back to them, a chord's sagitta off the input.
"""

from __future__ import annotations

import numpy as np

from tests.repair.curved_parts import oriented, split_cylinder
from tests.repair.surface import point_surface_distance
from tests.repair.test_match import assemble
from worker.repair.match.unfold import LIFT, lift_folds
from worker.repair.params import RepairParams
from worker.repair.pipeline import repair_arrays
from worker.repair.report import InputReport


def _ring(n: int, radius: float, z: float, phase: float = 0.0) -> np.ndarray:
    t = phase + 2 * np.pi * np.arange(n) / n
    return np.stack([radius * np.cos(t), radius * np.sin(t), np.full(n, z)], -1)


def _band(n: int, inner: int, outer: int) -> np.ndarray:
    """Triangles between two rings of n vertices each (ids inner + i, outer + i), inner → outer
    turning counterclockwise seen from +z when the inner ring lies inside the outer one."""
    i = np.arange(n)
    j = (i + 1) % n
    return np.concatenate([np.stack([inner + i, outer + i, outer + j], -1),
                           np.stack([inner + i, outer + j, inner + j], -1)])


def pocket_block(half: float = 20.0, height: float = 20.0, radius: float = 10.0, depth: float = 8.0,
                 wall_chords: int = 16, floor_chords: int = 61) -> tuple[np.ndarray, np.ndarray]:
    """A block [-half, half]² × [-height, 0] with a cylindrical pocket r ≤ radius, z ≥ -depth, its
    floor meshed on its own with floor_chords around the circle, the pocket's wall with wall_chords:
    the floor–wall edge is a concave crack whose wall side is the coarser. Every other face shares
    its border points. float32 vertices."""
    m = wall_chords
    t = 2 * np.pi * np.arange(m) / m
    square = np.stack([np.cos(t), np.sin(t)], -1)
    square = half * square / np.abs(square).max(axis=1)[:, None]  # rays onto the square (m % 8 == 0: its corners)
    top_ring, low_ring = _ring(m, radius, 0.0), _ring(m, radius, -depth)
    top_sq = np.c_[square, np.zeros(m)]
    low_sq = np.c_[square, np.full(m, -height)]
    points = np.vstack([top_ring, low_ring, top_sq, low_sq, [[0.0, 0.0, -height]]]).astype(np.float32).astype(np.float64)
    ring0, ring1, sq0, sq1, centre = 0, m, 2 * m, 3 * m, 4 * m
    j = np.arange(m)
    block = np.concatenate([
        oriented(points, _band(m, ring0, sq0), lambda c: np.tile([0, 0, 1.0], (len(c), 1))),  # top
        oriented(points, _band(m, ring1, ring0), lambda c: -np.c_[c[:, :2], np.zeros(len(c))]),  # pocket wall
        oriented(points, _band(m, sq1, sq0), lambda c: np.c_[c[:, :2], np.zeros(len(c))]),  # sides
        oriented(points, np.stack([np.full(m, centre), sq1 + j, sq1 + (j + 1) % m], -1),
                lambda c: np.tile([0, 0, -1.0], (len(c), 1))),  # bottom
    ])
    floor_pts = np.vstack([_ring(floor_chords, radius, -depth, phase=0.1), [[0.0, 0.0, -depth]]])
    floor_pts = floor_pts.astype(np.float32).astype(np.float64)
    k = np.arange(floor_chords)
    floor = oriented(floor_pts, np.stack([np.full(floor_chords, floor_chords), k, (k + 1) % floor_chords], -1),
                    lambda c: np.tile([0, 0, 1.0], (len(c), 1)))
    vertices, faces, _ = assemble([(points, block), (floor_pts, floor)])
    return vertices, faces


def _input_to_output(v: np.ndarray, f: np.ndarray, out_v: np.ndarray, out_f: np.ndarray) -> float:
    """Largest distance from the input's vertices and face centroids to the output, over the diagonal."""
    diag = float(np.linalg.norm(v.max(axis=0) - v.min(axis=0)))
    points = np.vstack([v, v[f].mean(axis=1)])
    return float(point_surface_distance(points, out_v, out_f).max()) / diag


def test_pocket_floor_rim_is_kept_where_the_wall_is_coarser():
    v, f = pocket_block()
    out = repair_arrays(v, f, InputReport(format="test"), params=RepairParams())
    check = out.report.verification
    assert out.report.status == "repaired"
    assert check.watertight and check.manifold3d_ok and check.shells == 1
    # main cut the floor back to the wall's chords: their sagitta, 0.19 (3.2e-3 of the diagonal)
    assert _input_to_output(v, f, out.vertices, out.faces) < 1e-4
    volume = 40.0 * 40.0 * 20.0 - np.pi * 10.0**2 * 8.0
    assert abs(check.volume - volume) < 0.01 * volume
    assert [r.kind for r in out.report.removed].count("fold_vertices_lifted") == 1


def test_cylinder_whose_side_is_coarser_than_its_caps_is_one_shell():
    v, f = split_cylinder(30.0, 20.0, sides=((11, 3), (13, 2)), caps=(61, 40))
    out = repair_arrays(v, f, InputReport(format="test"), params=RepairParams())
    check = out.report.verification
    # main: 232 shells, the folds over the caps kept as flat shells
    assert check.watertight and check.manifold3d_ok and check.shells == 1
    assert _input_to_output(v, f, out.vertices, out.faces) < 1e-4
    assert _input_to_output(out.vertices, out.faces, v, f) < 1e-3


def _fold_over_disk() -> tuple[np.ndarray, np.ndarray, int]:
    """A fan disk in z = 0 facing -z (12 chords on a circle of radius 10), a wall triangle on the
    chord between two points of the circle 60° apart going down to z = -5, and the stitch of that
    chord to the disk's point between them: folded over the disk. Input faces first."""
    disk = np.vstack([_ring(12, 10.0, 0.0), [[0.0, 0.0, 0.0]]])
    wall = np.vstack([_ring(6, 10.0, 0.0, phase=0.0)[:2], [[9.0, 3.0, -5.0]]])  # angles 0 and 60°
    k = np.arange(12)
    fan = np.stack([np.full(12, 12), (k + 1) % 12, k], -1)  # clockwise seen from +z: facing -z
    v = np.vstack([disk, wall])
    a0, a1, c = 13, 14, 15
    f = np.vstack([fan, [[a0, a1, c]], [[a1, a0, 1]]])  # the stitch: chord (a0, a1), apex at 30°
    return v, f.astype(np.int64), len(fan) + 1


def test_lift_moves_only_the_folds_off_plane_corners_by_lift():
    v, f, n_input = _fold_over_disk()
    tri = v[f[n_input]]
    assert np.cross(tri[1] - tri[0], tri[2] - tri[0])[2] > 0  # folded: the disk faces -z
    out = lift_folds(v, f, n_input)
    diag = float(np.linalg.norm(v.max(axis=0) - v.min(axis=0)))
    moved = np.flatnonzero(np.any(out.vertices != v, axis=1))
    assert sorted(moved.tolist()) == [13, 14]  # the wall's chord, not the disk's point on the circle
    step = out.vertices[moved] - v[moved]
    assert np.allclose(step, [0.0, 0.0, -LIFT * diag])  # down, to the wall's side
    assert out.folds == 1


def test_lift_leaves_fills_that_double_back_on_themselves():
    v, f, n_input = _fold_over_disk()
    doubled = np.vstack([f, [[13, 14, 1]]])  # the fold's twin, facing the other way
    out = lift_folds(v, doubled, n_input)
    assert np.array_equal(out.vertices, v)
