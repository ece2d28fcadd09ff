"""A needle's tip poking a few tolerances through a face, where the needle is narrower than the
tolerance (tips.py): its interval in the face's plane is one merged point, so nothing is cut; the
tip must not stay through the face (prusa_extruder_idler_quads, bench/README.md)."""

from __future__ import annotations

import numpy as np
import pytest

from tests.repair.crossings import crossing_pairs
from tests.repair.intersections.helpers import assert_solid, point_to_surface, volume
from tests.repair.intersections.shapes import box, join, tetrahedron
from worker.repair.intersections import resolve_intersections


def _needle(depth: float, width: float) -> tuple[np.ndarray, np.ndarray]:
    """A tetrahedron 1 long, its base (width wide) above the unit box's top, its apex depth below it."""
    return tetrahedron(np.array([[0.5, 0.5, 1.0 - depth], [0.5, 0.5, 2.0], [0.5 + width, 0.5, 2.0],
                                 [0.5, 0.5 + width, 2.0]]))


@pytest.mark.parametrize("depth", [2e-8, 5e-8, 2e-7])
def test_needle_tip_through_a_face_is_not_left_crossing(depth: float) -> None:
    width = 2e-9 / depth  # 2e-9 wide at the box's top: under the tolerance (1e-9 of the diagonal, 2.4e-9)
    v, f = join(box(), _needle(depth, width))
    assert len(crossing_pairs(v, f)) == 4
    r = resolve_intersections(v, f)
    assert r.report.closed
    assert_solid(r.vertices, r.faces)
    assert len(crossing_pairs(r.vertices, r.faces)) == 0
    assert volume(r.vertices, r.faces) == pytest.approx(1.0 + width * width / 6, rel=1e-9)
    assert point_to_surface(r.vertices, v, f).max() <= depth * 1.01
    assert r.vertices[:, 2][r.vertices[:, 2] > 0.5].min() == pytest.approx(1.0, abs=1e-12)  # the tip on the top


def test_needle_wide_at_the_face_is_cut() -> None:
    v, f = join(box(), _needle(0.05, 0.01))  # 5e-4 wide at the top: cut there, the tip dropped
    r = resolve_intersections(v, f)
    assert r.report.closed
    assert_solid(r.vertices, r.faces)
    assert len(crossing_pairs(r.vertices, r.faces)) == 0
    assert r.vertices[:, 2].min() == pytest.approx(0.0)
    assert not np.any((r.vertices[:, 2] < 1.0 - 1e-12) & (r.vertices[:, 2] > 0.5))


@pytest.mark.parametrize("depth", [2e-9, 3.5e-9])
def test_corner_in_a_face_slab_touches_it(depth: float) -> None:
    # one corner of a tetrahedron within the top face's slab (2 tol, tol 2.4e-9) but under it: in the
    # plane by the tolerance, so nothing is cut, and it must not stay through the face
    v, f = join(box(), tetrahedron(np.array([[0.3, 0.6, 1.0 - depth], [0.1, 0.5, 1.5], [0.5, 0.5, 1.5],
                                             [0.3, 0.8, 1.5]])))
    assert len(crossing_pairs(v, f, tol=1e-12)) == 3
    r = resolve_intersections(v, f)
    assert r.report.closed
    assert_solid(r.vertices, r.faces)
    assert len(crossing_pairs(r.vertices, r.faces, tol=1e-12)) == 0
    assert r.vertices[:, 2][r.vertices[:, 2] > 0.5].min() == 1.0
    assert point_to_surface(r.vertices, v, f).max() <= depth * 1.01
