"""Classification by propagation across edges: the chained winding numbers equal a query at every
patch, and overlapping solids sharing planes are classified with one query per connected group."""

from __future__ import annotations

import numpy as np
import pytest

from tests.repair.intersections.helpers import (
    Mesh,
    assert_matches,
    assert_solid,
    crossing_face_pairs,
    reference,
)
from tests.repair.intersections.shapes import (
    box,
    eight_cubes,
    five_tetrahedra,
    join,
    moved,
    rotation,
    uv_sphere,
)
from worker.repair.intersections import arrangement, classify, engine
from worker.repair.intersections.budget import WorkBudget


def grid_box(lo: tuple[float, float, float], hi: tuple[float, float, float], n: int) -> Mesh:
    """Axis-aligned box with each side split into n x n squares (2n² outward triangles a side)."""
    s = np.linspace(0, 1, n + 1)
    a, b = np.meshgrid(s, s, indexing="ij")
    vs, fs = [], []
    for axis in range(3):
        for side in (0, 1):
            pts = np.zeros(((n + 1) ** 2, 3))
            pts[:, axis] = side
            pts[:, (axis + 1) % 3] = a.ravel()
            pts[:, (axis + 2) % 3] = b.ravel()
            i = np.arange(n)[:, None] * (n + 1) + np.arange(n)[None, :]
            quad = np.stack([i, i + n + 1, i + n + 2, i + 1], axis=-1).reshape(-1, 4)
            tri = np.concatenate([quad[:, [0, 1, 2]], quad[:, [0, 2, 3]]])
            if side == 0:
                tri = tri[:, ::-1]
            fs.append(tri + sum(len(x) for x in vs))
            vs.append(pts)
    v = np.vstack(vs)
    # weld the sides' shared border points
    key, inverse = np.unique(np.round(v, 12), axis=0, return_inverse=True)
    f = inverse.ravel()[np.vstack(fs)]
    lo_, hi_ = np.asarray(lo, float), np.asarray(hi, float)
    return key * (hi_ - lo_) + lo_, f.astype(np.int64)


def overlapping_boxes() -> list[Mesh]:
    """Boxes overlapping along x, y and z and sharing planes (box_overlapping's class)."""
    return [grid_box((0.5 * i, 0.25 * (i % 2), 0), (0.5 * i + 1.0, 0.25 * (i % 2) + 1.0, 1.0 - 0.25 * (i % 3)), 3)
            for i in range(6)]


CASES = {
    "two boxes": lambda: [box(), moved(box(), rotation(np.array([1.0, 2.0, 3.0]), 30), shift=(0.4, 0.3, 0.2))],
    "five tetrahedra": five_tetrahedra,
    "eight cubes twice": lambda: [eight_cubes((0, 0, 0)), eight_cubes((0.5, 0.5, 0.5))],
    "sphere in box": lambda: [box((0, 0, 0), (2, 2, 2)), uv_sphere(0.8, (1.8, 1, 1), 10)],
    "boxes sharing planes": overlapping_boxes,
}


def _query_every_patch(monkeypatch: pytest.MonkeyPatch) -> None:
    real = classify.propagate

    def every(n_patches, rel, excluded, priority):  # type: ignore[no-untyped-def]
        pot, query, root = real(n_patches, rel, excluded, priority)
        return pot, np.ones(n_patches, bool), np.arange(n_patches)

    monkeypatch.setattr(classify, "propagate", every)


@pytest.mark.parametrize("name", sorted(CASES))
def test_classify_patches_chained_equals_queried(monkeypatch: pytest.MonkeyPatch, name: str) -> None:
    meshes = CASES[name]()
    monkeypatch.setattr(classify, "DIRECT_PATCHES", 0)  # chain even the few patches of the small cases
    for bipartite in (False, True):
        parts = meshes if bipartite else [join(*meshes)]
        chained = arrangement.arrange(parts, None, bipartite=bipartite).patches
        with monkeypatch.context() as m:
            _query_every_patch(m)
            queried = arrangement.arrange(parts, None, bipartite=bipartite).patches
        assert np.array_equal(chained.label, queried.label)
        assert np.array_equal(np.round(chained.w_front), np.round(queried.w_front))
        assert np.array_equal(np.round(chained.w_back), np.round(queried.w_back))
        assert np.array_equal(chained.coincident_shell_min, queried.coincident_shell_min)


def test_resolve_boxes_sharing_planes_one_query_per_group(monkeypatch: pytest.MonkeyPatch) -> None:
    meshes = overlapping_boxes()
    asked: list[int] = []
    real = classify.winding_at_points

    def counting(q, *args, **kwargs):  # type: ignore[no-untyped-def]
        asked.append(len(q))
        return real(q, *args, **kwargs)

    monkeypatch.setattr(classify, "winding_at_points", counting)
    v, f = join(*meshes)
    b = WorkBudget(len(f))
    r = engine._resolve(v, f, None, b)
    assert r.report.closed and r.report.patches > 50
    assert sum(asked) <= 2  # one connected group of patches (a second for safety's sake), not one per patch
    assert_solid(r.vertices, r.faces)
    assert_matches((r.vertices, r.faces), reference(meshes, "union"))
    assert crossing_face_pairs(r.vertices, r.faces) == 0


def test_an_edge_of_no_length_relates_nothing_and_divides_by_no_zero():
    """Two patches meeting along an edge whose ends coincide (a cut vertex merged onto its neighbour): the
    frame across it has no direction, so the faces around it are left unrelated, without a 0/0 (a
    RuntimeWarning on prusa_lnl3d_d5_bed's stderr before); the proper edges still relate the patches."""
    from worker.repair.intersections.propagate import edge_relations

    coords = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1], [0, 0, 0]], float)
    # a tetrahedron, one face split at a corner duplicated in place (vertex 4 = vertex 0)
    triangles = np.array([[0, 2, 1], [0, 1, 3], [1, 2, 3], [2, 4, 3], [4, 0, 3], [0, 4, 2]], np.int64)
    label = np.array([0, 0, 0, 1, 0, 1], np.int64)  # the two faces at the zero-length edge 0-4 differ
    zeros = np.zeros(len(triangles), np.int64)
    with np.errstate(all="raise"):
        rel = edge_relations(coords, triangles, label, zeros, zeros, 1, 1e-9)
    assert len(rel.a) > 0 and set(rel.a.tolist()) | set(rel.b.tolist()) <= {0, 1}
