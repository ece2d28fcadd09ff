"""Border loops (§4): the formal sum of the oriented facets, chained into simple cycles."""

from __future__ import annotations

import os
import time

import numpy as np
import pytest
import trimesh
from hypothesis import given, settings
from hypothesis import strategies as st

from worker.repair.topology.adjacency import edge_face_adjacency, face_edges
from worker.repair.topology.borders import find_border_loops
from worker.repair.topology.nonmanifold import split_nonmanifold
from worker.repair.topology.orient import orient_faces

from .test_orient import reverse
from .test_topology import box

# (origin, u, v) of the six unit-cube sides; u × v is the outward normal
CUBE_SIDES = [
    ((0, 0, 0), (0, 1, 0), (1, 0, 0)),
    ((0, 0, 1), (1, 0, 0), (0, 1, 0)),
    ((0, 0, 0), (1, 0, 0), (0, 0, 1)),
    ((0, 1, 0), (0, 0, 1), (1, 0, 0)),
    ((0, 0, 0), (0, 0, 1), (0, 1, 0)),
    ((1, 0, 0), (0, 1, 0), (0, 0, 1)),
]


def grid(nu: int, nv: int) -> tuple[np.ndarray, np.ndarray]:
    """(nu+1)(nv+1) points of [0,1]² (row-major in u) and 2·nu·nv faces counter-clockwise."""
    a, b = np.meshgrid(np.linspace(0, 1, nu + 1), np.linspace(0, 1, nv + 1), indexing="ij")
    idx = np.arange((nu + 1) * (nv + 1)).reshape(nu + 1, nv + 1)
    p00, p10, p01, p11 = idx[:-1, :-1].ravel(), idx[1:, :-1].ravel(), idx[:-1, 1:].ravel(), idx[1:, 1:].ravel()
    f = np.vstack([np.column_stack([p00, p10, p11]), np.column_stack([p00, p11, p01])])
    return np.column_stack([a.ravel(), b.ravel()]), f.astype(np.int64)


def tessellated_cube(n: int = 4) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Each side of the unit cube its own n×n grid, no vertex shared: vertices, faces, side normals (6,3)."""
    verts, faces, normals = [], [], []
    for origin, u, v in CUBE_SIDES:
        uv, f = grid(n, n)
        pts = np.asarray(origin, float) + uv[:, :1] * np.asarray(u, float) + uv[:, 1:] * np.asarray(v, float)
        faces.append(f + sum(len(p) for p in verts))
        verts.append(pts)
        normals.append(np.cross(u, v))
    return np.vstack(verts), np.vstack(faces), np.array(normals, float)


def vector_area(points: np.ndarray) -> np.ndarray:
    return 0.5 * np.cross(points, np.roll(points, -1, axis=0)).sum(axis=0)


def assert_loops_follow_faces(faces: np.ndarray, bl) -> None:
    """Every loop edge a→b is a directed border edge of the face said to own it; all border edges used."""
    assert len(bl.loops) == len(bl.loop_edges) == len(bl.loop_component)
    used = []
    for loop, owners in zip(bl.loops, bl.loop_edges, strict=True):
        assert loop.dtype == np.int64 and len(loop) >= 3
        assert len(np.unique(loop)) == len(loop)  # simple
        assert loop[0] == loop.min()  # canonical start
        nxt = np.roll(loop, -1)
        for a, b, fc in zip(loop, nxt, owners, strict=True):
            e = face_edges(faces[fc : fc + 1])
            assert np.any((e[:, 0] == a) & (e[:, 1] == b))
        used += list(zip(loop.tolist(), nxt.tolist(), strict=True))
    adj = edge_face_adjacency(faces)
    border = face_edges(faces)[adj.halfedge_count == 1]
    if bl.n_open == 0:
        assert sorted(used) == sorted(map(tuple, border.tolist()))


def test_find_border_loops_closed_icosphere_through_all_stages_unchanged():
    s = trimesh.creation.icosphere(subdivisions=3)
    v, f = np.asarray(s.vertices), np.asarray(s.faces, dtype=np.int64)
    sp = split_nonmanifold(v, f)
    o = orient_faces(sp.faces)
    bl = find_border_loops(o.faces, o.component)
    assert sp.faces is f and o.faces is f
    assert bl.loops == () and bl.n_split == 0 and bl.n_open == 0 and len(bl.loop_component) == 0


def test_find_border_loops_cube_missing_one_side():
    v, f = box()
    top = np.flatnonzero(np.all(v[f][:, :, 2] == 1.0, axis=1))
    assert len(top) == 2
    f = np.delete(f, top, axis=0)
    o = orient_faces(f)
    bl = find_border_loops(o.faces, o.component)
    assert len(bl.loops) == 1 and len(bl.loops[0]) == 4
    assert (bl.n_split, bl.n_open) == (0, 0)
    assert_loops_follow_faces(o.faces, bl)
    # the surface runs around its hole clockwise seen from outside (+z)
    np.testing.assert_allclose(vector_area(v[bl.loops[0]]), [0, 0, -1.0], atol=1e-12)
    np.testing.assert_array_equal(bl.loop_component, [0])


def test_find_border_loops_separately_tessellated_cube_sides():
    n = 4
    v, f, normals = tessellated_cube(n)
    o = orient_faces(f)
    assert o.n_components == 6 and not o.flipped.any()
    bl = find_border_loops(o.faces, o.component)
    assert len(bl.loops) == 6 and (bl.n_split, bl.n_open) == (0, 0)
    assert sorted(bl.loop_component.tolist()) == list(range(6))
    assert_loops_follow_faces(o.faces, bl)
    for loop, c in zip(bl.loops, bl.loop_component, strict=True):
        assert len(loop) == 4 * n
        # counter-clockwise around the outward normal: the way the side's faces run
        np.testing.assert_allclose(vector_area(v[loop]), normals[c], atol=1e-12)


def test_find_border_loops_direction_follows_flipped_component():
    v, f, normals = tessellated_cube(3)
    side = np.arange(len(f)) // 18
    bl = find_border_loops(reverse(f, side == 2), side)
    for loop, c in zip(bl.loops, bl.loop_component, strict=True):
        sign = -1.0 if c == 2 else 1.0
        np.testing.assert_allclose(vector_area(v[loop]), sign * normals[c], atol=1e-12)


def test_find_border_loops_bowtie_before_and_after_split():
    v = np.array([[0, 0, 0], [1, 0, 0], [1, 1, 0], [-1, 0, 0], [-1, -1, 0]], dtype=np.float64)
    f = np.array([[0, 1, 2], [0, 3, 4]])
    bl = find_border_loops(f, np.array([0, 1]))
    assert [loop.tolist() for loop in bl.loops] == [[0, 1, 2], [0, 3, 4]]
    assert bl.n_split == 0 and bl.loop_component.tolist() == [0, 1]
    sp = split_nonmanifold(v, f)
    assert sp.nonmanifold_vertices == 1
    bl = find_border_loops(sp.faces, np.array([0, 1]))
    assert [loop.tolist() for loop in bl.loops] == [[0, 1, 2], [3, 4, 5]]
    assert_loops_follow_faces(sp.faces, bl)


def test_find_border_loops_pinch_pairs_edges_within_each_fan():
    # two fans of two faces at vertex 0, listed so that pairing by face order would cross them
    a1, a2, a3, b1, b2, b3 = 1, 2, 3, 4, 5, 6
    f = np.array([[0, a1, a2], [0, b1, b2], [0, b2, b3], [0, a2, a3]])
    bl = find_border_loops(f, np.array([0, 1, 1, 0]))
    assert [loop.tolist() for loop in bl.loops] == [[0, a1, a2, a3], [0, b1, b2, b3]]
    assert bl.n_split == 0  # each fan's incoming edge continued by its own outgoing edge
    np.testing.assert_array_equal(bl.loop_edges[0], [0, 0, 3, 3])
    np.testing.assert_array_equal(bl.loop_component, [0, 1])
    assert_loops_follow_faces(f, bl)


def pinched_disk() -> tuple[np.ndarray, np.ndarray, int]:
    """A 4×4 grid whose left-middle and right-middle border vertices are one vertex."""
    uv, f = grid(4, 4)
    v = np.column_stack([uv, np.zeros(len(uv))])
    left, right = 0 * 5 + 2, 4 * 5 + 2
    f = np.where(f == right, left, f)
    return v, f, left


def test_find_border_loops_breaks_non_simple_cycle_at_pinch():
    v, f, pinch = pinched_disk()
    bl = find_border_loops(f, np.zeros(len(f), np.int64))
    assert bl.n_split == 1 and len(bl.loops) == 2
    assert [len(loop) for loop in bl.loops] == [8, 8]
    assert all(pinch in loop for loop in bl.loops)
    assert_loops_follow_faces(f, bl)

    sp = split_nonmanifold(v, f)
    assert sp.nonmanifold_vertices == 1
    bl = find_border_loops(sp.faces, np.zeros(len(f), np.int64))
    assert len(bl.loops) == 1 and len(bl.loops[0]) == 16 and bl.n_split == 0
    assert_loops_follow_faces(sp.faces, bl)


def test_find_border_loops_three_faces_on_an_edge():
    v = np.array([[0, 0, 0], [1, 0, 0], [0.5, 1, 0], [0.5, -1, 0], [0.5, 0, 1]], dtype=np.float64)
    f = np.array([[0, 1, 2], [1, 0, 3], [0, 1, 4]])
    # unsplit: the six single-face edges do not balance at the shared edge's ends
    bl = find_border_loops(f, np.arange(3))
    assert bl.n_open == 1
    assert [len(loop) for loop in bl.loops] == [4]
    assert_loops_follow_faces(f, bl)
    sp = split_nonmanifold(v, f)
    o = orient_faces(sp.faces)
    bl = find_border_loops(o.faces, o.component)
    assert [len(loop) for loop in bl.loops] == [3, 3, 3] and bl.n_open == 0
    assert sorted(bl.loop_component.tolist()) == [0, 1, 2]
    assert_loops_follow_faces(o.faces, bl)


def test_find_border_loops_mobius_border_does_not_close_directed():
    from .test_orient import mobius_strip

    _, f = mobius_strip(12)
    o = orient_faces(f)
    assert o.non_orientable.all()
    bl = find_border_loops(o.faces, o.component)
    assert_loops_follow_faces(o.faces, bl)
    # 24 border edges; at the inconsistent edge two of them meet head to head
    assert sum(len(loop) for loop in bl.loops) < 24 and bl.n_open >= 1


def holey_tessellated_cube(rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    v, f, _ = tessellated_cube(4)
    keep = rng.random(len(f)) > 0.25
    keep[0] = True
    return v, f[keep]


@settings(max_examples=40, deadline=None)
@given(seed=st.integers(0, 2**32 - 1))
def test_topology_stages_metamorphic_permutation_and_rotation(seed):
    rng = np.random.default_rng(seed)
    v, f = holey_tessellated_cube(rng)
    f = reverse(f, rng.random(len(f)) < 0.3)
    perm = rng.permutation(len(f))
    rot = rng.integers(0, 3, len(f))
    g = np.take_along_axis(f[perm], (np.arange(3)[None, :] + rot[:, None]) % 3, axis=1)

    results = []
    for faces in (f, g):
        sp = split_nonmanifold(v, faces)
        o = orient_faces(sp.faces)
        bl = find_border_loops(o.faces, o.component)
        assert_loops_follow_faces(o.faces, bl)
        assert bl.n_open == 0 and not o.non_orientable.any()
        results.append((sp, o, bl))
    (sa, oa, ba), (sb, ob, bb) = results
    assert (sa.nonmanifold_vertices, sa.nonmanifold_edges) == (sb.nonmanifold_vertices, sb.nonmanifold_edges)
    assert len(ba.loops) == len(bb.loops)
    assert sorted(map(len, ba.loops)) == sorted(map(len, bb.loops))
    assert ba.n_split == bb.n_split
    flip_b = np.empty(len(f), bool)
    flip_b[perm] = ob.flipped
    for c in range(oa.n_components):
        on = oa.component == c
        assert np.all(flip_b[on] == oa.flipped[on]) or np.all(flip_b[on] != oa.flipped[on])


timing = pytest.mark.skipif(not os.environ.get("PRINTPREP_TIMING"), reason="set PRINTPREP_TIMING=1 to time large meshes")


@pytest.mark.slow
@timing
def test_find_border_loops_100k_border_edges_timing():
    n = 500
    _, f = grid(n, n)
    cell = np.tile(np.arange(n * n), 2)
    i, j = cell // n, cell % n
    holes_at = (i % 3 == 1) & (j % 3 == 1) & (i < n - 1) & (j < n - 1)  # isolated, inside
    f = f[~holes_at]
    comp = np.zeros(len(f), np.int64)
    c0 = time.process_time()
    bl = find_border_loops(f, comp)
    assert time.process_time() - c0 < 0.5
    holes = len(range(1, n - 1, 3)) ** 2
    assert len(bl.loops) == holes + 1
    assert sum(map(len, bl.loops)) == 4 * holes + 4 * n >= 100_000


@pytest.mark.slow
@timing
def test_find_border_loops_million_faces_closed_timing():
    from .test_topology import torus_grid

    _, f = torus_grid(1000, 500)
    c0 = time.process_time()
    bl = find_border_loops(f, np.zeros(len(f), np.int64))
    assert time.process_time() - c0 < 1.0
    assert bl.loops == ()
