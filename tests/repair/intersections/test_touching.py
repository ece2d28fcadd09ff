"""Edges with four faces, split by touching.py (issue 10): two solids touching along an edge, and an
inside-out shell crossing another, which leaves along each crossing line two pieces of each shell's
face running the line the same way (one kept as it was, one flipped), so each shell's two faces there
bound two different wedges and pairing them by shell misorients the result. Every result must be
closed, outward, accepted by manifold3d, free of crossing faces (by tests/repair/crossings.py, which
shares nothing with the engine), with the volume of its |winding number| >= 1 region."""

from __future__ import annotations

import numpy as np
import pytest

from tests.repair.crossings import crossing_pairs
from tests.repair.intersections.helpers import Mesh, assert_solid, reference, volume
from tests.repair.intersections.shapes import box, join, moved, rotation
from worker.repair.intersections import resolve_intersections


def posts_under_a_cap() -> Mesh:
    """Two posts touching along their edge x = y = 1, joined at the top by a cap that overlaps both
    (its underside pieces meet at a point on the edge): the posts' faces are one sheet through the
    cap, so the edge comes apart only where its faces' fans do. Volume 3 + 3 + 1.5 - 2 x 0.25."""
    return join(box((0, 0, 0), (1, 1, 3)), box((1, 1, 0), (2, 2, 3)), box((0.5, 0.5, 2), (1.5, 1.5, 3.5)))


def _resolved_solid(v: np.ndarray, f: np.ndarray, want_volume: float):
    """resolve_intersections' result, checked: closed, a solid, of want_volume, no two faces crossing."""
    r = resolve_intersections(v, f)
    assert r.report.closed
    assert_solid(r.vertices, r.faces)
    assert abs(volume(r.vertices, r.faces) - want_volume) < 1e-9
    assert len(crossing_pairs(r.vertices, r.faces)) == 0
    return r


def test_resolve_posts_touching_along_an_edge_under_a_cap():
    _resolved_solid(*posts_under_a_cap(), 7.0)


def test_resolve_posts_under_a_cap_with_a_slab_against_one():
    # a slab standing in the corner beside the posts' edge, face to face against one post and the
    # cap: faces of one triangle back to back (one angle about an edge) alternate in direction with
    # the faces around them only when put in the right order. Volume 7 + 0.5 x 0.5 x 3
    _resolved_solid(*join(posts_under_a_cap(), box((1, 0, 0), (1.5, 0.5, 3))), 7.75)


def test_resolve_posts_under_a_cap_through_a_band():
    # a band round the posts low down: the posts' edge touches from the floor to the band (one end
    # free) and from the band to the cap (both ends inside the one body). Paired by posts there, the
    # edge's fans join at both ends: that stretch takes the other pairing. Volume 7 + 0.5 - 2 x 0.125
    r = _resolved_solid(*join(posts_under_a_cap(), box((0.5, 0.5, 0.5), (1.5, 1.5, 1))), 7.25)
    assert r.report.shells_out == 1


@pytest.mark.parametrize("degrees", [0.0, 15.0])
def test_resolve_box_and_inside_out_box_crossing_it_gives_their_symmetric_difference(degrees: float) -> None:
    a = box((0, 0, 0), (2, 2, 2))
    b = moved(box((1, 0.5, 1), (3, 1.5, 3)), rotation(np.array([1.0, 2.0, 3.0]), degrees))
    inside_out = (b[0], b[1][:, ::-1].copy())
    r = resolve_intersections(*join(a, inside_out))
    assert r.report.closed, r.report.note
    assert_solid(r.vertices, r.faces)
    assert len(crossing_pairs(r.vertices, r.faces)) == 0
    want = volume(*reference([a, b], "difference")) + volume(*reference([b, a], "difference"))
    assert volume(r.vertices, r.faces) == pytest.approx(want, rel=1e-9)
