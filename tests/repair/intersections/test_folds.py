"""Folds of one shell, the class the stitched CAD cracks leave (issue 10): layers of the shell lying
on each other (a strip folded back onto a face, a fin), and a shell crossing itself into a pocket
touching the rest along the crossing edge. Prisms over a polygon in the (x, z) plane whose outline
doubles back along itself or crosses itself; the result must be closed, outward, accepted by
manifold3d, free of crossing faces (an independent test), with the union's volume."""

from __future__ import annotations

import numpy as np
import pytest

from tests.repair.intersections.helpers import Mesh, assert_solid, crossing_face_pairs, hausdorff, volume
from tests.repair.intersections.shapes import box, moved, rotation
from worker.repair.intersections import resolve_intersections
from worker.repair.intersections.slivers import SLIVER_VOLUME


def prism(outline: list[tuple[float, float]], cap: list[tuple[int, int, int]], depth: float = 1.0) -> Mesh:
    """The outline (k points (x, z), a closed walk) swept along y over [0, depth]; cap: triangles of
    the outline's points closing both ends (zero-area ones where the outline doubles back)."""
    p = np.asarray(outline, np.float64)
    k = len(p)
    v = np.vstack([np.column_stack([p[:, 0], np.zeros(k), p[:, 1]]),
                   np.column_stack([p[:, 0], np.full(k, depth), p[:, 1]])])
    sides = [(i, (i + 1) % k, k + (i + 1) % k) for i in range(k)] + [(i, k + (i + 1) % k, k + i) for i in range(k)]
    c = np.asarray(cap, np.int64)
    # the far cap runs against the sides' far edges: the walk's edge i -> i+1 at y = depth is k+i+1 -> k+i
    walk = {(k + (i + 1) % k, k + i) for i in range(k)}
    far = c + k
    if any((int(t[j]), int(t[(j + 1) % 3])) in walk for t in far for j in range(3)):
        far = far[:, ::-1]
    near = far[:, ::-1] - k
    f = np.vstack([np.asarray(sides, np.int64), near, far])
    if volume(v, f) < 0:
        f = f[:, ::-1]
    return v, f


def tilted(mesh: Mesh) -> Mesh:
    """Off the axes, so that the layers are coplanar to round-off only."""
    return moved(mesh, rot=rotation(np.array([1.0, 2.0, 3.0]), 17.0), shift=(0.3, -0.2, 0.1), centre=np.zeros(3))


def assert_union(mesh: Mesh, want_volume: float, want: Mesh | None = None) -> None:
    r = resolve_intersections(*mesh)
    assert r.report.closed, r.report.note
    assert_solid(r.vertices, r.faces)
    assert crossing_face_pairs(r.vertices, r.faces) == 0
    assert r.report.shells_out == 1
    assert abs(volume(r.vertices, r.faces) - want_volume) < 1e-9
    if want is not None:
        assert hausdorff((r.vertices, r.faces), want) < 1e-9


# the top of a unit square walked right to left, back over [0.3, 0.6], and on again: three layers
Z_FOLD = [(0, 0), (1, 0), (1, 1), (0.3, 1), (0.6, 1), (0, 1)]
Z_FOLD_CAP = [(0, 1, 2), (0, 2, 3), (3, 4, 5), (0, 3, 5)]
# a fin over [0.3, 0.6] on the top of a notched square: two layers, outside on both sides
FIN = [(0, 0), (1, 0), (1, 0.5), (0.3, 0.5), (0.3, 1), (0.6, 1), (0, 1)]
FIN_CAP = [(0, 1, 2), (0, 2, 3), (0, 3, 4), (4, 5, 6), (0, 4, 6)]


@pytest.mark.parametrize("place", [lambda m: m, tilted], ids=["axes", "tilted"])
def test_three_layers_of_one_shell_keep_one(place) -> None:
    """A strip folded back onto the face it lies on and forward again: the face is kept once."""
    assert_union(place(prism(Z_FOLD, Z_FOLD_CAP)), 1.0, place(box()))


@pytest.mark.parametrize("place", [lambda m: m, tilted], ids=["axes", "tilted"])
def test_fin_of_two_layers_is_dropped(place) -> None:
    """Two layers of one shell wound oppositely with nothing inside on either side bound no solid."""
    assert_union(place(prism(FIN, FIN_CAP)), 0.5 + 0.3 * 0.5)


def test_fin_on_a_face_of_the_box_keeps_the_face() -> None:
    """A fill lying on a face: the face under a fin of two triangles attached along one of its
    edges (three layers there; that edge has four faces)."""
    v, f = box()
    top = np.flatnonzero(np.all(np.isclose(v[f][:, :, 2], 1.0), axis=1))[0]
    a, b, _ = f[top]
    inside = v[f[top]].mean(axis=0)
    v2 = np.vstack([v, inside])
    d = len(v)
    f2 = np.vstack([f, [[a, b, d], [b, a, d]]])
    r = resolve_intersections(v2, f2)
    assert r.report.closed, r.report.note
    assert_solid(r.vertices, r.faces)
    assert abs(volume(r.vertices, r.faces) - 1.0) < 1e-9


@pytest.mark.parametrize("height", [3e-6, 1e-5, 1e-3])
def test_shell_crossing_itself_into_a_pocket(height: float) -> None:
    """The top edge crosses itself into a loop wound -1 above the square (an X at the crossing
    line, four faces of one shell there): the pocket is solid by the nonzero rule and stays joined
    to the rest through the crossing line, one closed solid of the input's genus (no tunnel); a
    pocket of no volume (a sliver) is dropped."""
    top = [(1, 1), (0.4, 1 + height), (0.6, 1 + height), (0, 1)]
    outline = [(0, 0), (1, 0), *top]
    cap = [(0, 1, 2), (0, 2, 5), (2, 3, 4), (2, 4, 5)]
    r = resolve_intersections(*prism(outline, cap))
    assert r.report.closed, r.report.note
    assert_solid(r.vertices, r.faces)
    assert crossing_face_pairs(r.vertices, r.faces) == 0
    assert r.report.shells_out == 1
    assert euler_characteristic(r.faces) == 2
    # the square, the triangle (1,1), X, (0,1) under the crossing X at x = 0.5, and the pocket
    # X, (0.4, 1 + height), (0.6, 1 + height)
    x_lift = height * (0.5 / 0.6)
    main, pocket = 1 + 0.5 * x_lift, 0.5 * 0.2 * (height - x_lift)
    want = main + (pocket if pocket >= SLIVER_VOLUME * main else 0.0)
    assert abs(volume(r.vertices, r.faces) - want) < 1e-12


def euler_characteristic(f: np.ndarray) -> int:
    e = np.unique(np.sort(np.stack([f, np.roll(f, -1, axis=1)], axis=2).reshape(-1, 2), axis=1), axis=0)
    return len(np.unique(f)) - len(e) + len(f)
