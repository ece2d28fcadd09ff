"""Shells of no volume that a resolve leaves beside the body (a crack's fold pinched off where it
touches it) are dropped; input surface that bounds something, or lies far from nothing, is kept."""

from __future__ import annotations

import numpy as np

from tests import meshes
from worker.repair.intersections.slivers import SLIVER_THICKNESS, drop_open_slivers, drop_slivers, genus


def _tetra(base: np.ndarray, apex: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    v = np.vstack([base, apex])
    f = np.array([[0, 2, 1], [0, 1, 3], [1, 2, 3], [2, 0, 3]])
    if np.linalg.det(v[1:] - v[0]) < 0:
        f = f[:, ::-1]
    return v, f


def _with_cube(*shells: tuple[np.ndarray, np.ndarray]) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    vs, fs, label = [meshes.cube(10.0)[0]], [meshes.cube(10.0)[1]], [np.zeros(12, np.int64)]
    offset = 8
    for k, (v, f) in enumerate(shells, start=1):
        vs.append(v)
        fs.append(f + offset)
        label.append(np.full(len(f), k, np.int64))
        offset += len(v)
    return np.vstack(vs), np.concatenate(fs), np.concatenate(label)


def _dropped(vertices, faces, shell, cut=()) -> tuple[int, np.ndarray]:
    source = np.arange(len(faces))
    out = drop_slivers(vertices, faces, source, np.zeros(len(faces), bool), int(shell.max()) + 1, shell,
                        np.asarray(cut, np.int64))
    return out[-1], out[2]


def test_flat_pocket_of_whole_faces_is_dropped_a_thick_one_kept():
    base = np.array([[11.0, 0, 0], [13.0, 0, 0], [11.0, 2.0, 0]])
    diag = np.linalg.norm([13.0, 10.0, 10.0])
    flat = _tetra(base, np.array([11.5, 0.5, 0.01 * SLIVER_THICKNESS * diag]))  # a surface and its reverse
    thick = _tetra(base / 20 + (10.5, 0, 0), np.array([10.55, 0.02, 0.06]))  # 2e-8 of the cube, not flat
    v, f, shell = _with_cube(flat, thick)
    n, source = _dropped(v, f, shell)
    assert n == 1
    assert set(np.unique(shell[source])) == {0, 2}  # the cube and the small solid tetrahedron stay
    # the same small solid made of cut pieces only is a pocket of the cut: dropped as before
    n, source = _dropped(v, f, shell, cut=np.flatnonzero(shell == 2))
    assert n == 2 and set(np.unique(shell[source])) == {0}


def test_fin_with_no_area_is_dropped_a_fin_of_two_faces_kept():
    line = np.array([[11.0, 0, 0], [12.0, 0, 0], [13.0, 0, 0]])
    fin_v = np.array([[11.0, 0, 0], [13.0, 0, 0], [12.0, 1.0, 0]])
    two = np.array([[0, 1, 2], [0, 2, 1]])
    v, f, shell = _with_cube((line, two), (fin_v, two))
    n, source = _dropped(v, f, shell)
    assert n == 1 and set(np.unique(shell[source])) == {0, 2}


def test_nothing_dropped_when_every_shell_is_a_sliver():
    base = np.array([[0.0, 0, 0], [2.0, 0, 0], [0.0, 2.0, 0]])
    v, f = _tetra(base, np.array([0.5, 0.5, 1e-9]))
    n, _ = _dropped(v, f, np.zeros(4, np.int64))
    assert n == 0


def test_open_halves_of_a_flat_pocket_that_close_when_welded_are_dropped():
    # a flat double pyramid whose two sides have their own copies of the rim points (as a split at a
    # pinch leaves them): each side is open, the two together close into a pocket of no volume
    rim = np.array([[11.0, 0, 0], [13.0, 0, 0], [13.0, 2.0, 0], [11.0, 2.0, 0]])
    up, down = np.array([12.0, 1.0, 1e-6]), np.array([12.0, 1.0, -1e-6])
    top_v = np.vstack([rim, up])
    top_f = np.array([[0, 1, 4], [1, 2, 4], [2, 3, 4], [3, 0, 4]])
    bottom_v = np.vstack([rim, down])
    bottom_f = top_f[:, ::-1]
    v, f, _ = _with_cube((top_v, top_f), (bottom_v, bottom_f))
    source = np.arange(len(f))
    out_v, out_f, out_source, _, n = drop_open_slivers(v, f, source, np.zeros(len(f), bool), np.zeros(0, np.int64), 0)
    assert n == 1 and len(out_f) == 12 and np.array_equal(out_source, np.arange(12))
    assert len(out_v) == 8
    # what is left may not have more handles than the input had
    out = drop_open_slivers(v, f, source, np.zeros(len(f), bool), np.zeros(0, np.int64), -1)
    assert out[-1] == 0 and len(out[1]) == len(f)
    # one side alone does not close: nothing is dropped, the result stays open for the caller to refuse
    v, f, _ = _with_cube((top_v, top_f))
    out = drop_open_slivers(v, f, np.arange(len(f)), np.zeros(len(f), bool), np.zeros(0, np.int64), 0)
    assert out[-1] == 0 and len(out[1]) == len(f)


def test_open_pocket_with_volume_is_kept():
    rim = np.array([[11.0, 0, 0], [13.0, 0, 0], [13.0, 2.0, 0], [11.0, 2.0, 0]])
    top_f = np.array([[0, 1, 4], [1, 2, 4], [2, 3, 4], [3, 0, 4]])
    v, f, _ = _with_cube((np.vstack([rim, [12.0, 1.0, 1.0]]), top_f), (np.vstack([rim, [12.0, 1.0, -1.0]]), top_f[:, ::-1]))
    out = drop_open_slivers(v, f, np.arange(len(f)), np.zeros(len(f), bool), np.zeros(0, np.int64), 0)
    assert out[-1] == 0


def test_genus_of_shells():
    v, f = meshes.cube(10.0)
    assert genus(f, len(v)) == 0
    # a square torus: a 3 x 3 block of cubes' boundary without the middle one's column
    n = 4
    grid = np.arange(n * n * 2).reshape(2, n, n)
    quads = []
    for i in range(n - 1):
        for j in range(n - 1):
            if (i, j) != (1, 1):
                quads.append([grid[0, i, j], grid[0, i, j + 1], grid[0, i + 1, j + 1], grid[0, i + 1, j]])
                quads.append([grid[1, i, j], grid[1, i + 1, j], grid[1, i + 1, j + 1], grid[1, i, j + 1]])
    ring = [(0, 0), (0, 1), (0, 2), (0, 3), (1, 3), (2, 3), (3, 3), (3, 2), (3, 1), (3, 0), (2, 0), (1, 0)]
    hole = [(1, 1), (2, 1), (2, 2), (1, 2)]
    for loop in (ring, hole):
        for (a, b), (c, d) in zip(loop, loop[1:] + loop[:1], strict=True):
            quads.append([grid[0, a, b], grid[1, a, b], grid[1, c, d], grid[0, c, d]])
    tris = np.array([[q[0], q[1], q[2]] for q in quads] + [[q[0], q[2], q[3]] for q in quads])
    assert genus(tris, 2 * n * n) == 1
