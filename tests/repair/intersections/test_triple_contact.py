"""A triple point that one face decides by tolerance and the other two by crossing (Segal & Sequin,
"Numerical accuracy"): faces a and b a fraction of a degree apart, meeting at a common corner p, and a
face c across both near p. On c the traces of a and b are nearly parallel, and the end e of a's trace
(where a's edge from p, which lies nearly in b's plane, crosses c) is within tolerance of b's trace: a
T-contact. In a and in b the other two traces cross properly, at the three planes' point x, tens of
tolerances from e. With x and e two vertices, b is split at e (the contact) and at x, a at both, and the
arrangement has edges of three faces (generated plate_holes s4_011: a plate face, a hole fill and a
stitch at a hole's rim, with the hole's wall). The contact's point is the triple point for all three.
Built from primitives: two tetrahedra with tops a, b at one corner and a box whose side is c."""

from __future__ import annotations

import numpy as np
import pytest

from tests.repair.crossings import crossing_pairs
from tests.repair.intersections.helpers import assert_solid, reference, volume
from tests.repair.intersections.shapes import box, join, tetrahedron
from worker.repair.intersections import resolve_intersections


def _parts(slope_x: float, slope_y: float, depth: float) -> list[tuple[np.ndarray, np.ndarray]]:
    """Tetrahedron a with top in z = 0 (its edge from p = 0 along -x), tetrahedron b with top in
    z = slope_x x + slope_y y through p (a's edge drifts off it by slope_x), and a box whose side
    x = -depth crosses that edge at e = (-depth, 0, 0), 0.1-0.7 tolerances off b's plane."""
    a = tetrahedron(np.array([[0, 0, 0], [-0.3, 1, 0], [-1, 0, 0], [-0.4, 0.3, -1]], float))
    b_top = [(-1, -0.5), (-1, 0.5)]
    b = tetrahedron(np.array([[0, 0, 0], *[(x, y, slope_x * x + slope_y * y) for x, y in b_top],
                              [-0.5, 0, -1.1]], float))
    c = box((-depth - 0.5, -0.3, -0.36), (-depth, 0.39, 0.24))
    return [a, b, c]


def _assert_resolved_to_their_union(parts: list) -> None:
    """resolve closes on the parts together: a solid, manifold3d's union volume, no crossing pairs."""
    v, f = join(*parts)
    r = resolve_intersections(v, f)
    assert r.report.closed, r.report.note
    assert_solid(r.vertices, r.faces)
    want = volume(*reference(parts, "union"))
    assert abs(volume(r.vertices, r.faces) - want) <= 1e-6 * want
    assert len(crossing_pairs(r.vertices, r.faces)) == 0


@pytest.mark.parametrize(("slope_x", "slope_y", "depth"), [
    (-4e-5, -4.2e-3, 3e-6), (-4e-5, -4.2e-3, 9e-6), (-4e-5, -2e-3, 3e-6), (-8e-5, -4.2e-3, 3e-6),
])
def test_triple_point_decided_by_contact_in_one_face_is_that_point_in_all(
        slope_x: float, slope_y: float, depth: float) -> None:
    _assert_resolved_to_their_union(_parts(slope_x, slope_y, depth))


def test_triple_point_of_well_separated_traces_unchanged() -> None:
    """Wider angles (no trace within tolerance of another's end): the crossing's own point, as before."""
    _assert_resolved_to_their_union(_parts(-4e-2, -0.2, 3e-3))
