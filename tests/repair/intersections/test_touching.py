"""Edges where two solid wedges of the result meet (touching.py): an inside-out shell crossing another
leaves, along each crossing line, two pieces of each shell's face running the line the same way (one
kept as it was, one flipped), so each shell's two faces there bound two different wedges and pairing
them by shell misorients the result. Built from primitives: a box and an inside-out box crossing it,
whose |winding number| >= 1 region is their symmetric difference (manifold3d's A - B plus B - A)."""

from __future__ import annotations

import numpy as np
import pytest

from tests.repair.crossings import crossing_pairs
from tests.repair.intersections.helpers import assert_solid, reference, volume
from tests.repair.intersections.shapes import box, join, moved, rotation
from worker.repair.intersections import resolve_intersections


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
