"""The compiled weld grouping and edge sort (topology/_kernels.c) give exactly the numpy path's arrays."""

from __future__ import annotations

import shutil
import sysconfig
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from typing import Any

import numpy as np
import pytest
import trimesh
from hypothesis import given, settings
from hypothesis import strategies as st

from worker.repair.topology import kernels
from worker.repair.topology.adjacency import EdgeAdjacency, edge_face_adjacency
from worker.repair.topology.cleanup import clean_soup
from worker.repair.topology.components import connected_labels
from worker.repair.topology.weld import group_identical_rows, weld_vertices

needs_kernels = pytest.mark.skipif(kernels._kernels is None, reason="the C kernels are not built")
ADJACENCY_FIELDS = ("edges", "edge_index", "count", "twin", "pairs", "consistent")


@contextmanager
def numpy_path() -> Iterator[None]:
    kernels.ENABLED = False
    try:
        yield
    finally:
        kernels.ENABLED = True


def both_ways(function: Callable[..., Any], *args: Any) -> tuple[Any, Any]:
    """(numpy path's result, compiled path's result)."""
    with numpy_path():
        expected = function(*args)
    return expected, function(*args)


def assert_same_arrays(expected: Any, actual: Any) -> None:
    assert type(expected) is type(actual)
    assert expected.dtype == actual.dtype and expected.shape == actual.shape
    np.testing.assert_array_equal(expected, actual)


def assert_same_adjacency(faces: np.ndarray) -> EdgeAdjacency:
    expected, actual = both_ways(edge_face_adjacency, faces)
    for name in ADJACENCY_FIELDS:
        assert_same_arrays(getattr(expected, name), getattr(actual, name))
    return actual


def test_kernels_are_built_where_there_is_a_compiler():
    """The editable install (``make``) builds the extension in place whenever a C compiler is there."""
    cc = (sysconfig.get_config_var("CC") or "cc").split()[0]
    if shutil.which(cc) is None:
        pytest.skip(f"no C compiler ({cc}): the numpy path runs")
    assert kernels._kernels is not None, "pip install -e . (or python setup.py build_ext --inplace) builds it"


@st.composite
def rows_with_repeats(draw):
    """(n, 3) float32 rows drawn from a few distinct ones: repeats, -0.0 beside 0.0, NaN, inf."""
    values = st.sampled_from([0.0, -0.0, 1.0, -1.0, 0.5, 1e-30, 3.4e38, np.inf, np.nan, 7.25])
    pool = draw(st.lists(st.tuples(values, values, values), min_size=1, max_size=12))
    picks = draw(st.lists(st.integers(0, len(pool) - 1), min_size=1, max_size=60))
    return np.array([pool[i] for i in picks], dtype=np.float32)


@needs_kernels
@settings(max_examples=150, deadline=None)
@given(rows_with_repeats())
def test_weld_grouping_is_the_numpy_one(rows):
    for r in (rows, rows.astype(np.float64), rows.view(np.int32).astype(np.int64), rows[:, :2].astype(np.float64)):
        expected, actual = both_ways(group_identical_rows, r)
        for e, a in zip(expected, actual, strict=True):
            assert_same_arrays(e, a)
        inverse, first = actual
        np.testing.assert_array_equal(first[inverse] <= np.arange(len(r)), True)


@needs_kernels
def test_weld_of_a_soup_is_the_numpy_one_bit_for_bit():
    """A 20k-face sphere as an STL soup (float32 corners), with zeros signed both ways and unused rows:
    the same welded vertices (bit for bit), faces and inverse."""
    sphere = trimesh.creation.icosphere(subdivisions=5)
    soup = sphere.vertices[sphere.faces].reshape(-1, 3).astype(np.float32)
    soup[::7, 0] = 0.0
    soup[::14, 0] = -0.0
    soup = np.vstack([soup, soup[:50] + 1])  # rows no face uses
    faces = np.arange(3 * len(sphere.faces)).reshape(-1, 3)
    expected, actual = both_ways(weld_vertices, soup, faces)
    for name in ("vertices", "faces", "inverse"):
        assert_same_arrays(getattr(expected, name), getattr(actual, name))
    assert expected.vertices.tobytes() == actual.vertices.tobytes()  # -0.0 kept where it came first
    assert (expected.n_welded, expected.n_unreferenced) == (actual.n_welded, actual.n_unreferenced) != (0, 0)
    assert np.signbit(actual.vertices[actual.vertices[:, 0] == 0, 0]).any()  # a -0.0 came first somewhere


@st.composite
def triangle_soups(draw):
    """Faces over few vertices: borders, non-manifold edges (3+ faces), both orientations, repeats."""
    n = draw(st.integers(3, 9))
    tri = draw(st.lists(st.tuples(*[st.integers(0, n - 1)] * 3).filter(lambda t: len(set(t)) == 3),
                        min_size=1, max_size=40))
    return np.array(tri, dtype=np.int64)


@needs_kernels
@settings(max_examples=200, deadline=None)
@given(triangle_soups())
def test_edge_adjacency_is_the_numpy_one(faces):
    adjacency = assert_same_adjacency(faces)
    assert adjacency.count.sum() == faces.size


@needs_kernels
def test_edge_adjacency_of_a_fan_and_a_torus():
    """A vertex on 300 faces (the kernel's large-bucket sort), a closed torus and both in one mesh."""
    rim = np.arange(1, 301)
    fan = np.stack([np.zeros(300, np.int64), rim, np.roll(rim, -1)], axis=1)
    fan[150:] = fan[150:, ::-1]  # half of it turned over: inconsistent pairs
    torus = trimesh.creation.torus(4, 1, major_sections=80, minor_sections=40)
    tf = torus.faces.astype(np.int64) + 301
    for faces in (fan, tf, np.vstack([tf, fan, fan[:7]])):
        adjacency = assert_same_adjacency(faces)
        assert adjacency.count.max() >= 2
    assert assert_same_adjacency(tf).count.tolist() == [2] * (len(tf) * 3 // 2)


@needs_kernels
def test_clean_soup_is_the_numpy_one():
    """The whole cleanup (weld, degenerate and duplicate faces) on a soup with all of them."""
    box = trimesh.creation.box()
    soup = box.vertices[box.faces].reshape(-1, 3)
    faces = np.arange(len(soup)).reshape(-1, 3)
    faces = np.vstack([faces, faces[:2, ::-1], [[0, 0, 1], [0, 1, 4]]])
    expected, actual = both_ways(clean_soup, soup, faces)
    assert_same_arrays(expected.vertices, actual.vertices)
    assert_same_arrays(expected.faces, actual.faces)
    assert expected.report == actual.report


@needs_kernels
@settings(max_examples=200, deadline=None)
@given(st.integers(1, 40).flatmap(lambda n: st.tuples(
    st.just(n), st.lists(st.tuples(st.integers(0, n - 1), st.integers(0, n - 1)), max_size=60))))
def test_connected_labels_are_the_numpy_ones(graph):
    """Random graphs: isolated nodes, self-loops, repeated edges, components in any order."""
    n, edges = graph
    lo, hi = (np.array([e[j] for e in edges], dtype=np.int64) for j in (0, 1))
    (c_expected, expected), (c_actual, actual) = both_ways(connected_labels, lo, hi, n)
    assert c_expected == c_actual
    assert_same_arrays(expected, actual)


@needs_kernels
def test_connected_labels_of_a_long_path_in_shuffled_order():
    """A path whose edges come in random order (the numpy rounds' slow case) and a second component."""
    rng = np.random.default_rng(1)
    n = 20_000
    perm = rng.permutation(n)
    lo, hi = perm[:-1], perm[1:]
    edges = rng.permutation(len(lo))
    lo = np.concatenate([lo[edges[: n // 2]], lo[edges[n // 2 :]]])
    hi = np.concatenate([hi[edges[: n // 2]], hi[edges[n // 2 :]]])
    keep = (lo != perm[n // 2]) & (hi != perm[n // 2])  # cut the path in two
    (c_expected, expected), (c_actual, actual) = both_ways(connected_labels, lo[keep], hi[keep], n)
    assert c_expected == c_actual >= 2
    assert_same_arrays(expected, actual)


def _closed_meshes() -> Iterator[tuple[str, np.ndarray, int]]:
    """Closed, consistently oriented meshes: (name, faces, vertex count), each vertex one fan or not."""
    torus = trimesh.creation.torus(4, 1, major_sections=40, minor_sections=20)
    yield "torus", torus.faces.astype(np.int64), len(torus.vertices)
    tet = trimesh.creation.box().faces.astype(np.int64)  # 8 vertices
    yield "two boxes sharing a vertex", np.vstack([tet, np.where(tet == 0, 0, tet + 7)]), 15
    yield "two boxes, one vertex not used", np.vstack([tet, tet + 9]), 17
    sphere = trimesh.creation.icosphere(2)
    sf = sphere.faces.astype(np.int64)
    n = len(sphere.vertices)
    # two copies glued at one vertex (a pinch: two fans there) and a third apart
    yield "pinched spheres", np.vstack([sf, np.where(sf == 0, 0, sf + n - 1), sf + 2 * n - 1]), 3 * n - 1


@needs_kernels
@pytest.mark.parametrize("case", list(_closed_meshes()), ids=lambda c: c[0])
def test_one_fan_each_is_the_numpy_walk(case):
    """The compiled fan check of a closed oriented mesh answers as ``_one_fan_each`` on the corners around each
    vertex does, single fans or a pinch vertex of two; and the split gives the same result both ways."""
    from worker.repair.topology.nonmanifold import _MAX_WALK, _one_fan_each, split_nonmanifold

    name, faces, n = case
    adjacency = edge_face_adjacency(faces)
    assert np.all(adjacency.count == 2) and adjacency.consistent.all()
    around = adjacency.twin + np.tile([1, 1, -2], len(faces))[adjacency.twin]
    expected = _one_fan_each(around, faces.reshape(-1), n)
    assert kernels.one_fan_each(faces.reshape(-1), adjacency.twin, n, _MAX_WALK) is expected
    assert expected is name.startswith(("torus", "two boxes, one"))
    assert kernels.one_fan_each(faces.reshape(-1), adjacency.twin, n, 2) is False  # past the walk's limit
    vertices = np.random.default_rng(0).random((n, 3))
    slow, fast = both_ways(split_nonmanifold, vertices, faces, adjacency)
    assert (slow.nonmanifold_vertices, slow.nonmanifold_edges) == (fast.nonmanifold_vertices, fast.nonmanifold_edges)
    assert_same_arrays(slow.faces, fast.faces)
    assert_same_arrays(slow.vertices, fast.vertices)


@needs_kernels
def test_one_fan_each_declines_what_is_not_a_closed_oriented_mesh():
    """A twin table that sends a corner to another vertex, or out of range: None (the numpy path runs)."""
    faces = trimesh.creation.box().faces.astype(np.int64)
    twin = edge_face_adjacency(faces).twin.copy()
    bad = twin.copy()
    bad[[0, 1]] = bad[[1, 0]]
    assert kernels.one_fan_each(faces.reshape(-1), bad, 8, 4096) is None
    bad[0] = len(twin)
    assert kernels.one_fan_each(faces.reshape(-1), bad, 8, 4096) is None
    assert kernels.one_fan_each(faces.reshape(-1), twin, 8, 4096) is True


@needs_kernels
def test_stl_records_are_the_numpy_ones_bit_for_bit():
    """The binary STL's records from the compiled corners and cross products equal the numpy path's, byte for
    byte: coordinates over 12 orders of magnitude, faces repeating a vertex, collinear and float32-rounded
    slivers, more faces than one block, and the two-thread split."""
    from worker.repair import background
    from worker.repair.io.stl import stl_records

    rng = np.random.default_rng(7)
    n, m = 3000, 40_000
    vertices = rng.standard_normal((n, 3)) * 10.0 ** rng.integers(-6, 6, (n, 1))
    vertices[:10] = [[0, 0, 0], [1, 1, 1], [2, 2, 2], [1e-30, 0, 0], [0, 1e-30, 0], [1, 1 + 1e-9, 1],
                     [3, 3, 3 + 1e-12], [-0.0, 0, 0], [1e20, 1e20, 1e20], [1e20, -1e20, 1e20]]
    faces = rng.integers(0, n, (m, 3))
    faces[:40] = rng.integers(0, 10, (40, 3))
    faces[40:50, 1] = faces[40:50, 0]
    for threads in (False, True):
        background.THREADS = threads
        try:
            expected, actual = both_ways(stl_records, vertices, faces)
        finally:
            background.THREADS = None
        assert expected.tobytes() == actual.tobytes()
    assert not np.all(actual["normal"][:50] != 0)  # some degenerate faces among them: zero normals
    cross = np.empty((1, 3))
    assert kernels.stl_fill(np.empty(1, expected.dtype), np.eye(3, dtype=np.float32), np.array([[0, 1, 2]]), 0, 1,
                            cross)  # the compiled path ran
    assert cross.tolist() == [[1.0, 1.0, 1.0]]


@needs_kernels
@settings(max_examples=150, deadline=None)
@given(st.lists(st.tuples(st.integers(0, 30), st.integers(0, 30), st.integers(0, 30)), min_size=1, max_size=80))
def test_faces_distinct_answers_as_the_duplicate_test(faces):
    """No two faces on one vertex set (either orientation) exactly when ``_first_with_same_vertices`` finds none."""
    from worker.repair.topology.cleanup import _first_with_same_vertices

    f = np.array(faces, dtype=np.int64)
    with numpy_path():
        expected = bool(np.array_equal(_first_with_same_vertices(f), np.arange(len(f))))
    assert kernels.faces_distinct(f) is expected
    assert_same_arrays(*both_ways(_first_with_same_vertices, f))


@needs_kernels
def test_faces_distinct_of_a_torus_with_and_without_a_copied_face():
    faces = trimesh.creation.torus(4, 1, major_sections=200, minor_sections=100).faces.astype(np.int64)
    assert kernels.faces_distinct(faces) is True
    assert kernels.faces_distinct(np.vstack([faces, faces[1234, ::-1]])) is False
    assert kernels.faces_distinct(np.vstack([faces, [[-1, 0, 1]]])) is None  # a negative index: numpy decides
    assert kernels.faces_distinct(np.vstack([faces, [[2**22, 0, 1]]])) is None  # three do not pack in a word


@needs_kernels
def test_stl_vertices_copy_the_corners_and_bound_them_as_numpy_does():
    """The read's corners and bounding box from the kernel equal numpy's; the bounds are left to numpy (None)
    where a coordinate is NaN or inf or a bound is ±0 (whose sign numpy's reduction order picks)."""
    from worker.repair.io.stl import _RECORD, HEADER_BYTES

    rng = np.random.default_rng(3)
    records = np.zeros(5000, _RECORD)
    records["vertices"] = (rng.standard_normal((5000, 3, 3)) * 10.0 ** rng.integers(-8, 8, (5000, 1, 1))) + 0.5
    records["normal"] = rng.standard_normal((5000, 3))
    records["attr"] = 7

    def read(recs: np.ndarray) -> tuple[np.ndarray, tuple[float, ...] | None]:
        data = np.frombuffer(b"\0" * (HEADER_BYTES + 4) + recs.tobytes(), np.uint8)
        out = kernels.stl_vertices(data, HEADER_BYTES + 4, len(recs))
        assert out is not None
        vertices = out[0]
        np.testing.assert_array_equal(vertices, recs["vertices"].reshape(-1, 3))
        return out

    vertices, bounds = read(records)
    assert bounds == tuple(float(vertices[:, j].min()) for j in range(3)) + tuple(
        float(vertices[:, j].max()) for j in range(3))
    for value in (np.nan, np.inf, -np.inf):
        bad = records.copy()
        bad["vertices"][17, 1, 2] = value
        assert read(bad)[1] is None
    bad = records.copy()
    bad["vertices"][:, :, 0] = np.abs(bad["vertices"][:, :, 0])
    bad["vertices"][3, 2, 0] = -0.0  # the x minimum is a zero
    assert read(bad)[1] is None


@needs_kernels
def test_near_collinear_soup_is_the_numpy_test():
    """The compiled float64 near-collinearity test of a float32 soup marks exactly the faces numpy's marks:
    random triangles over 16 orders of magnitude, exactly collinear ones, slivers just off a line, repeats."""
    from worker.repair.tolerances import CROSS_ERROR_BOUND
    from worker.repair.topology.cleanup import _near_collinear, _zero_area_of_soup

    rng = np.random.default_rng(5)
    m = 30_000
    tri = (rng.standard_normal((m, 3, 3)) * 10.0 ** rng.integers(-8, 8, (m, 1, 1))).astype(np.float32)
    t = rng.random((m // 3, 1)).astype(np.float32)
    line = tri[: m // 3]
    line[:, 2] = line[:, 0] + t * (line[:, 1] - line[:, 0])  # on the line, up to float32 rounding
    tri[m // 3 : m // 3 + 100, 2] = tri[m // 3 : m // 3 + 100, 0]  # a corner repeated
    tri[m // 3 + 100 : m // 3 + 200] = np.array([[0, 0, 0], [1, 1, 1], [2, 2, 2]], np.float32)
    tri[m // 3 + 200 : m // 3 + 300] = np.array([[1, 1, 1], [3, 3, 3], [2, 2, 2 + 2**-20]], np.float32)
    soup = tri.reshape(-1, 3)
    expected = _near_collinear([tri[:, 0, j].astype(np.float64) for j in range(3)], [tri[:, 1, j] for j in range(3)],
                               [tri[:, 2, j] for j in range(3)])
    actual = kernels.near_collinear_soup(soup, CROSS_ERROR_BOUND)
    assert actual is not None
    assert_same_arrays(expected, actual)
    assert 100 < expected.sum() < m
    assert_same_arrays(*both_ways(_zero_area_of_soup, soup))


@needs_kernels
def test_column_means_are_numpys_mean_over_axis_0():
    """The compiled means of (n, 3) float64 rows are ``mean(axis=0)``'s bits: sums over 10 orders of magnitude,
    cancelling ones, one row, a 2-column array; and the report of a mesh not resolved holds that centre."""
    from worker.repair.intersections.budget import unresolved_report

    rng = np.random.default_rng(11)
    for n in (1, 2, 7, 1000, 100_003):
        rows = rng.standard_normal((n, 3)) * 10.0 ** rng.integers(-5, 5, (n, 1))
        rows[::2] *= -1e3
        means = kernels.column_means(rows)
        assert means is not None and means.tobytes() == rows.mean(axis=0).tobytes()
    two = rng.random((500, 2))
    assert kernels.column_means(two).tobytes() == two.mean(axis=0).tobytes()
    assert kernels.column_means(two.astype(np.float32)) is None
    rows = rng.standard_normal((5000, 3))
    with numpy_path():
        expected = unresolved_report(rows, "work budget", None)
    assert unresolved_report(rows, "work budget", None) == expected
