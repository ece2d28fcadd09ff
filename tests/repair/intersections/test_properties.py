"""Metamorphic / randomized: primitives under random rigid motions, every op against manifold3d."""

from __future__ import annotations

import numpy as np
import trimesh
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from tests.repair.intersections.helpers import assert_matches, assert_solid, reference
from tests.repair.intersections.shapes import rotation
from worker.repair.intersections import boolean_all, resolve_intersections

PRIMITIVES = {
    "box": lambda: trimesh.creation.box((1.0, 0.8, 0.6)),
    "icosphere": lambda: trimesh.creation.icosphere(subdivisions=2, radius=0.6),
    "cylinder": lambda: trimesh.creation.cylinder(radius=0.4, height=1.2, sections=16),
}


def _placed(name: str, axis: tuple[float, float, float], degrees: float, shift: tuple[float, float, float]):
    m = PRIMITIVES[name]()
    v = np.asarray(m.vertices, float) @ rotation(np.asarray(axis) + 1e-3, degrees).T + np.asarray(shift)
    return v, np.asarray(m.faces, np.int64)


coord = st.floats(-1.0, 1.0, allow_nan=False)
motion = st.tuples(st.sampled_from(sorted(PRIMITIVES)), st.tuples(coord, coord, coord),
                   st.floats(0.0, 360.0), st.tuples(*(st.floats(-0.5, 0.5),) * 3))


@settings(max_examples=12, derandomize=True, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(motion, motion)
def test_boolean_all_primitives_rigid_motions_match_manifold(a, b) -> None:
    meshes = [_placed(*a), _placed(*b)]
    results = boolean_all(meshes)
    for op, r in results.items():
        want = reference(meshes, op)
        assert r.report.closed or r.report.status == "flagged"
        if r.report.closed:
            assert_solid(r.vertices, r.faces, allow_empty=len(want[1]) == 0)
            assert_matches((r.vertices, r.faces), want)


@settings(max_examples=6, derandomize=True, deadline=None)
@given(motion, motion)
def test_resolve_joined_primitives_is_union(a, b) -> None:
    (va, fa), (vb, fb) = _placed(*a), _placed(*b)
    r = resolve_intersections(np.vstack([va, vb]), np.vstack([fa, fb + len(va)]))
    assert_solid(r.vertices, r.faces)
    assert_matches((r.vertices, r.faces), reference([(va, fa), (vb, fb)], "union"))
