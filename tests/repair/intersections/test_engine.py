"""Intersection removal and CSG against manifold3d's own booleans (issue 10's cases)."""

from __future__ import annotations

import numpy as np
import pytest

from tests.repair.intersections.helpers import (
    Mesh,
    assert_matches,
    assert_solid,
    crossing_face_pairs,
    reference,
    volume,
)
from tests.repair.intersections.shapes import (
    box,
    dodecahedron_vertices,
    eight_cubes,
    five_tetrahedra,
    join,
    moved,
    rotation,
    uv_sphere,
)
from worker.repair.intersections import IntersectionResult, boolean_all, boolean_meshes, resolve_intersections
from worker.repair.report import IntersectionReport

OPS = ("union", "intersection", "difference")


def check_against_manifold(results: dict[str, IntersectionResult], meshes: list[Mesh]) -> None:
    for op in OPS:
        got = results[op]
        want = reference(meshes, op)
        assert got.report.closed, (op, got.report.flags[:3])
        assert_solid(got.vertices, got.faces, allow_empty=len(want[1]) == 0)
        assert_matches((got.vertices, got.faces), want)
        assert crossing_face_pairs(got.vertices, got.faces) == 0
        assert got.source_face.shape == (len(got.faces),)


@pytest.mark.parametrize("degrees", [0.0001, 0.001, 0.05, 15.0])
def test_boolean_all_cubes_rotated_fig20(degrees: float) -> None:
    a = box()
    b = moved(box(), rotation(np.array([0.3, 0.5, 0.8]), degrees))
    results = boolean_all([a, b])
    for r in results.values():
        # valid solid or an explicit flag, never a silent broken mesh
        assert r.report.closed or r.report.status == "flagged"
        if degrees < 1:
            assert r.report.status == "flagged"  # grazing edges: new-vertex tolerance over the maximum (Fig. 19)
            assert {f.kind for f in r.report.flags} >= {"grazing_edge"}
    check_against_manifold(results, [a, b])


def test_boolean_intersection_five_tetrahedra_is_icosahedron_fig22() -> None:
    tets = five_tetrahedra()
    dodeca = dodecahedron_vertices()
    for v, _ in tets:
        assert np.min(np.linalg.norm(v[:, None] - dodeca[None], axis=2), axis=1).max() < 1e-12
    results = boolean_all(tets)
    check_against_manifold(results, tets)
    ico = results["intersection"]
    assert len(ico.vertices) == 12 and len(ico.faces) == 20
    # no duplicated vertices: every pair further apart than the icosahedron's edge / 2
    d = np.linalg.norm(ico.vertices[:, None] - ico.vertices[None], axis=2)
    assert d[np.triu_indices(12, 1)].min() > 0.5
    r = np.linalg.norm(ico.vertices, axis=1)
    assert np.ptp(r) < 1e-12


def test_boolean_all_eight_cubes_fig21() -> None:
    a = eight_cubes((0.0, 0.0, 0.0))
    b = eight_cubes((0.5, 0.3, 0.2))  # touching faces at x = 1.5 (coplanar, opposite) as well as overlaps
    results = boolean_all([a, b])
    check_against_manifold(results, [a, b])
    rep = results["union"].report
    assert rep.pairs_considered == 96 * 96
    assert rep.pairs_rejected_by_boxes + rep.pairs_tested == rep.pairs_considered
    assert rep.pairs_intersecting > 0 and rep.pairs_coplanar > 0


@pytest.mark.parametrize(
    ("name", "other"),
    [
        ("sharing_a_face", box((0, 0, 1), (1, 1, 2))),
        ("cube_on_cube", box((0.3, 0.2, 1), (1.3, 1.2, 2))),
        ("offset_coplanar_inside", box((0.25, 0.1, 0.25), (0.75, 0.6, 1.0))),
        ("same_cube", box()),
        ("coplanar_sides", box((0.5, 0, 0), (1.5, 1, 1))),
        ("small_on_top", box((0.2, 0.2, 1), (0.6, 0.7, 1.4))),
    ],
)
def test_boolean_all_coplanar_faces_fig26(name: str, other: Mesh) -> None:
    meshes = [box(), other]
    check_against_manifold(boolean_all(meshes), meshes)


def test_boolean_all_overlapping_spheres() -> None:
    a = uv_sphere(1.0, (0, 0, 0), 12)
    b = uv_sphere(0.8, (0.9, 0.3, 0.1), 10)
    check_against_manifold(boolean_all([a, b]), [a, b])


def test_boolean_meshes_three_solids_difference() -> None:
    meshes = [box((0, 0, 0), (2, 2, 2)), uv_sphere(0.7, (1, 1, 2), 10), box((-0.5, 0.5, 0.5), (0.5, 1.5, 1.5))]
    for op in OPS:
        r = boolean_meshes(meshes, op)  # type: ignore[arg-type]
        want = reference(meshes, op)
        assert_solid(r.vertices, r.faces, allow_empty=len(want[1]) == 0)
        assert_matches((r.vertices, r.faces), want)


def test_resolve_two_overlapping_shells() -> None:
    a = box()
    b = moved(box(), rotation(np.array([1.0, 2.0, 3.0]), 30), shift=(0.4, 0.3, 0.2))
    r = resolve_intersections(*join(a, b))
    assert_solid(r.vertices, r.faces)
    assert_matches((r.vertices, r.faces), reference([a, b], "union"))
    assert r.report.status == "done" and r.report.shells_in == 2 and r.report.shells_out == 1
    assert r.report.shells_merged == 2 and r.report.faces_removed_interior > 0
    assert r.report.area_removed_interior > 0
    assert crossing_face_pairs(r.vertices, r.faces) == 0


def test_resolve_keeps_cavity_shell() -> None:
    outer = box((0, 0, 0), (3, 3, 3))
    cv, cf = box((1, 1, 1), (2, 2, 2))
    cavity = (cv, cf[:, ::-1].copy())  # inward shell
    over = box((2.5, 0.5, 0.5), (4, 2.5, 2.5))  # overlaps the outer shell only
    r = resolve_intersections(*join(outer, cavity, over))
    assert_solid(r.vertices, r.faces)
    want_volume = 27 - 1 + (1.5 * 2 * 2 - 0.5 * 2 * 2)
    assert abs(volume(r.vertices, r.faces) - want_volume) < 1e-9
    assert r.report.shells_out == 2  # the merged outer solid and the cavity


def test_resolve_nonintersecting_mesh_unchanged() -> None:
    v, f = join(box(), box((2, 0, 0), (3, 1, 1)), uv_sphere(0.5, (5, 0, 0), 8))
    r = resolve_intersections(v, f)
    assert r.vertices.tobytes() == v.tobytes() and r.faces.tobytes() == f.tobytes()
    assert r.report.status == "done" and r.report.pairs_intersecting == 0
    assert r.report.pairs_considered == len(f) * (len(f) - 1) // 2
    assert r.report.shells_in == r.report.shells_out == 3


def test_resolve_removes_nested_shell() -> None:
    r = resolve_intersections(*join(box((0, 0, 0), (3, 3, 3)), box((1, 1, 1), (2, 2, 2))))
    assert len(r.faces) == 12 and abs(volume(r.vertices, r.faces) - 27) < 1e-12


def test_boolean_meshes_disjoint_intersection_is_empty() -> None:
    r = boolean_meshes([box(), box((2, 2, 2), (3, 3, 3))], "intersection")
    assert r.faces.shape == (0, 3) and r.vertices.shape == (0, 3)
    assert r.report.closed


def test_report_defaults_validate() -> None:
    rep = IntersectionReport()
    assert rep.status == "not_run" and rep.flags == []
    IntersectionReport.model_validate_json(rep.model_dump_json())


def test_boolean_meshes_rejects_bad_input() -> None:
    v, f = box()
    with pytest.raises(ValueError):
        boolean_meshes([(v, f)], "xor")  # type: ignore[arg-type]
    with pytest.raises(ValueError):
        resolve_intersections(v, f + 100)
