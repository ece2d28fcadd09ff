"""Holes whose loop passes one position twice (pinched): cut there into loops that pass each
position once, each filled on its own (issue 11 item 3). Every solid is built here from
primitives: the box of ``test_multiface`` with its top and front dropped, and beside the hole a
triangle of a face kept missing that touches the hole at one loop vertex only (the sliver of an
unstitched crack reaching the hole's rim)."""

from __future__ import annotations

import numpy as np
import pytest

from tests.repair.test_holes import assert_closed_consistent, border_loops, volume
from tests.repair.test_multiface import assert_rebuilt, extruded, genus_and_shells, rectangle
from worker.repair.holes.fill import fill_holes
from worker.repair.holes.loops import pinch_loops, pinched

BOX = 8.0 * 10.0 * 6.0


def box_with_top_and_front_dropped() -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """The 8 × 10 × 6 box (x, y, z), its faces, the kept ones and their one border loop."""
    v, f = extruded(rectangle(10.0, 6.0, 4), 8.0, 4)
    c = v[f].mean(axis=1)
    kept = f[~((np.abs(c[:, 2] - 6.0) < 1e-9) | (np.abs(c[:, 1]) < 1e-9))]
    (loop,) = border_loops(kept)
    return v, f, kept, loop


def touching_face(v: np.ndarray, kept: np.ndarray, loop: np.ndarray, plane: tuple[int, float]) -> tuple[int, int]:
    """A kept face on the plane x[axis] = value with one corner on the loop, at a vertex where
    the loop runs straight on, and no edge on it: (face row, that corner)."""
    axis, value = plane
    on_loop = np.isin(kept, loop)
    at = np.flatnonzero((on_loop.sum(axis=1) == 1) & (np.abs(v[kept][:, :, axis] - value) < 1e-9).all(axis=1))
    for row in at.tolist():
        q = int(kept[row][on_loop[row]][0])
        k = int(np.flatnonzero(loop == q)[0])
        before, after = v[loop[k - 1]] - v[q], v[loop[(k + 1) % len(loop)]] - v[q]
        if np.linalg.norm(np.cross(before, after)) < 1e-9:
            return row, q
    raise AssertionError("no such face")


def split_at(kept: np.ndarray, q: int, copy: int, removed: int) -> np.ndarray:
    """The kept faces without row ``removed``, the faces around q on one side of it (joined to
    the first face of that side through edges at q) using ``copy`` instead: two vertices at one
    place, as where a crack's two sides were left unstitched."""
    faces = np.delete(kept, removed, axis=0)
    around = np.flatnonzero((faces == q).any(axis=1))
    side = {int(around[0])}
    grew = True
    while grew:
        grew = False
        for a in around.tolist():
            if a not in side and any(len(set(faces[a]) & set(faces[b])) == 2 for b in side):
                side.add(a)
                grew = True
    rows = sorted(side)
    faces[rows] = np.where(faces[rows] == q, copy, faces[rows])
    return faces


def test_pinched_loop_is_split_into_the_hole_across_two_planes_and_the_sliver():
    # the right end (x = 8) keeps all its faces but one that touches the hole's rim at one vertex;
    # the faces there on one side of it use a copy of that vertex, so the border is one loop that
    # passes the place twice (on main: faired whole, off the box by several per cent)
    v, f, kept, loop = box_with_top_and_front_dropped()
    row, q = touching_face(v, kept, loop, (1, 10.0))
    copy = len(v)
    v = np.concatenate([v, v[[q]]])
    faces = split_at(kept, q, copy, row)
    loops = border_loops(faces)
    assert len(loops) == 1 and pinched(v[loops[0]])

    r = fill_holes(v, faces, loops, fair_min_vertices=12)

    assert_closed_consistent(r.faces)
    assert volume(r.vertices, r.faces) == pytest.approx(BOX, rel=1e-9)
    assert_rebuilt(r, v, f, len(faces))
    (rep,) = r.reports
    assert rep.method == "dp_refined_faces" and "cut there into 2 loops" in rep.note


def test_loop_through_one_vertex_twice_is_split_and_each_part_filled_on_its_surface():
    # as above with the vertex left whole: the loop is given passing it twice (on main: its
    # simple cycles got the plain DP, the two planes' cycle a flat patch across the box's corner)
    v, f, kept, loop = box_with_top_and_front_dropped()
    row, q = touching_face(v, kept, loop, (1, 10.0))
    faces = np.delete(kept, row, axis=0)
    a, b, c = kept[row]
    k = int(np.flatnonzero(loop == q)[0])
    loop = np.roll(loop, -k)  # loop[0] = q
    tri = np.roll([a, b, c], -[a, b, c].index(q))  # q, then its face's other corners in its order
    walk = np.concatenate([loop, [tri[0], tri[2], tri[1]]])  # the sliver's border runs against its face
    assert pinched(v[walk]) and len(pinch_loops(v, walk)) == 2

    r = fill_holes(v, faces, [walk], fair_min_vertices=12)

    assert_closed_consistent(r.faces)
    assert genus_and_shells(r.faces) == (0, 1)
    assert volume(r.vertices, r.faces) == pytest.approx(BOX, rel=1e-9)
    assert_rebuilt(r, v, f, len(faces))
    (rep,) = r.reports
    assert rep.method == "dp_refined_faces"


def test_annulus_whose_rims_touch_is_not_cut_into_two_discs():
    # a plate's top dropped but for one triangle touching the rim at one vertex: the hole is the
    # annulus around it, one loop through that vertex twice. A disc on the outer rim would cover
    # the triangle (its vertices lie on that disc's patch), so the loop is not cut into two
    # loops filled on their surfaces; it keeps the fill it had (a guard: as on main)
    v, f = extruded(rectangle(4.0, 4.0, 4), 4.0, 4)
    c = v[f].mean(axis=1)
    top = np.abs(c[:, 2] - 4.0) < 1e-9
    (rim,) = border_loops(f[~top])
    on_rim = np.isin(f, rim)
    island = int(np.flatnonzero(top & (on_rim.sum(axis=1) == 1) & (np.abs(c[:, 1] - 2.0) < 1.0))[0])
    tri = f[island]
    q = int(tri[on_rim[island]][0])
    tri = np.roll(tri, -list(tri).index(q))
    walk = np.concatenate([np.roll(rim, -int(np.flatnonzero(rim == q)[0])), tri])  # the rim, then the island's edges
    kept = f[~top | (np.arange(len(f)) == island)]
    assert pinched(v[walk])

    r = fill_holes(v, kept, [walk], fair_min_vertices=12)

    (rep,) = r.reports
    assert rep.method == "degenerate" and "simple cycles" in rep.note
    assert_closed_consistent(r.faces)
    assert volume(r.vertices, r.faces) == pytest.approx(64.0, rel=1e-9)


def test_pinch_loops_cut_at_each_pinch_and_close_through_the_copies():
    # a figure eight through one vertex, through two vertices at one place, and a loop pinched
    # twice; consecutive vertices at one place are no pinch
    v = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [-1, 0, 0], [0, -1, 0], [0, 0, 0], [2, 2, 0], [2, 2, 0]], float)
    assert [c.tolist() for c in pinch_loops(v, np.array([0, 1, 2, 0, 3, 4]))] == [[0, 1, 2], [0, 3, 4]]
    assert [c.tolist() for c in pinch_loops(v, np.array([1, 2, 5, 3, 4, 0]))] == [[5, 3, 4, 0], [1, 2, 5, 0]]
    nested = np.array([0, 1, 6, 2, 7, 5, 3, 4])  # (2, 2, 0) passed inside the loop through (0, 0, 0)
    cycles = pinch_loops(v, nested)
    assert [c.tolist() for c in cycles] == [[6, 2, 7], [0, 1, 6, 7, 5], [0, 5, 3, 4]]
    crossed = np.array([0, 1, 6, 2, 5, 3, 7, 4])  # the two pinches interleaved
    cycles = pinch_loops(v, crossed)
    assert [c.tolist() for c in cycles] == [[0, 1, 6, 2, 5], [0, 5, 3, 7, 4]]
    assert not any(pinched(v[c]) for c in cycles)
    assert [c.tolist() for c in pinch_loops(v, np.array([1, 6, 7, 2]))] == [[1, 6, 7, 2]]


def test_chain_of_small_lobes_keeps_the_whole_loops_fill():
    # four diamonds in a row, their tips two vertices at one place (a zipped crack's remnant): no
    # lobe is large enough for a fitted surface, so the cut gains nothing and the loop keeps the
    # fill it had (a guard: as on main)
    top = [[x, 1.0 if x % 2 else 0.0, 0.0] for x in range(9)]  # (0, 0) → (8, 0) over the tops
    bottom = [[x, -1.0 if x % 2 else 0.0, 0.0] for x in range(7, 0, -1)]  # and back under them
    v = np.array(top + bottom, dtype=float)
    walk = np.arange(len(v))
    assert pinched(v[walk]) and len(pinch_loops(v, walk)) == 4

    r = fill_holes(v, np.empty((0, 3), np.int64), [walk], fair_min_vertices=12)

    (rep,) = r.reports
    assert "cut there" not in (rep.note or "")
