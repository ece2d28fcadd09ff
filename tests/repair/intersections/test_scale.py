"""Scale: two 100k-triangle spheres, the broad phase's rejection and the time against manifold3d."""

from __future__ import annotations

import time

import pytest

from tests.repair.intersections.helpers import assert_solid, to_manifold64, volume
from tests.repair.intersections.shapes import uv_sphere
from worker.repair.intersections import boolean_meshes


def test_boolean_union_spheres_broad_phase_rejects_most_pairs() -> None:
    a = uv_sphere(1.0, (0, 0, 0), 40)
    b = uv_sphere(1.0, (0.7, 0.3, 0.2), 40)
    r = boolean_meshes([a, b], "union")
    rep = r.report
    assert rep.pairs_considered == len(a[1]) * len(b[1])
    assert rep.pairs_tested < 0.01 * rep.pairs_considered
    assert rep.pairs_rejected_by_boxes == rep.pairs_considered - rep.pairs_tested
    assert set(rep.timings) >= {"broad", "narrow", "cut", "classify"}
    assert_solid(r.vertices, r.faces)


@pytest.mark.slow
def test_boolean_union_100k_spheres_within_budget() -> None:
    a = uv_sphere(1.0, (0, 0, 0), 158)  # 99,856 triangles
    b = uv_sphere(1.0, (0.7, 0.3, 0.2), 158)
    boolean_meshes([a, b], "union")  # warm imports and caches
    t0 = time.perf_counter()
    r = boolean_meshes([a, b], "union")
    ours = time.perf_counter() - t0
    ma, mb = to_manifold64(*a), to_manifold64(*b)
    t0 = time.perf_counter()
    ref = (ma + mb)
    ref.to_mesh64()
    theirs = time.perf_counter() - t0
    rep = r.report
    print(f"ours {ours:.3f}s manifold3d {theirs:.3f}s ratio {ours / theirs:.1f} timings {rep.timings} "
          f"rejected {rep.pairs_rejected_by_boxes / rep.pairs_considered:.6%}")
    assert rep.pairs_rejected_by_boxes > 0.99 * rep.pairs_considered
    assert abs(volume(r.vertices, r.faces) - ref.volume()) < 1e-6 * ref.volume()
    assert_solid(r.vertices, r.faces)
    assert ours < 20 * theirs  # goal 10x; see the report for the measured ratio
