import numpy as np
import trimesh

from worker.repair.separate import separate_coincident_vertices


def _two_cubes_sharing_an_edge():
    a = trimesh.creation.box((1, 1, 1))
    b = trimesh.creation.box((1, 1, 1))
    b.apply_translation([1, 1, 0])  # touches a along the vertical edge x = y = 0.5
    v = np.vstack([a.vertices, b.vertices])
    f = np.vstack([a.faces, b.faces + len(a.vertices)]).astype(np.int64)
    return v, f


def test_separate_coincident_vertices_pushes_each_copy_into_its_own_cube():
    v, f = _two_cubes_sharing_an_edge()
    r = separate_coincident_vertices(v, f)
    assert r.moved == 4  # two shared corners, one copy on each side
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
