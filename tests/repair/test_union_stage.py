"""The pipeline's intersection stage: overlapping shells in one file come out as their union."""

from __future__ import annotations

import json

import manifold3d
import numpy as np
import pytest

from tests import meshes
from tests.repair.intersections.helpers import to_manifold64
from tests.repair.intersections.shapes import box
from worker.repair.finish import union
from worker.repair.finish.union import KEPT_NEAR, LOST_DIAGONAL_FRACTION, _lost_pieces, union_shells
from worker.repair.finish.verify import signed_volume
from worker.repair.intersections.geometry import face_components
from worker.repair.params import RepairParams
from worker.repair.pipeline import repair_arrays
from worker.repair.report import FACE_KINDS, InputReport


def _repair(vertices, faces, **params):
    params.setdefault("remove_intersections", True)
    return repair_arrays(vertices, faces, InputReport(format="test"), params=RepairParams(**params))


def _two_overlapping_cubes(offset=(4.0, 3.0, 2.0)):
    va, fa = meshes.cube(10.0)
    vb, fb = meshes.cube(10.0)
    return np.concatenate([va, vb + offset]), np.concatenate([fa, fb + len(va)])


def _manifold_union_volume(vertices, faces, n_first):
    def solid(v, f):
        return manifold3d.Manifold(manifold3d.Mesh(vert_properties=np.ascontiguousarray(v, np.float32),
                                                   tri_verts=np.ascontiguousarray(f, np.uint32)))
    fa, fb = faces[:n_first], faces[n_first:] - faces[n_first:].min()
    return (solid(vertices[: fa.max() + 1], fa) + solid(vertices[fa.max() + 1:], fb)).volume()


def test_repair_overlapping_cubes_gives_their_union():
    v, f = _two_overlapping_cubes()
    out = _repair(v, f)
    r = out.report
    assert r.status == "repaired" and r.verification.watertight and r.verification.manifold3d_ok
    assert r.verification.shells == 1
    assert r.intersections.pairs_intersecting > 0 and r.intersections.faces_removed_interior > 0
    assert r.verification.volume == pytest.approx(_manifold_union_volume(v, f, 12), rel=1e-6)
    assert signed_volume(out.vertices, out.faces) == pytest.approx(2000 - 6 * 7 * 8, rel=1e-6)
    assert any(item.kind == "interior_faces" for item in r.removed)
    assert (out.face_kind == FACE_KINDS.index("intersection")).any()


def test_repair_without_remove_intersections_keeps_both_cubes():
    v, f = _two_overlapping_cubes()
    r = _repair(v, f, remove_intersections=False).report
    assert r.intersections.status == "not_run" and r.verification.shells == 2
    assert r.verification.volume == pytest.approx(2000.0)


def test_repair_of_disjoint_solids_is_unchanged_by_the_stage():
    v, f = _two_overlapping_cubes(offset=(30.0, 0.0, 0.0))
    on, off = _repair(v, f), _repair(v, f, remove_intersections=False)
    assert on.report.status == off.report.status == "already_solid"
    assert on.report.intersections.pairs_intersecting == 0
    assert np.array_equal(on.vertices, off.vertices) and np.array_equal(on.faces, off.faces)


def test_repair_keeps_a_cavity_shell_through_the_union():
    va, fa = meshes.cube(10.0)
    vb, fb = meshes.cube(2.0)
    v, f = np.concatenate([va, vb + 4.0]), np.concatenate([fa, fb + len(va)])
    r = _repair(v, f).report  # a shell nested once is a cavity (shells stage), and the union keeps it
    assert r.verification.shells == 2 and r.verification.volume == pytest.approx(1000.0 - 8.0)
    assert r.intersections.faces_removed_interior == 0


def test_cli_remove_intersections_is_on_by_default_and_the_flag_turns_it_off(tmp_path):
    from worker.cli import main

    v, f = _two_overlapping_cubes()
    (tmp_path / "in.stl").write_bytes(meshes.stl_bytes(v, f))
    for flags, shells in (([], 1), (["--remove-intersections"], 1), (["--no-remove-intersections"], 2)):
        report = tmp_path / f"{len(flags)}{''.join(flags)}.json"
        assert main(["repair", str(tmp_path / "in.stl"), "-o", str(tmp_path / "out.stl"), "--report", str(report),
                     "-q", *flags]) == 0
        assert json.loads(report.read_text())["verification"]["shells"] == shells


@pytest.mark.parametrize("shift", [(10.0, 0.0, 0.0), (10.0, 4.0, 3.0)], ids=["whole_face", "part_of_a_face"])
def test_repair_keeps_solids_that_only_touch_as_two_bodies(shift):
    # face to face, no volume in common: each body keeps its own surface (the contact included), so
    # the input's faces all stay where they were; the print is the same as the fused solid's
    v, f = _two_overlapping_cubes(offset=shift)
    out = _repair(v, f)
    r = out.report
    assert r.verification.watertight and r.verification.manifold3d_ok
    assert r.verification.shells == 2
    # the separate stage pushes the shared vertices' copies a hair into their own body
    assert r.verification.volume == pytest.approx(2000.0, rel=1e-4)
    assert r.intersections.faces_removed_interior == 0
    # the contact plane x = 10 is covered twice, once by each body, facing opposite ways
    tri = out.vertices[out.faces]
    normal = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    on_contact = np.all(np.abs(tri[:, :, 0] - 10.0) < 1e-3, axis=1)
    area = 0.5 * np.linalg.norm(normal, axis=1)
    # cube A's +x face and cube B's -x face, whole (cut where they overlap, if they only partly do)
    assert area[on_contact & (normal[:, 0] > 0)].sum() == pytest.approx(100.0, rel=1e-4)
    assert area[on_contact & (normal[:, 0] < 0)].sum() == pytest.approx(100.0, rel=1e-4)


def test_removed_input_is_checked_against_the_input_s_own_winding_number(monkeypatch: pytest.MonkeyPatch) -> None:
    # a union may remove what the input itself encloses (|w| >= 1 just off it on both sides), never
    # what only the gap filling's faces enclose
    v, f = meshes.cube(10.0)
    kind = np.full(len(f), FACE_KINDS.index("original"), np.int8)
    inside = np.array([[[4.0, 4.0, 5.0], [6.0, 4.0, 5.0], [5.0, 6.0, 5.0]]])  # a piece inside the cube
    assert _lost_pieces(v, f, kind, inside, np.array([0]), (v, f)).sum() == 0
    open_box = kind.copy()
    open_box[np.all(np.isclose(v[f][:, :, 2], 10.0), axis=1)] = FACE_KINDS.index("hole")  # its lid filled
    near_lid = inside + (0.0, 0.0, 4.9)
    assert _lost_pieces(v, f, open_box, near_lid, np.array([0]), (v, f)).sum() == 1
    mid_lid = inside + (0.0, 0.0, 5.0 - 0.5 * LOST_DIAGONAL_FRACTION * np.sqrt(3) * 10.0)
    assert _lost_pieces(v, f, open_box, mid_lid, np.array([0]), (v, f)).sum() == 1
    # within the faithful gate of the result's surface (the lid) and of the input's open rim (a fold
    # of the fill over the rim): not lost, whether every piece is tested or only the largest can be
    # (over SHEET_WORK); with no result near it is
    gate = LOST_DIAGONAL_FRACTION * np.sqrt(3) * 10.0
    rim = np.array([[[0.2 * gate, 4.0, 10 - 0.2 * gate], [0.2 * gate, 6.0, 10 - 0.2 * gate],
                     [0.4 * gate, 5.0, 10 - 0.2 * gate]]])
    assert _lost_pieces(v, f, open_box, rim, np.array([0]), (v, f)).sum() == 0
    assert _lost_pieces(v, f, open_box, rim, np.array([0]), (v[:0], f[:0])).sum() == 1
    monkeypatch.setattr(union, "SHEET_WORK", 0)
    monkeypatch.setattr(union, "EXACT_SHEET_WORK", 0)
    assert not _lost_pieces(v, f, open_box, rim, np.array([0]), (v, f)).any()
    assert _lost_pieces(v, f, open_box, rim, np.array([0]), (v[:0], f[:0])) is None
    assert _lost_pieces(v, f, open_box, mid_lid, np.array([0]), (v, f)) is None


def test_many_removed_pieces_over_the_old_work_limit_are_each_decided() -> None:
    """400 pieces inside a closed sphere and one, the largest, outside it: 28 x pieces x faces is over
    the 40M exact point-face pairs that main tested at most (it refused the union for the lost piece
    among the largest); the fast winding number decides every piece (fails on main: None)."""
    v, f = meshes.uv_sphere(80, 40)
    assert 28 * 401 * len(f) > 40_000_000
    kind = np.full(len(f), FACE_KINDS.index("original"), np.int8)
    rng = np.random.default_rng(5)
    centres = rng.uniform(-4.0, 4.0, (400, 3))
    inside = centres[:, None, :] + rng.uniform(-0.5, 0.5, (400, 3, 3))
    outside = np.array([[[12.0, -3.0, 0.0], [12.0, 3.0, 0.0], [13.0, 0.0, 4.0]]])
    pieces = np.concatenate([inside, outside])

    lost = _lost_pieces(v, f, kind, pieces, np.zeros(len(pieces), np.int64), (v, f))

    assert lost is not None and lost.tolist() == [False] * 400 + [True]


def test_double_sided_solids_whose_union_drops_what_they_do_not_enclose_keep_their_surface():
    """Two overlapping cubes given double-sided (every face also with the opposite orientation, as a
    soup of sheets): their own winding number is 0 everywhere, so they enclose nothing and the union
    would drop input surface the scorer counts (fails on main: the faces inside the other cube go)."""
    v, f = _two_overlapping_cubes()
    out = _repair(v, np.concatenate([f, f[:, ::-1]]))
    r = out.report
    assert r.status == "repaired" and r.verification.watertight and r.verification.shells == 2
    assert r.verification.volume == pytest.approx(2000.0, rel=1e-4)
    assert any("does not enclose" in w for w in r.warnings)
    # every input face's centroid and corners are on the output's surface
    from worker.repair.solidify.distance import points_within

    tri = v[f]
    points = np.concatenate([tri.mean(axis=1), tri.reshape(-1, 3)])
    assert points_within(points, out.vertices[out.faces], 1e-4).all()


def test_removed_input_within_the_merge_radius_of_the_result_is_kept_where_it_was():
    # a piece of a crack's fold, removed, whose points all lie within KEPT_NEAR of the result's faces:
    # the result keeps that surface (the scorer's distance), whatever the input's own enclosure
    v, f = meshes.cube(10.0)
    kind = np.full(len(f), FACE_KINDS.index("original"), np.int8)
    kind[np.all(np.isclose(v[f][:, :, 2], 10.0), axis=1)] = FACE_KINDS.index("hole")  # the lid is a fill
    diag = float(np.linalg.norm(np.ptp(v, axis=0)))
    piece = np.array([[[4.0, 4.0, 10.0], [6.0, 4.0, 10.0], [5.0, 6.0, 10.0]]])
    under = piece - (0.0, 0.0, 0.5 * KEPT_NEAR * diag)
    assert _lost_pieces(v, f, kind, under, np.array([0]), (v, f)).sum() == 0
    assert _lost_pieces(v, f, kind, piece - (0.0, 0.0, 2 * KEPT_NEAR * diag), np.array([0]), (v, f)).sum() == 1
    # a piece far from the result elsewhere: the union moved input surface, nothing is excused
    far_piece = np.array([[[4.0, 4.0, 5.0], [6.0, 4.0, 5.0], [5.0, 6.0, 5.0]]])
    both = np.concatenate([under, far_piece])
    assert _lost_pieces(v, f, kind, both, np.array([0, 1]), (v, f)).tolist() == [False, True]
    # the distance is to the result, not the input: without the lid in the result the piece is far
    assert _lost_pieces(v, f, kind, under, np.array([0]), (v, f[kind != FACE_KINDS.index("hole")])).sum() == 1


def test_over_the_face_budget_the_stage_reports_what_the_engine_would(monkeypatch: pytest.MonkeyPatch) -> None:
    """A mesh over budget.MAX_FACES is given up on before the engine is imported: same report, mesh kept."""
    from worker.repair.intersections import budget, engine

    v, f = _two_overlapping_cubes()
    monkeypatch.setattr(budget, "MAX_FACES", len(f) - 1)
    kind = np.zeros(len(f), np.int8)
    quick = union_shells(v, f, kind, takes_part=np.ones(len(f), bool))
    assert not quick.changed and quick.faces is f
    assert quick.report == engine.resolve_intersections(v, f).report
    assert quick.report.note and "work budget: faces" in quick.report.note


def test_repair_of_a_cube_with_a_corner_tetrahedron_on_its_edges_gives_the_cube():
    # the tetrahedron shares the cube's three edges at a corner (4 faces each: split, their slits filled
    # by fills folded onto the cube's faces) and lies on its three faces there: the union is the cube,
    # each covered piece kept once, though its layers' patches are chained from their neighbours
    from tests.repair.crossings import crossing_pairs
    from tests.repair.intersections.helpers import point_to_surface

    v = np.array([[x, y, z] for x in (0.0, 10.0) for y in (0.0, 10.0) for z in (0.0, 10.0)])
    cube = [[0, 6, 4], [0, 2, 6], [0, 3, 2], [0, 1, 3], [2, 7, 6], [2, 3, 7],
            [4, 6, 7], [4, 7, 5], [0, 4, 5], [0, 5, 1], [1, 5, 7], [1, 7, 3]]
    tetrahedron = [[0, 2, 4], [0, 1, 2], [4, 1, 0], [4, 2, 1]]  # corners 0, 10 x, 10 y, 10 z
    f = np.array(cube + tetrahedron)
    out = _repair(v, f)
    r = out.report
    assert r.intersections.closed and r.verification.watertight and r.verification.manifold3d_ok
    assert r.verification.shells == 1 and len(crossing_pairs(out.vertices, out.faces)) == 0
    vt = v[[0, 1, 2, 4]]  # the tetrahedron on its own vertices, for manifold3d
    ft = np.searchsorted([0, 1, 2, 4], f[12:])
    union = _manifold_union_volume(np.concatenate([v, vt]), np.concatenate([f[:12], ft + 8]), 12)
    assert r.verification.volume == pytest.approx(union, rel=1e-6)
    # the cube's surface (the input's outside) is all still there
    samples = np.random.default_rng(0).uniform(0.0, 10.0, (400, 3))
    samples[np.arange(400), np.arange(400) % 3] = np.where(np.arange(400) % 2, 10.0, 0.0)
    assert point_to_surface(samples, out.vertices, out.faces).max() < 1e-6


def test_repair_keeps_a_wall_of_no_thickness_across_a_tunnel_as_a_flat_shell():
    # a blind hole whose floor lies on the outer face: where they coincide the two layers are a wall
    # of no thickness with empty space on both sides. The union drops the layers (a tunnel through the
    # box, manifold3d's box minus the through hole); the input's wall comes back as flat shells of
    # their own, not as a second layer on the solid's face
    from tests.repair.crossings import crossing_pairs
    from tests.repair.intersections.helpers import point_to_surface, surface_samples

    box = manifold3d.Manifold.cube([10.0, 10.0, 10.0])
    mesh = (box - manifold3d.Manifold.cube([11.0, 4.0, 4.0]).translate([-2.0, 3.0, 3.0])).to_mesh()
    v = np.asarray(mesh.vert_properties, np.float64)[:, :3].copy()
    f = np.asarray(mesh.tri_verts, np.int64)
    v[np.isclose(v[:, 0], 9.0), 0] = 10.0  # the floor at x = 9 moved onto the face at x = 10
    out = _repair(v, f)
    r = out.report
    assert r.intersections.closed and r.verification.watertight and r.verification.manifold3d_ok
    assert len(crossing_pairs(out.vertices, out.faces)) == 0
    tri = out.vertices[out.faces]
    normal = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    area = 0.5 * np.linalg.norm(normal, axis=1)
    _, shells = face_components(out.faces, len(out.vertices))
    solid = shells == np.bincount(shells).argmax()
    through = box - manifold3d.Manifold.cube([14.0, 4.0, 4.0]).translate([-2.0, 3.0, 3.0])
    assert signed_volume(out.vertices, out.faces[solid]) == pytest.approx(through.volume(), rel=1e-5)
    on_face = np.all(np.abs(tri[:, :, 0] - 10.0) < 1e-3, axis=1)
    # the solid's face at x = 10 is one layer, with the tunnel's mouth open; the wall is flat shells
    assert area[solid & on_face & (normal[:, 0] > 0)].sum() == pytest.approx(84.0, rel=1e-4)
    assert not (solid & on_face & (normal[:, 0] < 0)).any()
    assert area[~solid & on_face & (normal[:, 0] > 0)].sum() == pytest.approx(16.0, rel=1e-4)
    assert point_to_surface(surface_samples(v, f, 2000), out.vertices, out.faces).max() < 1e-3


def test_farther_than_border_is_the_distance_to_every_border_edge():
    """The box query over the open border's edges finds what the distance to each of them says."""
    from worker.repair.finish.union import _farther_than_border

    rng = np.random.default_rng(5)
    vertices = rng.random((40, 3))
    faces = np.array([rng.choice(40, 3, replace=False) for _ in range(30)])  # a soup: most edges open
    points = rng.random((300, 3))
    reach = 0.08
    edges = np.sort(np.stack([faces, np.roll(faces, -1, axis=1)], axis=2).reshape(-1, 2), axis=1)
    uniq, count = np.unique(edges, axis=0, return_counts=True)
    a, b = vertices[uniq[count == 1, 0]], vertices[uniq[count == 1, 1]]
    d = b - a
    t = np.clip(np.einsum("pej,ej->pe", points[:, None] - a[None], d) / np.einsum("ej,ej->e", d, d), 0.0, 1.0)
    distance = np.linalg.norm(a[None] + t[..., None] * d[None] - points[:, None], axis=2).min(axis=1)
    far = _farther_than_border(points, vertices, faces, reach)
    assert 0 < far.sum() < len(points)
    assert np.array_equal(far, distance > reach)


def _prism_along_y(square, line_y):
    """Closed outward convex prism over the (x, z) polygon square, y from line_y[0] to line_y[-1]; its
    edge at the first corner has a vertex at every line_y (the faces on either side of it share them)."""
    sq = [tuple(map(float, p)) for p in square]
    pts: list[tuple[float, float, float]] = []

    def at(x, y, z):
        pts.append((x, y, z))
        return len(pts) - 1

    line = [at(sq[0][0], y, sq[0][1]) for y in line_y]
    ends = {i: (at(sq[i][0], line_y[0], sq[i][1]), at(sq[i][0], line_y[-1], sq[i][1])) for i in range(1, len(sq))}
    ends[0] = (line[0], line[-1])
    n = len(sq)
    polys = []
    for i in range(n):
        (a0, a1), (b0, b1) = ends[i], ends[(i + 1) % n]
        polys.append([b0, b1, *line[::-1]] if i == 0 else [a1, a0, *line] if i == n - 1 else [a0, b0, b1, a1])
    polys += [[ends[i][0] for i in range(n)], [ends[i][1] for i in range(n)]]
    v = np.array(pts)
    faces = []
    for poly in polys:  # fanned from a corner off the split edge, turned outward
        tri = np.array([[poly[0], poly[k], poly[k + 1]] for k in range(1, len(poly) - 1)])
        t = v[tri]
        if np.cross(t[:, 1] - t[:, 0], t[:, 2] - t[:, 0]).sum(axis=0) @ (v[poly].mean(axis=0) - v.mean(axis=0)) < 0:
            tri = tri[:, ::-1]
        faces.append(tri)
    return v, np.concatenate(faces).astype(np.int64)


def test_repair_plate_and_block_touching_along_an_edge_keeps_both_outward():
    # a plate and a block sharing an edge (four faces there, split by the topology stage into two borders
    # that match either way round with the same score): the tie goes to the match that keeps the input's
    # orientation; on main the block came out inside out and a box overlapping it was carved (not closed)
    line_y = (-1.0, -0.4, 0.3, 1.0)
    plate = _prism_along_y([(2, 0), (-2, 0), (-2, -1), (2, -1)], line_y)
    block = _prism_along_y([(2, 0), (2.5, 0.5), (3, 0), (2.5, -0.5)], line_y)
    ids = np.arange(len(block[0])) + len(plate[0])
    ids[: len(line_y)] = np.arange(len(line_y))  # the shared edge's points
    vb, fb = box((1.5, -0.5, 0.1), (2.6, 0.5, 1.0))
    v = np.concatenate([plate[0], block[0], vb])
    f = np.concatenate([plate[1], ids[block[1]], fb + len(plate[0]) + len(block[0])])
    out = _repair(v, f)
    r = out.report
    assert r.selection.components_flipped == []
    assert r.intersections.closed and r.verification.watertight and r.verification.manifold3d_ok
    want = (to_manifold64(*plate) + to_manifold64(*block) + to_manifold64(vb, fb)).volume()
    assert r.verification.volume == pytest.approx(want, rel=1e-5)
