"""Edge adjacency (§4's sort of edges by endpoint ids) and the non-manifold split."""

from __future__ import annotations

import os
import time

import numpy as np
import pytest
import trimesh
from hypothesis import given, settings
from hypothesis import strategies as st

from worker.repair.topology.adjacency import edge_face_adjacency, face_components, face_edges
from worker.repair.topology.nonmanifold import split_nonmanifold


def box(lo=(0.0, 0.0, 0.0), hi=(1.0, 1.0, 1.0)) -> tuple[np.ndarray, np.ndarray]:
    b = trimesh.creation.box(bounds=[lo, hi])
    return np.asarray(b.vertices, dtype=np.float64), np.asarray(b.faces, dtype=np.int64)


def weld(parts: list[tuple[np.ndarray, np.ndarray]]) -> tuple[np.ndarray, np.ndarray]:
    """Concatenate meshes and merge bit-identical vertices."""
    verts, faces, off = [], [], 0
    for v, f in parts:
        verts.append(v)
        faces.append(f + off)
        off += len(v)
    v = np.vstack(verts)
    uniq, inv = np.unique(v, axis=0, return_inverse=True)
    return uniq, inv.reshape(-1)[np.vstack(faces)]


def edge_counts(faces: np.ndarray) -> np.ndarray:
    return edge_face_adjacency(faces).count


def assert_split_identity(v_in, f_in, r) -> None:
    n = len(v_in)
    assert r.faces.shape == f_in.shape
    np.testing.assert_array_equal(r.vertex_origin[:n], np.arange(n))
    np.testing.assert_array_equal(r.vertices, v_in[r.vertex_origin])
    np.testing.assert_array_equal(r.vertices[r.faces], v_in[f_in])
    np.testing.assert_array_equal(r.vertex_origin[r.faces], f_in)


# --- topology helpers -------------------------------------------------------------------


def test_face_edges_face_major_order():
    f = np.array([[0, 1, 2], [2, 1, 3]])
    np.testing.assert_array_equal(
        face_edges(f), [[0, 1], [1, 2], [2, 0], [2, 1], [1, 3], [3, 2]]
    )


def test_edge_face_adjacency_closed_cube_all_manifold_consistent():
    _, f = box()
    adj = edge_face_adjacency(f)
    assert len(adj.edges) == 18
    assert np.all(adj.count == 2)
    assert adj.consistent.all() and len(adj.pairs) == 18
    fe = np.sort(face_edges(f), axis=1)
    np.testing.assert_array_equal(adj.edges[adj.edge_index], fe)
    assert np.all(adj.edges[:, 0] < adj.edges[:, 1])
    np.testing.assert_array_equal(adj.twin[adj.twin], np.arange(36))
    # each twin runs the other way: a→b against b→a
    e = face_edges(f)
    np.testing.assert_array_equal(e[adj.twin], e[:, ::-1])


def test_edge_face_adjacency_detects_inconsistent_pair_and_nonmanifold_edge():
    same_way = np.array([[0, 1, 2], [0, 1, 3]])
    adj = edge_face_adjacency(same_way)
    assert len(adj.pairs) == 1 and not adj.consistent[0]
    np.testing.assert_array_equal(adj.face_pairs, [[0, 1]])

    fan3 = np.array([[0, 1, 2], [1, 0, 3], [0, 1, 4]])
    adj = edge_face_adjacency(fan3)
    assert sorted(adj.count.tolist()) == [1] * 6 + [3]
    assert len(adj.pairs) == 0 and np.all(adj.twin == -1)
    np.testing.assert_array_equal(adj.halfedge_count[[0, 3, 6]], [3, 3, 3])


def test_edge_sort_peak_memory_is_a_few_halfedge_arrays():
    """The edge sort lets each (3m,) array go once used: its peak above what it returns is under four arrays
    of one int64 per half-edge (2.6; on main 6.6: they set the clean 1M repair's peak RSS), and it returns
    the same arrays."""
    import tracemalloc

    from tests import meshes

    v, f = meshes.uv_sphere(200, 100)  # 40k faces
    expected = edge_face_adjacency(f)
    tracemalloc.start()
    try:
        base = tracemalloc.get_traced_memory()[0]
        tracemalloc.reset_peak()
        adj = edge_face_adjacency(f)
        kept, peak = (x - base for x in tracemalloc.get_traced_memory())
    finally:
        tracemalloc.stop()
    halfedge_array = 3 * len(f) * 8
    assert peak - kept <= 4 * halfedge_array
    for name in ("edges", "edge_index", "count", "twin", "pairs", "consistent"):
        got, want = getattr(adj, name), getattr(expected, name)
        assert got.dtype == want.dtype and np.array_equal(got, want)
    ends = f.reshape(-1), np.roll(f, -1, axis=1).reshape(-1)
    assert np.array_equal(adj.edges[adj.edge_index], np.sort(np.stack(ends, axis=1), axis=1))


def test_face_components_numbered_by_smallest_face():
    va, fa = box()
    vb, fb = box((5, 0, 0), (6, 1, 1))
    _, f = weld([(vb, fb), (va, fa)])
    # interleave the two cubes' faces
    f = f[np.argsort(np.r_[np.arange(12) * 2 + 1, np.arange(12) * 2])]
    n, comp = face_components(f, edge_face_adjacency(f))
    assert n == 2
    np.testing.assert_array_equal(comp, np.tile([0, 1], 12))


def test_face_components_vertex_or_nonmanifold_contact_does_not_join():
    bowtie = np.array([[0, 1, 2], [0, 3, 4]])
    assert face_components(bowtie, edge_face_adjacency(bowtie))[0] == 2
    fan3 = np.array([[0, 1, 2], [1, 0, 3], [0, 1, 4]])
    assert face_components(fan3, edge_face_adjacency(fan3))[0] == 3


# --- split_nonmanifold ------------------------------------------------------------------


def test_split_nonmanifold_clean_icosphere_unchanged():
    s = trimesh.creation.icosphere(subdivisions=3)
    v, f = np.asarray(s.vertices), np.asarray(s.faces, dtype=np.int64)
    r = split_nonmanifold(v, f)
    assert r.faces is f and r.vertices is v
    assert (r.nonmanifold_edges, r.nonmanifold_vertices) == (0, 0)
    np.testing.assert_array_equal(r.vertex_origin, np.arange(len(v)))


def test_split_nonmanifold_bowtie_splits_pinch_vertex():
    v = np.array([[0, 0, 0], [1, 0, 0], [1, 1, 0], [-1, 0, 0], [-1, -1, 0]], dtype=np.float64)
    f = np.array([[0, 1, 2], [0, 3, 4]])
    r = split_nonmanifold(v, f)
    assert (r.nonmanifold_edges, r.nonmanifold_vertices) == (0, 1)
    assert len(r.vertices) == 6
    np.testing.assert_array_equal(r.faces, [[0, 1, 2], [5, 3, 4]])
    assert_split_identity(v, f, r)


def test_split_nonmanifold_three_faces_on_one_edge():
    v = np.array([[0, 0, 0], [1, 0, 0], [0.5, 1, 0], [0.5, -1, 0], [0.5, 0, 1]], dtype=np.float64)
    f = np.array([[0, 1, 2], [1, 0, 3], [0, 1, 4]])
    r = split_nonmanifold(v, f)
    assert (r.nonmanifold_edges, r.nonmanifold_vertices) == (1, 2)
    assert len(r.vertices) == 5 + 4
    assert np.all(edge_counts(r.faces) == 1)
    assert face_components(r.faces, edge_face_adjacency(r.faces))[0] == 3
    assert_split_identity(v, f, r)


def test_split_nonmanifold_two_cubes_on_an_edge_become_two_closed_cubes():
    v, f = weld([box(), box((1, 1, 0), (2, 2, 1))])
    assert np.count_nonzero(edge_counts(f) == 4) == 1
    r = split_nonmanifold(v, f)
    assert (r.nonmanifold_edges, r.nonmanifold_vertices) == (1, 2)
    assert len(r.vertices) == len(v) + 2
    assert np.all(edge_counts(r.faces) == 2)
    assert_split_identity(v, f, r)
    n, comp = face_components(r.faces, edge_face_adjacency(r.faces))
    assert n == 2
    for c in range(2):
        m = trimesh.Trimesh(r.vertices, r.faces[comp == c], process=False)
        assert m.is_watertight and m.volume == pytest.approx(1.0)


def test_split_nonmanifold_two_cubes_on_a_vertex_pinch_only():
    v, f = weld([box(), box((1, 1, 1), (2, 2, 2))])
    assert np.all(edge_counts(f) == 2)  # every edge manifold, still pinched
    r = split_nonmanifold(v, f)
    assert (r.nonmanifold_edges, r.nonmanifold_vertices) == (0, 1)
    assert len(r.vertices) == len(v) + 1
    assert_split_identity(v, f, r)
    n, comp = face_components(r.faces, edge_face_adjacency(r.faces))
    assert n == 2
    assert len(np.intersect1d(r.faces[comp == 0], r.faces[comp == 1])) == 0


@pytest.mark.parametrize("max_walk", [2, 4096])
def test_split_nonmanifold_closed_pinch_found_by_walk_and_by_search(monkeypatch, max_walk):
    import worker.repair.topology.nonmanifold as nonmanifold

    monkeypatch.setattr(nonmanifold, "_MAX_WALK", max_walk)  # 2: the corners' search decides
    v, f = weld([box(), box((1, 1, 1), (2, 2, 2))])
    assert split_nonmanifold(v, f).nonmanifold_vertices == 1
    s = trimesh.creation.icosphere(subdivisions=2)
    clean_v, clean_f = np.asarray(s.vertices), np.asarray(s.faces, dtype=np.int64)
    assert split_nonmanifold(clean_v, clean_f).faces is clean_f


def test_split_nonmanifold_leaves_inputs_untouched():
    v = np.array([[0, 0, 0], [1, 0, 0], [1, 1, 0], [-1, 0, 0], [-1, -1, 0]], dtype=np.float64)
    f = np.array([[0, 1, 2], [0, 3, 4]])
    v0, f0 = v.copy(), f.copy()
    split_nonmanifold(v, f)
    np.testing.assert_array_equal(v, v0)
    np.testing.assert_array_equal(f, f0)


@st.composite
def triangle_soups(draw):
    """Random faces over few vertices: non-manifold edges and pinches galore."""
    n = draw(st.integers(4, 9))
    tri = draw(
        st.lists(st.tuples(*[st.integers(0, n - 1)] * 3).filter(lambda t: len(set(t)) == 3), min_size=1, max_size=25)
    )
    f = np.array(tri, dtype=np.int64)
    _, first = np.unique(np.sort(f, axis=1), axis=0, return_index=True)
    return np.sort(first), f


@settings(max_examples=80, deadline=None)
@given(triangle_soups())
def test_split_nonmanifold_soup_becomes_edge_manifold_and_pinch_free(soup):
    keep, f = soup
    f = f[keep]
    v = np.random.default_rng(0).normal(size=(int(f.max()) + 1, 3))
    r = split_nonmanifold(v, f)
    assert_split_identity(v, f, r)
    assert edge_counts(r.faces).max() <= 2
    again = split_nonmanifold(r.vertices, r.faces)
    assert again.nonmanifold_vertices == 0 and again.faces is r.faces


def torus_grid(nu: int, nv: int) -> tuple[np.ndarray, np.ndarray]:
    """A closed, consistently oriented torus of 2·nu·nv faces."""
    i, j = np.meshgrid(np.arange(nu), np.arange(nv), indexing="ij")
    a, b = 2 * np.pi * i.ravel() / nu, 2 * np.pi * j.ravel() / nv
    v = np.column_stack([(3 + np.cos(b)) * np.cos(a), (3 + np.cos(b)) * np.sin(a), np.sin(b)])
    idx = lambda p, q: (p % nu) * nv + (q % nv)  # noqa: E731
    p00, p10, p01, p11 = idx(i, j), idx(i + 1, j), idx(i, j + 1), idx(i + 1, j + 1)
    f = np.vstack([np.column_stack([p00.ravel(), p10.ravel(), p11.ravel()]),
                   np.column_stack([p00.ravel(), p11.ravel(), p01.ravel()])])
    return v, f.astype(np.int64)


timing = pytest.mark.skipif(not os.environ.get("PRINTPREP_TIMING"), reason="set PRINTPREP_TIMING=1 to time 1M faces")


@pytest.mark.slow
@timing
def test_split_nonmanifold_million_faces_clean_torus_timing():
    v, f = torus_grid(1000, 500)
    c0 = time.process_time()  # CPU time: the shared machine's wall clock is noisy
    r = split_nonmanifold(v, f)
    assert time.process_time() - c0 < 1.5
    assert r.faces is f
