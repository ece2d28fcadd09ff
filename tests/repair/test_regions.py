"""count_crack_regions: components joined across cracks, in memory proportional to the footprints."""

from __future__ import annotations

import tracemalloc

import numpy as np
import pytest
import scipy.spatial  # noqa: F401  imported before tracing: its import would count as the stage's memory

from worker.repair.topology.regions import count_crack_regions

# coarse 16-gons: each border edge turns by 2π/16 < CHORD_MAX_TURN, so every footprint is widened by
# its chord's sagitta (≈ 1.5 mm at radius 40): a printer bed's rim and slots, exported coarse
RING_SIDES, RING_RADIUS, RING_GAP, RINGS = 16, 40.0, 0.5, 6


def _ring(radius: float, centre: tuple[float, float]) -> np.ndarray:
    t = np.linspace(0.0, 2.0 * np.pi, RING_SIDES, endpoint=False)
    return np.stack([centre[0] + radius * np.cos(t), centre[1] + radius * np.sin(t), np.zeros(RING_SIDES)], -1)


def _rings() -> tuple[np.ndarray, list[np.ndarray], np.ndarray]:
    """RINGS concentric coarse rings RING_GAP apart (one component each) and one far from them."""
    rings = [_ring(RING_RADIUS + k * RING_GAP, (0.0, 0.0)) for k in range(RINGS)]
    rings.append(_ring(RING_RADIUS, (4.0 * RING_RADIUS, 0.0)))
    loops = [k * RING_SIDES + np.arange(RING_SIDES) for k in range(len(rings))]
    return np.vstack(rings), loops, np.arange(len(rings), dtype=np.int64)


def test_count_crack_regions_widened_coarse_rings_in_proportional_memory():
    v, loops, loop_component = _rings()
    tracemalloc.start()
    try:
        regions = count_crack_regions(v, loops, loop_component, len(loops), reach=0.2, discretization=0.1)
        _, peak = tracemalloc.get_traced_memory()
    finally:
        tracemalloc.stop()
    assert regions == 2  # the concentric rings within their widened reach of each other, and the far one
    # 18k footprints, 1.2M pairs within the widened reach (8e2bffc listed them: 92 MB traced)
    assert peak < 20e6


def test_count_crack_regions_rings_beyond_reach_stay_apart():
    v, loops, loop_component = _rings()
    regions = count_crack_regions(v, loops, loop_component, len(loops), reach=0.2, discretization=0.1,
                                  local_epsilon=False)
    assert regions == len(loops)  # 0.5 mm apart, beyond ε = 0.2 without the chord widening


@pytest.mark.parametrize("listed_ball", [0.0, np.inf], ids=["nearest-neighbour rounds", "pairs listed"])
def test_join_regions_is_the_pair_graphs_components(monkeypatch, listed_ball):
    monkeypatch.setattr("worker.repair.topology.regions.REGION_LISTED_BALL", listed_ball)
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components

    from worker.repair.match.chord import pairs_within, search_radius
    from worker.repair.topology.regions import _join_regions

    rng = np.random.default_rng(7)
    for _ in range(30):
        n, k = int(rng.integers(1, 300)), int(rng.integers(1, 30))
        points, component = rng.random((n, 3)) * 3.0, rng.integers(0, k, n)
        epsilon = float(rng.uniform(0.02, 0.3))
        extra = np.where(rng.random(n) < 0.5, rng.exponential(0.3, n), 0.0)
        pairs = pairs_within(points, epsilon, extra)
        a, b = component[pairs[:, 0]], component[pairs[:, 1]]
        graph = coo_matrix((np.ones(len(a)), (a, b)), shape=(k, k))
        expected = connected_components(graph, directed=False)[1]
        region = _join_regions(points, epsilon, search_radius(epsilon, extra, n), component, k)
        # the same partition: each region one expected label, as many regions as labels
        assert len(np.unique(region)) == len(np.unique(expected))
        assert len(np.unique(np.stack([region, expected], 1), axis=0)) == len(np.unique(expected))


def _small_rings(count: int) -> tuple[np.ndarray, list[np.ndarray], np.ndarray]:
    """``count`` coarse 16-gons of radius 2 on a grid 5 apart (a support structure's open tube ends), every
    second one doubled 0.15 above its neighbour: within its chord-widened reach, beyond ε."""
    side = int(np.ceil(np.sqrt(count / 2)))
    rings = []
    for k in range(count // 2):
        centre = (5.0 * (k % side), 5.0 * (k // side))
        ring = _ring(2.0, centre)
        rings += [ring, ring + [0.0, 0.0, 0.15]]
    loops = [k * RING_SIDES + np.arange(RING_SIDES) for k in range(len(rings))]
    return np.vstack(rings), loops, np.arange(len(rings), dtype=np.int64)


def test_count_crack_regions_many_small_pieces_lists_the_pairs(monkeypatch):
    """1,200 small pieces, 150k widened footprints with a few neighbours each: the pairs are listed and
    joined, not searched for by Borůvka's rounds over 11 label bits (1.9 s against 0.36 s of CPU at
    0779329, bench/README.md), and the regions are the pair graph's components."""
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components

    from worker.repair.match.chord import pairs_within, widening
    from worker.repair.match.footprints import sample_borders
    from worker.repair.topology import regions as regions_module

    def no_rounds(*args, **kwargs):
        raise AssertionError("Borůvka's rounds on a mesh of small pieces")

    monkeypatch.setattr(regions_module, "_join_within", no_rounds)
    v, loops, loop_component = _small_rings(1200)
    regions = count_crack_regions(v, loops, loop_component, len(loops), reach=0.1, discretization=0.1)
    fp = sample_borders(v, loops, 0.1).footprints
    pairs = pairs_within(fp.points, 0.1, widening(v, loops, fp))
    a, b = loop_component[fp.loop[pairs[:, 0]]], loop_component[fp.loop[pairs[:, 1]]]
    expected = connected_components(coo_matrix((np.ones(len(a)), (a, b)), shape=(len(loops),) * 2))[0]
    assert regions == expected == len(loops) // 2  # each ring joined to its double, no other
