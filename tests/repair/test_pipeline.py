"""Whole-pipeline tests on hand-made broken solids: the result is checked as geometry."""

import numpy as np
import pytest
from scipy.spatial import cKDTree

from tests import meshes
from worker.repair.finish.verify import verify_solid
from worker.repair.params import RepairParams
from worker.repair.pipeline import repair_arrays
from worker.repair.report import InputReport


def _repair(vertices, faces, **params):
    return repair_arrays(vertices, faces, InputReport(format="test"), params=RepairParams(**params))


def _max_input_to_output_vertex_distance(v_in, v_out):
    return float(cKDTree(v_out).query(v_in)[0].max())


def _assert_solid(outcome, volume, rel=0.01):
    report = outcome.report
    assert report.status == "repaired", report.reason
    check = verify_solid(outcome.vertices, outcome.faces)
    assert check.manifold3d_ok and check.watertight and check.winding_consistent and check.outward, check.reasons
    assert check.volume == pytest.approx(volume, rel=rel)
    assert report.verification.manifold3d_ok


def test_repair_cracked_cube_closes_every_crack_by_matching():
    v, f = meshes.cracked_cube(size=20.0, gap=0.05)
    out = _repair(v, f)
    _assert_solid(out, 8000.0)
    accepted = [m for m in out.report.matches if m.accepted]
    assert len(accepted) >= 12  # every cube edge is a matched crack
    assert all(m.kind == "inverted" for m in accepted)
    assert sum(m.triangles_added for m in accepted) > 0
    # only small holes at the corners are left for the hole filler
    assert all(h.vertices <= 12 for h in out.report.holes)
    assert _max_input_to_output_vertex_distance(v, out.vertices) < 1e-5


def test_repair_cracked_cube_with_reversed_patch_flips_that_component():
    v, f = meshes.cracked_cube(size=20.0, gap=0.05, flip=(2,))
    out = _repair(v, f)
    _assert_solid(out, 8000.0)
    assert len(out.report.selection.components_flipped) in (1, 5)  # the odd one, or the other five
    assert any(m.kind == "direct" for m in out.report.matches if m.accepted)
    flipped = out.report.selection.flipped  # where each flipped component is, in model coordinates
    assert [c.component for c in flipped] == out.report.selection.components_flipped
    assert sum(c.faces for c in flipped) == out.report.selection.faces_flipped
    for c in flipped:  # each one lies on the cube, and its centroid inside its box
        assert np.all(np.asarray(c.bbox_min) >= -0.1) and np.all(np.asarray(c.bbox_max) <= 20.1)
        assert np.all(np.asarray(c.bbox_min) <= c.centroid) and np.all(np.asarray(c.centroid) <= c.bbox_max)


def test_repair_octant_cube_eight_nonplanar_components():
    v, f = meshes.octant_cube(size=20.0)
    out = _repair(v, f)
    _assert_solid(out, 8000.0, rel=0.01)
    assert out.report.topology.components == 8


def test_repair_perforated_sphere_fills_the_poles():
    v, f = meshes.perforated_sphere(radius=10.0)
    out = _repair(v, f)
    closed_v, closed_f = meshes.uv_sphere(radius=10.0)
    _assert_solid(out, verify_solid(closed_v, closed_f).volume, rel=0.01)
    assert len(out.report.holes) == 2
    assert all(h.triangles_added >= h.vertices - 2 for h in out.report.holes)


def test_repair_open_cup_is_closed_not_refused():
    v, f = meshes.open_cylinder_cup(radius=10.0, height=20.0)
    out = _repair(v, f)
    n = 48
    prism_volume = 0.5 * n * 10.0**2 * np.sin(2 * np.pi / n) * 20.0
    # the 48-vertex opening is planar: it gets a flat lid (the wall below it is a cylinder that
    # goes all around the opening, so it is not a surface the lid can lie on)
    _assert_solid(out, prism_volume, rel=1e-6)  # float32 output
    assert out.vertices[:, 2].max() == pytest.approx(20.0)
    assert out.report.holes[0].method == "dp_refined_plane"


@pytest.mark.parametrize("make", [meshes.flat_sheet, meshes.triangle_soup], ids=["sheet", "soup"])
def test_repair_refuses_input_that_bounds_no_volume(make):
    v, f = make()
    out = _repair(v, f)
    assert out.report.status == "refused"
    assert "enclose no solid once closed" in (out.report.reason or "")


def test_repair_keeps_stray_flat_facet_beside_a_solid_and_warns():
    v, f = meshes.uv_sphere()
    stray = np.array([[40.0, 0, 0], [41.0, 0, 0], [40.0, 1.0, 0]])
    out = _repair(np.vstack([v, stray]), np.vstack([f, [[len(v), len(v) + 1, len(v) + 2]]]))
    assert out.report.ok, out.report.reason
    assert _max_input_to_output_vertex_distance(stray, out.vertices) < 1e-6
    assert any("enclose no volume" in w for w in out.report.warnings)
    assert verify_solid(out.vertices, out.faces).shells == 2


def test_repair_clean_sphere_is_untouched():
    v, f = meshes.uv_sphere()
    out = _repair(v, f)
    assert out.report.status == "already_solid"
    assert len(out.faces) == len(f)
    assert out.report.matches == [] and out.report.holes == []


def test_repair_is_invariant_under_rigid_motion():
    v, f = meshes.cracked_cube(size=20.0, gap=0.05, seed=3)
    rng = np.random.default_rng(7)
    q, _ = np.linalg.qr(rng.normal(size=(3, 3)))
    q *= np.sign(np.linalg.det(q))
    moved = (v @ q.T + np.array([100.0, -40.0, 7.0])).astype(np.float32).astype(np.float64)
    a, b = _repair(v, f), _repair(moved, f)
    _assert_solid(b, 8000.0)
    assert b.report.verification.volume == pytest.approx(a.report.verification.volume, rel=1e-3)
    n_a = sum(m.accepted for m in a.report.matches)
    n_b = sum(m.accepted for m in b.report.matches)
    assert abs(n_a - n_b) <= 2


@pytest.mark.parametrize("seed", range(5))
def test_bad_added_faces_counted_locally_equal_the_whole_mesh_count(seed):
    from worker.repair.holes.conflicts import bad_added_faces as _bad_added_faces
    from worker.repair.holes.conflicts import bad_edge_faces as _bad_edge_faces

    rng = np.random.default_rng(seed)
    _, f = meshes.uv_sphere(n_around=12, n_rings=8)
    # added faces: copies of existing faces both ways round (a repeated directed edge, a
    # third face on an edge) and random triangles among a few vertices
    picks = f[rng.choice(len(f), 6, replace=False)]
    few = rng.choice(int(f.max()) + 1, 8, replace=False)
    random = np.array([rng.choice(few, 3, replace=False) for _ in range(10)])
    added = np.concatenate([picks[:3], picks[3:, ::-1], random])
    faces = np.concatenate([f, added])
    expected = _bad_edge_faces(faces)[len(f):]
    assert expected.any() and not expected.all()
    np.testing.assert_array_equal(_bad_added_faces(faces, len(f)), expected)


def test_repair_stray_flat_pieces_never_read_as_inside_out():
    """Flat shells have volume 0 up to rounding; summed as Σ(a·(b×c))/6 or as Σ(a·(b×c)/6)
    (readers do both) no shell may come out negative."""
    rng = np.random.default_rng(7)
    v, f = meshes.uv_sphere()
    parts_v, parts_f, n = [v], [f], len(v)
    for _ in range(40):
        corner = rng.uniform(30.0, 90.0, 3)
        u, w = rng.normal(size=(2, 3))
        quad = corner + np.array([[0, 0, 0], u, u + w, w]) * rng.uniform(0.3, 2.0)
        parts_v.append(quad)
        parts_f.append(np.array([[0, 1, 2], [0, 2, 3]]) + n)
        n += 4
    out = _repair(np.vstack(parts_v), np.vstack(parts_f))
    assert out.report.ok, out.report.reason
    from worker.repair.finish.shells import face_shells

    n_shells, shell = face_shells(out.faces, len(out.vertices))
    a, b, c = (out.vertices[out.faces[:, k]] for k in range(3))
    six = np.einsum("ij,ij->i", a, np.cross(b, c))
    assert n_shells == 41
    assert (np.bincount(shell, weights=six, minlength=n_shells) / 6.0 >= 0).all()
    assert (np.bincount(shell, weights=six / 6.0, minlength=n_shells) >= 0).all()


def test_sliver_shell_a_few_float32_steps_thick_is_not_left_inside_out():
    from worker.repair.finish.flat_shells import orient_flat_shells as _flat_shells_facing_out
    from worker.repair.finish.shells import face_shells, shell_volumes
    from worker.repair.finish.verify import to_float32_welded

    v, f = meshes.uv_sphere()
    # a tetrahedron 1.5e-4 mm high at 80 mm (16 float32 steps), wound inside out: compact
    # enough to pass for a solid (volume / area^1.5 = 2e-5), thinner than rounding can tell
    tet = np.array([[80.0, 0, 0], [81.4, 0, 0], [80.0, 1.4, 0], [80.4, 0.4, 1.5e-4]])
    inside_out = np.array([[0, 1, 2], [0, 3, 1], [1, 3, 2], [2, 3, 0]])  # base normal +z, towards the apex
    v, f = to_float32_welded(np.vstack([v, tet]), np.vstack([f, inside_out + len(v)]))
    n, shell = face_shells(f, len(v))
    assert shell_volumes(v, f, shell, n)[1] < 0
    out = _flat_shells_facing_out(v, f)
    volumes = shell_volumes(v, out, shell, n)
    assert volumes[1] >= 0
    np.testing.assert_array_equal(out[shell == 0], f[shell == 0])


def test_repair_cylinder_missing_its_whole_curved_face_is_repaired_not_refused():
    """Two caps only: the band between their loops lies on the cylinder through them, so
    its area counts as given (it is far more than the caps' and would read as invented)."""
    n, r, h = 48, 5.0, 30.0
    phi = np.linspace(0, 2 * np.pi, n, endpoint=False)
    ring = np.column_stack([r * np.cos(phi), r * np.sin(phi)])
    v = np.vstack([np.column_stack([ring, np.zeros(n)]), np.column_stack([ring, np.full(n, h)]),
                   [[0, 0, 0], [0, 0, h]]])
    j, jn = np.arange(n), (np.arange(n) + 1) % n
    f = np.vstack([np.column_stack([np.full(n, 2 * n), jn, j]),  # bottom, facing -z
                   np.column_stack([np.full(n, 2 * n + 1), n + j, n + jn])])  # top, facing +z
    out = _repair(v, f)
    prism = 0.5 * n * r**2 * np.sin(2 * np.pi / n) * h
    assert out.report.status == "repaired", out.report.reason
    _assert_solid(out, prism, rel=1e-3)
    assert {hole.method for hole in out.report.holes} == {"dp_refined_cylinder"}


def test_flipped_components_located_like_one_scan_per_component():
    """The faces grouped once give each flipped component the faces, centroid and box that scanning
    every face for it gives (components interleaved in the face order, one left out)."""
    from worker.repair.finish.report_items import flipped_component, flipped_components

    v0, f0 = meshes.cube(2.0)
    pieces = [(v0 + [3.0 * k, 0.5 * k, 0.0], f0 + 8 * k) for k in range(5)]
    v = np.concatenate([p[0] for p in pieces])
    f = np.concatenate([p[1] for p in pieces])
    rng = np.random.default_rng(3)
    order = rng.permutation(len(f))
    f, component = f[order], np.repeat(np.arange(5), 12)[order]
    flipped = [4, 0, 2]
    got = flipped_components(flipped, v, f, component)
    assert got == [flipped_component(c, v, f[component == c]) for c in flipped]
    assert [g.faces for g in got] == [12, 12, 12]
    assert got[0].bbox_min == (12.0, 2.0, 0.0) and got[0].bbox_max == (14.0, 4.0, 2.0)
    assert flipped_components([], v, f, component) == []
