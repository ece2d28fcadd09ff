"""Small holes across sharp edges of coarse tessellations (issue 11 item 3): a loop of fewer than
``fair_hole_min_vertices`` vertices over two or three surfaces gets the surfaces beside it
extended and the sharp edge or corner rebuilt, not the chord plane of the plain DP. Every solid
is built here from primitives."""

from __future__ import annotations

import numpy as np
import pytest
import trimesh

from tests.repair.surface import point_surface_distance
from tests.repair.test_holes import assert_closed_consistent, revolved_solid, volume
from worker.repair.holes.fill import fill_holes
from worker.repair.topology.borders import find_border_loops


def _filled(v: np.ndarray, f: np.ndarray, drop: np.ndarray):
    kept = np.delete(f, drop, axis=0)
    loops = list(find_border_loops(kept, np.zeros(len(kept), dtype=np.int64)).loops)
    return fill_holes(v, kept, loops), loops, len(kept)


def _distances(r, v: np.ndarray, f: np.ndarray, n_kept: int, drop: np.ndarray) -> tuple[float, float]:
    """Largest distance, relative to the diagonal, of the fill to the truth (v, f) (samples of
    its faces) and of the truth's points (samples of the dropped faces) to the filled mesh."""
    diag = float(np.linalg.norm(np.ptp(v, axis=0)))
    w = np.random.default_rng(0).dirichlet([1.0, 1.0, 1.0], 20)
    fill = np.einsum("sk,fkj->fsj", w, r.vertices[r.faces[n_kept:]]).reshape(-1, 3)
    truth = np.concatenate([np.einsum("sk,fkj->fsj", w, v[f[drop]]).reshape(-1, 3), v[np.unique(f[drop])]])
    out = point_surface_distance(np.concatenate([fill, r.vertices[len(v):]]), v, f).max()
    back = point_surface_distance(truth, r.vertices, r.faces).max()
    return out / diag, back / diag


@pytest.mark.parametrize("corner", range(8))
def test_box_corner_with_its_faces_dropped_gets_the_corner_back(corner):
    # every face at one corner of a 12-triangle box dropped: a loop of 4 or 5 vertices over
    # three planes (one side dropped whole where its diagonal ran to the corner); main's DP
    # cut the corner off along the chords (0.14-0.16 of the diagonal)
    box = trimesh.creation.box(extents=(30.0, 20.0, 12.0))
    v, f = np.asarray(box.vertices, dtype=np.float64), np.asarray(box.faces, dtype=np.int64)
    drop = np.flatnonzero((f == corner).any(axis=1))
    r, loops, n_kept = _filled(v, f, drop)

    assert len(loops) == 1 and len(loops[0]) < 12
    (rep,) = r.reports
    assert rep.method == "dp_refined_faces" and "surface(s) of the faces beside it extended" in rep.note
    assert_closed_consistent(r.faces)
    assert volume(r.vertices, r.faces) == pytest.approx(30.0 * 20.0 * 12.0, rel=1e-9)
    assert max(_distances(r, v, f, n_kept, drop)) <= 1e-6
    assert (np.abs(r.vertices[len(v):] - v[corner]).max(axis=1) < 1e-9).sum() == 1  # the corner itself


@pytest.mark.parametrize(("sections", "rows", "run"), [(24, 4, 2), (16, 3, 1), (32, 5, 3)])
def test_coarse_cylinder_rim_run_dropped_gets_the_rim_and_the_side_curvature(sections, rows, run):
    # a capped coarse cylinder (r 8, h 20): every face at `run` consecutive rim vertices dropped,
    # a loop of 5-7 vertices over the cap and the side; main's DP took the chord plane across
    # the rim (0.016-0.020 of the diagonal from the truth)
    v, f = revolved_solid(np.full(rows, 8.0), np.linspace(0.0, 20.0, rows), sections)
    rim = (rows - 1) * sections + np.arange(3, 3 + run)
    drop = np.flatnonzero(np.isin(f, rim).any(axis=1))
    r, loops, n_kept = _filled(v, f, drop)

    assert len(loops) == 1 and len(loops[0]) < 12
    (rep,) = r.reports
    assert rep.method == "dp_refined_faces" and "cylinder" in rep.note and "plane" in rep.note
    assert_closed_consistent(r.faces)
    diag = float(np.linalg.norm(np.ptp(v, axis=0)))
    sag = 8.0 * (1 - np.cos(np.pi / sections)) / diag  # the truth's facets are chords of the cylinder
    assert max(_distances(r, v, f, n_kept, drop)) <= sag + 1e-3
    new = r.vertices[len(v):]
    on_side = np.abs(np.hypot(new[:, 0], new[:, 1]) - 8.0) < 1e-6
    on_cap = np.abs(new[:, 2] - 20.0) < 1e-6
    assert (on_side | on_cap).all() and (on_side & on_cap).sum() >= 1  # the rim rebuilt


def test_small_holes_on_one_surface_or_with_their_edges_kept_keep_the_plain_dp():
    # cheap cases stay cheap and as they were: a box's bottom dropped (its walls do not meet
    # beyond the rim), two triangles across a box edge (the edge is on the loop), a triangle of
    # a coarse sphere (one smooth patch around it)
    box = trimesh.creation.box(extents=(30.0, 20.0, 12.0))
    v, f = np.asarray(box.vertices, dtype=np.float64), np.asarray(box.faces, dtype=np.int64)
    normals = trimesh.Trimesh(v, f, process=False).face_normals
    across = trimesh.Trimesh(v, f, process=False).face_adjacency
    bent = across[np.abs(np.einsum("ij,ij->i", normals[across[:, 0]], normals[across[:, 1]])) < 0.5][0]
    sphere = trimesh.creation.icosphere(subdivisions=2, radius=10.0)
    cases = [(v, f, np.flatnonzero(normals[:, 2] < -0.9)), (v, f, bent),
             (np.asarray(sphere.vertices), np.asarray(sphere.faces, dtype=np.int64), np.array([7]))]
    for vv, ff, drop in cases:
        r, loops, n_kept = _filled(vv, ff, drop)
        assert [rep.method for rep in r.reports] == ["dp"]
        assert len(r.vertices) == len(vv) and max(_distances(r, vv, ff, n_kept, drop)) <= 1e-9
