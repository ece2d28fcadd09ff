"""Coplanar face pairs are cut along each other's edges (paper, "Coplanar faces"): boxes on a grid,
whose faces share planes in every way, against manifold3d's union."""

from __future__ import annotations

import numpy as np
import pytest

from tests.repair.intersections.helpers import (
    assert_matches,
    assert_solid,
    crossing_face_pairs,
    point_to_surface,
    reference,
    surface_samples,
    volume,
)
from tests.repair.intersections.shapes import box, join
from worker.repair.intersections import resolve_intersections
from worker.repair.intersections.geometry import face_components
from worker.repair.intersections.tolerances import RELATIVE_TOLERANCE

# (lo, hi) per box; every case has faces of two or three boxes in one plane, overlapping in part
LAYOUTS = {
    "three_sharing_a_plane": [((2, 2, 0), (5, 4, 3)), ((2, 1, 0), (4, 4, 1)), ((2, 1, 0), (4, 4, 3))],
    "flush_tops": [((0, 0, 0), (3, 3, 2)), ((1, 1, 0), (4, 2, 2))],
    "stacked_offset": [((0, 0, 0), (2, 2, 2)), ((1, 1, 0), (3, 3, 2)), ((0, 1, 1), (2, 3, 3))],
    "corner_flush": [((0, 0, 0), (2, 2, 2)), ((0, 0, 0), (1, 3, 1))],
}


@pytest.mark.parametrize("name", sorted(LAYOUTS))
def test_resolve_boxes_with_coplanar_faces_is_their_union(name: str) -> None:
    boxes = [box(lo, hi) for lo, hi in LAYOUTS[name]]
    r = resolve_intersections(*join(*boxes))
    assert r.report.closed and r.report.pairs_coplanar > 0
    assert_solid(r.vertices, r.faces)
    assert_matches((r.vertices, r.faces), reference(boxes, "union"))
    assert crossing_face_pairs(r.vertices, r.faces) == 0


def test_resolve_random_boxes_on_a_grid_mostly_match_manifold() -> None:
    # not every layout resolves yet (some give up, closed=false, the input kept): none may be wrong.
    # Boxes that only touch stay two bodies (their contact kept twice), so the result is compared by
    # volume and by the union's surface lying on it
    rng = np.random.default_rng(1)
    resolved = 0
    for _ in range(40):
        boxes = []
        for _ in range(int(rng.integers(2, 4))):
            lo = rng.integers(0, 4, 3)
            boxes.append(box(tuple(lo), tuple(lo + rng.integers(1, 4, 3))))
        r = resolve_intersections(*join(*boxes))
        if not r.report.closed:
            continue
        resolved += 1
        assert_solid(r.vertices, r.faces)
        want = reference(boxes, "union")
        assert volume(r.vertices, r.faces) == pytest.approx(volume(*want), rel=1e-9)
        assert point_to_surface(surface_samples(*want, n=2000), r.vertices, r.faces).max() < 1e-9
    assert resolved >= 36


# A body touching, face to face, a place where two crossing (or overlapping) shells of another body
# coincide: winding 2 on that side, 1 on the other; contact all the same (house policy: bodies that
# only touch stay two), with one copy of the overlap's faces
TOUCHING_AN_OVERLAP = {
    "crossing_pair_on_a_slab": ([((0, 0, 0), (2, 1, 2)), ((1, 0, 0.5), (3, 1, 1.5))], [((0, -1, 0), (3, 0, 2))]),
    "stacked_pair_beside_a_box": ([((1, 3, 0), (2, 4, 2)), ((1, 3, 1), (2, 4, 3))], [((1, 1, 0), (2, 3, 2))]),
    "box_on_two_crossing": ([((3, 2, 3), (5, 3, 5)), ((2, 1, 3), (4, 3, 5))], [((3, 3, 3), (5, 4, 5))]),
}


@pytest.mark.parametrize("name", sorted(TOUCHING_AN_OVERLAP))
def test_resolve_body_touching_an_overlap_stays_two_bodies(name: str) -> None:
    first, second = ([box(lo, hi) for lo, hi in group] for group in TOUCHING_AN_OVERLAP[name])
    r = resolve_intersections(*join(*first, *second))
    assert r.report.closed
    assert_solid(r.vertices, r.faces)
    assert crossing_face_pairs(r.vertices, r.faces) == 0
    n, shell = face_components(r.faces, len(r.vertices))
    assert n == 2
    bodies = [(r.vertices, r.faces[shell == k]) for k in range(2)]
    for want in (reference(first, "union"), reference(second, "union")):
        got = min(bodies, key=lambda b: abs(volume(*b) - volume(*want)))
        assert_matches(got, want)


@pytest.mark.parametrize("lift", [1.2, 1.9])
@pytest.mark.parametrize("upper", [((1, 1, 1), (3, 3, 2)), ((1, -1, 1), (3, 1, 2))])
def test_resolve_box_resting_within_tolerance_on_another_is_closed(lift: float, upper: tuple) -> None:
    # the upper box's bottom lies lift vertex tolerances above the lower box's top: coplanar (within the
    # face slab) but further apart than the merge radius, so an edge of one crossing an edge of the
    # other in the plane must be the point where it crosses the other's side wall
    lower = box((0, 0, 0), (2, 2, 1))
    v, f = join(lower, box(*upper))
    diag = float(np.linalg.norm(v.max(axis=0) - v.min(axis=0)))
    v[8:][v[8:, 2] == 1, 2] += lift * RELATIVE_TOLERANCE * diag
    r = resolve_intersections(v, f)
    assert r.report.closed and r.report.pairs_coplanar > 0
    assert_solid(r.vertices, r.faces)
    assert crossing_face_pairs(r.vertices, r.faces) == 0
    assert volume(r.vertices, r.faces) == pytest.approx(volume(v, f), rel=1e-7)
    assert point_to_surface(surface_samples(v, f, n=2000), r.vertices, r.faces).max() < 4 * RELATIVE_TOLERANCE * diag


@pytest.mark.parametrize("rise", [3.0, 10.0])
@pytest.mark.parametrize("front", [0.05, 0.3])
def test_resolve_box_on_a_wedge_gap_within_tolerance_is_closed(rise: float, front: float) -> None:
    # the upper box's bottom rises from the lower box's top, rise tolerances over its depth: nearly
    # coplanar faces, each with an edge within the other's plane, the two edges apart across a thin
    # wedge; the segment found along the planes' line lies along one of them only
    lower, upper = box((0, 0, 0), (4, 4, 1)), box((0.5, front, 1), (3.5, 4, 2))
    v, f = join(lower, upper)
    diag = float(np.linalg.norm(v.max(axis=0) - v.min(axis=0)))
    tol = RELATIVE_TOLERANCE * diag
    bottom = (np.arange(len(v)) >= 8) & (v[:, 2] == 1)
    v[bottom, 2] += rise * tol / 4 * v[bottom, 1]
    r = resolve_intersections(v, f)
    assert r.report.closed
    assert_solid(r.vertices, r.faces)
    assert crossing_face_pairs(r.vertices, r.faces) == 0
    assert volume(r.vertices, r.faces) == pytest.approx(volume(v, f), rel=1e-7)
    assert point_to_surface(surface_samples(v, f, n=2000), r.vertices, r.faces).max() < 4 * tol


def test_resolve_boxes_jittered_within_tolerance_mostly_close() -> None:
    # every coordinate moved by up to 0.9 vertex tolerances: faces coplanar within the slab, their
    # vertices up to 3 tolerances apart; a face may pass that close to another's corner (a segment
    # shorter than the merge span, which cuts nothing). Not every layout closes yet; none may be wrong
    closed = 0
    for seed in range(30):
        rng = np.random.default_rng(seed)
        boxes = []
        for _ in range(2):
            lo = rng.integers(0, 4, 3)
            boxes.append(box(tuple(lo), tuple(lo + rng.integers(1, 4, 3))))
        v, f = join(*boxes)
        diag = float(np.linalg.norm(v.max(axis=0) - v.min(axis=0)))
        v = v + rng.uniform(-0.9, 0.9, v.shape) * RELATIVE_TOLERANCE * diag
        r = resolve_intersections(v, f)
        if not r.report.closed:
            continue
        closed += 1
        assert_solid(r.vertices, r.faces)
        assert crossing_face_pairs(r.vertices, r.faces) == 0
        want = reference([(v[:8], f[:12]), (v[8:], f[12:] - 8)], "union")
        assert volume(r.vertices, r.faces) == pytest.approx(volume(*want), rel=1e-7)
    assert closed >= 28
