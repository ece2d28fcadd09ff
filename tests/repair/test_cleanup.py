"""weld_vertices and clean_soup: exact welding and exact counts of what was removed.

(The weld tests live here too: welding is cleanup's first step.)
"""

from __future__ import annotations

import numpy as np
import pytest
import trimesh
from hypothesis import given, settings
from hypothesis import strategies as st

import worker.repair.topology.weld as weld_module
from worker.repair.errors import NonFiniteMeshError
from worker.repair.topology.cleanup import clean_soup
from worker.repair.topology.weld import group_identical_rows, weld_vertices


def cube() -> tuple[np.ndarray, np.ndarray]:
    box = trimesh.creation.box()
    return np.asarray(box.vertices, dtype=np.float64), np.asarray(box.faces, dtype=np.int64)


def soup(vertices: np.ndarray, faces: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    return vertices[faces].reshape(-1, 3), np.arange(3 * len(faces)).reshape(-1, 3)


# -- weld ---------------------------------------------------------------------------------


def test_weld_vertices_cube_soup_identity():
    v_in, f_in = soup(*cube())
    result = weld_vertices(v_in, f_in)
    assert len(result.vertices) == 8
    assert (result.n_welded, result.n_unreferenced) == (28, 0)
    assert np.array_equal(result.vertices[result.inverse], v_in)
    assert np.array_equal(result.vertices[result.faces], v_in[f_in])
    # first-occurrence order: output vertex i is the i-th distinct input position
    _, first = np.unique(v_in, axis=0, return_index=True)
    assert np.array_equal(result.vertices, v_in[np.sort(first)])


def test_weld_vertices_negative_zero():
    v = np.array([[0.0, 1.0, 2.0], [-0.0, 1.0, 2.0], [0.0, -0.0, -0.0], [0.0, 0.0, 0.0]])
    result = weld_vertices(v, np.array([[0, 2, 1], [3, 2, 0]]))
    assert len(result.vertices) == 2
    assert result.inverse.tolist() == [0, 0, 1, 1]
    assert result.faces.tolist() == [[0, 1, 0], [1, 1, 0]]


def test_weld_vertices_nearly_equal_stay_apart():
    v = np.array([[1.0, 2.0, 3.0], [np.nextafter(1.0, 2.0), 2.0, 3.0], [1.0, 2.0, 3.0]])
    result = weld_vertices(v, np.array([[0, 1, 2]]))
    assert result.inverse.tolist() == [0, 1, 0]


def test_weld_vertices_drops_unreferenced():
    v = np.array([[0.0, 0, 0], [5, 5, 5], [1, 0, 0], [0, 1, 0], [5, 5, 5], [7, 7, 7]])
    result = weld_vertices(v, np.array([[0, 2, 3]]))
    assert result.inverse.tolist() == [0, -1, 1, 2, -1, -1]
    assert result.n_unreferenced == 3 and result.n_welded == 0
    assert result.faces.tolist() == [[0, 1, 2]]


def test_weld_vertices_float32_groups_as_float64_does():
    rng = np.random.default_rng(3)
    v32 = rng.integers(-3, 4, (3000, 3)).astype(np.float32) * np.float32(0.1)
    v32[rng.random(v32.shape) < 0.05] = -0.0
    v32[7] = np.nextafter(v32[7], np.float32(9))  # one ulp apart from its twins: stays apart
    faces = np.arange(3000).reshape(-1, 3)
    wide, narrow = weld_vertices(v32.astype(np.float64), faces), weld_vertices(v32, faces)
    assert narrow.vertices.dtype == np.float64
    assert np.array_equal(narrow.inverse, wide.inverse) and np.array_equal(narrow.faces, wide.faces)
    assert np.array_equal(narrow.vertices, wide.vertices)
    assert narrow.n_welded == wide.n_welded > 2000


def test_weld_vertices_does_not_mutate():
    v_in, f_in = soup(*cube())
    v_in[0, 0] = -0.0
    v_copy, f_copy = v_in.copy(), f_in.copy()
    weld_vertices(v_in, f_in)
    assert np.array_equal(v_in, v_copy) and np.signbit(v_in[0, 0]) and np.array_equal(f_in, f_copy)


@pytest.mark.parametrize("dtype", [np.float64, np.float32])
@pytest.mark.parametrize("path", ["collisions", "argsort"])
def test_group_identical_rows_exact_under_hash_collisions(monkeypatch, path, dtype):
    """Force every row into a handful of hash buckets (or the unpacked sort path):
    the grouping must still equal np.unique's (-0.0 and 0.0 one value)."""
    if path == "collisions":
        monkeypatch.setattr(weld_module, "_hash_columns",
                            lambda columns: (columns[0] & np.uint64(3)).astype(np.uint64))
        monkeypatch.setattr(weld_module, "_hash_float32_words",
                            lambda bits: (bits[:, 0] & np.uint32(3)).astype(np.uint64))
    else:
        monkeypatch.setattr(weld_module, "_MAX_PACKED_INDEX_BITS", 0)
    rng = np.random.default_rng(1)
    rows = (rng.integers(0, 6, (500, 3)) - 2).astype(dtype) * dtype(0.5)
    rows[rng.random((500, 3)) < 0.1] = dtype(-0.0)
    inverse, first = group_identical_rows(rows)
    _, first_np, inverse_np = np.unique(rows + dtype(0.0), axis=0, return_index=True, return_inverse=True)
    assert np.array_equal(first, np.sort(first_np))
    assert np.array_equal(rows[first][inverse], rows)
    # same partition as np.unique
    pairs = set(zip(inverse.tolist(), inverse_np.reshape(-1).tolist(), strict=True))
    assert len(pairs) == len(first) == len(first_np)


# -- cleanup -------------------------------------------------------------------------------


def defective_cube() -> tuple[np.ndarray, np.ndarray]:
    """Cube soup + one duplicated face, one reversed duplicate, one repeated-index face
    (after welding) and one zero-area face (collinear, distinct corners)."""
    v, f = cube()
    n = len(v)
    extra = np.array([[0.5, 0.5, 0.5], [0.5, 0.5, 0.5], [0.0, 0.0, 0.0], [0.25, 0.25, 0.25], [0.75, 0.75, 0.75]])
    v2 = np.concatenate([v, extra]) - 0.5  # the cube [-1, 0]^3; collinear points on its diagonal
    f2 = np.concatenate([f, f[[3]], f[[5], ::-1], [[n, n + 1, 0]], [[n + 2, n + 3, n + 4]]])
    return soup(v2, f2)


def test_clean_soup_counts_exact():
    v_in, f_in = defective_cube()
    result = clean_soup(v_in, f_in)
    r = result.report
    assert (r.vertices_in, r.vertices_welded, r.unreferenced_vertices) == (48, 37, 3)
    assert (r.degenerate_repeated_index, r.degenerate_zero_area, r.duplicate_faces) == (1, 1, 2)
    assert (r.faces_out, r.vertices_out) == (12, 8)
    assert np.array_equal(result.face_index, np.arange(12))
    kinds = {item.kind: item for item in result.removed}
    assert {k: i.count for k, i in kinds.items()} == {
        "degenerate_faces": 1,
        "zero_area_faces": 1,
        "duplicate_faces": 2,
        "unreferenced_vertices": 3,
    }
    assert "1 of them with the opposite orientation" in kinds["duplicate_faces"].reason
    assert "crack" in kinds["zero_area_faces"].reason
    # the result is the closed cube again
    mesh = trimesh.Trimesh(result.vertices, result.faces, process=False)
    assert mesh.is_watertight and mesh.is_winding_consistent
    assert mesh.volume == pytest.approx(1.0)


def test_clean_soup_face_index_identity_and_order():
    v_in, f_in = defective_cube()
    rng = np.random.default_rng(5)
    perm = rng.permutation(len(f_in))
    result = clean_soup(v_in, f_in[perm])
    assert np.array_equal(result.vertices[result.faces], v_in[f_in[perm][result.face_index]])
    assert (np.diff(result.face_index) > 0).all()
    r = result.report
    assert (r.degenerate_repeated_index, r.degenerate_zero_area, r.duplicate_faces, r.faces_out) == (1, 1, 2, 12)


def test_clean_soup_keeps_first_of_duplicates():
    v, f = cube()
    faces = np.concatenate([f[[2]][:, [1, 2, 0]], f])  # a rotated copy of face 2 comes first
    result = clean_soup(v, faces)
    assert result.report.duplicate_faces == 1
    assert 0 in result.face_index and 3 not in result.face_index


def test_clean_soup_double_sided_sheet():
    v = np.array([[0.0, 0, 0], [1, 0, 0], [0, 1, 0]])
    result = clean_soup(v, np.array([[0, 1, 2], [0, 2, 1]]))
    assert result.report.duplicate_faces == 1
    assert result.faces.tolist() == [[0, 1, 2]]
    assert "1 of them with the opposite orientation" in result.removed[0].reason


def test_clean_soup_keeps_slivers():
    """Tiny positive area is real surface, also where float64 rounds the cross product to 0."""
    t = 2.0**27
    v = np.array(
        [
            [0.0, 0, 0], [1, 0, 0], [2, 2.0**-100, 0],  # sliver, area 2^-101
            [0.0, 0, 0], [t + 1, t, 0], [t, t - 1, 0],  # cross z = -1 exactly, float64 says 0
            [0.0, 0, 0], [1, 1, 1], [3, 3, 3],  # truly collinear
        ]
    )  # fmt: skip
    faces = np.arange(9).reshape(3, 3)
    assert np.cross(v[4] - v[3], v[5] - v[3])[2] == 0.0  # the float64 trap is real
    result = clean_soup(v, faces)
    assert result.report.degenerate_zero_area == 1
    assert result.face_index.tolist() == [0, 1]


def test_clean_soup_clean_input_unchanged():
    sphere = trimesh.creation.icosphere(subdivisions=2)
    v, f = np.asarray(sphere.vertices), np.asarray(sphere.faces, dtype=np.int64)
    result = clean_soup(*soup(v, f))
    assert result.removed == []
    assert (result.report.faces_out, result.report.vertices_out) == (len(f), len(v))
    assert np.array_equal(result.vertices[result.faces], v[f])


def test_clean_soup_non_finite_raises():
    v, f = cube()
    v[2, 0] = np.inf
    with pytest.raises(NonFiniteMeshError, match="1 distinct vertices"):
        clean_soup(v, f)


@settings(max_examples=25, deadline=None)
@given(seed=st.integers(0, 2**32 - 1))
def test_clean_soup_invariant_under_face_order_and_rotation(seed):
    """Metamorphic: permuting faces and rotating each face's corners changes no count,
    and the kept faces are the same triangles (as corner sets: which face of a
    double-sided pair comes first, and so is kept, depends on the order)."""
    v_in, f_in = defective_cube()
    rng = np.random.default_rng(seed)
    perm = rng.permutation(len(f_in))
    shifts = rng.integers(0, 3, len(f_in))
    rotated = np.stack([np.roll(face, s) for face, s in zip(f_in[perm], shifts, strict=True)])
    a, b = clean_soup(v_in, f_in), clean_soup(v_in, rotated)
    count_fields = set(type(a.report).model_fields) - {"faces_out"}
    assert {k: getattr(a.report, k) for k in count_fields} == {k: getattr(b.report, k) for k in count_fields}
    assert a.report.faces_out == b.report.faces_out
    assert corner_sets(a.vertices[a.faces]) == corner_sets(b.vertices[b.faces])


def corner_sets(tris: np.ndarray) -> set[frozenset]:
    return {frozenset(map(tuple, tri)) for tri in tris.tolist()}


@pytest.mark.parametrize("dtype", [np.float64, np.float32])
def test_the_zero_area_test_beside_the_weld_decides_the_same(dtype, monkeypatch: pytest.MonkeyPatch) -> None:
    """On the input's corners (in a thread, big meshes) as on the welded ones: collinear, repeated,
    duplicate and -0.0 corners all counted alike."""
    import worker.repair.background as background
    import worker.repair.topology.cleanup as cleanup

    v, f = soup(*cube())
    v = np.concatenate([v, [[0.0, 0.0, 0.0], [-0.0, 1.0, 0.0], [0.0, 2.0, 0.0], [-0.0, -0.0, 5.0]]]).astype(dtype)
    n = len(v) - 4
    f = np.concatenate([f, [[n, n + 1, n + 2], [n, n + 3, n + 1], [n, n, n + 3], f[0]]])  # collinear, one, repeated, dup
    serial = clean_soup(v, f)
    monkeypatch.setattr(cleanup, "PARALLEL_MIN_FACES", 1)
    monkeypatch.setattr(background, "THREADS", True)
    beside = clean_soup(v, f)
    assert beside.report == serial.report and beside.removed == serial.removed
    assert np.array_equal(beside.faces, serial.faces) and np.array_equal(beside.vertices, serial.vertices)
    assert serial.report.degenerate_zero_area == 1 and serial.report.degenerate_repeated_index == 1


@pytest.mark.parametrize("dtype", [np.float64, np.float32])
def test_the_zero_area_test_on_a_plain_soup_decides_as_on_gathered_corners(dtype) -> None:
    """The STL reader's soup (face i = rows 3i..3i+2) read through strided views: the same faces as the
    gathered float64 test, on collinear, near-collinear, repeated and -0.0 corners."""
    import worker.repair.topology.cleanup as cleanup

    rng = np.random.default_rng(7)
    tri = rng.integers(-4, 5, (3000, 3, 3)).astype(dtype) * dtype(0.25)
    t = rng.integers(-3, 4, (3000, 1, 1)).astype(dtype)
    collinear = rng.random(3000) < 0.3  # c = a + t (b - a), exactly representable
    tri[collinear, 2] = (tri[collinear, 0] + t[collinear, 0] * (tri[collinear, 1] - tri[collinear, 0]))
    tri[rng.random(tri.shape) < 0.05] = dtype(-0.0)
    tri[:50, 1] = tri[:50, 0]  # a repeated corner
    sliver = np.arange(100, 300)  # one ulp off the line through (0, 0, 0) and (1, 2, 3): real area, kept
    tri[sliver] = np.array([[0, 0, 0], [1, 2, 3], [2, 4, 6]], dtype) + t[sliver]
    tri[sliver, 2, 0] = np.nextafter(tri[sliver, 2, 0], dtype(np.inf))
    v, f = tri.reshape(-1, 3), np.arange(9000).reshape(-1, 3)
    assert cleanup._is_plain_soup(v, f)
    strided = cleanup._zero_area_of_input(v, f)
    gathered = cleanup._zero_area(v.astype(np.float64), f)
    assert np.array_equal(strided, gathered)
    assert 0 < strided.sum() < len(f) and not strided[sliver].any()
    # the same on the faces listed in another order (not a plain soup: the gathering path)
    order = rng.permutation(len(f))
    assert not cleanup._is_plain_soup(v, f[order])
    assert np.array_equal(cleanup._zero_area_of_input(v, f[order]), gathered[order])
