"""A shell that touches itself face to face (two of its parts back to back, solid on both sides): the
union keeps both layers, as it keeps two shells in contact, instead of fusing them and moving the
input surface by the parts' thickness. Built from primitives: a block with a slot of no width, alone
and crossed by a box."""

from __future__ import annotations

import numpy as np
import pytest

from tests.repair.intersections.helpers import (
    assert_solid,
    crossing_face_pairs,
    point_to_surface,
    reference,
    surface_samples,
    volume,
)
from tests.repair.intersections.shapes import box, join, slotted_block
from worker.repair.finish.union import union_shells
from worker.repair.report import FACE_KINDS


def _union(v: np.ndarray, f: np.ndarray):
    kind = np.full(len(f), FACE_KINDS.index("original"), np.int8)
    return union_shells(v, f, kind, takes_part=np.ones(len(f), bool))


@pytest.mark.parametrize("crossed", [False, True])
def test_union_keeps_the_walls_of_a_slot_of_no_width(crossed: bool) -> None:
    block = slotted_block(10.0)
    bar = box((-5.0, 3.0, 3.0), (25.0, 7.0, 7.0))  # through both arms' feet, below the slot
    pieces = [block, bar] if crossed else [block]
    v, f = join(*pieces)
    u = _union(v, f)
    assert u.report.closed, u.report.note
    assert_solid(u.vertices, u.faces)
    assert crossing_face_pairs(u.vertices, u.faces) == 0
    want = volume(*reference(pieces, "union"))
    assert abs(volume(u.vertices, u.faces) - want) < 1e-5 * want
    # the slot's walls stay where they were (pushed apart by the contact push only): fused, they
    # would be 5 from the result
    walls = np.flatnonzero(np.all(np.isclose(block[0][block[1]][:, :, 0], 10.0), axis=1))
    assert len(walls) == 4
    diag = float(np.linalg.norm(v.max(axis=0) - v.min(axis=0)))
    got = point_to_surface(surface_samples(block[0], block[1][walls], n=400), u.vertices, u.faces)
    assert got.max() < 1e-5 * diag


def test_union_fuses_a_slot_whose_walls_the_repair_made() -> None:
    # the same slot, its walls the repair's fills (kind "hole": a fill lying on a face of its shell, as
    # on the unseen seeds' drums and hollow box, which kept such layers made worse): fused, as before
    block = slotted_block(10.0)
    v, f = block
    walls = np.flatnonzero(np.all(np.isclose(v[f][:, :, 0], 10.0), axis=1))
    kind = np.full(len(f), FACE_KINDS.index("original"), np.int8)
    kind[walls] = FACE_KINDS.index("hole")
    u = union_shells(v, f, kind, takes_part=np.ones(len(f), bool))
    assert u.report.closed, u.report.note
    assert_solid(u.vertices, u.faces)
    assert abs(volume(u.vertices, u.faces) - 20.0 * 10.0 * 20.0) < 1e-6 * 4000.0
    got = point_to_surface(surface_samples(v, f[walls], n=400), u.vertices, u.faces)
    assert got.max() > 4.0  # the walls' middle is 5 from the block's sides
