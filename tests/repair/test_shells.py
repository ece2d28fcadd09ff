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


def _prism(cx: float, cy: float, z0: float, z1: float, r: float = 0.2, n: int = 12) -> tuple[np.ndarray, np.ndarray]:
    """A closed outward n-gon prism about (cx, cy) from z0 to z1 (caps fanned from their centres)."""
    ang = 2 * np.pi * np.arange(n) / n
    ring = np.column_stack([cx + r * np.cos(ang), cy + r * np.sin(ang)])
    v = np.concatenate([np.column_stack([ring, np.full(n, z0)]), np.column_stack([ring, np.full(n, z1)]),
                        [[cx, cy, z0], [cx, cy, z1]]])
    f = [[i, (i + 1) % n, n + (i + 1) % n] for i in range(n)] + [[i, n + (i + 1) % n, n + i] for i in range(n)]
    f += [[2 * n, (i + 1) % n, i] for i in range(n)] + [[2 * n + 1, n + i, n + (i + 1) % n] for i in range(n)]
    return v, np.array(f, np.int64)


@pytest.mark.parametrize("centre", [(0.7, 1.2), (1.3, 0.6), (1.6, 1.5), (0.4, 0.4)])
def test_orient_shells_outward_prism_with_caps_on_the_holder_stays_outward(centre):
    # the prism's cap vertices lie inside the box's top and bottom faces (winding number 1/2: on the box,
    # not inside it); on main the sign of a zero made three of these four a cavity
    box = trimesh.creation.box(bounds=((0, 0, 0), (2, 2, 2)))
    pv, pf = _prism(*centre, 0.0, 2.0)
    v = np.vstack([box.vertices, pv])
    f = np.vstack([np.asarray(box.faces, np.int64), pf + len(box.vertices)])
    r = orient_shells_outward(v, f)
    assert list(r.nesting_depth) == [0, 0]
    assert r.reversed_shells == ()
    assert r.shell_volume == pytest.approx([8.0, 12 * 0.5 * 0.04 * np.sin(2 * np.pi / 12) * 2.0])


def test_winding_numbers_on_a_face_is_one_half():
    box = trimesh.creation.box(bounds=((0, 0, 0), (2, 2, 2)))
    tri = box.vertices[box.faces]
    w = winding_numbers(np.array([[0.7, 1.2, 0.0], [1.3, 0.6, 2.0], [1.6, 1.5, 0.0]]), tri)
    assert w == pytest.approx([0.5, 0.5, 0.5], abs=1e-9)
