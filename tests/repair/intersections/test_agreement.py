"""The check a resolve's result must pass: inside the result exactly where the input's winding
number is nonzero, tested with the changed faces only and at points just off them."""

from __future__ import annotations

import numpy as np

from tests import meshes
from tests.repair.intersections.shapes import box, join
from worker.repair.intersections.agreement import changed_faces, disagreements
from worker.repair.intersections.engine import resolve_intersections
from worker.repair.intersections.slivers import SLIVER_THICKNESS


def test_changed_faces_cancel_identical_faces_as_a_multiset():
    v, f = meshes.cube(10.0)
    doubled = np.vstack([f, f[:1]])
    flipped = f.copy()
    flipped[3] = flipped[3, ::-1]
    gone_in, new_out = changed_faces(v, doubled, v, flipped)
    assert len(gone_in) == 2 and sorted(np.asarray(gone_in) % 12) == [0, 3]  # a copy of face 0, and face 3
    assert new_out.tolist() == [3]
    # the same faces, each rotated to start at another corner, are the same faces
    same_in, same_out = changed_faces(v, f, v, f[:, [1, 2, 0]])
    assert len(same_in) == 0 and len(same_out) == 0


def test_a_true_union_agrees():
    a, b = box((0, 0, 0), (10, 10, 10)), box((5, 5, 5), (15, 15, 15))
    v, f = join(a, b)
    result = resolve_intersections(v, f)
    assert result.report.closed
    assert len(disagreements(v, f, result.vertices, result.faces)) == 0


def test_a_thin_solid_bridge_where_the_input_is_empty_is_found():
    # a slab 1/500 of the diagonal thick beside the body: random points in the box miss it
    body = box((0, 0, 0), (10, 10, 10))
    slab = box((10.5, 0, 0), (10.5 + 0.035, 10, 10))
    v_out, f_out = join(body, slab)
    wrong = disagreements(*body, v_out, f_out)
    assert len(wrong) > 0
    assert np.all((wrong[:, 0] > 10.5) & (wrong[:, 0] < 10.535))


def test_a_dropped_body_the_input_encloses_is_found():
    a, b = box((0, 0, 0), (10, 10, 10)), box((5, 5, 5), (15, 15, 15))
    v, f = join(a, b)
    wrong = disagreements(v, f, *a)
    assert len(wrong) > 0
    assert np.all(wrong.max(axis=1) > 10 - 1e-9)  # all in the part of b outside a


def test_a_removed_pocket_thinner_than_a_sliver_is_excused_a_thick_one_is_not():
    body = box((0, 0, 0), (10, 10, 10))
    diag = np.linalg.norm([10.0, 10.0, 10.0])
    for thickness, excused in ((0.2 * SLIVER_THICKNESS * diag, True), (0.05 * diag, False)):
        # a flap of the body's own top, as a crack's fold leaves it: solid in the input, dropped
        flap = box((2, 2, 10), (8, 8, 10 + thickness))
        v, f = join(body, flap)
        assert (len(disagreements(v, f, *body)) == 0) == excused


def test_a_removed_inside_out_fold_is_excused():
    body = box((0, 0, 0), (10, 10, 10))
    v, f = body
    flap_v, flap_f = box((2, 2, 10), (8, 8, 10.5))
    v_in, f_in = join(body, (flap_v, flap_f[:, ::-1]))  # winding -1 inside the flap
    assert len(disagreements(v_in, f_in, v, f)) == 0


def test_solid_removed_inside_a_pocket_resolve_dropped_is_excused_elsewhere_not():
    # a flap thicker than a sliver, gone from the result: a disagreement, unless resolve dropped it
    # as a sliver pocket (drop_slivers judges by volume, so a pocket may be thicker than the check's
    # SLIVER_THICKNESS allowance); a pocket dropped elsewhere excuses nothing here
    body = box((0, 0, 0), (10, 10, 10))
    flap_v, flap_f = box((2, 2, 10), (8, 8, 10.5))
    elsewhere_v, elsewhere_f = box((2, 2, -0.5), (8, 8, 0))
    v, f = join(body, (flap_v, flap_f))
    assert len(disagreements(v, f, *body)) > 0
    assert len(disagreements(v, f, *body, dropped=flap_v[flap_f])) == 0
    assert len(disagreements(v, f, *body, dropped=elsewhere_v[elsewhere_f])) > 0


def test_a_cavity_filled_inside_a_pocket_resolve_dropped_is_excused_elsewhere_not():
    # a fold's cavity: an inward-wound box inside the body (the input's winding number 0 there), gone
    # from the result, which is solid there: a disagreement, unless resolve dropped it as a sliver
    # pocket (fails on main, which excused only solid removed inside a dropped pocket); a pocket
    # dropped elsewhere excuses nothing, and without cavities_filled nothing is excused
    body = box((0, 0, 0), (10, 10, 10))
    cavity_v, cavity_f = box((2, 2, 4), (8, 8, 4.5))
    cavity_f = cavity_f[:, ::-1]
    elsewhere_v, elsewhere_f = box((2, 2, 7), (8, 8, 7.5))
    v, f = join(body, (cavity_v, cavity_f))
    assert len(disagreements(v, f, *body)) > 0
    assert len(disagreements(v, f, *body, dropped=cavity_v[cavity_f])) == 0
    assert len(disagreements(v, f, *body, dropped=elsewhere_v[elsewhere_f[:, ::-1]])) > 0
    assert len(disagreements(v, f, *body, dropped=cavity_v[cavity_f], cavities_filled=False)) > 0
