"""Small solids beside a big one, and a shell that touches itself (issue 10, the printer beds): a
resolve keeps every piece the input encloses. A shell that meets itself may come apart where it
touches itself (its pieces shells of their own), and a small shell is no sliver of the cut because
another, unrelated, shell is a million times bigger."""

from __future__ import annotations

import numpy as np

from tests.repair.intersections.helpers import Mesh, assert_solid, crossing_face_pairs, volume
from tests.repair.intersections.shapes import box, join
from worker.repair.intersections import resolve_intersections
from worker.repair.intersections.geometry import face_components


def edge_bowtie() -> Mesh:
    """Two unit cubes touching along an edge, one shell through one shared corner: the result's
    touching edge is split, and the two cubes come out as two shells."""
    v, f = join(box((0, 0, 0), (1, 1, 1)), box((1, 1, 0), (2, 2, 1)))
    f = f.copy()
    f[f == 8] = 2  # the second cube's corner (1, 1, 0) is the first one's
    return v, f


def test_resolve_shell_touching_itself_comes_out_as_its_pieces():
    v, f = edge_bowtie()
    r = resolve_intersections(v, f)
    assert r.report.closed and r.report.shells_in == 1 and r.report.shells_out == 2
    assert_solid(r.vertices, r.faces)
    assert abs(volume(r.vertices, r.faces) - 2.0) < 1e-9
    assert crossing_face_pairs(r.vertices, r.faces) == 0


def test_resolve_keeps_small_solids_beside_a_big_one():
    # each small cube is 1/8e6 of the big box: under the sliver volume of the largest shell, but the
    # whole of its own input shell
    v, f = join(edge_bowtie(), box((10, 10, 10), (210, 210, 210)))
    r = resolve_intersections(v, f)
    assert r.report.closed and r.report.shells_out == 3
    assert abs(volume(r.vertices, r.faces) - (8e6 + 2.0)) < 1e-6
    n, shell = face_components(r.faces, len(r.vertices))
    small = [s for s in range(n) if r.vertices[r.faces[shell == s]].max() <= 2.0]
    assert len(small) == 2
    assert crossing_face_pairs(r.vertices, r.faces) == 0
    assert np.isclose(sum(volume(r.vertices, r.faces[shell == s]) for s in small), 2.0)
