"""The classification's winding numbers hold one block of solid-angle temporaries at a time, not a
whole chunk's: the memory of the near field does not grow with WINDING_BLOCK's chunk of pairs."""

from __future__ import annotations

import tracemalloc

import numpy as np

from tests import meshes
from worker.repair.intersections import point_winding
from worker.repair.intersections.tolerances import Tolerances


def test_near_field_memory_is_a_block_of_pairs_not_the_chunk(monkeypatch):
    monkeypatch.setattr(point_winding, "WINDING_BLOCK", 400_000)
    monkeypatch.setattr(point_winding, "SOLID_ANGLE_BLOCK", 1 << 14, raising=False)
    v, f = meshes.uv_sphere(64, 32, 10.0)
    rng = np.random.default_rng(0)
    q = rng.normal(size=(600, 3))
    q *= (rng.uniform(2.0, 9.5, len(q)) / np.linalg.norm(q, axis=1))[:, None]  # inside the sphere
    nq = np.tile([0.0, 0.0, 1.0], (len(q), 1))
    zeros = np.zeros(len(f), np.int64)

    tracemalloc.start()
    try:
        base, coin, _, _ = point_winding.winding_at_points(q, nq, np.zeros(len(q), np.int64), v[f], zeros, zeros,
                                                           1, Tolerances.from_length(1e-6), [])
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()

    assert np.all(np.abs(base[:, 0] - 1.0) < 0.05) and not coin.any()  # every point inside, none on the surface
    assert peak < 80e6  # main: 107 MB, the chunk's 400k pairs of temporaries at once
