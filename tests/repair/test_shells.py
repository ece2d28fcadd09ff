import numpy as np
import pytest
import trimesh

from worker.repair.finish.shells import face_shells, orient_shells_outward, winding_numbers


def _arrays(*meshes: trimesh.Trimesh, reverse: tuple[bool, ...] = ()) -> tuple[np.ndarray, np.ndarray]:
    vertices, faces, offset = [], [], 0
    for i, m in enumerate(meshes):
        f = np.asarray(m.faces, dtype=np.int64)
        if i < len(reverse) and reverse[i]:
            f = f[:, ::-1]
        vertices.append(np.asarray(m.vertices, dtype=np.float64))
        faces.append(f + offset)
        offset += len(m.vertices)
    return np.vstack(vertices), np.vstack(faces)


def test_winding_numbers_inside_and_outside_unit_sphere():
    sphere = trimesh.creation.icosphere(subdivisions=2)
    tri = sphere.vertices[sphere.faces]
    w = winding_numbers(np.array([[0.0, 0.0, 0.0], [3.0, 0.0, 0.0]]), tri)
    assert w == pytest.approx([1.0, 0.0], abs=1e-9)


def test_orient_shells_outward_hollow_box_keeps_cavity_inward():
    outer = trimesh.creation.box((10, 10, 10))
    inner = trimesh.creation.box((4, 4, 4))
    # both given outward-facing: the cavity must end up facing inward
    v, f = _arrays(outer, inner)
    r = orient_shells_outward(v, f)
    assert r.n_shells == 2
    assert sorted(r.shell_volume) == pytest.approx([-64.0, 1000.0])
    assert list(r.nesting_depth[np.argsort(r.shell_volume)]) == [1, 0]
    assert len(r.reversed_shells) == 1


def test_orient_shells_outward_flips_inside_out_separate_shell():
    a = trimesh.creation.box((2, 2, 2))
    b = trimesh.creation.box((2, 2, 2))
    b.apply_translation([5, 0, 0])
    v, f = _arrays(a, b, reverse=(False, True))
    r = orient_shells_outward(v, f)
    assert r.shell_volume == pytest.approx([8.0, 8.0])
    assert r.reversed_shells == (1,)


def test_orient_shells_outward_overlapping_shells_both_outward():
    a = trimesh.creation.box((4, 4, 4))
    b = trimesh.creation.box((4, 4, 4))
    b.apply_translation([2, 0, 0])  # half in, half out: not nested
    v, f = _arrays(a, b, reverse=(True, False))
    r = orient_shells_outward(v, f)
    assert np.all(r.shell_volume > 0)
    assert np.all(r.nesting_depth == 0)


def test_face_shells_counts_vertex_connected_pieces():
    a = trimesh.creation.box((1, 1, 1))
    b = trimesh.creation.box((1, 1, 1))
    b.apply_translation([3, 0, 0])
    v, f = _arrays(a, b)
    n, shell = face_shells(f, len(v))
    assert n == 2
    assert np.bincount(shell).tolist() == [12, 12]


def test_face_shells_ignores_unreferenced_vertices():
    v, f = trimesh.creation.box().vertices, np.asarray(trimesh.creation.box().faces, dtype=np.int64)
    lone = np.vstack([[9.0, 9, 9], v])  # vertex 0 is used by no face
    n, shell = face_shells(f + 1, len(lone))
    assert n == 1 and (shell == 0).all()


def test_face_volumes_areas_match_the_row_wise_formulas():
    from worker.repair.geometry import triangle_areas as face_areas
    from worker.repair.geometry import triangle_volumes_areas as face_volumes_areas

    m = trimesh.creation.icosphere(subdivisions=3)
    v = np.asarray(m.vertices) * 7.0 + [3.0, -2.0, 11.0]
    f = np.asarray(m.faces, dtype=np.int64)
    six, area = face_volumes_areas(v, f)
    a, b, c = (v[f[:, k]] for k in range(3))
    np.testing.assert_allclose(six, np.einsum("ij,ij->i", a, np.cross(b, c)), rtol=1e-12, atol=1e-9)
    np.testing.assert_allclose(area, face_areas(v, f), rtol=1e-12)
    assert abs(six.sum() / 6.0 - m.volume * 343.0) < 1e-6 * m.volume * 343.0
