"""verify_solid: one-defect solids with exact measures, judged at float32 as STL stores them."""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest
import trimesh
from hypothesis import given, settings
from hypothesis import strategies as st

from worker.repair.finish.verify import (
    signed_volume,
    status_from_manifold3d,
    to_float32_welded,
    verify_solid,
    verify_welded,
)
from worker.repair.topology.adjacency import edge_face_adjacency

SCORER = Path(__file__).resolve().parents[3] / "shared" / "bench" / "score.py"


def unit_cube(offset: tuple[float, float, float] = (0.0, 0.0, 0.0)) -> tuple[np.ndarray, np.ndarray]:
    box = trimesh.creation.box(bounds=[(0, 0, 0), (1, 1, 1)])
    return np.asarray(box.vertices) + offset, np.asarray(box.faces, dtype=np.int64)


def two_cubes(dx: float) -> tuple[np.ndarray, np.ndarray]:
    """[0,1]^3 and [1 + dx, 2]x[0,1]x[0,1] (the second cube's left side at x = 1 + dx)."""
    v, f = unit_cube()
    right = v.copy()
    right[:, 0] = np.where(v[:, 0] == 0, 1.0 + dx, 2.0)
    return np.concatenate([v, right]), np.concatenate([f, f + len(v)])


def test_verify_closed_cube():
    report = verify_solid(*unit_cube())
    assert report.reasons == []
    assert report.manifold3d_ok and report.manifold3d_status == "no_error"
    assert report.watertight and report.winding_consistent and report.outward
    assert report.volume == pytest.approx(1.0, abs=1e-9)
    assert report.surface_area == pytest.approx(6.0, abs=1e-9)
    assert (report.genus, report.shells, report.boundary_edges, report.nonmanifold_edges) == (0, 1, 0, 0)
    assert report.float32_roundtrip


def test_verify_soup_is_welded_first():
    v, f = unit_cube()
    report = verify_solid(v[f].reshape(-1, 3), np.arange(36).reshape(12, 3))
    assert report.reasons == [] and report.genus == 0


def test_verify_cube_missing_face():
    v, f = unit_cube()
    report = verify_solid(v, f[1:])
    assert not report.watertight and not report.manifold3d_ok
    assert report.boundary_edges == 3 and report.genus is None
    assert "not watertight: 3 boundary, 0 non-manifold edges" in report.reasons
    assert report.manifold3d_status == "not_manifold"
    assert any(r.startswith("manifold3d rejects: not_manifold") for r in report.reasons)


@pytest.mark.parametrize(
    ("spelling", "ours"),
    [
        ("NoError", "no_error"),  # 3.x: Error.NoError's name
        ("Error.NoError", "no_error"),  # 3.x: str(status)
        ("No error", "no_error"),  # 4.x: str(status)
        ("NotManifold", "not_manifold"),
        ("Not manifold", "not_manifold"),  # 4.x: ManifoldError's message
        ("exception: ManifoldError: Not manifold", "not_manifold"),  # the bench scorer's spelling of it
        ("NonFiniteVertex", "non_finite_vertex"),
        ("Non-finite vertex", "non_finite_vertex"),
        ("MergeIndexOutOfBounds", "merge_index_out_of_bounds"),
        ("ResultTooLarge", "result_too_large"),
        ("segmentation of the universe", "exception"),
        ("", "exception"),
    ],
)
def test_status_from_manifold3d_maps_every_spelling(spelling, ours):
    assert status_from_manifold3d(spelling) == ours


def test_verify_inside_out_cube():
    v, f = unit_cube()
    report = verify_solid(v, f[:, ::-1])
    assert report.watertight and report.winding_consistent
    assert not report.outward
    assert report.volume == pytest.approx(-1.0, abs=1e-9)
    assert "signed volume <= 0 (inward or inside-out)" in report.reasons


def test_verify_one_flipped_face():
    v, f = unit_cube()
    f = f.copy()
    f[4] = f[4, ::-1]
    report = verify_solid(v, f)
    assert report.watertight and not report.winding_consistent
    assert any(r.startswith("inconsistent winding: 3 directed edges") for r in report.reasons)


def test_verify_nonmanifold_fin():
    v, f = unit_cube()
    v2 = np.concatenate([v, [[0.5, 0.5, 3.0]]])
    # a fin on the cube's edge between corners 0 and 1
    report = verify_solid(v2, np.concatenate([f, [[0, 1, 8]]]))
    assert report.nonmanifold_edges == 1 and report.boundary_edges == 2
    assert not report.watertight and not report.manifold3d_ok


def test_verify_torus_genus_one():
    torus = trimesh.creation.torus(major_radius=10.0, minor_radius=3.0)
    report = verify_solid(np.asarray(torus.vertices), np.asarray(torus.faces))
    assert report.reasons == []
    assert (report.genus, report.shells) == (1, 1)
    assert report.volume == pytest.approx(2 * np.pi**2 * 10 * 9, rel=0.02)


def test_verify_two_disjoint_cubes():
    report = verify_solid(*two_cubes(dx=0.5))
    assert report.reasons == []
    assert (report.shells, report.genus) == (2, 0)
    assert report.volume == pytest.approx(1.5, abs=1e-9)


def test_verify_gap_below_float32_glues_cubes():
    """A 1e-10 gap is two clean shells in float64; STL's float32 closes it, so the shared
    side's edges get four faces each -- verify judges the stored mesh. (manifold3d
    pairs the four half-edges and accepts it; the edge count does not.)"""
    v, f = two_cubes(dx=1e-10)
    assert len(np.unique(v, axis=0)) == 16  # distinct in float64
    report = verify_solid(v, f)
    assert (report.nonmanifold_edges, report.boundary_edges) == (4, 0)
    assert not report.watertight and not report.winding_consistent
    assert "not watertight: 0 boundary, 4 non-manifold edges" in report.reasons
    assert report.shells == 1
    assert len(to_float32_welded(v, f)[0]) == 12


def test_verify_crack_below_float32_closes():
    """The other way round: a corner copy 1e-12 off is a crack in float64, none in STL."""
    v, f = unit_cube((1.0, 2.0, 3.0))  # away from 0, where float32 steps are ~1e-7
    v2 = np.concatenate([v, v[[0]] + 1e-12])
    f2 = f.copy()
    f2[f2 == 0] = np.where(np.arange((f2 == 0).sum()) % 2 == 0, 0, 8)
    assert len(np.unique(v2, axis=0)) == 9
    assert trimesh.Trimesh(v2, f2, process=False).is_watertight is False
    assert verify_solid(v2, f2).reasons == []


@pytest.mark.parametrize(
    ("vertices", "faces", "reason"),
    [
        (np.zeros((0, 3)), np.zeros((0, 3), np.int64), "mesh has no faces"),
        (np.zeros((3, 3)), np.array([[0, 1, 5]]), "face index out of range"),
    ],
    ids=["empty", "out-of-range"],
)
def test_verify_unusable_input_is_a_report(vertices, faces, reason):
    report = verify_solid(vertices, faces)
    assert not report.manifold3d_ok and report.manifold3d_status == "not_run"
    assert report.reasons[0].startswith(reason)


@pytest.mark.parametrize("bad", [np.nan, np.inf, 1e300], ids=["nan", "inf", "beyond-float32"])
def test_verify_non_finite_vertex_is_a_report(bad):
    v, f = unit_cube()
    v[3, 1] = bad
    report = verify_solid(v, f)
    assert report.manifold3d_status == "non_finite_vertex"
    assert any(r.startswith("manifold3d rejects: non_finite_vertex") for r in report.reasons)


def test_signed_volume_and_float32_weld():
    v, f = unit_cube((0.1, 0.2, 0.3))
    assert signed_volume(v, f) == pytest.approx(1.0, abs=1e-12)
    assert signed_volume(v, f[:, ::-1]) == pytest.approx(-1.0, abs=1e-12)
    v32, f32 = to_float32_welded(v[f].reshape(-1, 3), np.arange(36).reshape(12, 3))
    assert len(v32) == 8 and np.array_equal(v32, v32.astype(np.float32))
    assert np.array_equal(v32[f32], v.astype(np.float32)[f])


@pytest.mark.skipif(not SCORER.exists(), reason="shared/bench/score.py not present")
def test_verify_agrees_with_benchmark_scorer():
    """Same definitions as the scorer's topology() and manifold3d_check()."""
    sys.path.insert(0, str(SCORER.parent))
    try:
        import score
    finally:
        sys.path.remove(str(SCORER.parent))
    v, f = unit_cube()
    cases = [
        two_cubes(0.5),
        two_cubes(1e-10),
        (v, f[1:]),
        (v, f[:, ::-1]),
        (np.asarray(trimesh.creation.torus(5.0, 1.0).vertices), np.asarray(trimesh.creation.torus(5.0, 1.0).faces)),
    ]
    for vertices, faces in cases:
        ours = verify_solid(vertices, faces)
        v32, f32 = score._dedupe_vertices(vertices.astype(np.float32).astype(np.float64), faces)
        theirs = score.topology(v32, f32)
        ok, status, _, _ = score.manifold3d_check(v32, f32)
        assert ours.manifold3d_ok == ok and ours.manifold3d_status == status_from_manifold3d(status)
        assert ours.watertight == theirs["watertight"]
        assert ours.boundary_edges == theirs["boundary_edges"]
        assert ours.nonmanifold_edges == theirs["nonmanifold_edges"]
        assert ours.winding_consistent == theirs["winding_consistent"]
        assert ours.outward == theirs["outward"]
        assert ours.volume == theirs["signed_volume"]
        assert ours.surface_area == theirs["area"]
        assert ours.shells == theirs["n_shells"]
        assert ours.genus == theirs["genus"]


@settings(max_examples=20, deadline=None)
@given(seed=st.integers(0, 2**32 - 1))
def test_verify_invariant_under_exact_motions_and_permutations(seed):
    """Metamorphic: integer translations, axis permutations (with a reflection fix-up),
    vertex and face permutations and corner rotations leave every measure unchanged."""
    torus = trimesh.creation.torus(major_radius=8.0, minor_radius=2.0, major_sections=16, minor_sections=8)
    v = np.round(np.asarray(torus.vertices) * 64) / 64  # exact in float32 before and after moving
    f = np.asarray(torus.faces, dtype=np.int64)
    base = verify_solid(v, f)
    rng = np.random.default_rng(seed)
    axes = rng.permutation(3)
    moved = v[:, axes] + rng.integers(-100, 100, 3)
    odd = int(np.sign(np.linalg.det(np.eye(3)[axes]))) < 0
    vperm = rng.permutation(len(v))
    inv = np.empty_like(vperm)
    inv[vperm] = np.arange(len(v))
    faces = inv[f][rng.permutation(len(f))]
    faces = np.stack([np.roll(face, s) for face, s in zip(faces, rng.integers(0, 3, len(faces)), strict=True)])
    if odd:
        faces = faces[:, ::-1]
    other = verify_solid(moved[vperm], faces)
    assert other.reasons == base.reasons == []
    assert (other.genus, other.shells, other.watertight) == (base.genus, base.shells, base.watertight)
    assert other.volume == pytest.approx(base.volume, rel=1e-9)
    assert other.surface_area == pytest.approx(base.surface_area, rel=1e-9)


def _with_flipped_face(v: np.ndarray, f: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    f = f.copy()
    f[4] = f[4, ::-1]
    return v, f


def _with_fin(v: np.ndarray, f: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    return np.concatenate([v, [[0.5, 0.5, 3.0]]]), np.concatenate([f, [[0, 1, 8]]])


@pytest.mark.parametrize(
    "mesh",
    [
        unit_cube(),
        two_cubes(dx=0.5),
        (unit_cube()[0], unit_cube()[1][1:]),  # open
        (unit_cube()[0], unit_cube()[1][:, ::-1]),  # inside out
        _with_flipped_face(*unit_cube()),  # inconsistent
        _with_fin(*unit_cube()),  # an edge of 3 faces: counted again, not taken from the sort
        (np.asarray(trimesh.creation.torus(10.0, 3.0).vertices), np.asarray(trimesh.creation.torus(10.0, 3.0).faces)),
    ],
)
def test_verify_welded_with_the_topology_edge_sort_reports_the_same(mesh):
    v, f = to_float32_welded(*mesh)
    plain = verify_welded(v, f)
    assert verify_welded(v, f, edge_face_adjacency(f)) == plain
    assert verify_solid(*mesh) == plain
