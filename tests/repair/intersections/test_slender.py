"""A few long slender faces cut hundreds of times (boolean_glb's class): a bar crossed along its
length by small rotated cubes resolves under the default work budget to manifold3d's union."""

from __future__ import annotations

import numpy as np

from tests.repair.intersections.helpers import (
    Mesh,
    assert_matches,
    assert_solid,
    crossing_face_pairs,
    reference,
)
from tests.repair.intersections.shapes import box, join, moved, rotation
from worker.repair.intersections import engine
from worker.repair.intersections.budget import WorkBudget


def bar_crossed_by_cubes(k: int) -> list[Mesh]:
    """A 0.3 x 0.3 bar 0.8·k long (12 faces) and k cubes of edge 0.4 through it, each turned differently."""
    bar = box((0, 0, 0), (0.8 * k, 0.3, 0.3))
    cubes = [moved(box((-0.2, -0.2, -0.2), (0.2, 0.2, 0.2)), rotation(np.array([1.0, 0.3 + 0.1 * (i % 3), 0.7]), 17 * i),
                   (0.5 + 0.8 * i, 0.15, 0.15)) for i in range(k)]
    return [bar, *cubes]


def test_resolve_slender_faces_cut_hundreds_of_times_within_budget() -> None:
    meshes = bar_crossed_by_cubes(40)
    v, f = join(*meshes)
    b = WorkBudget(len(f))
    r = engine._resolve(v, f, None, b)
    assert r.report.closed, r.report.note
    assert b.used["segments in one face"] > 120  # the bar's long faces
    assert_solid(r.vertices, r.faces)
    assert_matches((r.vertices, r.faces), reference(meshes, "union"))
    assert crossing_face_pairs(r.vertices, r.faces) == 0
