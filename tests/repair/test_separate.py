from pathlib import Path

import numpy as np
import trimesh

from tests.repair.crossings import crossing_pairs
from worker.repair.finish.separate import _coincident, _into_fan, separate_coincident_vertices

FIXTURES = Path(__file__).parent / "fixtures"


def _two_cubes_sharing_an_edge():
    a = trimesh.creation.box((1, 1, 1))
    b = trimesh.creation.box((1, 1, 1))
    b.apply_translation([1, 1, 0])  # touches a along the vertical edge x = y = 0.5
    v = np.vstack([a.vertices, b.vertices])
    f = np.vstack([a.faces, b.faces + len(a.vertices)]).astype(np.int64)
    return v, f


def test_separate_coincident_vertices_pushes_one_copy_into_its_own_cube():
    v, f = _two_cubes_sharing_an_edge()
    r = separate_coincident_vertices(v, f)
    assert r.moved == 2  # two shared corners, one copy of each moved, the other where it was
    f32 = r.vertices.astype(np.float32)
    assert len(np.unique(f32, axis=0)) == len(v)  # no two vertices coincide in float32 any more
    moved = np.flatnonzero(np.any(r.vertices != v, axis=1))
    shift = np.linalg.norm(r.vertices[moved] - v[moved], axis=1)
    assert np.allclose(shift, r.distance)
    # copies of cube a move towards a's centre, copies of b towards b's
    centre = np.where(moved[:, None] < 8, [[0, 0, 0]], [[1, 1, 0]])
    assert np.all(np.linalg.norm(r.vertices[moved] - centre, axis=1) < np.linalg.norm(v[moved] - centre, axis=1))


def test_separate_coincident_vertices_leaves_clean_mesh_alone():
    m = trimesh.creation.icosphere()
    r = separate_coincident_vertices(np.asarray(m.vertices), np.asarray(m.faces, dtype=np.int64))
    assert r.moved == 0
    assert np.array_equal(r.vertices, m.vertices)


def test_float32_distinct_means_the_float32_weld_merges_nothing():
    from worker.repair.finish.verify import to_float32, to_float32_welded

    v, f = _two_cubes_sharing_an_edge()
    for mesh in [(v, f), (np.vstack([v, [[5.0, 5, 5]]]), f)]:  # the second has an unused vertex
        r = separate_coincident_vertices(*mesh)
        welded_v, welded_f = to_float32_welded(r.vertices, mesh[1])
        same = len(welded_v) == len(r.vertices) and np.array_equal(welded_v, to_float32(r.vertices))
        assert r.float32_distinct == (same and np.array_equal(welded_f, mesh[1]))
    assert separate_coincident_vertices(v, f).float32_distinct
    assert not separate_coincident_vertices(np.vstack([v, [[5.0, 5, 5]]]), f).float32_distinct


def test_copies_of_interleaved_fans_part_without_crossing():
    """Two pieces of a surface touching at a point, their fans interleaved (38 faces around such a
    point of a scanned bunny after the union): pushing both copies into their fans makes faces
    cross; one copy moving parts them cleanly."""
    fixture = np.load(FIXTURES / "touching_fans.npz")
    v, f = fixture["vertices"], fixture["faces"]
    assert len(crossing_pairs(v, f)) == 0
    r = separate_coincident_vertices(v, f)
    assert r.moved == 1
    assert len(np.unique(r.vertices.astype(np.float32), axis=0)) == len(v)
    assert len(crossing_pairs(r.vertices, f)) == 0
    both = v.copy()
    copies, _ = _coincident(v, np.arange(len(v)))
    both[copies] += r.distance * _into_fan(v, f, copies)
    assert len(crossing_pairs(both, f)) > 0  # what pushing every copy did


def test_copy_at_a_reflex_corner_moves_into_its_solid_not_through_the_solid_it_touches():
    """An L-shaped block and a tetrahedron in its notch touching it at the notch's top corner p: the
    centroid of the L's faces around p lies along the notch's wall, towards the tetrahedron, so the
    L's copy pushed there crosses it (4 crossing pairs on main, at any push length). It moves into the
    L along its inward normal instead: no crossing, the copies distinct in float32."""
    from tests.repair.intersections.helpers import reference
    from tests.repair.intersections.shapes import box, join, tetrahedron

    block = reference([box((0, 0, 0), (2, 1, 1)), box((0, 1, 0), (1, 2, 1))], "union")
    tip = tetrahedron(np.array([[1, 1, 1], [1.8, 1.4, 1.1], [1.7, 1.8, 1.0], [1.1, 1.1, 0.7]], float))
    v, f = join(tip, block)
    v = v * 30 + 100  # float32 steps of 7.6e-6 at these coordinates: the push is 32 of them
    assert len(crossing_pairs(v, f)) == 0
    r = separate_coincident_vertices(v, f, uncross=True)
    assert r.moved == 1 and r.float32_distinct and r.crossings_left == 0
    assert len(crossing_pairs(r.vertices, f)) == 0
    assert len(crossing_pairs(r.vertices.astype(np.float32).astype(np.float64), f)) == 0
    moved = np.flatnonzero(np.any(r.vertices != v, axis=1))
    assert moved.tolist() == [4 + int(np.flatnonzero((block[0] == 1).all(axis=1))[0])]  # the block's copy
    q = (r.vertices[moved[0]] - 100) / 30
    assert q[2] < 1 and (q[0] < 1 or q[1] < 1)  # inside the block, below its top, off the notch
    assert np.linalg.norm(r.vertices[moved[0]] - v[moved[0]]) <= r.distance * (1 + 1e-12)


def test_pushes_that_cross_whichever_way_is_tried_are_counted_not_hidden():
    """62 faces around a hole's rim of a plate whose union closed (an unseen plate_holes case): the plate,
    its hole fill and a stitch meet 0.02-0.25 degrees apart, so the split vertices' copies cross a layer
    whichever way they are pushed. The push stays (the copies must stay float32-distinct) and the pairs it
    left crossing are counted for the report."""
    fixture = np.load(FIXTURES / "pushed_layers.npz")
    v, f = fixture["vertices"], fixture["faces"]
    assert len(crossing_pairs(v, f)) == 0
    r = separate_coincident_vertices(v, f, uncross=True)
    assert r.moved > 0 and len(np.unique(r.vertices.astype(np.float32), axis=0)) == len(v)
    crossing = len(crossing_pairs(r.vertices, f))
    assert 0 < r.crossings_left <= crossing  # touching pairs are not counted by the stage
    assert separate_coincident_vertices(v, f).crossings_left == 0  # not checked without uncross
